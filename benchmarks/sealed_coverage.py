"""How much of the sealed deadspace each region meshes, against an independent voxel flood fill.

For the shared NIOSH medium head with its placed mask, at each grid: the
share of the sealed air (``tests/deadspace_voxels.py``: Open3D rays,
scipy's flood fill, VTK's cell locator; none of the mesher's code) whose
voxel centres lie in the mesh, and the mesh's volume outside the sealed
air, for ``--region between`` and ``--region sealed``. With ``--pictures
DIR`` it also draws the top view and two sections (sealed air against
cells) as PNG files.

Run from the repository (``../shared`` beside it)::

    python benchmarks/sealed_coverage.py [--grids 2 1 0.5] [--voxel 0.8] [--pictures docs/images]
        [--head ../shared/data/headforms/niosh_medium_20k_face.stl] [--regions sealed]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from deadspace_voxels import covered_by, sealed_deadspace  # noqa: E402
from mesher.export import write_mesh  # noqa: E402
from mesher.pipeline import mesh_two_surfaces  # noqa: E402
from mesher.settings import MeshSettings  # noqa: E402
from mesher.surface_io import read_surfaces  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
HEAD = DATA / "headforms" / "niosh_medium_20k.stl"
MASK = DATA / "respirators" / "invert_m_on_niosh_medium.stl"


def coverage(mesh, voxels, workdir: Path) -> tuple[float, float, np.ndarray]:
    """Share of sealed voxels in the mesh, mesh volume outside the sealed air (mm^3), and the inside mask."""
    path = workdir / "mesh.vtu"
    write_mesh(mesh, path, "vtu-linear")
    inside = np.zeros(voxels.sealed.shape, dtype=bool)
    interesting = voxels.sealed | _near(voxels.sealed, 4)
    inside[interesting] = covered_by(path, voxels.centres(interesting))
    covered = inside[voxels.sealed].mean()
    outside = (inside & ~voxels.sealed).sum() * voxels.size_mm ** 3
    return float(covered), float(outside), inside


def _near(mask: np.ndarray, steps: int) -> np.ndarray:
    from scipy.ndimage import binary_dilation

    return binary_dilation(mask, iterations=steps)


def picture(voxels, inside: np.ndarray, title: str, path: Path) -> None:
    """Top view (counts along z) and two sections: sealed air only, cells only, both."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sealed = voxels.sealed
    colours = np.zeros(sealed.shape + (3,))
    colours[sealed & inside] = (0.35, 0.65, 0.35)   # meshed sealed air
    colours[sealed & ~inside] = (0.85, 0.25, 0.2)   # sealed air missed
    colours[~sealed & inside] = (0.25, 0.4, 0.85)   # cells outside the sealed air
    ix, iy = sealed.shape[0] // 2, int(np.argmax(sealed.sum(axis=(0, 2))))
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    missed = (sealed & ~inside).sum(axis=2)
    extra = (~sealed & inside).sum(axis=2)
    top = np.zeros(missed.shape + (3,))
    top[sealed.any(axis=2)] = (0.35, 0.65, 0.35)
    top[missed > 0] = (0.85, 0.25, 0.2)
    top[extra > 0] = (0.25, 0.4, 0.85)
    extent = lambda a, b: [voxels.origin[a], voxels.origin[a] + sealed.shape[a] * voxels.size_mm,
                           voxels.origin[b], voxels.origin[b] + sealed.shape[b] * voxels.size_mm]
    axes[0].imshow(np.transpose(top, (1, 0, 2)), origin="lower", extent=extent(0, 1))
    axes[0].set_title("top view (x, y)")
    axes[1].imshow(np.transpose(colours[ix], (1, 0, 2)), origin="lower", extent=extent(1, 2))
    axes[1].set_title(f"section x = {voxels.origin[0] + (ix + 0.5) * voxels.size_mm:.0f} mm (y, z)")
    axes[2].imshow(np.transpose(colours[:, iy], (1, 0, 2)), origin="lower", extent=extent(0, 2))
    axes[2].set_title(f"section y = {voxels.origin[1] + (iy + 0.5) * voxels.size_mm:.0f} mm (x, z)")
    for ax in axes:
        ax.set_xlabel("mm")
    fig.suptitle(f"{title}: green meshed sealed air, red sealed air missed, blue cells outside it")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grids", type=float, nargs="+", default=[2.0, 1.0, 0.5])
    parser.add_argument("--voxel", type=float, default=0.8, help="voxel edge of the reference (mm)")
    parser.add_argument("--pictures", type=Path, help="write PNG coverage pictures here (needs matplotlib)")
    parser.add_argument("--head", type=Path, default=HEAD, help="the headform (default: the whole NIOSH head)")
    parser.add_argument("--regions", nargs="+", default=["between", "sealed"], choices=["between", "sealed"])
    args = parser.parse_args()
    voxels = sealed_deadspace(args.head, MASK, size_mm=args.voxel)
    print(f"{args.head.name} + {MASK.name}: sealed deadspace {voxels.volume_mm3 / 1000:.1f} cm^3 "
          f"on {args.voxel} mm voxels")
    s1, s2 = read_surfaces([args.head, MASK])
    print(f"{'region':8} {'grid':>5} {'wedges':>9} {'volume cm3':>10} {'covered':>8} {'outside cm3':>11} {'mesh s':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for region in args.regions:
            for grid in args.grids:
                start = time.perf_counter()
                result = mesh_two_surfaces(s1, s2, MeshSettings(grid_mm=grid, region=region))
                seconds = time.perf_counter() - start
                covered, outside, inside = coverage(result.mesh, voxels, Path(tmp))
                print(f"{region:8} {grid:5g} {result.mesh.n_cells:9,} {result.report['volume_mm3'] / 1000:10.1f} "
                      f"{100 * covered:7.1f}% {outside / 1000:11.2f} {seconds:7.2f}")
                if args.pictures:
                    args.pictures.mkdir(parents=True, exist_ok=True)
                    picture(voxels, inside, f"--region {region}, grid {grid:g} mm",
                            args.pictures / f"coverage_{region}_{grid:g}mm.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
