"""``pentamesh demo``: write the built-in demo case and mesh it."""

from __future__ import annotations

from pathlib import Path

NAME = "demo"
HELP = "write the built-in demo surfaces (a face and a cup) and mesh the gap between them"
ORDER = 5


def add_arguments(parser) -> None:
    parser.add_argument("-o", "--output-dir", default="pentamesh-demo", metavar="DIR",
                        help="folder for the surfaces, meshes and report (default ./pentamesh-demo)")
    parser.add_argument("--grid", type=float, default=2.0, metavar="MM", help="base cell size (default 2 mm)")
    parser.add_argument("--layers", type=int, default=5, metavar="N", help="layers (default 5)")


def run(args) -> int:
    from ..demo import write_demo_assets
    from ..errors import ExportError
    from ..export import write_mesh
    from ..levels import UniformCount
    from ..pipeline import MeshSettings, mesh_two_surfaces
    from ..surface_io import read_surface
    from ..quality_report import quality_report
    from ..report import summary_lines
    from ._common import write_report

    folder = Path(args.output_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"{folder}: cannot create the folder ({exc.strerror})") from None
    write_demo_assets(folder)
    face = read_surface(folder / "face.stl")
    cup = read_surface(folder / "cup.stl")
    settings = MeshSettings(grid_mm=args.grid, layers=UniformCount(args.layers), surface_names=("face", "cup"))
    result = mesh_two_surfaces(face, cup, settings)
    outputs = {"demo.vtu": "vtu", "demo.msh": "gmsh22", "demo.inp": "abaqus"}
    for name, fmt in outputs.items():
        write_mesh(result.mesh, folder / name, fmt)
    write_report({**result.report, "quality": quality_report(result.mesh)}, folder / "demo_report.json")
    for line in summary_lines(result.report, str(folder / "demo.vtu"), "vtu"):
        print(line)
    print(f"wrote {', '.join(['face.stl', 'cup.stl', *outputs, 'demo_report.json'])} in {folder}")
    return 0
