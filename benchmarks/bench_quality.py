"""Benchmark: every quality metric of 1,000,000 wedges (target: at most 1 s).

Builds a structured triangle grid (100 x 100 squares, 20,000 triangles),
extrudes it in 50 layers between a wavy bottom and a varying thickness (vertical
columns, as pentamesh builds them), then times:

- ``face_topology`` (the neighbour search orthogonal quality needs; callers
  that already have it, such as the Fluent exporter, pass it in),
- ``cell_quality`` with the topology given, on 1 and on 2 threads,
- ``cell_quality`` from scratch, and ``quality_report``.

Prints wall and CPU seconds (best of five; other work on the machine makes
single runs noisy) and the peak memory of the metrics
(tracemalloc, which numpy reports its arrays to). Run:
``python benchmarks/bench_quality.py [--cells-per-side 100] [--layers 50]``.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from synthetic import grid_points, grid_triangles  # noqa: E402

from mesher.quality import cell_quality  # noqa: E402
from mesher.quality_report import quality_report  # noqa: E402
from mesher.topology import face_topology  # noqa: E402
from mesher.volume import VolumeMesh  # noqa: E402


def extruded_mesh(n: int, layers: int, size_mm: float = 200.0) -> VolumeMesh:
    """``2 n^2 layers`` wedges: an n x n triangle grid extruded between wavy surfaces."""
    base = grid_points(size_mm, n)[:, :2]
    levels = layers + 1
    t = np.linspace(0.0, 1.0, levels)
    x, y = base[:, 0], base[:, 1]
    bottom = 10.0 * np.sin(x / 23.0) * np.cos(y / 17.0)
    thickness = 15.0 + 5.0 * np.sin(x / 31.0 + y / 29.0)
    z = bottom[:, None] + thickness[:, None] * t[None, :]
    points = np.column_stack([np.repeat(base, levels, axis=0), z.ravel()])
    tris = grid_triangles(n, n)
    layer = np.arange(layers)
    lower = tris[:, None, :] * levels + layer[None, :, None]
    wedges = np.concatenate([lower, lower + 1], axis=2).reshape(-1, 6)
    k = len(wedges)
    return VolumeMesh(points, wedges, np.zeros(k, np.int32), np.tile(layer, len(tris)),
                      np.repeat(np.arange(len(tris)), layers))


def timed(function, repeat: int = 5):
    """Best wall and CPU seconds of ``repeat`` calls, and the last result."""
    best_wall = best_cpu = float("inf")
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        result = function()
        best_wall = min(best_wall, time.perf_counter() - wall)
        best_cpu = min(best_cpu, time.process_time() - cpu)
    return best_wall, best_cpu, result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells-per-side", type=int, default=100)
    parser.add_argument("--layers", type=int, default=50)
    args = parser.parse_args(argv)

    wall = time.perf_counter()
    mesh = extruded_mesh(args.cells_per_side, args.layers)
    print(f"mesh: {mesh.n_cells:,} wedges, {mesh.n_points:,} nodes (built in {time.perf_counter() - wall:.2f} s)")

    wall, cpu, topology = timed(lambda: face_topology(mesh.wedges), repeat=1)
    print(f"face_topology:                       {wall:6.3f} s wall  {cpu:6.3f} s CPU")
    for workers in (1, 2):
        wall, cpu, quality = timed(lambda: cell_quality(mesh, topology=topology, workers=workers))
        print(f"cell_quality, topology given, {workers} thr: {wall:6.3f} s wall  {cpu:6.3f} s CPU")
    wall, cpu, _ = timed(lambda: cell_quality(mesh), repeat=1)
    print(f"cell_quality from scratch:           {wall:6.3f} s wall  {cpu:6.3f} s CPU")
    wall, cpu, report = timed(lambda: quality_report(mesh, quality=quality), repeat=1)
    print(f"quality_report (given the metrics):  {wall:6.3f} s wall  {cpu:6.3f} s CPU")

    tracemalloc.start()
    cell_quality(mesh, topology=topology)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"peak memory of cell_quality (tracemalloc): {peak / 2**20:.0f} MiB "
          f"(output arrays alone {9 * 8 * mesh.n_cells / 2**20:.0f} MiB)")
    print(f"peak resident size of the process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")

    print("figures:")
    for name, summary in report["metrics"].items():
        print(f"  {name:20s} min {summary['min']:.4g}  mean {summary['mean']:.4g}  max {summary['max']:.4g}")
    print(f"  non-positive volumes: {report['nonpositive_volume']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
