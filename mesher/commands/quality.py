"""``pentamesh quality MESH [--json FILE] [--png FILE]``: the quality report of a wedge mesh.

The mesh is anything meshio reads that holds 6-node wedges, or a Fluent
``.msh`` (read as ``pentamesh convert`` reads it, so a file in the other wedge
node convention is put right and said so). Prints a table of the Fluent and
Verdict metrics with the paper's figures beside them; ``--json`` writes the
full report (worst cells, histograms), ``--png`` the histograms.
"""

from __future__ import annotations

from pathlib import Path

NAME = "quality"
HELP = "report the cell quality of a wedge mesh (skewness, aspect ratio, squish, ...)"
ORDER = 30


def add_arguments(parser) -> None:
    parser.add_argument("mesh", metavar="MESH",
                        help="volume mesh with wedges (any format meshio reads, or a Fluent .msh)")
    parser.add_argument("--json", metavar="FILE", help="write the full report as JSON")
    parser.add_argument("--png", metavar="FILE", help="write histograms of every metric as a PNG")


def run(args) -> int:
    from ..errors import ExportError
    from ..quality_report import format_quality_summary, quality_report, write_histogram_png
    from ._common import write_report
    from .convert import read_volume_mesh

    for target in (args.json, args.png):
        if target and not Path(target).resolve().parent.is_dir():
            raise ExportError(f"{target}: folder {Path(target).parent} does not exist")
    mesh, reordered = read_volume_mesh(args.mesh)
    report = quality_report(mesh)
    report["file"] = str(args.mesh)
    if reordered:
        report["notes"].append(
            "meshio read every wedge inside out (the file uses the other wedge node order, "
            "e.g. a VTU in VTK 9.7's order); they were reordered before measuring"
        )
    print(format_quality_summary(report))
    if args.json:
        write_report(report, args.json)
        print(f"wrote {args.json}")
    if args.png:
        write_histogram_png(report, args.png, title=f"cell quality of {Path(args.mesh).name}")
        print(f"wrote {args.png}")
    return 0
