"""The figures issue 15 sets targets for, per case and grid: how good the worst cells are.

For the shared NIOSH medium head and its placed mask, at each grid, it meshes
``mesh --region between``, ``mesh --region sealed`` and the CFD stack's
paper preset scaled to the grid (``cfd --preset paper --grid G --refine G/2``)
and prints, from :mod:`mesher.quality` (Fluent's metrics):

- the largest equiangle skewness and the share of cells above 0.7 and 0.8
  (targets: at most 0.85, at most 0.1 % above 0.7, not rising as the grid
  is refined);
- the largest aspect ratio (target: under 100 away from thin gaps);
- the area left out by the quality repair (``rejected_by_checks`` and
  ``rejected_under_respirator``; target: nothing; the CFD stack's summary
  says how far it lowered steep walls, the target being no surface moved);
- the meshing call's seconds.

Run from the repository (``../shared`` beside it)::

    python benchmarks/bench_wall_quality.py [--grids 2 1 0.5] [--cases between sealed cfd]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mesher.pipeline import mesh_two_surfaces  # noqa: E402
from mesher.quality import cell_quality  # noqa: E402
from mesher.settings import MeshSettings, paper_settings  # noqa: E402
from mesher.stack import mesh_cfd  # noqa: E402
from mesher.surface_io import read_surfaces  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
HEAD = DATA / "headforms" / "niosh_medium_20k.stl"
MASK = DATA / "respirators" / "invert_m_on_niosh_medium.stl"

#: Areas of the report that the quality repair left out.
REPAIR_REASONS = ("rejected_by_checks", "rejected_under_respirator")


def mesh_case(case: str, grid_mm: float, head, mask):
    """(mesh, report as a dict) of one case at one grid."""
    if case == "cfd":
        paper = paper_settings()
        result = mesh_cfd(head, mask, paper.replace(grid_mm=grid_mm, refine_mm=grid_mm / 2))
        return result.mesh, result.report
    result = mesh_two_surfaces(head, mask, MeshSettings(grid_mm=grid_mm, region=case))
    report = result.report.as_dict() if hasattr(result.report, "as_dict") else result.report
    return result.mesh, report


def figures(mesh, report: dict) -> dict:
    """The quality figures of one mesh (see the module docstring)."""
    quality = cell_quality(mesh)
    skew = quality.skewness
    areas = report.get("areas_mm2", {})
    return {
        "wedges": mesh.n_cells,
        "max_skewness": float(skew.max()),
        "above_07": float((skew > 0.7).mean()),
        "above_08": float((skew > 0.8).mean()),
        "max_aspect": float(quality.aspect_ratio.max()),
        "repair_mm2": float(sum(areas.get(k, 0.0) for k in REPAIR_REASONS)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=float, nargs="+", default=[2.0, 1.0, 0.5])
    parser.add_argument("--cases", nargs="+", default=["between", "sealed", "cfd"], choices=["between", "sealed", "cfd"])
    args = parser.parse_args()
    head, mask = read_surfaces([HEAD, MASK])
    print(f"{'case':<8}{'grid':>6}{'wedges':>11}{'max skew':>10}{'> 0.7':>8}{'> 0.8':>8}{'max AR':>9}"
          f"{'repair mm2':>12}{'mesh s':>8}")
    for case in args.cases:
        previous = None
        for grid in args.grids:
            start = time.perf_counter()
            mesh, report = mesh_case(case, grid, head, mask)
            seconds = time.perf_counter() - start
            row = figures(mesh, report)
            rising = "" if previous is None or row["max_skewness"] <= previous + 1e-9 else "  (max rose)"
            previous = row["max_skewness"]
            print(f"{case:<8}{grid:>6g}{row['wedges']:>11,}{row['max_skewness']:>10.3f}{100 * row['above_07']:>7.2f}%"
                  f"{100 * row['above_08']:>7.2f}%{row['max_aspect']:>9.0f}{row['repair_mm2']:>12.0f}{seconds:>8.2f}"
                  f"{rising}")
    print("targets (issue 15): max skewness <= 0.85, <= 0.1 % above 0.7, max aspect ratio < 100 away from thin gaps, "
          "nothing left out for quality, no surface moved, the maximum not rising as the grid is refined")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
