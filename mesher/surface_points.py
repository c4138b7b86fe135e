"""Points on a triangle surface: at barycentric coordinates, closest to a point, seen along z.

A point on a surface is kept as a triangle id and barycentric coordinates
(:mod:`mesher.landmarks` stores landmarks so); :func:`point_from_barycentric`
turns them into a position with one fixed formula, :func:`snap_to_surface`
finds the exact closest point to any query point, and
:func:`drop_onto_surface` the most anterior point below an xy position.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError, SurfaceError
from .surface import Surface


def point_from_barycentric(surface: Surface, triangles: np.ndarray, barycentric: np.ndarray) -> np.ndarray:
    """Points at barycentric coordinates of surface triangles.

    Parameters
    ----------
    triangles : (p,) int64
    barycentric : (p, 3) float64

    Returns
    -------
    (p, 3) float64
        Points (mm). One fixed formula everywhere, so a position rebuilt from a
        stored triangle and barycentric coordinates is bit for bit the same.
    """
    corners = surface.points[surface.triangles[np.asarray(triangles, dtype=np.int64)]]
    b = np.asarray(barycentric, dtype=np.float64)
    return b[:, 0:1] * corners[:, 0] + b[:, 1:2] * corners[:, 1] + b[:, 2:3] * corners[:, 2]


def snap_to_surface(surface: Surface, points) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest points on a surface, exact, vectorised over the query points.

    A k-d tree over triangle centroids gives an upper bound on the distance;
    every triangle whose bounding sphere comes within that bound is then
    tested exactly, so the answer is the true closest point (float64).

    Parameters
    ----------
    surface : Surface
    points : (p, 3) array_like of float
        Query points (mm).

    Returns
    -------
    triangle : (p,) int64
    barycentric : (p, 3) float64
    position : (p, 3) float64
        Closest surface points (mm), computed from ``triangle`` and ``barycentric``.
    distance : (p,) float64
        Distance from each query point to its closest point (mm).
    """

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(points).all():
        raise ParameterError("points to snap onto the surface are not all finite")
    if len(points) == 0:
        return (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    corners = surface.points[surface.triangles]
    centroids = corners.mean(axis=1)
    radius = np.linalg.norm(corners - centroids[:, None], axis=2).max(axis=1)
    tree = _centroid_tree(surface, centroids)
    k = min(8, len(centroids))
    _, near = tree.query(points, k=k)
    near = np.asarray(near).reshape(len(points), k)
    # Exact distance to the k nearest-centroid triangles bounds the answer.
    pid = np.repeat(np.arange(len(points)), k)
    _, d2 = _closest_on_triangles(points[pid], corners[near.ravel()])
    bound = np.sqrt(d2.reshape(len(points), k).min(axis=1))
    candidates = tree.query_ball_point(points, bound + radius.max() + 1e-9)
    counts = np.array([len(c) for c in candidates])
    cand = np.concatenate([np.asarray(c, dtype=np.int64) for c in candidates])
    pid = np.repeat(np.arange(len(points)), counts)
    bary, d2 = _closest_on_triangles(points[pid], corners[cand])
    # Per query point, the candidate with the least distance (ties: lowest triangle id).
    order = np.lexsort((cand, d2, pid))
    first = np.r_[0, np.cumsum(counts)[:-1]]
    best = order[first]
    triangle = cand[best]
    barycentric = bary[best]
    position = point_from_barycentric(surface, triangle, barycentric)
    distance = np.linalg.norm(position - points, axis=1)
    return triangle, barycentric, position, distance


_TREE_CACHE: dict = {}


def _centroid_tree(surface: Surface, centroids: np.ndarray):
    """k-d tree of a surface's triangle centroids, cached per surface object
    (GUI dragging snaps one point per mouse move)."""
    from scipy.spatial import cKDTree

    key = id(surface)
    cached = _TREE_CACHE.get(key)
    if cached is not None and cached[0] is surface:
        return cached[1]
    tree = cKDTree(centroids)
    _TREE_CACHE.clear()
    _TREE_CACHE[key] = (surface, tree)
    return tree


def _closest_on_triangles(p: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of triangles to points, one triangle per point.

    Parameters
    ----------
    p : (q, 3) float64
    tri : (q, 3, 3) float64
        Triangle corners.

    Returns
    -------
    barycentric : (q, 3) float64
    distance_squared : (q,) float64
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        # Interior (default), then the Voronoi regions of edges and vertices
        # (Ericson, Real-Time Collision Detection, 5.1.5), later ones winning.
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        bary = np.stack([1 - v - w, v, w], axis=1)
        cases = [
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 1, 2, (d4 - d3) / ((d4 - d3) + (d5 - d6))),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), 0, 2, d2 / (d2 - d6)),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), 0, 1, d1 / (d1 - d3)),
        ]
        for mask, i, j, t in cases:
            edge = np.zeros_like(bary)
            edge[:, i] = 1 - t
            edge[:, j] = t
            bary = np.where(mask[:, None], edge, bary)
        for mask, i in (((d6 >= 0) & (d5 <= d6), 2), ((d3 >= 0) & (d4 <= d3), 1), ((d1 <= 0) & (d2 <= 0), 0)):
            vertex = np.zeros_like(bary)
            vertex[:, i] = 1
            bary = np.where(mask[:, None], vertex, bary)
    # Degenerate triangles give NaN in the interior formula: fall back to corner a.
    bad = ~np.isfinite(bary).all(axis=1)
    bary[bad] = (1.0, 0.0, 0.0)
    bary = np.clip(bary, 0.0, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    closest = bary[:, 0:1] * a + bary[:, 1:2] * b + bary[:, 2:3] * c
    return bary, np.einsum("ij,ij->i", closest - p, closest - p)


def drop_onto_surface(surface: Surface, xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface points seen from +z: the most anterior hit of a ray along -z at each xy.

    Parameters
    ----------
    xy : (p, 2) array_like of float (mm)

    Returns
    -------
    triangle : (p,) int64
    barycentric : (p, 3) float64
    position : (p, 3) float64

    Raises
    ------
    SurfaceError
        A ray misses the surface.
    """
    import open3d as o3d

    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(surface.points.astype(np.float32)),
                        o3d.core.Tensor(surface.triangles.astype(np.uint32)))
    top = surface.points[:, 2].max() + 1.0
    rays = np.column_stack([xy, np.full(len(xy), top), np.zeros((len(xy), 2)), -np.ones(len(xy))])
    hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))
    t = hit["t_hit"].numpy()
    if not np.isfinite(t).all():
        miss = xy[~np.isfinite(t)][0]
        raise SurfaceError(f"no point of {surface.name} at x = {miss[0]:g}, y = {miss[1]:g} mm along z")
    rough = np.column_stack([xy, top - t.astype(np.float64)])
    # Float32 ray casting gives the triangle; the exact point comes from float64 snapping.
    tri, bary, position, _ = snap_to_surface(surface, rough)
    return tri, bary, position
