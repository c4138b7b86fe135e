"""Where the tissue layer is: the landmarks' hull grown by a margin (problem 2).

Depths are measured at the landmarks; away from them any interpolation is a
guess, and on a scan of a whole bust (skull, ears, shoulders) a guess that
reaches the back of the head puts "bone" outside the body. The tissue region
is therefore where the landmarks are: the convex hull of their positions in
the projection (xy), grown by ``margin_mm``. Inside the hull every depth is the
interpolated one; across the margin it tapers smoothly to zero (the paper
closes its layer the same way, with four zero-depth points at the corners of
the face); beyond, the bone is the skin and nothing is meshed.

The hull is a region of the projection, and a closed head has skin behind the
face at the same (x, y): the region is only the part of the surface inside it
that faces +z and is joined to the landmarks through such vertices, grown by
``GROW_RINGS`` rings of neighbours (the overhangs under the nose, which face
-z, lie within them), so the back of the head keeps its skin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .surface import facing_vertex_normals

#: Where the tissue layer is: ``"landmarks"`` (hull + margin) or ``"whole"`` (the whole face).
TISSUE_REGIONS = ("landmarks", "whole")

#: Rings of neighbours the +z-facing part around the landmarks is grown by.
GROW_RINGS = 3

#: Default width of the margin around the landmarks' hull over which the depth tapers to zero (mm).
REGION_MARGIN_MM = 10.0


@dataclass(frozen=True)
class TissueRegion:
    """The landmarks' hull and how much of the depth each face vertex keeps.

    Attributes
    ----------
    hull_xy : (h, 2) float64
        Corners of the landmarks' convex hull in xy (mm), counter-clockwise.
    margin_mm : float
        The depth falls from full at the hull to zero at this distance outside it.
    taper : (n,) float64
        Per face vertex, in [0, 1]: 1 inside the hull, 0 beyond the margin
        and on parts of the surface not connected to the landmarks, smooth
        (``3u^2 - 2u^3``) in between.
    triangles : (m,) bool
        The face's triangles with a corner of non-zero taper: the part of the
        surface the tissue layer lies under.
    """

    hull_xy: np.ndarray
    margin_mm: float
    taper: np.ndarray
    triangles: np.ndarray

    def describe(self) -> dict:
        """JSON-ready: margin, hull area (mm^2), vertices at full depth and in the taper."""
        x, y = self.hull_xy[:, 0], self.hull_xy[:, 1]
        area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        return {"region": "landmarks", "margin_mm": float(self.margin_mm), "hull_area_mm2": area,
                "triangles": int(self.triangles.sum()),
                "full_depth_vertices": int((self.taper == 1.0).sum()),
                "taper_vertices": int(((self.taper > 0) & (self.taper < 1)).sum()),
                "outside_vertices": int((self.taper == 0).sum())}


def convex_hull_xy(points_xy: np.ndarray) -> np.ndarray:
    """(h, 2) float64: the convex hull of points in the plane, counter-clockwise (mm).

    Raises
    ------
    ParameterError
        Fewer than three points, or all on one line.
    """
    from scipy.spatial import ConvexHull, QhullError

    points_xy = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    try:
        hull = ConvexHull(points_xy)
    except (QhullError, ValueError):
        raise ParameterError(f"the {len(points_xy)} landmarks span no area in the projection (xy); "
                             "expected at least three not on one line") from None
    return points_xy[hull.vertices]  # Qhull lists 2-D hull corners counter-clockwise


def distance_outside(points_xy: np.ndarray, polygon_xy: np.ndarray) -> np.ndarray:
    """(n,) float64: distance from each point to a convex polygon (0 inside, mm).

    Parameters
    ----------
    points_xy : (n, 2) float64
    polygon_xy : (h, 2) float64
        Convex, counter-clockwise.
    """
    a = polygon_xy
    b = np.roll(polygon_xy, -1, axis=0)
    edge = b - a  # (h, 2)
    to_point = points_xy[:, None, :] - a[None, :, :]  # (n, h, 2)
    # Counter-clockwise: a point is inside when it is left of (or on) every edge.
    cross = edge[None, :, 0] * to_point[..., 1] - edge[None, :, 1] * to_point[..., 0]
    inside = (cross >= 0).all(axis=1)
    t = np.clip((to_point * edge[None]).sum(axis=2) / np.maximum((edge ** 2).sum(axis=1), 1e-300)[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * edge[None]
    distance = np.sqrt(((points_xy[:, None, :] - nearest) ** 2).sum(axis=2)).min(axis=1)
    distance[inside] = 0.0
    return distance


def landmark_region(points: np.ndarray, triangles: np.ndarray, landmarks: np.ndarray,
                    margin_mm: float = REGION_MARGIN_MM) -> TissueRegion:
    """The tissue region of a face: the landmarks' hull grown by ``margin_mm``.

    Parameters
    ----------
    points : (n, 3) float64
        The face's vertices (mm), +z anterior.
    triangles : (m, 3) int64
        The face's triangles.
    landmarks : (p, 3) float64
        The landmarks' positions (mm), on the face.
    margin_mm : float
        Width of the taper outside the hull (mm), > 0.

    Returns
    -------
    TissueRegion
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if not (np.isfinite(margin_mm) and margin_mm > 0):
        raise ParameterError(f"tissue region margin {margin_mm!r} mm; expected a positive number")
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    landmarks = np.asarray(landmarks, dtype=np.float64).reshape(-1, 3)
    hull = convex_hull_xy(landmarks[:, :2])
    u = np.clip(1.0 - distance_outside(points[:, :2], hull) / margin_mm, 0.0, 1.0)
    # Only the +z-facing surface connected to the landmarks through vertices in
    # the region, grown by a few rings; +z as the skin at the landmarks faces.
    seeds = cKDTree(points).query(landmarks)[1]
    normals = facing_vertex_normals(points, triangles, seeds)
    inside = u > 0
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    edges = edges[inside[edges].all(axis=1)]
    front = inside & (normals[:, 2] > 0)
    facing_edges = edges[front[edges].all(axis=1)]
    graph = coo_matrix((np.ones(len(facing_edges)), (facing_edges[:, 0], facing_edges[:, 1])),
                       shape=(len(points), len(points)))
    _, label = connected_components(graph, directed=False)
    keep = front & np.isin(label, label[seeds[front[seeds]]])
    for _ in range(GROW_RINGS):
        reached = keep[edges].any(axis=1)
        keep[edges[reached].ravel()] = True
    u[~keep] = 0.0
    taper = u * u * (3.0 - 2.0 * u)
    taper[u == 1.0] = 1.0
    return TissueRegion(hull, float(margin_mm), taper, (taper[triangles] > 0).any(axis=1))
