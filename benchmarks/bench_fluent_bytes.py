"""Fluent export time against the time to write its bytes (issue 19: at most 3x at 10 M wedges).

For each size, a box of wedges (tests/synthetic.py ``block_wedge_mesh``: a
triangle grid extruded in 10 layers over 240 x 120 x 20 mm, three face sets)
is built, and its face
topology and wedge volumes are found before any timing, as the mesher hands
them to the exporter. Then, interleaved ``--repeat`` times:

- ``export``: ``write_mesh(mesh, path, fmt="fluent")`` (checks, zones,
  formatting, writing, the atomic rename), on 1 and on 2 threads
  (``mesher.threads.set_threads``);
- ``bytes``: the same file's contents, already in memory, written to a new
  file in the same folder in blocks of 8 MB (the size of the export's chunks;
  one write of the whole file was slower and far noisier here), then renamed
  to the same name; no fsync (the export does not sync either);
- ``format``: the Fluent writer alone into ``os.devnull`` (every step but the
  disk), on 1 and on 2 threads.

Before each timed run the previous file is deleted (untimed), so no run pays
for dropping another's pages. Medians are printed with the ratio export /
bytes and the 1-to-2-thread speed-ups. Every export is compared with the first one byte for byte (one
thread must write what two write). Memory: about 600 MB per million wedges at
the peak (mesh, topology, writer, and the file's bytes held for the bytes run).

Run: ``python benchmarks/bench_fluent_bytes.py [--sizes 1,10] [--threads 1,2]
[--repeat 3] [--folder DIR]`` (sizes in millions of wedges; the folder should
be on the disk the exports go to; default: a temporary folder under
``build/`` of the repository).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from mesher.resources import prefer_small_pages  # noqa: E402

prefer_small_pages()  # as the command line does, before numpy loads

from synthetic import block_wedge_mesh  # noqa: E402

from mesher.export import write_mesh  # noqa: E402
from mesher.export.fluent import write_fluent  # noqa: E402
from mesher.threads import set_threads  # noqa: E402

#: Layers of the synthetic box; the grid is sized for the wedge count.
LAYERS = 10

#: Bytes per write of the bytes run.
BLOCK = 8 << 20


def box_mesh(millions: float):
    """A box of about ``millions`` x 1e6 wedges with its topology and volumes found."""
    triangles = millions * 1e6 / LAYERS
    ny = max(1, round((triangles / 4) ** 0.5))  # nx = 2 ny: 2 nx ny triangles
    nx = max(1, round(triangles / (2 * ny)))
    # Face-sized (coordinates below 1000 mm, as a mesh of a face has): finer cells, not a larger box.
    mesh = block_wedge_mesh(nx, ny, LAYERS, size=(240.0, 120.0, 20.0), origin=(-120.0, -60.0, 40.0))
    mesh.topology  # noqa: B018 - found once, as the mesher's known topology
    mesh.cell_volumes()
    return mesh


def file_digest(path: Path) -> str:
    digest = hashlib.blake2b(digest_size=16)
    with open(path, "rb") as source:
        while block := source.read(1 << 24):
            digest.update(block)
    return digest.hexdigest()


def time_export(mesh, target: Path, threads: int) -> float:
    target.unlink(missing_ok=True)
    set_threads(threads)
    try:
        start = time.perf_counter()
        write_mesh(mesh, target, fmt="fluent")
        return time.perf_counter() - start
    finally:
        set_threads(None)


def time_format(mesh, threads: int) -> float:
    set_threads(threads)
    try:
        start = time.perf_counter()
        write_fluent(mesh, Path(os.devnull))
        return time.perf_counter() - start
    finally:
        set_threads(None)


def time_bytes(data: bytes, target: Path) -> float:
    target.unlink(missing_ok=True)
    part = target.with_name(f".{target.name}.bytes")
    view = memoryview(data)
    start = time.perf_counter()
    with open(part, "wb") as out:
        for at in range(0, len(view), BLOCK):
            out.write(view[at:at + BLOCK])
    os.replace(part, target)
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,10", help="millions of wedges, comma-separated")
    parser.add_argument("--threads", default="1,2", help="thread counts, comma-separated")
    parser.add_argument("--repeat", type=int, default=3, help="interleaved rounds; medians are reported")
    parser.add_argument("--folder", type=Path, default=None, help="where the files go (default: under build/)")
    args = parser.parse_args(argv)
    thread_counts = [int(t) for t in args.threads.split(",")]
    parent = args.folder or ROOT / "build"
    parent.mkdir(parents=True, exist_ok=True)
    print(f"cpus: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}, folder: {parent}")
    with tempfile.TemporaryDirectory(dir=parent, prefix="bench_fluent_") as folder:
        target = Path(folder) / "mesh.msh"
        for millions in (float(s) for s in args.sizes.split(",")):
            start = time.perf_counter()
            mesh = box_mesh(millions)
            print(f"\n{mesh.n_cells:,} wedges, {mesh.n_points:,} nodes, {mesh.topology.n_faces:,} faces "
                  f"(built in {time.perf_counter() - start:.1f} s)")
            time_export(mesh, target, thread_counts[0])  # warm: first touch of the page cache, imports
            reference = file_digest(target)
            data = target.read_bytes()
            times = {t: [] for t in thread_counts}
            format_times = {t: [] for t in thread_counts}
            bytes_times = []
            for _ in range(args.repeat):
                for threads in thread_counts:
                    times[threads].append(time_export(mesh, target, threads))
                    if file_digest(target) != reference:
                        print(f"  ERROR: the {threads}-thread file differs from the first export")
                        return 1
                    bytes_times.append(time_bytes(data, target))
                    format_times[threads].append(time_format(mesh, threads))
            written = statistics.median(bytes_times)
            print(f"  file: {len(data) / 1e6:,.0f} MB; bytes written in {written:.3f} s "
                  f"(median of {len(bytes_times)}: {', '.join(f'{t:.2f}' for t in bytes_times)})")
            for threads in thread_counts:
                seconds = statistics.median(times[threads])
                print(f"  {threads} thread{'s' if threads > 1 else ' '}: export {seconds:6.3f} s, "
                      f"ratio {seconds / written:5.2f}x bytes; format only {statistics.median(format_times[threads]):6.3f} s"
                      f"  (export runs: {', '.join(f'{t:.2f}' for t in times[threads])})")
            if len(thread_counts) > 1:
                first, last = thread_counts[0], thread_counts[-1]
                print(f"  speed-up {first} -> {last} threads: export "
                      f"{statistics.median(times[first]) / statistics.median(times[last]):.2f}x, format only "
                      f"{statistics.median(format_times[first]) / statistics.median(format_times[last]):.2f}x")
            del mesh, data
    return 0


if __name__ == "__main__":
    sys.exit(main())
