"""``pentamesh cfd HEAD RESPIRATOR -o OUT``: the three-zone CFD mesh (paper section 3)."""

from __future__ import annotations

from ._common import add_output_arguments, check_output_target, export_with_report, positive_float, positive_int

NAME = "cfd"
HELP = "three-zone CFD mesh: deadspace, respirator medium and outside air over a headform"
ORDER = 15


def add_arguments(parser) -> None:
    parser.add_argument("head", help="the headform surface (closed or open)")
    parser.add_argument("respirator", help="the respirator: a closed shell with wall thickness, or an open surface")
    add_output_arguments(parser)
    parser.add_argument("--preset", choices=("paper",),
                        help="the paper's configuration: Segment K 232 x 251 mm, 4 mm cells (2 mm under the "
                             "respirator), zone III 6 x 0.5 mm + 20 layers, domain 160 mm deep")
    grid = parser.add_argument_group("Segment K")
    grid.add_argument("--grid", type=positive_float, metavar="MM", help="base cell size (default 4 mm)")
    grid.add_argument("--refine", type=positive_float, metavar="MM",
                      help="cell size where the respirator projects; grid / refine = 2, 4, 8 ... (default 2 mm)")
    grid.add_argument("--size", type=positive_float, nargs=2, metavar=("W", "H"),
                      help="Segment K size, centred on the respirator (mm)")
    grid.add_argument("--margin", type=positive_float, metavar="MM",
                      help="without --size: the respirator's footprint grown by this (default 30 mm)")
    ext = parser.add_argument_group("exterior")
    ext.add_argument("--exterior-distance", type=positive_float, metavar="MM",
                     help="exterior plane this far above the highest point (default 40 mm)")
    ext.add_argument("--domain-depth", type=positive_float, metavar="MM",
                     help="leave out columns whose head is deeper than this below the exterior (paper: 160)")
    ext.add_argument("--exterior", metavar="FILE", help="an exterior surface instead of the plane")
    layers = parser.add_argument_group("layers")
    layers.add_argument("--gap-layers", type=positive_int, metavar="N", help="layers of each air gap below a wall (5)")
    layers.add_argument("--wall-layers", type=positive_int, metavar="N", help="layers across the medium (1)")
    layers.add_argument("--outside-layers", type=positive_int, metavar="N", help="layers of the outside air (26)")
    layers.add_argument("--first-layer", type=positive_float, metavar="MM",
                        help="outside air: boundary layer height on the respirator (0.5)")
    layers.add_argument("--growth", type=positive_float, metavar="R", help="outside air: boundary layer growth (1.0)")
    layers.add_argument("--boundary-layers", type=positive_int, metavar="M", help="outside air: graded layers (6)")
    resp = parser.add_argument_group("respirator")
    resp.add_argument("--thickness", type=positive_float, metavar="MM",
                      help="wall thickness of an open respirator surface (default 3 mm)")
    resp.add_argument("--max-walls", type=positive_int, metavar="N",
                      help="walls one column can hold, counted from the top (default 2: lip and cup)")
    steep = resp.add_mutually_exclusive_group()
    steep.add_argument("--max-wall-slope", type=positive_float, metavar="S",
                       help="lower the respirator where it is steeper than |dz/dxy| = S along z (default 5, "
                            "about 79 degrees): nearly vertical cup sides otherwise give sliver cells")
    steep.add_argument("--keep-steep-walls", action="store_true",
                       help="mesh the respirator's walls exactly as found, however steep")
    opts = parser.add_argument_group("meshing")
    opts.add_argument("--smooth", type=int, metavar="N", help="Taubin iterations (default 10, 0 = off)")
    opts.add_argument("--no-repair", action="store_true", help="keep the cells checkMesh would reject")
    opts.add_argument("--max-cell-skewness", type=positive_float, metavar="S",
                      help="leave out cells beyond this Fluent equiangle skewness (default 0.94)")
    opts.add_argument("--max-aspect-ratio", type=positive_float, metavar="A",
                      help="leave out cells beyond this Fluent aspect ratio (default 300)")
    opts.add_argument("--max-squish", type=positive_float, metavar="Q",
                      help="leave out cells beyond this Fluent squish (default 0.95)")
    opts.add_argument("--units", choices=("mm", "cm", "m"), default="mm", help="units of the surface files (default mm)")


def settings_from_args(args):
    from ..levels import Graded
    from ..smooth import Smoothing
    from ..stack import CfdSettings, paper_settings

    base = paper_settings() if args.preset == "paper" else CfdSettings()
    changes = {}
    for arg, key in (("grid", "grid_mm"), ("refine", "refine_mm"), ("margin", "margin_mm"),
                     ("exterior_distance", "exterior_distance_mm"), ("domain_depth", "domain_depth_mm"),
                     ("gap_layers", "gap_layers"), ("wall_layers", "wall_layers"),
                     ("thickness", "respirator_thickness_mm"), ("max_walls", "max_walls"),
                     ("max_wall_slope", "max_wall_slope"), ("max_cell_skewness", "max_skewness"),
                     ("max_aspect_ratio", "max_aspect_ratio"), ("max_squish", "max_squish")):
        value = getattr(args, arg)
        if value is not None:
            changes[key] = value
    if args.size is not None:
        changes["size_xy"] = tuple(args.size)
    if args.grid is not None and args.refine is None and base.refine_mm is not None and base.refine_mm >= args.grid:
        changes["refine_mm"] = None
    rule = base.outside_layers
    if any(v is not None for v in (args.outside_layers, args.first_layer, args.growth, args.boundary_layers)):
        first = args.first_layer if args.first_layer is not None else getattr(rule, "first_mm", 0.5)
        growth = args.growth if args.growth is not None else getattr(rule, "growth", 1.0)
        n = args.outside_layers if args.outside_layers is not None else rule.n_layers(None)
        graded = args.boundary_layers if args.boundary_layers is not None else getattr(rule, "n_graded", 6)
        changes["outside_layers"] = Graded(first, growth, n, "bottom", min(graded, n - 1) if n > 1 else None)
    if args.smooth is not None:
        changes["smoothing"] = Smoothing(args.smooth, vertical=False)
    if args.no_repair:
        changes["repair"] = False
    if args.keep_steep_walls:
        changes["max_wall_slope"] = None
    return CfdSettings(**{**base.__dict__, **changes})


def run(args) -> int:
    import time

    from ..stack import mesh_cfd
    from ..surface import read_surfaces

    settings = settings_from_args(args)
    check_output_target(args)
    start = time.perf_counter()
    paths = [args.head, args.respirator] + ([args.exterior] if args.exterior else [])
    head, respirator, *rest = read_surfaces(paths, units=args.units)
    exterior = rest[0] if rest else None
    load_s = time.perf_counter() - start
    result = mesh_cfd(head, respirator, settings, exterior=exterior)
    report = {**result.report, "seconds": {"load": round(load_s, 6), **result.report["seconds"]}}
    written, report = export_with_report(result.mesh, report, args)
    from ..report import summary_lines

    for line in summary_lines(report, args.output, written.name):
        print(line)
    return 0
