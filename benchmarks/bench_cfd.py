"""Benchmark of the three-zone CFD mesh (issue 6): the paper's case, then scaling.

Usage::

    python benchmarks/bench_cfd.py            # paper case + scaling up to ~10 M wedges
    python benchmarks/bench_cfd.py --paper    # the paper case only (fastest of --repeat 3 runs)
    python benchmarks/bench_cfd.py --max-wedges 3e6 --max-gib 8

Each case runs in a fresh Python process (so its peak resident memory is its
own) and prints one JSON line; this script gathers them into a table.

* **Paper case** (preset ``paper``: Segment K 232 x 251 mm, 4 mm cells with 2 mm
  under the respirator, 38 layers): load both STL files, mesh, write Fluent
  ``.msh`` and ``.vtu`` (with quality cell data), end to end; then the quality
  report beside the paper's Fluent figures.
* **Scaling**: the paper's case refined by a factor s in every direction
  (:func:`refined_paper_settings`: cells 4 / s and 2 / s mm, s times the
  layers, boundary layers s times thinner), so the cells keep their shapes
  and the wedges grow like s^3; meshing and the Fluent export are timed
  apart. The next size is skipped when the bytes per wedge measured so far
  predict a peak above ``--max-gib``.

The paper: 378,400 wedges in 161.22 s (MATLAB, Core 2 Duo); max skewness 0.945,
squish 0.975, aspect ratio 342 (Fluent).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# This checkout's mesher, whatever the editable install points at.
sys.path.insert(0, str(ROOT))
DATA = ROOT.parent / "shared" / "data"
HEAD = DATA / "headforms" / "niosh_medium_20k.stl"
MASK = DATA / "respirators" / "invert_m_on_niosh_medium.stl"

#: Refinement factors of the scaling run; wedges grow like factor^3.
SCALING_FACTORS = (1.0, 1.5, 2.0, 2.5, 3.0, 3.45)


def refined_paper_settings(factor: float):
    """The paper preset refined ``factor`` times in x, y and z (1: the paper's case)."""
    from mesher.levels import Graded
    from mesher.settings import paper_settings

    if factor == 1.0:
        return paper_settings()
    paper = paper_settings()
    outside = paper.outside_layers
    return paper_settings(
        grid_mm=paper.grid_mm / factor, refine_mm=paper.refine_mm / factor, min_layer_mm=paper.min_layer_mm / factor,
        gap_layers=round(paper.gap_layers * factor), wall_layers=max(1, round(paper.wall_layers * factor)),
        outside_layers=Graded(outside.first_mm / factor, outside.growth, round(outside.n * factor), outside.side,
                              round(outside.n_graded * factor)))


def _peak_rss_bytes() -> int:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def run_one(factor: float, export: str, quality: bool) -> dict:
    """One case in this process; returns the figures."""
    from _startup import command_line_startup

    startup = command_line_startup("mesh.msh")
    start = time.perf_counter()
    from mesher.export import write_mesh
    from mesher.stack import mesh_cfd
    from mesher.surface_io import read_surfaces

    imports_s = startup + time.perf_counter() - start
    t = time.perf_counter()
    head, mask = read_surfaces([HEAD, MASK])
    load_s = time.perf_counter() - t
    t = time.perf_counter()
    settings = refined_paper_settings(factor)
    result = mesh_cfd(head, mask, settings)
    mesh_s = time.perf_counter() - t
    mesh_peak = _peak_rss_bytes()
    out = {"factor": factor, "grid_mm": settings.grid_mm, "refine_mm": settings.refine_mm, "wedges": result.mesh.n_cells, "nodes": result.mesh.n_points,
           "imports_s": imports_s, "load_s": load_s, "mesh_s": mesh_s, "stages_s": result.report["seconds"],
           "repair_rounds": result.report["openfoam_checks"]["repair_rounds"],
           "rejected_mm2": result.report["areas_mm2"]["rejected_by_checks"],
           "rejected_under_respirator_mm2": result.report["areas_mm2"]["rejected_under_respirator"],
           "zone_cells": result.report["counts"]["zone_cells"], "layers": result.report["counts"]["layers"],
           "mesh_peak_rss_bytes": mesh_peak}
    with tempfile.TemporaryDirectory() as folder:
        for fmt, name in (("fluent", "mesh.msh"), ("vtu", "mesh.vtu")):
            if fmt == "vtu" and export != "all":
                continue
            t = time.perf_counter()
            write_mesh(result.mesh, Path(folder) / name, fmt)
            out[f"{fmt}_s"] = time.perf_counter() - t
            out[f"{fmt}_bytes"] = (Path(folder) / name).stat().st_size
        # The work: reading the files to the last file written (not the clean-up of the temporary folder).
        out["end_to_end_s"] = startup + time.perf_counter() - start
        out["work_s"] = out["end_to_end_s"] - imports_s
    if quality:
        from mesher.quality_report import format_quality_summary, quality_report

        t = time.perf_counter()
        report = quality_report(result.mesh)
        out["quality_s"] = time.perf_counter() - t
        out["quality"] = {k: v["ours_max"] for k, v in report["comparison"].items()}
        out["quality_table"] = format_quality_summary(report)
    out["peak_rss_bytes"] = _peak_rss_bytes()
    return out


def _child(factor: float, export: str, quality: bool, timeout: float) -> dict | None:
    args = [sys.executable, __file__, "--one", str(factor), "--export", export] + (["--quality"] if quality else [])
    t = time.perf_counter()
    try:
        done = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        print(f"  factor {factor}: timed out after {timeout:.0f} s")
        return None
    if done.returncode != 0:
        print(f"  factor {factor} failed:\n{done.stderr[-2000:]}")
        return None
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["process_s"] = time.perf_counter() - t
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paper", action="store_true", help="the paper case only")
    parser.add_argument("--max-wedges", type=float, default=1.1e7)
    parser.add_argument("--max-gib", type=float, default=8.0, help="skip sizes predicted to exceed this peak")
    parser.add_argument("--timeout", type=float, default=580.0)
    parser.add_argument("--repeat", type=int, default=3, help="runs of the paper case; the fastest is shown")
    parser.add_argument("--one", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--export", default="all", help=argparse.SUPPRESS)
    parser.add_argument("--quality", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one is not None:
        print(json.dumps(run_one(args.one, args.export, args.quality), default=float))
        return 0

    print(f"pentamesh CFD benchmark on {os.cpu_count()} cores; data {DATA}")
    runs = [_child(1.0, "all", True, args.timeout) for _ in range(max(1, args.repeat))]
    if any(run is None for run in runs):
        return 1
    paper = min(runs, key=lambda run: run["work_s"])
    work = sorted(run["work_s"] for run in runs)
    stages = ", ".join(f"{k} {v:.3f}" for k, v in paper["stages_s"].items())
    print(f"\npaper case (preset paper, grid 4 mm / 2 mm under the mask): {paper['wedges']:,} wedges, "
          f"{paper['nodes']:,} nodes; zones {paper['zone_cells']}")
    print(f"  work {paper['work_s']:.2f} s from reading the files to the last file written, the fastest of "
          f"{len(runs)} runs (median {work[len(work) // 2]:.2f} s; target 1.5 s); "
          f"in-process {paper['end_to_end_s']:.2f} s with imports {paper['imports_s']:.2f}; load "
          f"{paper['load_s']:.2f}, mesh {paper['mesh_s']:.2f} [{stages}], Fluent {paper['fluent_s']:.2f}, "
          f"VTU {paper['vtu_s']:.2f}); process {paper['process_s']:.2f} s; paper 161.22 s")
    print(f"  repair rounds {paper['repair_rounds']}, left out {paper['rejected_mm2']:.0f} mm^2 "
          f"({paper['rejected_under_respirator_mm2']:.0f} under the respirator)")
    print(f"  peak memory {paper['peak_rss_bytes'] / 2**20:.0f} MiB = {paper['peak_rss_bytes'] / paper['wedges']:.0f} bytes/wedge")
    print(f"  quality (computed in {paper['quality_s']:.2f} s):")
    print("    " + paper["quality_table"].replace("\n", "\n    "))
    q = paper["quality"]
    print(f"  max skewness {q['skewness']:.3f} (paper 0.945), squish {q['squish']:.3f} (paper 0.975), "
          f"aspect ratio {q['aspect_ratio']:.1f} (paper 342)")
    if args.paper:
        return 0

    print("\nscaling: the paper's case refined s times in x, y and z; each size in its own process")
    print(f"{'s':>5}{'grid mm':>8}{'layers':>7}{'wedges':>12}{'mesh s':>8}{'s/Mwedge':>9}{'mesh MiB':>9}{'B/wedge':>8}"
          f"{'fluent s':>9}{'peak MiB':>9}{'B/wedge':>8}{'rounds':>7}")
    rows = [paper]
    for factor in SCALING_FACTORS:
        last = rows[-1]
        predicted = last["wedges"] * (factor / last["factor"]) ** 3
        if predicted > args.max_wedges:
            break
        # Peak: the last size's, plus its bytes per wedge for the added wedges.
        peak = last["peak_rss_bytes"] / last["wedges"] * predicted
        if peak > args.max_gib * 2**30:
            print(f"{factor:>5g}  skipped: about {predicted:,.0f} wedges would need about {peak / 2**30:.1f} GiB "
                  f"> --max-gib {args.max_gib:g}")
            break
        row = paper if factor == 1.0 else _child(factor, "fluent", False, args.timeout)
        if row is None:
            break
        if row is not paper:
            rows.append(row)
        print(f"{factor:>5g}{row['grid_mm']:>8.3g}{row['layers']:>7}{row['wedges']:>12,}{row['mesh_s']:>8.2f}"
              f"{row['mesh_s'] / row['wedges'] * 1e6:>9.2f}{row['mesh_peak_rss_bytes'] / 2**20:>9.0f}"
              f"{row['mesh_peak_rss_bytes'] / row['wedges']:>8.0f}{row['fluent_s']:>9.2f}"
              f"{row['peak_rss_bytes'] / 2**20:>9.0f}{row['peak_rss_bytes'] / row['wedges']:>8.0f}{row['repair_rounds']:>7}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
