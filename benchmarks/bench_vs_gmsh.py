"""pentamesh against Gmsh's flat extrusion of the same prism count, as whole commands.

For each grid size, ``pentamesh mesh`` meshes the shared NIOSH head and mask
(5 layers, VTU) in a fresh process; then Gmsh (the PyPI ``gmsh`` package)
meshes a flat rectangle with as many triangles as pentamesh's base triangles
and extrudes it in 5 layers of prisms, writing a ``.msh``, also in a fresh
process: no rays, no smoothing, no checks, the least a layered mesher does.
The two run in turn, A B A B ..., and the script prints each one's median
wall time (start-up included) and the median of the pairwise ratios
pentamesh / Gmsh. Run:

``python benchmarks/bench_vs_gmsh.py [--grids 2 1 0.5] [--repeat 7]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
HEAD = DATA / "headforms" / "niosh_medium_20k.stl"
MASK = DATA / "respirators" / "invert_m_on_niosh_medium.stl"
LAYERS = 5

#: The Gmsh job: a rectangle meshed with triangles of size h, extruded in layers of prisms.
GMSH_JOB = """
import sys
import gmsh

h, layers, out = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
gmsh.initialize(["-nt", "1"])
gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.add("flat")
gmsh.model.occ.addRectangle(0, 0, 0, 200.0, 150.0)
gmsh.model.occ.synchronize()
gmsh.option.setNumber("Mesh.MeshSizeMin", h)
gmsh.option.setNumber("Mesh.MeshSizeMax", h)
gmsh.model.mesh.generate(2)
gmsh.model.geo.synchronize()
surfaces = gmsh.model.getEntities(2)
gmsh.model.occ.extrude(surfaces, 0, 0, 10.0, numElements=[layers], recombine=True)
gmsh.model.occ.synchronize()
gmsh.model.mesh.generate(3)
types, tags, _ = gmsh.model.mesh.getElements(3)
prisms = sum(len(t) for kind, t in zip(types, tags) if kind == 6)
gmsh.write(out)
gmsh.finalize()
print(prisms)
"""


def run(args: list[str]) -> tuple[float, str]:
    """Wall seconds of one fresh process and what it printed."""
    start = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, check=True, cwd=REPO)
    return time.perf_counter() - start, done.stdout


def pentamesh_args(grid: float, folder: Path) -> list[str]:
    return [sys.executable, "-m", "mesher", "mesh", str(HEAD), str(MASK), "-o", str(folder / "p.vtu"),
            "--grid", f"{grid:g}", "--layers", str(LAYERS), "--report", str(folder / "p.json")]


def gmsh_args(h: float, folder: Path) -> list[str]:
    return [sys.executable, "-c", GMSH_JOB, f"{h:.6g}", str(LAYERS), str(folder / "g.msh")]


def matching_size(wedges: int, folder: Path) -> tuple[float, int]:
    """The Gmsh triangle size whose flat extrusion has about ``wedges`` prisms, and that count."""
    h = (200.0 * 150.0 * LAYERS * 2.3 / wedges) ** 0.5
    for _ in range(4):
        prisms = int(run(gmsh_args(h, folder))[1].split()[-1])
        if abs(prisms - wedges) < 0.03 * wedges:
            break
        h *= (prisms / wedges) ** 0.5
    return h, prisms


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=float, nargs="+", default=[2.0, 1.0, 0.5], help="grid sizes (mm)")
    parser.add_argument("--repeat", type=int, default=7, help="pairs of runs per grid (default 7)")
    args = parser.parse_args(argv)
    print(f"whole commands, medians of {args.repeat} interleaved pairs; Gmsh: flat rectangle, "
          f"{LAYERS} layers of prisms, same prism count")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for grid in args.grids:
            run(pentamesh_args(grid, folder))  # warm-up, and the wedge count
            wedges = json.loads((folder / "p.json").read_text())["counts"]["wedges"]
            h, prisms = matching_size(wedges, folder)
            ours, theirs, ratios = [], [], []
            for _ in range(args.repeat):
                a = run(pentamesh_args(grid, folder))[0]
                b = run(gmsh_args(h, folder))[0]
                ours.append(a)
                theirs.append(b)
                ratios.append(a / b)
            print(f"grid {grid:g} mm: pentamesh {wedges:,} wedges {statistics.median(ours):.2f} s, "
                  f"Gmsh {prisms:,} prisms {statistics.median(theirs):.2f} s, "
                  f"pentamesh / Gmsh {statistics.median(ratios):.2f} ({min(ratios):.2f} to {max(ratios):.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
