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
3. **Connectivity** (:func:`sealed_air`): air cells joined through faces that
   are neither medium, nor a cap, nor on a seal edge; every component that
   reaches the domain's exterior or outer sides is outside air, every other
   is sealed. All sealed pieces are kept.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .components import connected_components
from .edges import edge_incidence, split_keys
from .footprint import Footprint, triangle_components
from .project import Lattice, cast_z_rays_each, close_shell_seams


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
    """

    keys: np.ndarray
    fractions: np.ndarray
    query: np.ndarray
    shell: object
    touches: np.ndarray
    closed: bool

    @functools.cached_property
    def _shell_above(self) -> _CrossingsAbove:
        return _CrossingsAbove(self.shell)

    def seal_keys(self) -> np.ndarray:
        """(k,) int64: sorted keys of the edges along which the shell touches the skin."""
        return self.keys[self.touches[self.query].any(axis=1)]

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
    unique_ij, sample_query = np.unique(sample_ij, axis=0, return_inverse=True)
    grid = np.full(fine.shape, -1, dtype=np.int64)
    grid[unique_ij[:, 0], unique_ij[:, 1]] = np.arange(len(unique_ij))
    head_hits, shell_hits = cast_z_rays_each([head, shell], fine, grid)
    if outward:
        shell_hits = close_shell_seams(shell_hits, outward)
    m = len(unique_ij)
    z_head = np.full(m, np.nan)
    has = head_hits.counts() > 0
    z_head[has] = head_hits.z[head_hits.starts()[1:][has] - 1]
    # A shell crossing touches the skin when it lies within gap_mm of the
    # skin's last crossing or inside the head (an odd number of head
    # crossings above it): the rim pressed into the skin.
    z_skin = z_head[shell_hits.query]
    near_skin = np.abs(shell_hits.z - z_skin) < gap_mm
    inside_head = (_CrossingsAbove(head_hits)(shell_hits.query, shell_hits.z) % 2 == 1) & (shell_hits.z < z_skin)
    touches = np.zeros(m, dtype=bool)
    touches[shell_hits.query[near_skin | inside_head]] = True
    return EdgeSamples(keys, fractions, sample_query.reshape(len(keys), -1), shell_hits, touches, bool(outward))


def sealed_air(topology, air: np.ndarray, outside_seeds: np.ndarray, cap_cells: np.ndarray,
               blocked_quads: np.ndarray | None = None) -> np.ndarray:
    """(k,) bool: the air cells not connected to the outside.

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

    Returns
    -------
    (k,) bool
        Air cells of components with no seed.
    """
    n = len(air)
    a_parts, b_parts = [], []
    own, nei = topology.tri_owner.astype(np.int64), topology.tri_neighbour.astype(np.int64)
    inner = nei >= 0
    low, high = np.minimum(own, nei)[inner], np.maximum(own, nei)[inner]
    capped = np.zeros(n, dtype=bool)
    capped[cap_cells] = True
    keep = air[low] & air[high] & ~(capped[low] & (high == low + 1))
    a_parts.append(low[keep])
    b_parts.append(high[keep])
    own, nei = topology.quad_owner.astype(np.int64), topology.quad_neighbour.astype(np.int64)
    inner = nei >= 0
    keep = inner & air[own] & air[np.maximum(nei, 0)]
    if blocked_quads is not None:
        keep &= ~blocked_quads
    a_parts.append(own[keep])
    b_parts.append(nei[keep])
    labels = connected_components(n, np.concatenate(a_parts), np.concatenate(b_parts))
    outside = np.zeros(n, dtype=bool)
    outside[labels[outside_seeds[air[outside_seeds]]]] = True
    return air & ~outside[labels]


__all__ = ["EdgeSamples", "opening_triangles", "sample_edges", "sealed_air"]
