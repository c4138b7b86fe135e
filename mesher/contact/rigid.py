"""The respirator's seal as a rigid surface: the part of its shell that faces the skin, near it.

A respirator file is a whole shell (cup, flange, sealing lip, valve). Only the
side facing the skin can touch it, and only where it is within reach of the
press. The seal surface is cut from the shell by rays along z:

* a triangle **faces the skin** if it is the first crossing of the shell seen
  from the skin below it (a ray from its centroid along -z meets the skin
  before any other part of the shell) and is not seen edge-on
  (``|n_z| >= MIN_FACING_NZ``); its winding is turned so that its normal points
  to the skin (-z);
* its **gap** is its height above the skin along z. Parts of the shell deeper
  than ``max_overlap_mm`` inside the skin (a flange or an inward sealing lip,
  which folds onto the face when the mask is worn, as a rigid body cannot) are
  **folded onto the skin**: their vertices inside it are put on the skin along
  z, so the seal starts touching the face along the whole band where the mask
  was placed into it (the contact line of a worn mask), not only at the edges
  of what is left;
* the whole seal is lifted along +z by the **touch offset**, so that the
  shallower parts just touch the skin (nothing of them inside), the folded
  parts are put onto the skin after the lift, and the seal is cropped to the
  triangles whose gap is at most the press depth plus ``crop_mm``: what the
  press can reach.

The rigid body is then a layer of wedges ``thickness_mm`` thick above the
surface (:func:`rigid_layer`); its bottom faces are the contact surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NoVolumeError

#: Triangles of the shell more nearly edge-on along z than this (|n_z|) cannot
#: be reached by a press along z; they are not part of the seal (about 84 degrees).
MIN_FACING_NZ = 0.1

#: Rays of the z queries start this far above or below their point (mm).
RAY_START_MM = 1e-3

#: Far above everything, where the downward rays start (mm).
_RAY_FAR_MM = 1e4


@dataclass(frozen=True)
class SealSurface:
    """The respirator's seal: triangles facing the skin, lifted to just touching.

    Attributes
    ----------
    points : (n, 3) float64
        Vertices (mm), already lifted by ``offset_mm`` along +z.
    triangles : (m, 3) int64
        Each with its normal towards the skin (n_z < 0).
    offset_mm : float
        How far the placed respirator was lifted along +z to just touch the skin
        (0 when it did not reach the skin).
    report : dict
        Triangle counts: ``shell``, ``facing``, ``folded_onto_skin`` (deeper
        than ``max_overlap_mm`` inside the skin), ``out_of_reach`` (farther than
        the press and the crop), ``seal``; ``folded_vertices`` (put onto the
        skin); ``gap_mm`` (min, max) after the lift; the settings used.
    """

    points: np.ndarray
    triangles: np.ndarray
    offset_mm: float
    report: dict


def _scene(points, triangles):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(points, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(triangles, dtype=np.uint32)))
    return scene


def _cast(scene, origins, direction_z: float) -> np.ndarray:
    """(k,) float64: distance along ``(0, 0, direction_z)`` from each origin to the first hit (inf: none)."""
    import open3d as o3d

    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    rays = np.zeros((len(origins), 6), dtype=np.float32)
    rays[:, :3] = origins
    rays[:, 5] = direction_z
    return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)


def skin_height(scene, xy) -> np.ndarray:
    """(k,) float64: z of the topmost skin point over each (x, y) (mm); NaN where none."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    t = _cast(scene, np.column_stack([xy, np.full(len(xy), _RAY_FAR_MM)]), -1.0)
    return np.where(np.isfinite(t), _RAY_FAR_MM - t, np.nan)


def seal_surface(shell_points, shell_triangles, skin_points, skin_triangles, reach_mm: float, crop_mm: float,
                 max_overlap_mm: float) -> SealSurface:
    """Cut the seal surface from a respirator shell and lift it to just touch the skin.

    Parameters
    ----------
    shell_points : (n, 3) float64
        The respirator as placed (mm, +z anterior: the skin lies below it).
    shell_triangles : (m, 3) int
    skin_points : (p, 3) float64
        The skin of the tissue mesh (mm).
    skin_triangles : (q, 3) int
    reach_mm : float
        How far the respirator will move towards the skin (the press depth; an
        estimate under a force).
    crop_mm : float
        Triangles up to ``reach_mm + crop_mm`` above the skin (after the lift) are kept.
    max_overlap_mm : float
        Parts of the shell deeper than this inside the skin (along z) are folded
        onto it; shallower overlaps are removed by lifting the whole seal.

    Returns
    -------
    SealSurface

    Raises
    ------
    NoVolumeError
        No triangle of the shell faces the skin within reach.
    """
    p = np.asarray(shell_points, dtype=np.float64)
    t = np.asarray(shell_triangles, dtype=np.int64).reshape(-1, 3)
    skin = _scene(skin_points, skin_triangles)
    shell = _scene(p, t)
    corners = p[t]
    centroid = corners.mean(axis=1)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1)
    nz = np.divide(normal[:, 2], length, out=np.zeros(len(t)), where=length > 0)
    gap = centroid[:, 2] - skin_height(skin, centroid[:, :2])
    with np.errstate(invalid="ignore"):
        over_skin = np.isfinite(gap)
        below = centroid - [0.0, 0.0, RAY_START_MM]
        shell_below = _cast(shell, below, -1.0)
        # First crossing seen from the skin: no other part of the shell between it and the skin.
        first = over_skin & ~(shell_below < gap - RAY_START_MM)
        facing = first & (np.abs(nz) >= MIN_FACING_NZ)
    if not facing.any():
        raise NoVolumeError("no part of the respirator faces the skin over the tissue mesh; expected its seal "
                            "(rim, cushion) above the face along z")
    depth = _depth_inside(p, t, facing, skin, skin_points, skin_triangles)
    folded = facing & (depth > max_overlap_mm)
    shallow = facing & ~folded
    offset = max(0.0, float(depth[shallow].max())) if shallow.any() else 0.0
    rows = np.where((nz > 0)[:, None], t[:, ::-1], t)
    lifted = p + [0.0, 0.0, offset]
    skin_z = skin_height(skin, p[:, :2])
    # The folded parts lie on the skin: their vertices inside it are put onto it along z.
    on_folded = np.zeros(len(p), dtype=bool)
    on_folded[t[folded].ravel()] = True
    with np.errstate(invalid="ignore"):
        onto = on_folded & np.isfinite(skin_z) & (lifted[:, 2] < skin_z)
    lifted[onto, 2] = skin_z[onto]
    # Lowest vertex of each triangle above the skin after the lift: what the press must close.
    vertex_gap = lifted[:, 2] - skin_z
    with np.errstate(invalid="ignore"):
        low = np.nanmin(np.where(np.isfinite(vertex_gap[t]), vertex_gap[t], np.inf), axis=1)
        reach = facing & (np.minimum(low, np.where(folded, np.inf, gap + offset)) <= reach_mm + crop_mm)
    keep_rows = rows[reach]
    if len(keep_rows) == 0:
        raise NoVolumeError(f"no part of the respirator within {reach_mm + crop_mm:g} mm of the skin after lifting "
                            f"it {offset:.2f} mm to touch; expected its seal near the face")
    kept = np.unique(keep_rows)
    index = np.full(len(p), -1, dtype=np.int64)
    index[kept] = np.arange(len(kept))
    final_gap = low[reach]
    report = {
        "shell_triangles": int(len(t)), "facing_triangles": int(facing.sum()), "folded_onto_skin": int(folded.sum()),
        "folded_vertices": int(onto.sum()), "out_of_reach": int((facing & ~reach).sum()),
        "seal_triangles": int(len(keep_rows)), "offset_mm": float(offset),
        "gap_mm": [float(np.nanmin(final_gap)), float(np.nanmax(final_gap))], "crop_mm": float(crop_mm),
        "max_overlap_mm": float(max_overlap_mm),
    }
    return SealSurface(lifted[kept], index[keep_rows], float(offset), report)


def _depth_inside(p, t, facing, skin, skin_points, skin_triangles) -> np.ndarray:
    """(m,) float64: how deep each facing triangle reaches inside the skin along z (mm; <= 0 outside).

    The larger of its vertices' depths below the skin and the heights of skin
    vertices above it (a large triangle can pass under a skin bump between its
    vertices); -inf for triangles that do not face the skin.
    """
    depth = np.full(len(t), -np.inf)
    with np.errstate(invalid="ignore"):
        vertex_depth = skin_height(skin, p[:, :2]) - p[:, 2]
        vertex_depth = np.where(np.isfinite(vertex_depth), vertex_depth, -np.inf)
    depth[facing] = vertex_depth[t[facing]].max(axis=1)
    import open3d as o3d

    part = _scene(p, t[facing])
    skin_p = np.asarray(skin_points, dtype=np.float64)[np.unique(np.asarray(skin_triangles, dtype=np.int64))]
    rays = np.zeros((len(skin_p), 6), dtype=np.float32)
    rays[:, :3] = skin_p + [0.0, 0.0, RAY_START_MM]
    rays[:, 5] = -1.0
    hit = part.cast_rays(o3d.core.Tensor(rays))
    dist = hit["t_hit"].numpy().astype(np.float64)
    found = np.isfinite(dist)
    owner = np.flatnonzero(facing)[hit["primitive_ids"].numpy()[found].astype(np.int64)]
    np.maximum.at(depth, owner, dist[found] - RAY_START_MM)
    return depth


def rigid_layer(points: np.ndarray, triangles: np.ndarray, thickness_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """A layer of wedges behind a surface: its triangles are the wedges' bottom faces (C3D6 face S1).

    The surface is translated by ``thickness_mm`` along +z, so every wedge is an
    affine prism (planar, parallel faces) with a constant positive Jacobian:
    vertex normals would twist the wedges of slivers.

    Parameters
    ----------
    points : (n, 3) float64
    triangles : (m, 3) int64
        Normals towards the contact partner, all with n_z < 0.
    thickness_mm : float

    Returns
    -------
    nodes : (2n, 3) float64
        The surface's points, then the same points ``thickness_mm`` higher.
    wedges : (m, 6) int64
        Gmsh prism order with positive volume; face S1 (nodes 0, 1, 2) is the
        surface, its outward normal towards the partner.
    """
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    top = points + [0.0, 0.0, thickness_mm]
    bottom = triangles[:, ::-1]  # counter-clockwise seen from above
    return np.vstack([points, top]), np.hstack([bottom, bottom + len(points)])
