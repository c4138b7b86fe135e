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

Painted region. The user may add triangles to that region and remove some
from it (:func:`painted_region`; the application's brush): triangle indices
of the face as read (not of the face with its landmarks inserted), so they
survive reading the file again in other units, undo and session files. The
painted region must be one the layer can lie under: every added triangle
faces +z (the side the landmarks face), every landmark lies inside it (not on
its edge), and every separate piece of it holds a landmark; otherwise
:class:`~mesher.errors.ParameterError` says which rule is broken and where.
Where a stroke adds skin, the depth tapers to zero across the margin to the
new outline (full depth deeper in); where one removes skin, the layer ends at
the new outline (its vertices have zero depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .surface import facing_sign, facing_vertex_normals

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
        surface the tissue layer lies under (with painting: the painted region).
    painted : tuple of int
        (triangles added, triangles removed) by painting, counted on the face
        as read; (0, 0) for the margin's region.
    """

    hull_xy: np.ndarray
    margin_mm: float
    taper: np.ndarray
    triangles: np.ndarray
    painted: tuple = (0, 0)

    def describe(self) -> dict:
        """JSON-ready: margin, hull area (mm^2), vertices at full depth and in the taper."""
        x, y = self.hull_xy[:, 0], self.hull_xy[:, 1]
        area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        return {"region": "landmarks", "margin_mm": float(self.margin_mm), "hull_area_mm2": area,
                "triangles": int(self.triangles.sum()),
                "painted_added": int(self.painted[0]), "painted_removed": int(self.painted[1]),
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
    from scipy.spatial import cKDTree

    from .components import connected_components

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
    label = connected_components(len(points), facing_edges[:, 0], facing_edges[:, 1])
    keep = front & np.isin(label, label[seeds[front[seeds]]])
    for _ in range(GROW_RINGS):
        reached = keep[edges].any(axis=1)
        keep[edges[reached].ravel()] = True
    u[~keep] = 0.0
    taper = _smoothstep(u)
    return TissueRegion(hull, float(margin_mm), taper, (taper[triangles] > 0).any(axis=1))


def _smoothstep(u: np.ndarray) -> np.ndarray:
    """``3u^2 - 2u^3`` with 1 kept exactly 1 (full depth)."""
    taper = u * u * (3.0 - 2.0 * u)
    taper[u == 1.0] = 1.0
    return taper


def facing_triangles(points: np.ndarray, triangles: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(m,) bool: triangles facing +z the way the skin at vertices ``at`` (the landmarks') does."""
    normal_z = np.cross(points[triangles[:, 1]] - points[triangles[:, 0]],
                        points[triangles[:, 2]] - points[triangles[:, 0]])[:, 2]
    return facing_sign(points, triangles, at) * normal_z > 0


def brush_triangles(points: np.ndarray, triangles: np.ndarray, centre, radius_mm: float,
                    landmark_triangles=(), erase: bool = False) -> np.ndarray:
    """(k,) int64: the triangles a brush stroke of ``radius_mm`` at ``centre`` paints.

    Those whose centroid lies within ``radius_mm`` of ``centre`` (3-D). Adding
    takes only triangles facing the way the skin at the landmarks does (the
    layer cannot lie under the others, :func:`painted_region`); erasing
    leaves the landmarks' triangles and those sharing a corner with them, so a
    landmark always keeps skin around it.

    Parameters
    ----------
    points : (n, 3) float64
        The face as read (mm).
    triangles : (m, 3) int64
    centre : (3,) float
        Where the brush touches the face (mm).
    radius_mm : float
    landmark_triangles : (p,) int
        The face triangle each placed landmark lies on.
    erase : bool
    """
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    landmark_triangles = np.asarray(landmark_triangles, dtype=np.int64).reshape(-1)
    centroids = points[triangles].mean(axis=1)
    near = ((centroids - np.asarray(centre, dtype=np.float64)) ** 2).sum(axis=1) <= float(radius_mm) ** 2
    if erase:
        near &= ~np.isin(triangles, triangles[landmark_triangles]).any(axis=1)
    elif len(landmark_triangles):
        near &= facing_triangles(points, triangles, triangles[landmark_triangles, 0])
    return np.flatnonzero(near)


def check_paint(added, removed, n_triangles: int, where: str = "tissue region") -> tuple:
    """The painted triangle lists as two sorted tuples of int, checked against the face.

    Parameters
    ----------
    added, removed : sequence of int
        Triangle indices of the face as read.
    n_triangles : int
        The face's triangle count.

    Raises
    ------
    ParameterError
        An index that is not an integer in [0, n_triangles) (painted on another surface?).
    """
    lists = []
    for name, values in (("added", added), ("removed", removed)):
        array = np.asarray(values if values is not None else (), dtype=np.float64).reshape(-1)
        bad = ~np.isfinite(array) | (array != np.round(array)) | (array < 0) | (array >= n_triangles)
        if bad.any():
            raise ParameterError(f"{where}: painted ({name}) triangle {array[bad][0]:g}; the face has "
                                 f"{n_triangles} triangles (0 to {n_triangles - 1}); was the region painted "
                                 "on another surface? Reset the region")
        lists.append(tuple(int(v) for v in np.unique(array.astype(np.int64))))
    return tuple(lists)


def painted_region(base: TissueRegion, points: np.ndarray, triangles: np.ndarray, origin: np.ndarray,
                   added, removed, landmark_vertices: np.ndarray, names=None) -> TissueRegion:
    """The margin's region with painted triangles added and removed.

    Parameters
    ----------
    base : TissueRegion
        :func:`landmark_region` of the same face.
    points : (n, 3) float64
        The face's vertices (mm), +z anterior (with the landmarks inserted).
    triangles : (m, 3) int64
        Its triangles.
    origin : (m,) int64
        The face-as-read triangle each of ``triangles`` lies in
        (:attr:`mesher.landmark_vertices.LandmarkVertices.origin`).
    added, removed : sequence of int
        Triangles of the face as read painted into and out of the region
        (``removed`` wins where both name one).
    landmark_vertices : (p,) int64
        The vertex of each landmark.
    names : sequence of str, optional
        The landmarks' names, for the messages.

    Returns
    -------
    TissueRegion

    Raises
    ------
    ParameterError
        An index off the face, an added triangle facing away from +z, a
        landmark outside the region or on its edge, a piece of the region
        without a landmark.
    """
    from scipy.spatial import cKDTree

    from .components import connected_components
    from .edges import edge_incidence

    n_read = int(origin.max()) + 1 if len(origin) else 0
    added, removed = check_paint(added, removed, n_read)
    if not added and not removed:
        return base
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    landmark_vertices = np.asarray(landmark_vertices, dtype=np.int64)
    names = list(names) if names is not None else [f"landmark {i + 1}" for i in range(len(landmark_vertices))]
    add = np.isin(origin, added) & ~base.triangles
    remove = np.isin(origin, removed)
    # The layer is meshed along +z: skin facing away from the landmarks' side cannot be its top.
    away = add & ~remove & ~facing_triangles(points, triangles, landmark_vertices)
    if away.any():
        at = points[triangles[np.flatnonzero(away)[0]]].mean(axis=0)
        raise ParameterError(f"the painted tissue region adds {int(np.unique(origin[away]).size)} triangle(s) that "
                             f"face away from the landmarks' side (first near ({at[0]:.1f}, {at[1]:.1f}, {at[2]:.1f}) "
                             "mm); the layer lies under skin facing +z: erase them or reset the region")
    mask = (base.triangles | add) & ~remove
    keys, inverse, counts = edge_incidence(triangles, len(points))
    in_mask = np.bincount(inverse[mask].ravel(), minlength=len(keys))
    # The outline: edges between a region triangle and a face triangle outside it
    # (the scan's own edge is not one: the layer keeps its depth there, as in the margin's region).
    outline_keys = (in_mask == 1) & (counts == 2)
    outline = np.zeros(len(points), bool)
    ends = np.column_stack([keys[outline_keys] // len(points), keys[outline_keys] % len(points)])
    outline[ends.ravel()] = True
    in_region = np.zeros(len(points), bool)
    in_region[triangles[mask].ravel()] = True
    inside = in_region & ~outline
    for i, v in enumerate(landmark_vertices):
        if not inside[v]:
            where = "on the edge of" if in_region[v] else "outside"
            raise ParameterError(f"{names[i]} lies {where} the painted tissue region; its depth needs skin around "
                                 "it: paint over it or reset the region")
    edges = triangles[mask][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    label = connected_components(len(points), edges[:, 0], edges[:, 1])
    pieces = np.unique(label[in_region])
    orphans = np.setdiff1d(pieces, label[landmark_vertices])
    if len(orphans):
        piece = in_region & (label == orphans[0])
        at = points[piece].mean(axis=0)
        raise ParameterError(f"the painted tissue region has {len(orphans)} piece(s) without a landmark (one of "
                             f"{int(piece.sum())} vertices about ({at[0]:.1f}, {at[1]:.1f}, {at[2]:.1f}) mm); the "
                             "depth is measured at the landmarks: erase the piece or join it to the rest")
    # Depth fraction before the smooth step: the margin's (zero where it left the skin out) ...
    u = np.clip(1.0 - distance_outside(points[:, :2], base.hull_xy) / base.margin_mm, 0.0, 1.0)
    u[base.taper == 0] = 0.0
    # ... and, within a margin of added skin, the distance into the region from its outline.
    grown = np.zeros(len(points), bool)
    grown[triangles[add & mask].ravel()] = True
    if grown.any() and outline.any():
        near_added = cKDTree(points[grown, :2]).query(points[:, :2], distance_upper_bound=base.margin_mm)[0] < np.inf
        depth_in = cKDTree(points[outline, :2]).query(points[near_added, :2])[0]
        u[near_added] = np.maximum(u[near_added], np.clip(depth_in / base.margin_mm, 0.0, 1.0))
    elif grown.any():
        u[grown] = 1.0
    u[~inside] = 0.0
    painted = (int(np.unique(origin[add & mask]).size), int(np.unique(origin[remove & base.triangles]).size))
    return TissueRegion(base.hull_xy, base.margin_mm, _smoothstep(u), mask, painted)
