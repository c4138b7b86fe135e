"""The sealed deadspace: openings of the respirator capped, air split by connectivity.

The air a respirator seals against the skin is a 3D region, not a rule per
column: a ray from the skin may cross the shell several times before the
deadspace ends (an inward-turned lip, a flared side), and the air under the
mask's outer flare, beyond the seal, is outside. Here, on the cells of a
layered stack:

1. **Openings** (:func:`opening_triangles`): base triangles inside the outline
   of the respirator's topmost wall where that wall is not medium (a valve
   port, an unmodelled filter) are closed by a *cap*: the level faces of the
   wall's inner interface over them. There the interface is virtual, the
   smooth (screened harmonic) continuation of the rim's heights, so the cap
   is a smooth membrane spanning the rim. Each connected opening is one
   patch, ``opening_0`` the largest.
2. **Walls between columns** (:func:`sample_edges`): a respirator seals
   against the skin along its rim, and where the rim is a steep wall it
   touches the skin between two columns, not at them; where an inward lip
   turns into the cup, the air above the lip ends between two columns too.
   Extra z-rays along every base edge near the respirator find the edges
   along which the shell comes within ``gap_mm`` of the skin (or into it),
   and the side faces that reach into the shell's material at some ray
   (anywhere but near their top and bottom); air does not pass sideways across either.
3. **Cells the shell passes through** (:meth:`EdgeSamples.straddling`): where
   a steep wall, seen nearly edge-on along z, runs between the corners of a
   base triangle, one cell holds air on both sides of it. At the edge rays
   of each cell, the shell's crossings above its bottom and top (a tenth
   inside) tell whether the shell reaches into it; such a cell passes air
   between two of its faces, or between a face and a probe (its centroid,
   points halfway to its corners), only where the straight segment between
   them does not cross the shell (:meth:`EdgeSamples.clear`, Open3D's ray
   casting), and takes the zone most of its probes have (the shell's
   material, medium, where they reach no air).
4. **Connectivity** (:func:`sealed_air`): air cells joined through faces that
   are neither medium, nor a cap, nor on a seal edge (and through those
   segments inside the cells of 3); every component that reaches the
   domain's exterior or outer sides is outside air, every other is sealed.
   All sealed pieces are kept.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .components import connected_components
from .edges import edge_incidence, split_keys
from .footprint import Footprint, triangle_components
from .open3d_core import open3d_core
from .project import Lattice, cast_z_rays_each, close_shell_seams
from .threads import pool_size


def opening_triangles(triangles: np.ndarray, top_medium: np.ndarray, border_nodes: np.ndarray,
                      areas: np.ndarray) -> np.ndarray:
    """Label the base triangles of each opening of the respirator's topmost wall.

    Parameters
    ----------
    triangles : (t, 3) int64
        Base triangles of Segment K.
    top_medium : (t,) bool
        The topmost wall is medium over the triangle (present at its three corners).
    border_nodes : (p,) bool
        Nodes on the border of Segment K.
    areas : (t,) float64
        Triangle areas (mm^2), to number the openings from the largest.

    Returns
    -------
    (t,) int64
        Opening of each triangle, 0 the largest; -1 where none (medium, or
        air connected to the border of Segment K: outside the respirator).
    """
    out = np.full(len(triangles), -1, dtype=np.int64)
    rows = np.flatnonzero(~top_medium)
    if len(rows) == 0 or not top_medium.any():
        return out
    labels = triangle_components(triangles[rows], len(border_nodes))
    n = int(labels.max()) + 1
    touches = np.zeros(n, dtype=bool)
    np.logical_or.at(touches, labels, border_nodes[triangles[rows]].any(axis=1))
    area = np.bincount(labels, weights=areas[rows], minlength=n)
    inside = np.flatnonzero(~touches)
    order = inside[np.argsort(-area[inside], kind="stable")]
    number = np.full(n, -1, dtype=np.int64)
    number[order] = np.arange(len(order))
    out[rows] = number[labels]
    return out


class _CrossingsAbove:
    """Counts the crossings of a :class:`~mesher.project.RayHits` above given heights.

    The hits' sort keys (ray, then height) are made once; each count is one
    ``searchsorted``.
    """

    def __init__(self, hits):
        self.starts = hits.starts()[1:]
        self.low = float(hits.z.min(initial=0.0)) - 1.0
        self.high = float(hits.z.max(initial=0.0)) + 1.0
        self.span = self.high - self.low + 1.0
        self.keys = hits.query * self.span + (hits.z - self.low)

    def __call__(self, query: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(k,) int64: crossings on ray ``query`` above height ``z`` (mm)."""
        # Heights beyond every hit count as just beyond them, so keys of one ray stay apart from the next.
        z = np.clip(z, self.low, self.high)
        return self.starts[query] - np.searchsorted(self.keys, query * self.span + (z - self.low), side="right")


#: The part of a side face's height, as shares from its bottom, where the shell's material is looked for:
#: all of it but a tenth at either end, where the face meets the interfaces above and below.
FACE_SPAN = (0.1, 0.9)

#: Where the probes of a straddling cell lie between its centroid and each corner (shares of the way).
PROBE_SHARES = (0.5,)

#: Direction of the parity rays of :meth:`EdgeSamples.inside`: +z, tilted off the axes.
PARITY_TILT = np.array([0.0123, 0.0071, 1.0])

#: Length left out at either end of a segment by :meth:`EdgeSamples.clear` (mm): float32 rounding.
SEGMENT_INSET_MM = 1e-3


@dataclass(frozen=True)
class EdgeSamples:
    """Extra z-rays along the base edges near the respirator (see the module docstring, 2).

    Attributes
    ----------
    keys : (e,) int64
        Sorted keys ``min_node * p + max_node`` of the sampled edges.
    fractions : (s,) float64
        Where along each edge (0 at its smaller node) the rays are.
    query : (e, s) int64
        Ray of each sample.
    shell : RayHits
        The shell's crossings of the rays (seams joined).
    touches : (r,) bool
        The ray finds the shell within ``gap_mm`` of the skin, or inside the head.
    closed : bool
        The shell has material sides (a closed shell): inside is an odd number of crossings above.
    shell_surface : ((n, 3) float64, (m, 3) int64), optional
        The shell's points (local frame, mm) and triangles, for :meth:`clear`.
    n_nodes : int
        Nodes of the footprint (the ``p`` of the keys).
    """

    keys: np.ndarray
    fractions: np.ndarray
    query: np.ndarray
    shell: object
    touches: np.ndarray
    closed: bool
    shell_surface: tuple | None = None
    n_nodes: int = 0

    @functools.cached_property
    def _shell_above(self) -> _CrossingsAbove:
        return _CrossingsAbove(self.shell)

    def seal_keys(self) -> np.ndarray:
        """(k,) int64: sorted keys of the edges along which the shell touches the skin."""
        return self.keys[self.touches[self.query].any(axis=1)]

    def straddling(self, corner_nodes: np.ndarray, corner_levels: np.ndarray) -> np.ndarray:
        """(a, n) bool: cells the shell passes through, seen at the rays along their base edges.

        At every sample ray of a triangle's sampled edges, the cell of layer
        ``k`` spans the heights between its bottom and top level
        (:data:`FACE_SPAN` of it). The shell passes through the cell when a
        crossing lies in that span at some ray, or when the number of
        crossings above its bottom, above its top or below its bottom is not
        the same at all of the triangle's rays: then the shell may cross a
        level face (or ends beneath; the segments of :meth:`clear` decide).

        Parameters
        ----------
        corner_nodes : (a, 3) int64
            Footprint nodes of each base triangle's corners.
        corner_levels : (a, 3, n + 1) float64
            Node levels (mm) of the columns at the corners.
        """
        a, n = len(corner_nodes), corner_levels.shape[2] - 1
        out = np.zeros((a, n), dtype=bool)
        if len(self.keys) == 0 or a == 0:
            return out
        p = self.n_nodes
        # The sampled edge (row of self.keys) of each triangle's edge j, -1 where not sampled.
        edge = np.full((a, 3), -1, dtype=np.int64)
        for j in range(3):
            u, v = corner_nodes[:, j], corner_nodes[:, (j + 1) % 3]
            keys = np.minimum(u, v) * p + np.maximum(u, v)
            at = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
            edge[:, j] = np.where(self.keys[at] == keys, at, -1)
        # An edge of two triangles has the same rays and levels in both: its counts are found once.
        tri, j = np.nonzero(edge >= 0)
        edges, first = np.unique(edge[tri, j], return_index=True)
        tri, j = tri[first], j[first]
        ends = np.stack([corner_levels[tri, j], corner_levels[tri, (j + 1) % 3]], axis=1)  # (e, 2, n + 1)
        swap = corner_nodes[tri, j] > corner_nodes[tri, (j + 1) % 3]
        small, large = np.where(swap[:, None], ends[:, 1], ends[:, 0]), np.where(swap[:, None], ends[:, 0], ends[:, 1])
        per_ray = [self._counts_in_cells(self.query[edges, k], (1 - t) * small + t * large)
                   for k, t in enumerate(self.fractions)]
        reference = np.full((a, 3, n), -1, dtype=np.int64)
        for j in range(3):
            rows = np.flatnonzero(edge[:, j] >= 0)
            at = np.searchsorted(edges, edge[rows, j])
            for counts, crossing in per_ray:
                counts, crossing = counts[at], crossing[at]
                seen = reference[rows]
                seen = np.where(seen < 0, counts, seen)
                reference[rows] = seen
                out[rows] |= crossing | (counts != seen).any(axis=1)
        return out

    def _counts_in_cells(self, query: np.ndarray, level: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The shell's crossings of rays ``query`` (e,) about cells between ``level`` (e, n + 1) (mm).

        Returns
        -------
        counts : (e, 3, n) int64
            Crossings above each cell's bottom, above its top and below its
            bottom (the bottom and top of :data:`FACE_SPAN`).
        crossing : (e, n) bool
            A crossing lies between them.
        """
        first, last = FACE_SPAN
        bottom, top = level[:, :-1], level[:, 1:]
        below_all = np.full(len(query), self._shell_above.low - 1.0)
        total = self._shell_above(query, below_all)[:, None]
        rays = np.broadcast_to(query[:, None], bottom.shape).ravel()
        low = self._shell_above(rays, (bottom + first * (top - bottom)).ravel()).reshape(bottom.shape)
        high = self._shell_above(rays, (bottom + last * (top - bottom)).ravel()).reshape(bottom.shape)
        return np.stack([low, high, total - low], axis=1), low != high

    @functools.cached_property
    def _scene(self):
        o3d = open3d_core()
        points, triangles = self.shell_surface
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(np.asarray(points, dtype=np.float32)),
                            o3d.core.Tensor(np.asarray(triangles, dtype=np.uint32)))
        return scene

    def clear(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """(k,) bool: the segments from ``start`` to ``end`` (mm, local frame) do not cross the shell.

        The first and last :data:`SEGMENT_INSET_MM` of each segment are left
        out (its ends may lie on the shell's surface, to float32 rounding).
        """
        if len(start) == 0:
            return np.zeros(0, dtype=bool)
        o3d = open3d_core()
        direction = end - start
        length = np.linalg.norm(direction, axis=1)
        unit = direction / np.maximum(length, 1e-300)[:, None]
        rays = np.hstack([start + SEGMENT_INSET_MM * unit, unit]).astype(np.float32)
        hit = self._scene.cast_rays(o3d.core.Tensor(rays), nthreads=pool_size(2))["t_hit"].numpy()
        return ~(hit < length - 2 * SEGMENT_INSET_MM)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(k,) bool: points (mm, local frame) inside a closed shell's material (odd crossings above).

        The rays leave almost along +z, tilted by :data:`PARITY_TILT` so
        that none runs along the shell's edges. An open surface has no
        material: all False.
        """
        if not self.closed or len(points) == 0:
            return np.zeros(len(points), dtype=bool)
        o3d = open3d_core()
        rays = np.hstack([points, np.broadcast_to(PARITY_TILT, points.shape)]).astype(np.float32)
        count = self._scene.count_intersections(o3d.core.Tensor(rays), nthreads=pool_size(2)).numpy()
        return count % 2 == 1

    def crossed(self, keys: np.ndarray, z_low: np.ndarray, z_high: np.ndarray) -> np.ndarray:
        """(f,) bool: side faces the shell's material reaches into at some sample ray.

        At each ray along the face's edge, the face spans an interval of
        heights (:data:`FACE_SPAN` of it); the material reaches into it when
        a shell crossing lies in the interval or the interval starts inside
        the material (an odd number of crossings above).

        Parameters
        ----------
        keys : (f,) int64
            Edge key of each side face.
        z_low, z_high : (f, 2) float64
            Bottom and top of the face at the edge's smaller and larger node (mm).
        """
        out = np.zeros(len(keys), dtype=bool)
        if not self.closed or len(self.keys) == 0:
            return out
        at = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
        sampled = self.keys[at] == keys
        rows = np.flatnonzero(sampled)
        first, last = FACE_SPAN
        for k, t in enumerate(self.fractions):
            bottom = (1 - t) * z_low[rows, 0] + t * z_low[rows, 1]
            top = (1 - t) * z_high[rows, 0] + t * z_high[rows, 1]
            query = self.query[at[rows], k]
            above_low = self._shell_above(query, bottom + first * (top - bottom))
            above_high = self._shell_above(query, bottom + last * (top - bottom))
            out[rows[(above_low != above_high) | (above_low % 2 == 1)]] = True
        return out


def sample_edges(footprint: Footprint, near: np.ndarray, head, shell, outward: int, gap_mm: float,
                 subdivisions: int = 4) -> EdgeSamples:
    """Cast z-rays along the base edges near the respirator onto the head and the shell.

    Parameters
    ----------
    footprint : Footprint
    near : (p,) bool
        Nodes under or beside the respirator; only edges with an end there are sampled.
    head, shell : ((n, 3) float64, (m, 3) int64)
        Points (local frame, mm) and triangles of the head and of the respirator.
    outward : int
        +1 if a closed shell's normals point out of its material, -1 if in
        (0: an open surface, no material sides).
    gap_mm : float
        A shell crossing closer than this to the skin touches it.
    subdivisions : int
        Rays at ``1 / subdivisions`` steps along each edge, ends excluded.
    """
    n = footprint.n_nodes
    keys, _, _ = edge_incidence(footprint.triangles, n)
    keys = keys[near[split_keys(keys, n)].any(axis=1)]
    ends = split_keys(keys, n)
    fractions = np.arange(1, subdivisions) / subdivisions
    lattice = footprint.lattice
    ij_a, ij_b = footprint.node_ij[ends[:, 0]], footprint.node_ij[ends[:, 1]]
    steps = np.arange(1, subdivisions)
    sample_ij = (subdivisions * ij_a[:, None, :] + steps[None, :, None] * (ij_b - ij_a)[:, None, :]).reshape(-1, 2)
    fine = Lattice(lattice.origin, lattice.spacing_mm / subdivisions,
                   (subdivisions * (lattice.shape[0] - 1) + 1, subdivisions * (lattice.shape[1] - 1) + 1))
    # Rows (i, j) as keys i * ny + j: the same order as unique rows, without a sort of rows.
    unique_keys, sample_query = np.unique(sample_ij[:, 0] * fine.shape[1] + sample_ij[:, 1], return_inverse=True)
    unique_ij = np.column_stack(np.divmod(unique_keys, fine.shape[1]))
    grid = np.full(fine.shape, -1, dtype=np.int64)
    grid[unique_ij[:, 0], unique_ij[:, 1]] = np.arange(len(unique_ij))
    head_hits, shell_hits = cast_z_rays_each([head, shell], fine, grid)
    if outward:
        shell_hits = close_shell_seams(shell_hits, outward)
    m = len(unique_ij)
    z_head = np.full(m, np.nan)
    has = head_hits.counts() > 0
    z_head[has] = head_hits.z[head_hits.starts()[1:][has] - 1]
    # The shell touches the skin at a ray when one of its crossings lies
    # within gap_mm of the skin's last crossing, or when the rim is pressed
    # into the skin: for a closed shell, the skin lies in its material (an
    # odd number of shell crossings above it; a part buried deep in the head,
    # such as the lower edge of an inward lip, does not touch); for an open
    # one, a crossing lies inside the head (an odd number of head crossings above it).
    z_skin = z_head[shell_hits.query]
    near_skin = np.abs(shell_hits.z - z_skin) < gap_mm
    touches = np.zeros(m, dtype=bool)
    touches[shell_hits.query[near_skin]] = True
    if outward:
        rays = np.flatnonzero(has)
        touches[rays[_CrossingsAbove(shell_hits)(rays, z_head[rays]) % 2 == 1]] = True
    else:
        inside_head = (_CrossingsAbove(head_hits)(shell_hits.query, shell_hits.z) % 2 == 1) & (shell_hits.z < z_skin)
        touches[shell_hits.query[inside_head]] = True
    return EdgeSamples(keys, fractions, sample_query.reshape(len(keys), -1), shell_hits, touches, bool(outward),
                       shell_surface=shell, n_nodes=n)


def sealed_air(topology, air: np.ndarray, outside_seeds: np.ndarray, cap_cells: np.ndarray,
               blocked_quads: np.ndarray | None = None, straddling: np.ndarray | None = None,
               points: np.ndarray | None = None, shell=None) -> tuple[np.ndarray, np.ndarray]:
    """The air cells not connected to the outside, and those in the shell's material.

    Parameters
    ----------
    topology : FaceTopology
        Of the layered stack, whose cell ``c + 1`` lies on top of cell ``c``
        in the same column (cells numbered by column, then layer).
    air : (k,) bool
        Cells of air (not medium).
    outside_seeds : (s,) int64
        Air cells on the domain's exterior or outer sides.
    cap_cells : (m,) int64
        Cells whose top face is a cap: no air passes from them to the cell above.
    blocked_quads : (q,) bool, optional
        Side faces no air passes (on seal edges).
    straddling : (k,) bool, optional
        Cells the shell passes through (:meth:`EdgeSamples.straddling`): in
        them air passes only along segments ``clear`` finds free.
    points : (p, 3) float64, optional
        The mesh's nodes (local frame, mm), for the centroids of the
        straddling cells and their faces.
    shell : EdgeSamples, optional
        Its :meth:`~EdgeSamples.clear` tells which segments are free and
        :meth:`~EdgeSamples.inside` which probes lie in the material.

    Returns
    -------
    sealed : (k,) bool
        Air cells of components with no seed. A straddling cell has seven
        probes (its centroid and the points halfway to its corners), each
        sealed, outside, or in the shell's material (reaching no whole air
        cell); it takes the most common (ties: its centroid's).
    enclosed : (k,) bool
        Straddling cells whose probes lie mostly in the shell's material.
    """
    n = len(air)
    n_nodes, a, b, split, probes, in_material = air_graph(topology, air, cap_cells, blocked_quads, straddling,
                                                          points, shell)
    labels = connected_components(n_nodes, a, b, numbered=False)  # each node's smallest node: enough to index by
    outside = np.zeros(n_nodes, dtype=bool)
    outside[labels[outside_seeds[air[outside_seeds]]]] = True
    # A component is air only if a whole cell is in it: a probe that reaches
    # no whole air cell lies in the shell's material.
    body = np.zeros(n_nodes, dtype=bool)
    body[labels[np.flatnonzero(air & ~split)]] = True
    cell_labels = labels[:n]
    sealed = air & ~outside[cell_labels] & body[cell_labels]
    enclosed = np.zeros(n, dtype=bool)
    if len(probes):
        # A straddling cell takes the most common kind of its probes (ties: its centroid's).
        probe_labels = labels[probes]
        kind = np.where(outside[probe_labels], 1, np.where(body[probe_labels], 0, 2))  # 0 sealed, 1 outside, 2 material
        kind[in_material] = 2
        votes = np.stack([(kind == k).sum(axis=1) for k in range(3)], axis=1) * 2
        votes[np.arange(len(kind)), kind[:, 0]] += 1
        winner = votes.argmax(axis=1)
        sealed[probes[:, 0]] = winner == 0
        enclosed[probes[:, 0]] = winner == 2
    return sealed, enclosed


def air_graph(topology, air: np.ndarray, cap_cells: np.ndarray, blocked_quads: np.ndarray | None = None,
              straddling: np.ndarray | None = None, points: np.ndarray | None = None,
              shell=None) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The graph :func:`sealed_air` labels: air cells, and the faces of straddling cells.

    Parameters are those of :func:`sealed_air`.

    Returns
    -------
    n_nodes : int
        Nodes: the ``k`` cells, then one node per open face of a straddling cell.
    a, b : (e,) int64
        Edges.
    split : (k,) bool
        The straddling air cells.
    probes : (s, 7) int64
        Nodes of the probes of each straddling cell (its own node first).
    in_material : (s, 7) bool
        The probes that lie in the shell's material (joined to nothing).
    """
    n = len(air)
    capped = np.zeros(n, dtype=bool)
    capped[cap_cells] = True
    tri_own, tri_nei = topology.tri_owner.astype(np.int64), topology.tri_neighbour.astype(np.int64)
    tri_open = tri_nei >= 0
    low, high = np.minimum(tri_own, tri_nei), np.maximum(tri_own, tri_nei)
    tri_open &= air[low] & air[np.maximum(high, 0)] & ~(capped[low] & (high == low + 1))
    quad_own, quad_nei = topology.quad_owner.astype(np.int64), topology.quad_neighbour.astype(np.int64)
    quad_open = (quad_nei >= 0) & air[quad_own] & air[np.maximum(quad_nei, 0)]
    if blocked_quads is not None:
        quad_open &= ~blocked_quads
    owner = np.concatenate([tri_own, quad_own])
    neighbour = np.concatenate([tri_nei, quad_nei])
    face_open = np.concatenate([tri_open, quad_open])
    split = np.zeros(n, dtype=bool) if straddling is None else straddling & air
    through = split[owner] | split[np.maximum(neighbour, 0)]
    direct = face_open & ~through
    a_parts, b_parts = [owner[direct]], [neighbour[direct]]
    n_nodes = n
    probes = np.zeros((0, 1 + len(PROBE_SHARES) * 6), dtype=np.int64)
    in_material = np.zeros(probes.shape, dtype=bool)
    if split.any():
        # Faces of straddling cells are nodes of their own (numbered from n):
        # a whole cell beside one joins it. Inside a straddling cell, free
        # segments join its faces to each other and to its probes: its
        # centroid (the cell's node) and points between it and its corners.
        ported = np.flatnonzero(face_open & through)
        face_node = n + np.arange(len(ported))
        centre = _face_centres(topology, points, ported)
        side_cells, side_nodes, side_centres = [], [], []
        for side in (owner[ported], neighbour[ported]):
            whole = ~split[side]
            a_parts.append(side[whole])
            b_parts.append(face_node[whole])
            side_cells.append(side[~whole])
            side_nodes.append(face_node[~whole])
            side_centres.append(centre[~whole])
        cells = np.concatenate(side_cells)
        nodes = np.concatenate(side_nodes)
        centres = np.concatenate(side_centres)
        order = np.argsort(cells, kind="stable")
        cells, nodes, centres = cells[order], nodes[order], centres[order]
        straddlers = np.flatnonzero(split)
        corners = _cell_corners(topology, points, straddlers)  # (s, 6, 3)
        centroid = corners.mean(axis=1)
        probe_at = np.concatenate([centroid[:, None]] + [(1 - t) * centroid[:, None] + t * corners
                                                         for t in PROBE_SHARES], axis=1)  # (s, m, 3)
        n_probes = probe_at.shape[1]
        in_material = shell.inside(probe_at.reshape(-1, 3)).reshape(len(straddlers), n_probes)
        first_point = n + len(ported)
        probes = np.column_stack([straddlers, first_point + np.arange(len(straddlers) * (n_probes - 1)).reshape(
            len(straddlers), n_probes - 1)])
        n_nodes = first_point + len(straddlers) * (n_probes - 1)
        segments = _cell_segments(cells, nodes, centres, np.searchsorted(straddlers, cells), probe_at, probes,
                                  in_material)
        a_new, b_new = _joining_segments(n_nodes, *segments, shell)
        a_parts.append(a_new)
        b_parts.append(b_new)
    return n_nodes, np.concatenate(a_parts), np.concatenate(b_parts), split, probes, in_material


#: The rounds of :func:`_joining_segments`: probe 0 (the centroid) to each face of its cell, every other
#: probe to the first face of its cell, then the rest (probes to the other faces, pairs of faces).
CENTROID_ROUND, FIRST_FACE_ROUND, LAST_ROUND = 0, 1, 2


def _cell_segments(cells: np.ndarray, nodes: np.ndarray, centres: np.ndarray, owner_row: np.ndarray,
                   probe_at: np.ndarray, probes: np.ndarray, in_material: np.ndarray) -> tuple:
    """The segments inside the straddling cells that may join two graph nodes (see :func:`air_graph`).

    Parameters
    ----------
    cells, nodes : (f,) int64
        The straddling cell of each of its open faces, sorted, and the face's node.
    centres : (f, 3) float64
        The faces' centroids (mm).
    owner_row : (f,) int64
        Row of the face's cell in ``probe_at``.
    probe_at : (s, m, 3) float64
        The probes of each straddling cell (mm).
    probes, in_material : (s, m) int64, bool
        Their nodes, and those in the shell's material (no segment starts there).

    Returns
    -------
    a, b : (g,) int64
        The nodes each segment would join.
    spots : (s * m + f, 3) float64
        The probes, then the face centroids (mm).
    start, end : (g,) int64
        Rows of ``spots`` where each segment starts and ends (its points
        are looked up only for the segments cast).
    rounds : (g,) int64
        :data:`CENTROID_ROUND`, :data:`FIRST_FACE_ROUND` or :data:`LAST_ROUND`.
    """
    n_cells, n_probes = probe_at.shape[:2]
    spots = np.concatenate([probe_at.reshape(-1, 3), centres])
    centre_at = n_cells * n_probes + np.arange(len(cells))
    first_face = np.ones(len(cells), dtype=bool)
    first_face[1:] = cells[1:] != cells[:-1]
    a, b, start, end, rounds = [], [], [], [], []
    for k in range(n_probes):
        rows = np.flatnonzero(~in_material[owner_row, k])
        a.append(probes[owner_row[rows], k]), b.append(nodes[rows])
        start.append(owner_row[rows] * n_probes + k), end.append(centre_at[rows])
        rounds.append(np.full(len(rows), CENTROID_ROUND) if k == 0
                      else np.where(first_face[rows], FIRST_FACE_ROUND, LAST_ROUND))
    # Pairs of faces of one cell: rows i < j with the same cell (at most five faces a cell).
    for gap in range(1, 5):
        i = np.arange(len(cells) - gap)
        i = i[cells[i] == cells[i + gap]]
        a.append(nodes[i]), b.append(nodes[i + gap])
        start.append(centre_at[i]), end.append(centre_at[i + gap])
        rounds.append(np.full(len(i), LAST_ROUND))
    a, b, start, end, rounds = (np.concatenate(parts) for parts in (a, b, start, end, rounds))
    return a, b, spots, start, end, rounds


def _joining_segments(n_nodes: int, a: np.ndarray, b: np.ndarray, spots: np.ndarray, start: np.ndarray,
                      end: np.ndarray, rounds: np.ndarray, shell) -> tuple[np.ndarray, np.ndarray]:
    """The free segments (:meth:`EdgeSamples.clear`) of :func:`_cell_segments`, as graph edges.

    A segment whose two nodes the free segments of the rounds before it
    already join adds nothing to the components: it is not cast. The
    components of :func:`sealed_air` are those of all free segments.

    Returns
    -------
    a, b : (j,) int64
        The nodes the free segments cast join.
    """
    joined_a, joined_b = [], []
    for step in (CENTROID_ROUND, FIRST_FACE_ROUND, LAST_ROUND):
        rows = np.flatnonzero(rounds == step)
        if step != CENTROID_ROUND and joined_a:
            labels = connected_components(n_nodes, np.concatenate(joined_a), np.concatenate(joined_b), numbered=False)
            rows = rows[labels[a[rows]] != labels[b[rows]]]
        free = rows[shell.clear(spots[start[rows]], spots[end[rows]])]
        joined_a.append(a[free])
        joined_b.append(b[free])
    return np.concatenate(joined_a), np.concatenate(joined_b)


def _face_centres(topology, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(f, 3) float64: centroids of faces numbered triangles first, then quads."""
    n_tri = len(topology.tri_nodes)
    out = np.empty((len(faces), 3))
    is_tri = faces < n_tri
    out[is_tri] = points[topology.tri_nodes[faces[is_tri]].astype(np.int64)].mean(axis=1)
    out[~is_tri] = points[topology.quad_nodes[faces[~is_tri] - n_tri].astype(np.int64)].mean(axis=1)
    return out


def _cell_corners(topology, points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(c, 6, 3) float64: the corners of some wedges, from their two triangle faces (sorted cells)."""
    faces = np.arange(len(topology.tri_nodes))
    sides = np.concatenate([topology.tri_owner, topology.tri_neighbour]).astype(np.int64)
    rows = np.flatnonzero(np.isin(sides, cells))
    rows = rows[np.argsort(sides[rows], kind="stable")]
    tri = topology.tri_nodes[np.tile(faces, 2)[rows]].astype(np.int64).reshape(len(cells), 6)
    return points[tri]


__all__ = ["EdgeSamples", "air_graph", "opening_triangles", "sample_edges", "sealed_air"]
