"""Given points made nodes of Segment K, so that a column runs through each (problem 2's landmarks).

The base grid's nodes lie on a lattice; a landmark between them gets its
thickness from the columns around it, linearly interpolated. Here each point
becomes a node: the nearest corner of the base triangle it lies in is moved
onto it, or the triangle (or the triangle and its neighbour across an edge)
is split at it, whichever leaves the changed triangles the largest smallest
angle (:func:`mesher.point_insertion.insert_point`). The triangulation stays
conforming (every interior edge shared by two triangles); nodes on the border
of Segment K and nodes already pinned are never moved. Each new triangle keeps
the cell size of the one it came from. The rays of the pinned nodes are cast
where they are (:meth:`~mesher.footprint.Footprint.pinned_rays`). Points much
closer together than the grid get rings of extra nodes around them
(:func:`grading_points`), so that the triangles between them are not slivers.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .footprint import Footprint
from .point_insertion import insert_point, triangle_min_angles


@dataclasses.dataclass(frozen=True)
class Pinned:
    """Segment K with some points as nodes.

    Attributes
    ----------
    footprint : Footprint
    nodes : (k,) int64
        The node at each point; -1 where the point lies outside Segment K.
    report : dict
        JSON-ready: points pinned, by kind (moved, split, fan, already a node),
        the grading nodes added around close points (``grading_points``),
        the smallest angle of the base triangles around them before and after
        (within two rings of every node placed or moved; degrees), and
        the edges flipped and the neighbouring nodes moved to improve it.
    """

    footprint: Footprint
    nodes: np.ndarray
    report: dict


def _bounds(xy: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, 2) lowest and (t, 2) highest corner of each triangle's bounding box (mm)."""
    corners = xy[triangles]
    return corners.min(axis=1), corners.max(axis=1)


def _containing(xy: np.ndarray, triangles: np.ndarray, lo: np.ndarray, hi: np.ndarray, point: np.ndarray) -> int:
    """The triangle (counter-clockwise) that holds ``point`` best (largest smallest barycentric); -1 if none.

    ``lo``, ``hi`` are the triangles' bounding boxes (:func:`_bounds`)."""
    near = np.flatnonzero((lo[:, 0] <= point[0] + 1e-9) & (point[0] - 1e-9 <= hi[:, 0])
                          & (lo[:, 1] <= point[1] + 1e-9) & (point[1] - 1e-9 <= hi[:, 1]))
    if len(near) == 0:
        return -1
    corners = xy[triangles[near]]
    pa, pb, pc = corners[:, 0], corners[:, 1], corners[:, 2]

    def cross(u, v, w):
        return (v[:, 0] - u[:, 0]) * (w[:, 1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (w[:, 0] - u[:, 0])

    p = np.broadcast_to(point, pa.shape)
    area = cross(pa, pb, pc)
    bary = np.column_stack([cross(p, pb, pc), cross(pa, p, pc), cross(pa, pb, p)]) / area[:, None]
    best = int(np.argmax(bary.min(axis=1)))
    return int(near[best]) if bary[best].min() >= -1e-9 else -1


def _smallest_angle(xy: np.ndarray, triangles: np.ndarray) -> float:
    return float(triangle_min_angles(xy[triangles]).min()) if len(triangles) else 180.0


def pin_nodes(footprint: Footprint, points_xy: np.ndarray) -> Pinned:
    """Make every point a node of Segment K.

    Parameters
    ----------
    footprint : Footprint
    points_xy : (k, 2) float64
        Local frame (mm).

    Returns
    -------
    Pinned
    """
    points_xy = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    nodes_wanted = points_xy
    points_xy = np.vstack([points_xy, grading_points(points_xy, footprint)])
    xy = np.array(footprint.xy)
    tri = footprint.triangles
    sizes = footprint.triangle_size_mm
    node_ij = footprint.node_ij
    fixed = footprint.on_border()
    fixed[footprint.pinned] = True
    pinned = set(int(v) for v in footprint.pinned)
    nodes, kinds, angles = [], [], []
    lo, hi = _bounds(xy, tri)
    for point in points_xy:
        t = _containing(xy, tri, lo, hi, point)
        if t < 0:
            nodes.append(-1)
            kinds.append("outside")
            continue
        step = insert_point(xy, tri, t, point, movable=~fixed)
        if len(step.points) > len(xy):
            node_ij = np.vstack([node_ij, [(-1, -1)]])
            fixed = np.append(fixed, True)
        xy, tri, sizes = step.points, step.triangles, sizes[step.parent]
        if len(tri) > len(lo):
            lo, hi = np.vstack([lo, np.zeros((len(tri) - len(lo), 2))]), np.vstack([hi, np.zeros((len(tri) - len(hi), 2))])
        lo[step.changed], hi[step.changed] = _bounds(xy, tri[step.changed])
        fixed[step.vertex] = True
        pinned.add(step.vertex)
        nodes.append(step.vertex)
        kinds.append(step.kind)
        angles.append(step.min_angle_deg)
    placed = np.array(sorted(pinned), dtype=np.int64)
    tri, sizes, flips = improve_by_flips(xy, tri, sizes, placed)
    # Then the free nodes next to them move to their neighbours' centroid where that helps
    # (they leave the lattice too, so they are pinned: their rays are cast where they go).
    xy, relaxed = relax_around(xy, tri, placed, fixed)
    tri, sizes, more = improve_by_flips(xy, tri, sizes, np.union1d(placed, relaxed))
    flips += more
    order = np.union1d(placed, relaxed).astype(np.int64)
    out = Footprint(footprint.lattice, node_ij, tri, sizes, order, xy[order])
    # Smallest angles where anything changed: the triangles within two rings of the nodes placed or moved.
    region = np.unique(tri[np.isin(tri, order).any(axis=1)])
    after = _smallest_angle(xy, tri[np.isin(tri, region).any(axis=1)])
    original = footprint.triangles
    before = _smallest_angle(footprint.xy, original[np.isin(original, region[region < footprint.n_nodes]).any(axis=1)])
    report = {"points": len(nodes_wanted), "outside": kinds[:len(nodes_wanted)].count("outside"),
              "grading_points": int(len(points_xy) - len(nodes_wanted)),
              "kinds": {k: kinds.count(k) for k in ("moved", "triangle", "edge", "vertex") if k in kinds},
              "min_angle_deg_before": before, "min_angle_deg_after": after,
              "min_angle_deg_changed": float(min(angles, default=180.0)), "edges_flipped": flips,
              "nodes_relaxed": int(len(relaxed))}
    return Pinned(out, np.array(nodes[:len(nodes_wanted)], dtype=np.int64), report)


#: Two points closer than this fraction of the grid get rings of nodes around
#: them, so that the triangles between them are not slivers.
CLOSE_FRACTION = 0.3

#: Nodes per ring, and each ring's radius over the previous one's.
RING_NODES, RING_GROWTH = 6, 2.0


def grading_points(points_xy: np.ndarray, footprint: Footprint) -> np.ndarray:
    """(g, 2) float64: rings of extra nodes around points that lie close together.

    Two points ``d`` apart, much closer than the grid ``h`` (a landmark whose
    bone point is nearly below it), would make thin triangles between them
    and the grid's nodes, whose cells the quality repair leaves out: the
    landmark then lies on the mesh's border. Around each such pair, rings of
    :data:`RING_NODES` nodes at radii ``1.5 d``, ``3 d``, ... (below ``0.35 h``)
    about its midpoint grade the triangles from ``d`` to ``h``.
    """
    if len(points_xy) < 2:
        return np.zeros((0, 2))
    from scipy.spatial import cKDTree

    h = float(np.min(footprint.triangle_size_mm)) if len(footprint.triangle_size_mm) else 0.0
    pairs = cKDTree(points_xy).query_pairs(CLOSE_FRACTION * h, output_type="ndarray")
    rings = []
    for a, b in pairs:
        d = float(np.linalg.norm(points_xy[a] - points_xy[b]))
        if d <= 1e-9:
            continue
        centre = 0.5 * (points_xy[a] + points_xy[b])
        axis = np.arctan2(*(points_xy[b] - points_xy[a])[::-1])
        radius, k = 1.5 * d, 0
        while radius < 0.35 * h:
            angle = axis + 2 * np.pi / RING_NODES * (np.arange(RING_NODES) + 0.5 * (k % 2))
            rings.append(centre + radius * np.column_stack([np.cos(angle), np.sin(angle)]))
            radius *= RING_GROWTH
            k += 1
    return np.vstack(rings) if rings else np.zeros((0, 2))


#: Passes of edge flips around the pinned nodes.
FLIP_PASSES = 8


def improve_by_flips(xy: np.ndarray, triangles: np.ndarray, sizes: np.ndarray,
                     around: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Flip the diagonals of the quads around some nodes where that raises the smallest angle.

    Two triangles (a, b, c) and (b, a, d) sharing edge (a, b) become
    (a, d, c) and (d, b, c) when the quad is convex and the smaller of their
    smallest angles grows; the nodes stay, so the pinned points remain nodes.
    Both new triangles take the smaller cell size of the two.

    Parameters
    ----------
    xy : (p, 2) float64
    triangles : (t, 3) int64
        Counter-clockwise.
    sizes : (t,) float64
    around : (k,) int64
        Nodes whose triangles' edges are tried (and, as they change, their neighbours').

    Returns
    -------
    triangles : (t, 3) int64
    sizes : (t,) float64
    flips : int
    """
    from .edges import edge_incidence

    triangles, sizes = triangles.copy(), sizes.copy()
    flips = 0
    for _ in range(FLIP_PASSES):
        near = np.flatnonzero(np.isin(triangles, around).any(axis=1))
        if len(near) == 0:
            break
        # One ring more, so that the edges opposite the nodes are tried too.
        near = np.flatnonzero(np.isin(triangles, np.unique(triangles[near])).any(axis=1))
        # The edges of those triangles and the triangles on both sides of each.
        _, inverse, _ = edge_incidence(triangles[near], len(xy))
        flat = inverse.ravel()
        order = np.argsort(flat, kind="stable")
        same = np.flatnonzero(flat[order][1:] == flat[order][:-1])  # slots order[i], order[i + 1] share an edge
        t1 = near[order[same] // 3]
        t2 = near[order[same + 1] // 3]
        # Orient each pair: t1 = (a, b, c) counter-clockwise with the shared edge a -> b, t2 = (b, a, d).
        slot = order[same] % 3  # the edge (k, k + 1) of t1 that is shared
        a = triangles[t1, slot]
        b = triangles[t1, (slot + 1) % 3]
        c = triangles[t1, (slot + 2) % 3]
        d = triangles[t2].sum(axis=1) - a - b
        old_min = np.minimum(triangle_min_angles(xy[triangles[t1]]), triangle_min_angles(xy[triangles[t2]]))
        n1, n2 = np.column_stack([a, d, c]), np.column_stack([d, b, c])
        new_min = np.minimum(triangle_min_angles(xy[n1]), triangle_min_angles(xy[n2]))  # 0 where not convex
        better = np.flatnonzero(new_min > old_min + 1e-9)
        touched = np.zeros(len(triangles), dtype=bool)
        changed = False
        for i in better[np.argsort(old_min[better] - new_min[better], kind="stable")]:
            if touched[t1[i]] or touched[t2[i]]:
                continue
            triangles[t1[i]], triangles[t2[i]] = n1[i], n2[i]
            sizes[t1[i]] = sizes[t2[i]] = min(sizes[t1[i]], sizes[t2[i]])
            touched[[t1[i], t2[i]]] = True
            flips += 1
            changed = True
        if not changed:
            break
        around = np.unique(triangles[touched])
    return triangles, sizes, flips


#: Passes of moving the free neighbours of the pinned nodes.
RELAX_PASSES = 3

#: Only the free corners of triangles around pinned nodes with a smaller angle than this move (degrees).
RELAX_BELOW_DEG = 30.0


def relax_around(xy: np.ndarray, triangles: np.ndarray, around: np.ndarray,
                 fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move the free neighbours of some nodes to the centroid of their neighbours where that raises
    the smallest angle of their triangles (and keeps every one counter-clockwise); only the corners
    of triangles around those nodes with an angle below :data:`RELAX_BELOW_DEG` are tried.

    Parameters
    ----------
    xy : (p, 2) float64
    triangles : (t, 3) int64
        Counter-clockwise.
    around : (k,) int64
        The nodes whose neighbours are tried.
    fixed : (p,) bool
        Nodes that never move (the border, the pinned ones).

    Returns
    -------
    xy : (p, 2) float64
    moved : (m,) int64
        The nodes moved.
    """
    xy = xy.copy()
    flat = triangles.ravel()
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(len(xy) + 1))
    near = np.flatnonzero(np.isin(triangles, around).any(axis=1))
    near = near[triangle_min_angles(xy[triangles[near]]) < RELAX_BELOW_DEG]  # the well-shaped ones stay
    candidates = np.setdiff1d(np.unique(triangles[near]), np.flatnonzero(fixed))
    moved = set()
    for _ in range(RELAX_PASSES):
        changed = False
        for v in candidates.tolist():
            star = triangles[order[starts[v]:starts[v + 1]] // 3]
            ring = np.unique(star[star != v])
            old = triangle_min_angles(xy[star]).min()
            keep = xy[v].copy()
            xy[v] = xy[ring].mean(axis=0)
            if triangle_min_angles(xy[star]).min() > old + 1e-9:  # 0 for a clockwise triangle
                moved.add(v)
                changed = True
            else:
                xy[v] = keep
        if not changed:
            break
    return xy, np.array(sorted(moved), dtype=np.int64)
