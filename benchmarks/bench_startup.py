"""Whole-command start-up of ``pentamesh``: fresh processes, timed from outside.

Each command runs ``--repeat`` times as a new process, the commands
interleaved (one run of each, then the next round) so that a busy machine
slows them alike; the figure is the median wall time of the whole process,
interpreter start included. The commands:

- ``python -c "import numpy"``: the reference (issue 19's target is the tiny
  mesh at most 1.5 times this);
- ``pentamesh --help``, ``pentamesh mesh --help`` and ``pentamesh formats``,
  which import no numpy;
- ``pentamesh mesh`` on a tiny case: two flat 40 x 40 mm squares 3 mm apart
  (4 x 4 squares each) meshed on a 4 mm grid to a VTU (250 wedges), where
  almost all of the time is start-up; once as OBJ, once as binary STL.

``pentamesh`` runs as ``python -m mesher`` with this file's source tree first
on ``PYTHONPATH``; ``--baseline DIR`` times another tree beside it in the
same rounds (a folder holding ``mesher/``, e.g. ``git archive <commit>
mesher | tar -x -C DIR``). Run: ``python benchmarks/bench_startup.py
[--repeat N] [--baseline DIR]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The source tree this benchmark belongs to (the folder holding mesher/).
HERE = Path(__file__).resolve().parents[1]

NUMPY = 'python -c "import numpy"'
TINY = "pentamesh mesh (tiny OBJ)"


def plane(z: float, size: float = 40.0, n: int = 4):
    """Vertices and counter-clockwise triangles of a flat square at height ``z`` (mm), +z normals.

    The grid of ``tests/synthetic.py``'s ``plane_surface``, in plain Python so
    that the benchmark itself imports nothing heavy.
    """
    step = size / n
    vertices = [(-0.5 * size + i * step, -0.5 * size + j * step, z) for j in range(n + 1) for i in range(n + 1)]
    triangles = []
    for j in range(n):
        for i in range(n):
            v00 = j * (n + 1) + i
            v10, v01, v11 = v00 + 1, v00 + n + 1, v00 + n + 2
            triangles += [(v00, v10, v11), (v00, v11, v01)]
    return vertices, triangles


def write_obj(path: Path, z: float) -> None:
    vertices, triangles = plane(z)
    lines = [f"v {x:g} {y:g} {h:g}" for x, y, h in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]  # OBJ counts from 1
    path.write_text("\n".join(lines) + "\n")


def write_binary_stl(path: Path, z: float) -> None:
    vertices, triangles = plane(z)
    facets = [struct.pack("<3f9fH", 0.0, 0.0, 1.0, *vertices[a], *vertices[b], *vertices[c], 0)
              for a, b, c in triangles]
    path.write_bytes(b"pentamesh start-up benchmark".ljust(80) + struct.pack("<I", len(facets)) + b"".join(facets))


def pentamesh_commands(folder: Path) -> dict[str, list[str]]:
    """The timed ``pentamesh`` command lines by label (the tiny cases written into ``folder``)."""
    for name, z in (("low", 0.0), ("high", 3.0)):
        write_obj(folder / f"{name}.obj", z)
        write_binary_stl(folder / f"{name}.stl", z)
    pm = [sys.executable, "-m", "mesher"]
    return {
        "pentamesh --help": [*pm, "--help"],
        "pentamesh mesh --help": [*pm, "mesh", "--help"],
        "pentamesh formats": [*pm, "formats"],
        TINY: [*pm, "mesh", str(folder / "low.obj"), str(folder / "high.obj"), "-o", str(folder / "tiny.vtu"),
               "--grid", "4"],
        "pentamesh mesh (tiny STL)": [*pm, "mesh", str(folder / "low.stl"), str(folder / "high.stl"), "-o",
                                      str(folder / "tiny.vtu"), "--grid", "4"],
    }


def environment(tree: Path) -> dict:
    """This environment with ``tree`` first on PYTHONPATH."""
    paths = [str(tree)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}


def time_once(argv: list[str], env: dict) -> float:
    """Wall seconds of one fresh process (output discarded; a failure stops the benchmark)."""
    start = time.perf_counter()
    proc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=tempfile.gettempdir())
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr.decode()[-500:]}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="fresh processes per command (default 15)")
    parser.add_argument("--baseline", type=Path, metavar="DIR",
                        help="another source tree (holding mesher/) to time in the same rounds")
    args = parser.parse_args()
    trees = {"": HERE} if args.baseline is None else {"": HERE, "baseline ": args.baseline.resolve()}
    folder = Path(tempfile.mkdtemp(prefix="pentamesh-startup-"))
    try:
        timed = {NUMPY: ([sys.executable, "-c", "import numpy"], dict(os.environ))}
        for prefix, tree in trees.items():
            for label, argv in pentamesh_commands(folder).items():
                timed[prefix + label] = (argv, environment(tree))
        for argv, env in timed.values():  # warm the file cache and byte code once, untimed
            time_once(argv, env)
        times = {label: [] for label in timed}
        for _ in range(args.repeat):
            for label, (argv, env) in timed.items():
                times[label].append(time_once(argv, env))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    medians = {label: statistics.median(t) for label, t in times.items()}
    print(f"whole-command wall time, median of {args.repeat} fresh processes each (interleaved), "
          f"{os.cpu_count()} cores, Python {sys.version.split()[0]}; tree {HERE}"
          + (f", baseline {args.baseline}" if args.baseline else ""))
    width = max(len(label) for label in times)
    print(f"{'command':<{width}} {'median s':>9} {'min s':>7} {'max s':>7} {'x numpy':>8}")
    for label, t in times.items():
        print(f"{label:<{width}} {medians[label]:>9.3f} {min(t):>7.3f} {max(t):>7.3f} "
              f"{medians[label] / medians[NUMPY]:>8.2f}")
    print(f"target (issue 19): pentamesh mesh on a tiny case at most 1.5x import numpy; "
          f"now {medians[TINY] / medians[NUMPY]:.2f}x (OBJ)")


if __name__ == "__main__":
    main()
