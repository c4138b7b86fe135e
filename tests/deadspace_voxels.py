"""An independent measure of the sealed deadspace: voxels, ray parity and a flood fill.

Written for the tests with none of the mesher's code (the rays are Open3D's
``RaycastingScene``, the surfaces are read by meshio, the flood fill is
``scipy.ndimage.label``), after the recipe of ``../shared/DESIGN.md``:

* solid is below the head's last crossing along +z, or inside the
  respirator's shell (ray parity; a shell's exit and re-entry closer than
  ``seam_mm`` is a glued seam and is joined);
* 2D holes of the shell's projection (a valve port) are capped by a membrane
  one voxel thick at the height of the rim around them;
* the sealed deadspace is the largest air component that does not touch the
  box's boundary (6-connected voxels).

Voxel centres can then be located in a mesh by VTK (:func:`covered_by`) to
measure how much of the deadspace a mesh fills, and how much of the mesh lies
outside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Voxels:
    """A voxel grid over a box and its sealed deadspace.

    Attributes
    ----------
    origin : (3,) float64
        Corner of the box (mm).
    size_mm : float
        Voxel edge (mm).
    sealed : (nx, ny, nz) bool
        Voxels of the sealed deadspace.
    cap : (nx, ny, nz) bool
        Voxels of the membranes over the shell's holes.
    solid : (nx, ny, nz) bool
        Voxels below the head's last crossing or inside the shell.
    """

    origin: np.ndarray
    size_mm: float
    sealed: np.ndarray
    cap: np.ndarray
    solid: np.ndarray

    @property
    def volume_mm3(self) -> float:
        return float(self.sealed.sum()) * self.size_mm ** 3

    def centres(self, mask: np.ndarray) -> np.ndarray:
        """(k, 3) float64: centres of the voxels where ``mask`` is True (mm)."""
        return self.origin + (np.argwhere(mask) + 0.5) * self.size_mm


def _read(path):
    import meshio

    mesh = meshio.read(path)
    tri = np.concatenate([c.data for c in mesh.cells if c.type == "triangle"])
    return np.asarray(mesh.points, dtype=np.float64), np.asarray(tri, dtype=np.int64)


def _crossings(points, triangles, xy, z0, length):
    """Sorted z of every crossing of the +z rays from ``(xy, z0)``: a list of (k_i,) arrays."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(points.astype(np.float32)), o3d.core.Tensor(triangles.astype(np.uint32)))
    rays = np.zeros((len(xy), 6), dtype=np.float32)
    rays[:, :2] = xy
    rays[:, 2] = z0
    rays[:, 5] = length
    hits = scene.list_intersections(o3d.core.Tensor(rays))
    splits = hits["ray_splits"].numpy()
    t = hits["t_hit"].numpy().astype(np.float64)
    out = []
    for i in range(len(xy)):
        out.append(np.sort(z0 + t[splits[i]:splits[i + 1]] * length))
    return out


def sealed_deadspace(head_path, respirator_path, size_mm: float = 0.4, margin_mm: float = 6.0,
                     seam_mm: float = 0.2) -> Voxels:
    """Voxels of the air sealed by the head, the respirator's shell and caps over its holes.

    Parameters
    ----------
    head_path, respirator_path : path
        A closed or open head (its last crossing bounds the solid) and a
        closed respirator shell, in one frame, +z from the head to the mask.
    size_mm : float
        Voxel edge.
    margin_mm : float
        The box is the respirator's bounding box grown by this.
    seam_mm : float
        Exits and re-entries of the shell closer than this are joined.
    """
    from scipy import ndimage

    ph, th = _read(head_path)
    pr, tr = _read(respirator_path)
    lo = pr.min(axis=0) - margin_mm
    hi = pr.max(axis=0) + margin_mm
    shape = np.ceil((hi - lo) / size_mm).astype(int)
    # A tiny offset keeps rays off the triangles' shared edges.
    xs = lo[0] + (np.arange(shape[0]) + 0.5) * size_mm + 1.234e-4
    ys = lo[1] + (np.arange(shape[1]) + 0.5) * size_mm + 2.345e-4
    zc = lo[2] + (np.arange(shape[2]) + 0.5) * size_mm
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    z0 = min(ph[:, 2].min(), pr[:, 2].min()) - 10.0
    length = max(ph[:, 2].max(), pr[:, 2].max()) + 10.0 - z0
    head_hits = _crossings(ph, th, xy, z0, length)
    shell_hits = _crossings(pr, tr, xy, z0, length)

    solid = np.zeros(shape, dtype=bool)
    projected = np.zeros(len(xy), dtype=bool)
    rim_top = np.full(len(xy), np.nan)
    for q in range(len(xy)):
        i, j = divmod(q, shape[1])
        h = head_hits[q]
        if len(h):
            solid[i, j] = zc <= h[-1]
        s = shell_hits[q]
        if len(s) >= 2:
            if len(s) % 2:
                s = s[:-1]
            enter, leave = s[0::2], s[1::2]
            # Join a glued seam: an exit followed closely by a re-entry.
            keep_leave = np.ones(len(leave), dtype=bool)
            keep_enter = np.ones(len(enter), dtype=bool)
            gap = enter[1:] - leave[:-1]
            keep_leave[:-1] = gap >= seam_mm
            keep_enter[1:] = gap >= seam_mm
            for a, b in zip(enter[keep_enter], leave[keep_leave]):
                solid[i, j] |= (zc >= a) & (zc <= b)
            projected[q] = True
            rim_top[q] = s[-1]
    projected = projected.reshape(shape[:2])
    rim_top = rim_top.reshape(shape[:2])
    holes = ndimage.binary_fill_holes(projected) & ~projected
    labels, n_holes = ndimage.label(holes)
    cap = np.zeros(shape, dtype=bool)
    ring = ndimage.binary_dilation(holes) & projected
    for k in range(1, n_holes + 1):
        hole = labels == k
        rim = ndimage.binary_dilation(hole) & ring
        height = float(np.nanmedian(rim_top[rim]))
        level = int(np.clip(np.floor((height - lo[2]) / size_mm), 0, shape[2] - 1))
        cap[hole, level] = True
    air = ~(solid | cap)
    components, n = ndimage.label(air)
    border = np.unique(np.concatenate([
        components[0].ravel(), components[-1].ravel(), components[:, 0].ravel(), components[:, -1].ravel(),
        components[:, :, 0].ravel(), components[:, :, -1].ravel()]))
    sizes = np.bincount(components.ravel(), minlength=n + 1)
    sizes[0] = 0
    sizes[border] = 0
    sealed = components == int(np.argmax(sizes)) if sizes.max() > 0 else np.zeros(shape, dtype=bool)
    return Voxels(lo, size_mm, sealed, cap, solid)


def covered_by(vtu_path, points: np.ndarray) -> np.ndarray:
    """(k,) bool: which points lie in some cell of a ``.vtu``, located by VTK's own cell locator."""
    import vtk
    from vtk.util.numpy_support import numpy_to_vtk

    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(vtu_path))
    reader.Update()
    grid = reader.GetOutput()
    probe_points = vtk.vtkPoints()
    probe_points.SetData(numpy_to_vtk(np.ascontiguousarray(points, dtype=np.float64), deep=True))
    source = vtk.vtkPolyData()
    source.SetPoints(probe_points)
    probe = vtk.vtkProbeFilter()
    probe.SetInputData(source)
    probe.SetSourceData(grid)
    probe.Update()
    from vtk.util.numpy_support import vtk_to_numpy

    valid = probe.GetOutput().GetPointData().GetArray(probe.GetValidPointMaskArrayName())
    return vtk_to_numpy(valid).astype(bool)
