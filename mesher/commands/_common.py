"""Arguments and output shared by the meshing subcommands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..atomic import atomic_output
from ..errors import ParameterError


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a positive number")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number of at least 1")
    return value


def add_layer_arguments(parser: argparse.ArgumentParser, default_layers: int | None = 5) -> None:
    """``--layers N | --spacing MM | --first-layer MM [--growth R] [--graded-side S]``."""
    group = parser.add_argument_group("layers along the columns")
    group.add_argument("--layers", type=positive_int, metavar="N",
                       help=f"number of layers in every column (default {default_layers})" if default_layers else "number of layers in every column")
    group.add_argument("--spacing", type=positive_float, metavar="MM",
                       help="largest layer height; the layer count follows the thickest column")
    group.add_argument("--first-layer", type=positive_float, metavar="MM",
                       help="graded layers: height of the layer on the surface (use with --layers, --growth)")
    group.add_argument("--growth", type=positive_float, default=1.2, metavar="R",
                       help="graded layers: ratio of each layer to the one before (default 1.2)")
    group.add_argument("--graded-side", choices=("bottom", "top"), default="bottom",
                       help="graded layers start on surface 1 (bottom, default) or surface 2 (top)")
    group.add_argument("--graded-layers", type=positive_int, metavar="M",
                       help="graded layers: at most M graded layers, the rest uniform")


def layers_from_args(args, default_layers: int = 5):
    """The layer rule the arguments ask for."""
    from ..levels import Graded, UniformCount, UniformSpacing

    if args.spacing is not None and (args.layers is not None or args.first_layer is not None):
        raise ParameterError("--spacing cannot be combined with --layers or --first-layer")
    if args.first_layer is not None:
        return Graded(args.first_layer, args.growth, args.layers or 10, args.graded_side, args.graded_layers)
    if args.spacing is not None:
        return UniformSpacing(args.spacing)
    return UniformCount(args.layers or default_layers)


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="mesh file to write; the extension picks the format (.vtu, .msh, .inp, ...)")
    parser.add_argument("--format", metavar="F", help="output format (see `pentamesh formats`)")
    parser.add_argument("--report", metavar="FILE.json", help="write the full report as JSON")
    parser.add_argument("--force", action="store_true", help="write even a mesh with non-positive wedges")


def check_output_target(args) -> None:
    """Fail before any work if the output cannot be written."""
    from ..errors import ExportError
    from ..export import format_for

    format_for(args.output, args.format)
    for target in [args.output] + ([args.report] if getattr(args, "report", None) else []):
        folder = Path(target).parent
        if not folder.is_dir():
            raise ExportError(f"{target}: folder {folder} does not exist")


def format_notice(written, fmt: str | None) -> str | None:
    """One summary line when the extension chose a format some readers take wrongly, else None.

    Gmsh 4.1 is the default for ``.msh``, and OpenFOAM v1912's ``gmshToFoam``
    silently makes negative cells from it (see :mod:`mesher.export.gmsh41`).

    Parameters
    ----------
    written : MeshFormat
        The format :func:`mesher.export.write_mesh` wrote.
    fmt : str or None
        The ``--format`` given; None when the extension chose.
    """
    if fmt is None and written.name == "gmsh":
        return "wrote Gmsh MSH 4.1 (the .msh default); for OpenFOAM's gmshToFoam write --format gmsh22"
    return None


def export_with_report(mesh, report: dict, args):
    """Write the mesh (timed) and, with ``--report``, the report with its quality section.

    Prints the :func:`format_notice` line, if any, on stdout.

    Returns
    -------
    written : MeshFormat
    report : dict
        The report as written (quality and export seconds added).
    """
    import time

    from ..export import write_mesh

    report = dict(report)
    if getattr(args, "report", None):
        from ..quality_report import quality_report

        report["quality"] = quality_report(mesh)
    start = time.perf_counter()
    written = write_mesh(mesh, args.output, args.format, force=args.force)
    report["seconds"] = {**report.get("seconds", {}), "export": round(time.perf_counter() - start, 6)}
    if notice := format_notice(written, args.format):
        print(notice)
    if getattr(args, "report", None):
        write_report(report, args.report)
    return written, report


def write_report(report, path) -> None:
    """Write a report (MeshReport or dict) as JSON, atomically."""
    report = report.as_dict() if hasattr(report, "as_dict") else report
    with atomic_output(path) as tmp:
        Path(tmp).write_text(json.dumps(report, indent=2, default=float) + "\n")
