"""Loading surfaces: the whole process and the in-process read of the NIOSH pair.

Whole process: each command runs ``--repeat`` times as a new interpreter, the
commands interleaved (one run of each, then the next round) so that a busy
machine slows them alike; the figure is the median wall time, interpreter
start included:

- ``python -c "import numpy"``: the reference;
- ``python -c "import mesher.surface_io"``: what the load path imports;
- ``python -c "from mesher.surface_io import read_surfaces; read_surfaces([...])"``:
  the shared head form and respirator, read and cleaned.

It also says which of meshio, scipy.sparse and open3d reading the files imports.

In process (a child interpreter per checkout, after one untimed read): the
median of ``--repeat`` calls of ``read_surface`` on each file and of
``read_surfaces`` on both.

``--against DIR`` runs the same commands on another checkout as well (its
``mesher`` package first on ``PYTHONPATH``), interleaved with this one, for a
before/after comparison on one busy machine, e.g.
``git archive <commit> mesher | tar -x -C /tmp/before``.

Run: ``python benchmarks/bench_load.py [--repeat N] [--against DIR] [FILES ...]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
PAIR = [DATA / "headforms" / "niosh_medium_20k.stl", DATA / "respirators" / "invert_m_on_niosh_medium.stl"]


def in_process(files: list[str], repeat: int) -> dict:
    """Median seconds of read_surface per file and of read_surfaces on all (run in a child)."""
    from mesher.surface_io import read_surface, read_surfaces

    def median_of(fn) -> float:
        fn()  # untimed: file cache, lazy imports
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return statistics.median(times)

    result = {Path(f).name: median_of(lambda f=f: read_surface(f)) for f in files}
    result["read_surfaces (all)"] = median_of(lambda: read_surfaces(files))
    return result


def environment(checkout: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(checkout), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def time_once(argv: list[str], env: dict) -> float:
    """Wall seconds of one fresh process (a failure stops the benchmark)."""
    start = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=True, env=env, cwd="/")
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", default=[str(p) for p in PAIR])
    parser.add_argument("--repeat", type=int, default=7, help="fresh processes per command and calls in process (7)")
    parser.add_argument("--against", type=Path, help="another checkout to time the same way, interleaved")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    files = [str(Path(f).resolve()) for f in args.files]
    if args.child:
        print(json.dumps(in_process(files, args.repeat)))
        return 0

    checkouts = {"this": ROOT}
    if args.against:
        checkouts["against"] = args.against.resolve()
    read = f"from mesher.surface_io import read_surfaces; read_surfaces({files!r})"
    timed = {'python -c "import numpy"': ([sys.executable, "-c", "import numpy"], environment(ROOT))}
    for label, checkout in checkouts.items():
        env = environment(checkout)
        timed[f"import mesher.surface_io [{label}]"] = ([sys.executable, "-c", "import mesher.surface_io"], env)
        timed[f"read_surfaces(pair) [{label}]"] = ([sys.executable, "-c", read], env)
    for command, env in timed.values():  # warm the file cache and byte-code once, untimed
        time_once(command, env)
    times = {label: [] for label in timed}
    for _ in range(args.repeat):
        for label, (command, env) in timed.items():
            times[label].append(time_once(command, env))

    print(f"whole process, median of {args.repeat} fresh processes each (interleaved), "
          f"{os.cpu_count()} cores, Python {sys.version.split()[0]}")
    for label, checkout in checkouts.items():
        print(f"  [{label}] = {checkout}")
    print("  files: " + ", ".join(Path(f).name for f in files))
    print(f"  {'command':<36} {'median s':>9} {'min s':>7} {'max s':>7}")
    for label, t in times.items():
        print(f"  {label:<36} {statistics.median(t):>9.3f} {min(t):>7.3f} {max(t):>7.3f}")

    heavy = ("meshio", "scipy.sparse", "open3d")
    probe = read + f"; import sys; print(','.join(m for m in {heavy!r} if m in sys.modules) or '-')"
    for label, checkout in checkouts.items():
        loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                                env=environment(checkout), cwd="/").stdout.strip()
        print(f"  [{label}] of {', '.join(heavy)}, reading the files imports: {loaded}")

    print(f"in process, median of {args.repeat} calls after one untimed")
    results = {}
    for label, checkout in checkouts.items():
        proc = subprocess.run([sys.executable, __file__, "--child", "--repeat", str(args.repeat), *files],
                              capture_output=True, text=True, check=True, env=environment(checkout), cwd="/")
        results[label] = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"  {'read':<36} " + " ".join(f"{label + ' s':>9}" for label in checkouts))
    for key in results["this"]:
        print(f"  {key:<36} " + " ".join(f"{results[label][key]:>9.4f}" for label in checkouts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
