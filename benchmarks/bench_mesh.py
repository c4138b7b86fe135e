"""Benchmark of problem 1 on the real NIOSH medium headform and mask.

For each grid size (2, 1 and 0.5 mm, 5 layers) a fresh process reads both
files, meshes and writes a VTU; it prints wedges, seconds per stage and the
peak resident memory. "Work" runs from reading the files to the written VTU
(with its quality cell data); the interpreter and library imports (numpy,
scipy, meshio, mesher) are start-up and shown apart. The paper's figure to
beat: 378,400 wedges in 161.22 s (MATLAB, Core 2 Duo). Run:
``python benchmarks/bench_mesh.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
HEAD = DATA / "headforms" / "niosh_medium_20k.stl"
MASK = DATA / "respirators" / "invert_m_on_niosh_medium.stl"


def one_run(grid_mm: float, layers: int, out_dir: str) -> dict:
    import resource
    import time

    from _startup import command_line_startup

    startup = command_line_startup("bench.vtu")
    start = time.perf_counter()
    from mesher.export import write_mesh
    from mesher.levels import UniformCount
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from mesher.surface_io import read_surfaces

    imports = startup + time.perf_counter() - start
    t0 = time.perf_counter()
    head, mask = read_surfaces([HEAD, MASK])
    load = time.perf_counter() - t0
    result = mesh_two_surfaces(head, mask, MeshSettings(grid_mm=grid_mm, layers=UniformCount(layers)))
    t1 = time.perf_counter()
    write_mesh(result.mesh, Path(out_dir) / "bench.vtu")
    export = time.perf_counter() - t1
    stages = {"load": load, **result.report["seconds"], "export": export}
    return {
        "grid_mm": grid_mm,
        "wedges": result.mesh.n_cells,
        "nodes": result.mesh.n_points,
        "imports_s": imports,
        "stages_s": stages,
        "work_s": sum(stages.values()),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per size; the fastest is shown")
    parser.add_argument("--grids", type=float, nargs="+", default=[2.0, 1.0, 0.5])
    parser.add_argument("--layers", type=int, default=5)
    parser.add_argument("--child", nargs=2, metavar=("GRID", "DIR"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(one_run(float(args.child[0]), args.layers, args.child[1])))
        return
    print(f"pentamesh problem-1 benchmark on {os.cpu_count()} cores: {HEAD.name} + {MASK.name}, {args.layers} layers")
    print("paper: 378,400 wedges in 161.22 s (MATLAB, Core 2 Duo 2.14 GHz)")
    header = f"{'grid':>6} {'wedges':>9} {'load':>6} {'rays':>6} {'build':>6} {'export':>6} {'work s':>7} {'peak MB':>8}"
    print(header)
    for grid in args.grids:
        runs = []
        for _ in range(args.repeat):
            # A new folder per run: the VTU is a new file, not a replacement of the last run's.
            with tempfile.TemporaryDirectory() as out_dir:
                proc = subprocess.run([sys.executable, __file__, "--layers", str(args.layers), "--child", str(grid), out_dir],
                                      capture_output=True, text=True, check=True)
            runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        best = min(runs, key=lambda r: r["work_s"])
        s = best["stages_s"]
        build = sum(v for k, v in s.items() if k not in ("load", "rays", "export"))
        median = sorted(r["work_s"] for r in runs)[len(runs) // 2]
        print(f"{grid:>6g} {best['wedges']:>9,} {s['load']:>6.3f} {s['rays']:>6.3f} {build:>6.3f} "
              f"{s['export']:>6.3f} {best['work_s']:>7.3f} {best['peak_rss_mb']:>8.0f}   (median of {len(runs)}: {median:.3f} s)")
        print("       stages: " + ", ".join(f"{k} {v:.3f}" for k, v in s.items()))


if __name__ == "__main__":
    main()
