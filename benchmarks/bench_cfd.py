"""Benchmark of the three-zone CFD mesh (issue 6): the paper's case, then scaling.

Usage::

    python benchmarks/bench_cfd.py            # paper case + scaling up to ~10 M wedges
    python benchmarks/bench_cfd.py --paper    # the paper case only
    python benchmarks/bench_cfd.py --max-wedges 3e6 --max-gib 8

Each case runs in a fresh Python process (so its peak resident memory is its
own) and prints one JSON line; this script gathers them into a table.

* **Paper case** (preset ``paper``: Segment K 232 x 251 mm, 4 mm cells with 2 mm
  under the respirator, 38 layers): load both STL files, mesh, write Fluent
  ``.msh`` and ``.vtu`` (with quality cell data), end to end; then the quality
  report beside the paper's Fluent figures.
* **Scaling**: the same preset on finer grids (grid g, refine g / 2), meshing
  and the Fluent export timed; the next size is skipped when the bytes per
  wedge measured so far predict a peak above ``--max-gib``.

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

#: Grids of the scaling run (mm); wedges grow like 1 / grid^2.
SCALING_GRIDS = (4.0, 2.0, 1.0, 0.8, 0.7)


def _peak_rss_bytes() -> int:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def run_one(grid: float, export: str, quality: bool) -> dict:
    """One case in this process; returns the figures."""
    start = time.perf_counter()
    import meshio  # noqa: F401  (library start-up, imported lazily by the reader)

    import mesher.quality  # noqa: F401  (imported lazily by the VTU export)

    from mesher.export import write_mesh
    from mesher.stack import mesh_cfd, paper_settings
    from mesher.surface import read_surfaces

    imports_s = time.perf_counter() - start
    t = time.perf_counter()
    head, mask = read_surfaces([HEAD, MASK])
    load_s = time.perf_counter() - t
    t = time.perf_counter()
    result = mesh_cfd(head, mask, paper_settings(grid_mm=grid, refine_mm=grid / 2))
    mesh_s = time.perf_counter() - t
    out = {"grid_mm": grid, "refine_mm": grid / 2, "wedges": result.mesh.n_cells, "nodes": result.mesh.n_points,
           "imports_s": imports_s, "load_s": load_s, "mesh_s": mesh_s, "stages_s": result.report["seconds"],
           "repair_rounds": result.report["openfoam_checks"]["repair_rounds"],
           "rejected_mm2": result.report["areas_mm2"]["rejected_by_checks"],
           "rejected_under_respirator_mm2": result.report["areas_mm2"]["rejected_under_respirator"],
           "zone_cells": result.report["counts"]["zone_cells"]}
    with tempfile.TemporaryDirectory() as folder:
        for fmt, name in (("fluent", "mesh.msh"), ("vtu", "mesh.vtu")):
            if fmt == "vtu" and export != "all":
                continue
            t = time.perf_counter()
            write_mesh(result.mesh, Path(folder) / name, fmt)
            out[f"{fmt}_s"] = time.perf_counter() - t
            out[f"{fmt}_bytes"] = (Path(folder) / name).stat().st_size
        # The work: reading the files to the last file written (not the clean-up of the temporary folder).
        out["end_to_end_s"] = time.perf_counter() - start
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


def _child(grid: float, export: str, quality: bool, timeout: float) -> dict | None:
    args = [sys.executable, __file__, "--one", str(grid), "--export", export] + (["--quality"] if quality else [])
    t = time.perf_counter()
    try:
        done = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        print(f"  grid {grid} mm: timed out after {timeout:.0f} s")
        return None
    if done.returncode != 0:
        print(f"  grid {grid} mm failed:\n{done.stderr[-2000:]}")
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
    parser.add_argument("--one", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--export", default="all", help=argparse.SUPPRESS)
    parser.add_argument("--quality", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one is not None:
        print(json.dumps(run_one(args.one, args.export, args.quality), default=float))
        return 0

    print(f"pentamesh CFD benchmark on {os.cpu_count()} cores; data {DATA}")
    paper = _child(4.0, "all", True, args.timeout)
    if paper is None:
        return 1
    stages = ", ".join(f"{k} {v:.3f}" for k, v in paper["stages_s"].items())
    print(f"\npaper case (preset paper, grid 4 mm / 2 mm under the mask): {paper['wedges']:,} wedges, "
          f"{paper['nodes']:,} nodes; zones {paper['zone_cells']}")
    print(f"  work {paper['work_s']:.2f} s from reading the files to the last file written (target 1.5 s); "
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

    print("\nscaling (mesh + Fluent export; each size in its own process)")
    print(f"{'grid mm':>8}{'wedges':>13}{'mesh s':>9}{'fluent s':>10}{'total s':>9}{'peak MiB':>10}{'B/wedge':>9}{'rounds':>7}")
    rows = [paper]
    # Peak = start-up (imports, surfaces) + marginal bytes per wedge, from the last two sizes.
    bytes_per_wedge = paper["peak_rss_bytes"] / paper["wedges"]
    for grid in SCALING_GRIDS:
        predicted = paper["wedges"] * (4.0 / grid) ** 2
        if predicted > args.max_wedges:
            break
        last = rows[-1]
        peak = last["peak_rss_bytes"] + (predicted - last["wedges"]) * bytes_per_wedge
        if peak > args.max_gib * 2**30:
            print(f"{grid:>8.2f}  skipped: {predicted:,.0f} wedges, {bytes_per_wedge:.0f} B/wedge marginal predicts "
                  f"{peak / 2**30:.1f} GiB > {args.max_gib:g} GiB")
            break
        row = paper if grid == 4.0 else _child(grid, "fluent", False, args.timeout)
        if row is None:
            break
        if row is not rows[-1] and row["wedges"] > rows[-1]["wedges"]:
            bytes_per_wedge = (row["peak_rss_bytes"] - rows[-1]["peak_rss_bytes"]) / (row["wedges"] - rows[-1]["wedges"])
            rows.append(row)
        total = row["mesh_s"] + row["fluent_s"]
        print(f"{grid:>8.2f}{row['wedges']:>13,}{row['mesh_s']:>9.2f}{row['fluent_s']:>10.2f}{total:>9.2f}"
              f"{row['peak_rss_bytes'] / 2**20:>10.0f}{row['peak_rss_bytes'] / row['wedges']:>9.0f}"
              f"{row['repair_rounds']:>7}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
