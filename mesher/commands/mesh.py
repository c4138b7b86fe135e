"""``pentamesh mesh S1 S2 -o OUT``: problem 1, the volume between two surfaces."""

from __future__ import annotations

from ..tolerances import MAX_SLOPE
from ._common import (add_layer_arguments, add_output_arguments, check_output_target, export_with_report,
                      layers_from_args, positive_float)

NAME = "mesh"
HELP = "mesh the volume between two surfaces with layers of wedges"
ORDER = 10


def parse_vector(text: str):
    import numpy as np

    from ..errors import ParameterError

    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not np.all(np.isfinite(values)):
        raise ParameterError(f"{text!r}: expected three numbers separated by commas, e.g. 0,0,1")
    return np.array(values)


def add_arguments(parser) -> None:
    parser.add_argument("surface1", help="the lower surface (e.g. the headform); z points from it to surface 2")
    parser.add_argument("surface2", help="the upper surface (e.g. the respirator)")
    add_output_arguments(parser)
    grid = parser.add_argument_group("Segment K (the base grid)")
    grid.add_argument("--grid", type=positive_float, default=1.0, metavar="MM", help="base cell size (default 1 mm)")
    grid.add_argument("--refine", type=positive_float, metavar="MM",
                      help="cell size where surface 2 projects; grid / refine must be 2, 4, 8 ...")
    add_layer_arguments(parser)
    opts = parser.add_argument_group("meshing")
    opts.add_argument("--smooth", type=int, default=10, metavar="N", help="Taubin iterations (default 10, 0 = off)")
    opts.add_argument("--smooth-lambda", type=float, default=0.5, metavar="L", help="Taubin lambda (default 0.5)")
    opts.add_argument("--smooth-mu", type=float, default=-0.53, metavar="M", help="Taubin mu (default -0.53)")
    opts.add_argument("--min-thickness", type=positive_float, default=0.1, metavar="MM",
                      help="thinner gaps are left out and reported (default 0.1 mm)")
    opts.add_argument("--max-slope", type=positive_float, default=MAX_SLOPE, metavar="S",
                      help=f"leave out cells where a surface is steeper than |dz/dxy| = S (default {MAX_SLOPE:g})")
    opts.add_argument("--wall-layer-cells", type=positive_float, default=2.0, metavar="K",
                      help="layers on the surfaces at most K cell sizes tall (default 2)")
    opts.add_argument("--no-wall-cap", action="store_true",
                      help="keep the layer rule exactly (the paper's); may fail checkMesh on steep, deep regions")
    opts.add_argument("--max-cell-skewness", type=positive_float, metavar="S",
                      help="also leave out cells beyond this Fluent equiangle skewness (e.g. 0.94)")
    opts.add_argument("--max-aspect-ratio", type=positive_float, metavar="A",
                      help="also leave out cells beyond this Fluent aspect ratio (e.g. 300)")
    opts.add_argument("--max-squish", type=positive_float, metavar="Q", help="also leave out cells beyond this squish (e.g. 0.95)")
    opts.add_argument("--keep-pieces", choices=("largest", "all"), default="largest",
                      help="keep the largest connected piece (default) or all pieces")
    opts.add_argument("--units", choices=("mm", "cm", "m"), default="mm", help="units of both surface files (default mm)")
    opts.add_argument("--frame", choices=("input", "pca"), default="input",
                      help="projection frame: the input's z axis (default) or a PCA fit")
    opts.add_argument("--axis", metavar="X,Y,Z", help="projection axis (overrides --frame)")
    opts.add_argument("--origin", metavar="X,Y,Z", help="origin of the projection frame (with --axis; the grid is laid out from it)")
    opts.add_argument("--names", nargs=2, metavar=("NAME1", "NAME2"), default=("surface1", "surface2"),
                      help="names of the boundary sets on the two surfaces")


def settings_from_args(args):
    from ..pipeline import MeshSettings
    from ..smooth import Smoothing

    from ..errors import ParameterError
    from ..frame import frame_from_axis

    if args.origin and not args.axis:
        raise ParameterError("--origin needs --axis")
    frame = args.frame
    if args.axis:
        frame = frame_from_axis(parse_vector(args.axis), parse_vector(args.origin) if args.origin else None)
    return MeshSettings(
        grid_mm=args.grid,
        refine_mm=args.refine,
        layers=layers_from_args(args),
        smoothing=Smoothing(args.smooth, args.smooth_lambda, args.smooth_mu),
        min_thickness_mm=args.min_thickness,
        max_slope=args.max_slope,
        frame=frame,
        surface_names=tuple(args.names),
        wall_layer_cells=None if args.no_wall_cap else args.wall_layer_cells,
        keep_pieces=args.keep_pieces,
        max_cell_skewness=args.max_cell_skewness,
        max_aspect_ratio=args.max_aspect_ratio,
        max_squish=args.max_squish,
    )


def run(args) -> int:
    import time

    from ..pipeline import mesh_two_surfaces
    from ..surface import read_surfaces

    settings = settings_from_args(args)
    check_output_target(args)
    start = time.perf_counter()
    s1, s2 = read_surfaces([args.surface1, args.surface2], units=args.units)
    load_s = time.perf_counter() - start
    result = mesh_two_surfaces(s1, s2, settings)
    report = {**result.report, "seconds": {"load": round(load_s, 6), **result.report["seconds"]}}
    written, report = export_with_report(result.mesh, report, args)
    from ..report import summary_lines

    for line in summary_lines(report, args.output, written.name):
        print(line)
    return 0
