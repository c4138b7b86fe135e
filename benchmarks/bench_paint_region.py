"""Time of one tissue-region brush stroke in the application's controller, from
the stroke to the redrawn virtual surface (no window), on the NIOSH face crop
(about 3k vertices) or any face: ``python benchmarks/bench_paint_region.py [--face F] [--repeat N]``.

Prints the median and the range of N strokes (each painted then undone, so
every stroke changes the region), and of N undos.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO / "tests"))
    from test_tissue import niosh_landmarks

    from app.backend import MesherBackend, entry_from_landmark
    from app.controller import Controller, NullView
    from app.state import AppState, SurfaceSlot

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--face", default=str(REPO.parent / "shared" / "data" / "headforms" / "niosh_medium_20k_face.stl"))
    parser.add_argument("--repeat", type=int, default=9)
    parser.add_argument("--radius", type=float, default=8.0, help="brush radius (mm)")
    args = parser.parse_args(argv)
    ctl = Controller(AppState(), MesherBackend(), NullView(), threaded=False)
    face = ctl.backend.read_surface(args.face)
    ctl.state.surfaces = {"surface1": SurfaceSlot(face, "surface1")}
    marks = niosh_landmarks(face)
    ctl.state.reset_history(ctl.state.document.__class__(landmarks=tuple(entry_from_landmark(m) for m in marks.landmarks)))
    ctl.refresh_virtual()
    skin = ctl.state.virtual.skin
    region = ctl.state.virtual.region.triangles
    top = skin.points[np.unique(skin.triangles[region])]
    at = top[np.argmax(top[:, 1])]
    stroke = ctl.brush_triangles(at, args.radius, erase=False)
    paint, undo = [], []
    for _ in range(args.repeat):
        start = time.perf_counter()
        assert ctl.paint_stroke(stroke), ctl.view.errors
        paint.append(time.perf_counter() - start)
        start = time.perf_counter()
        ctl.undo()
        undo.append(time.perf_counter() - start)
    print(f"{Path(args.face).name}: {face.n_points} vertices, stroke of {len(stroke)} triangles")
    for name, times in (("stroke", paint), ("undo", undo)):
        print(f"{name}: median {1000 * statistics.median(times):.0f} ms "
              f"(min {1000 * min(times):.0f}, max {1000 * max(times):.0f}) over {len(times)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
