"""Segment K: the base triangulation in the xy plane (paper sections 2.2, 2.4).

The paper discretises Segment K into rectangles and splits each pseudo
hexahedron into two wedges; here the rectangles are split into two triangles
first, which is the same thing seen from above. Local refinement is a 2:1
balanced quadtree: square cells of size ``grid_mm / 2**level``, and a cell
with a finer neighbour is split into a fan around its centre so that every
edge is shared by exactly two triangles (no hanging nodes).
"""

from __future__ import annotations

import dataclasses
import functools

import math
from dataclasses import dataclass

import numpy as np

from .components import connected_components
from .edges import edge_incidence
from .errors import ParameterError
from .indexing import unique_bounded
from .project import Lattice, cast_z_rays


@dataclass(frozen=True)
class Footprint:
    """A conforming triangulation of Segment K on a lattice.

    Attributes
    ----------
    lattice : Lattice
        The finest lattice; every node of the triangulation is one of its nodes.
    node_ij : (p, 2) int64
        Lattice indices of the nodes (the columns of the volume mesh).
    triangles : (t, 3) int64
        Node indices, counter-clockwise seen from +z.
    triangle_size_mm : (t,) float64
        Size of the quadtree cell each triangle came from (mm).
    pinned : (k,) int64
        Nodes placed off the lattice (:mod:`mesher.footprint_pins`): a lattice
        node moved, or a node added (its ``node_ij`` is (-1, -1)).
    pinned_xy : (k, 2) float64
        Their positions (mm).
    """

    lattice: Lattice
    node_ij: np.ndarray
    triangles: np.ndarray
    triangle_size_mm: np.ndarray
    pinned: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    pinned_xy: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))

    @functools.cached_property
    def xy(self) -> np.ndarray:
        """(p, 2) float64 node positions (mm), computed once (read-only)."""
        xy = self.lattice.xy(self.node_ij[:, 0], self.node_ij[:, 1])
        xy[self.pinned] = self.pinned_xy
        xy.setflags(write=False)
        return xy

    def pinned_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """The rays the lattice does not cast: ``(pinned_xy (k, 2), pinned (k,))``, for
        :func:`mesher.project.cast_z_rays_each`'s ``at``."""
        return self.pinned_xy, self.pinned

    @property
    def n_nodes(self) -> int:
        return len(self.node_ij)

    def query_grid(self, mask: np.ndarray | None = None) -> np.ndarray:
        """(nx, ny) int64: node index of each lattice node, -1 elsewhere.

        Parameters
        ----------
        mask : (p,) bool, optional
            Only nodes where the mask is true get their index.
        """
        grid = np.full(self.lattice.shape, -1, dtype=np.int64)
        on_lattice = np.ones(self.n_nodes, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).copy()
        on_lattice[self.pinned] = False  # their rays are cast where they are (pinned_rays)
        nodes = np.flatnonzero(on_lattice)
        grid[self.node_ij[nodes, 0], self.node_ij[nodes, 1]] = nodes
        return grid

    def on_border(self) -> np.ndarray:
        """(p,) bool: nodes on the border of Segment K (never a pinned node)."""
        ij = self.node_ij
        nx, ny = self.lattice.shape
        border = (ij[:, 0] == 0) | (ij[:, 1] == 0) | (ij[:, 0] == nx - 1) | (ij[:, 1] == ny - 1)
        border[self.pinned] = False
        return border

    def triangle_areas(self) -> np.ndarray:
        """(t,) float64 triangle areas (mm^2), computed once (read-only)."""
        return self._triangle_areas

    @functools.cached_property
    def _triangle_areas(self) -> np.ndarray:
        x, y = np.ascontiguousarray(self.xy[:, 0]), np.ascontiguousarray(self.xy[:, 1])
        a, b, c = (self.triangles[:, k] for k in range(3))
        areas = 0.5 * ((x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a]))
        areas.setflags(write=False)
        return areas


def refinement_levels(grid_mm: float, refine_mm: float | None) -> int:
    """Number of quadtree levels between the base grid and the refined size."""
    if not (np.isfinite(grid_mm) and grid_mm > 0):
        raise ParameterError(f"grid size {grid_mm} mm; expected a positive number")
    if refine_mm is None or math.isclose(refine_mm, grid_mm):
        return 0
    if not (np.isfinite(refine_mm) and 0 < refine_mm < grid_mm):
        raise ParameterError(
            f"refined size {refine_mm} mm; expected a positive size smaller than the grid ({grid_mm} mm)"
        )
    ratio = grid_mm / refine_mm
    levels = round(math.log2(ratio))
    if levels < 1 or not math.isclose(2.0 ** levels, ratio, rel_tol=1e-6):
        raise ParameterError(
            f"grid {grid_mm} mm / refined {refine_mm} mm = {ratio:.4g}; expected a power of two "
            f"(2, 4, 8 ...) so that the refined cells nest in the grid, e.g. --refine {grid_mm / 2:g}"
        )
    if levels > 6:
        raise ParameterError(f"grid / refined size = {ratio:g}; at most 64 is supported")
    return levels


def coarse_lattice(bounds_xy: np.ndarray, grid_mm: float) -> Lattice:
    """The lattice of base-grid corners covering ``bounds_xy`` ((2, 2): min, max).

    The grid is centred on the bounds so that it is symmetric about them.
    """
    lo, hi = np.asarray(bounds_xy, dtype=np.float64)
    n_cells = np.maximum(np.ceil((hi - lo) / grid_mm - 1e-9).astype(np.int64), 1)
    origin = 0.5 * (lo + hi) - 0.5 * n_cells * grid_mm
    return Lattice(origin, float(grid_mm), (int(n_cells[0]) + 1, int(n_cells[1]) + 1))


def _block_min(field: np.ndarray, block: int) -> np.ndarray:
    nx, ny = field.shape
    return field.reshape(nx // block, block, ny // block, block).min(axis=(1, 3))


def _leaf_levels(level_map: np.ndarray, levels: int) -> np.ndarray:
    """Level of the quadtree leaf covering each fine cell (see module docstring)."""
    leaf = np.zeros_like(level_map)
    for level in range(1, levels + 1):
        block = 2 ** level
        ok = _block_min(level_map, block) >= level
        leaf = np.where(np.repeat(np.repeat(ok, block, 0), block, 1), level, leaf)
    return leaf


def _balanced_leaf_levels(coarse_refine: np.ndarray, levels: int) -> np.ndarray:
    block = 2 ** levels
    level_map = np.where(coarse_refine, 0, levels).astype(np.int16)
    level_map = np.repeat(np.repeat(level_map, block, 0), block, 1)
    leaf = _leaf_levels(level_map, levels)
    for _ in range(4 * levels + 4):
        padded = np.pad(leaf, 1, mode="edge")
        around = np.minimum.reduce([
            padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:],
            padded[:-2, :-2], padded[2:, 2:], padded[:-2, 2:], padded[2:, :-2],
        ])
        new_map = np.minimum(level_map, around + 1)
        if np.array_equal(new_map, level_map):
            break
        level_map = new_map
        leaf = _leaf_levels(level_map, levels)
    return leaf


def build_footprint(lattice_coarse: Lattice, refine_levels: int = 0, coarse_refine: np.ndarray | None = None) -> Footprint:
    """Triangulate Segment K, refined where ``coarse_refine`` is true.

    Parameters
    ----------
    lattice_coarse : Lattice
        Corners of the base grid (see :func:`coarse_lattice`).
    refine_levels : int
        Quadtree levels: refined cells are ``grid / 2**refine_levels``.
    coarse_refine : (ncx, ncy) bool, optional
        Base cells to refine (all false when omitted).

    Returns
    -------
    Footprint
    """
    ncx, ncy = lattice_coarse.shape[0] - 1, lattice_coarse.shape[1] - 1
    block = 2 ** refine_levels
    fine = Lattice(lattice_coarse.origin, lattice_coarse.spacing_mm / block, (ncx * block + 1, ncy * block + 1))
    if refine_levels == 0:
        leaf = np.zeros((ncx, ncy), dtype=np.int16)
    else:
        if coarse_refine is None:
            coarse_refine = np.zeros((ncx, ncy), dtype=bool)
        leaf = _balanced_leaf_levels(np.asarray(coarse_refine, dtype=bool), refine_levels)
    tri_parts, size_parts = [], []
    for level in range(refine_levels + 1):
        for tri in _leaf_triangles(leaf, level):
            tri_parts.append(tri)
            size_parts.append(np.full(len(tri), 2 ** level))
    tri_ij = np.concatenate(tri_parts).astype(np.int64)  # (t, 3, 2)
    sizes = np.concatenate(size_parts) * fine.spacing_mm
    return _numbered_footprint(fine, tri_ij, sizes)


def _leaf_triangles(leaf: np.ndarray, level: int) -> list[np.ndarray]:
    """The triangles of the quadtree leaves of one level, in fine-lattice indices.

    Parameters
    ----------
    leaf : (nfx, nfy) int16
        Level of the leaf covering each fine cell (see :func:`_balanced_leaf_levels`).
    level : int
        Leaves of size ``2**level`` fine cells.

    Returns
    -------
    list of (t, 3, 2) int64
        Plain leaves as two triangles along the diagonal (paper Fig. 5); a
        leaf with a finer neighbour as a fan around its centre through the
        midpoints of the sides it shares with finer leaves.
    """
    s = 2 ** level
    ii, jj = np.nonzero(leaf == level)
    at_origin = (ii % s == 0) & (jj % s == 0)
    i0, j0 = ii[at_origin].astype(np.int64), jj[at_origin].astype(np.int64)
    if len(i0) == 0:
        return []
    corners = [(i0, j0), (i0 + s, j0), (i0 + s, j0 + s), (i0, j0 + s)]
    hanging = np.zeros((len(i0), 4), dtype=bool) if level == 0 else _finer_sides(leaf, level, i0, j0)
    half = s // 2
    mids = [(i0 + half, j0), (i0 + s, j0 + half), (i0 + half, j0 + s), (i0, j0 + half)]
    plain = ~hanging.any(axis=1)
    parts = [np.stack([np.column_stack(corners[k]) for k in (a, b, c)], axis=1)[plain]
             for a, b, c in ((0, 1, 2), (0, 2, 3))]
    if level > 0 and (~plain).any():
        sel = ~plain
        centre = np.column_stack([i0 + half, j0 + half])[sel]
        ring = np.stack([np.column_stack(corners[0]), np.column_stack(mids[0]),
                         np.column_stack(corners[1]), np.column_stack(mids[1]),
                         np.column_stack(corners[2]), np.column_stack(mids[2]),
                         np.column_stack(corners[3]), np.column_stack(mids[3])], axis=1)[sel]
        parts += _fan(centre, ring, hanging[sel])
    return parts


def _finer_sides(leaf: np.ndarray, level: int, i0: np.ndarray, j0: np.ndarray) -> np.ndarray:
    """(c, 4) bool: which sides (bottom, right, top, left) of leaves at ``(i0, j0)`` border a finer leaf."""
    nfx, nfy = leaf.shape
    s = 2 ** level

    def finer(ci, cj):
        inside = (ci >= 0) & (ci < nfx) & (cj >= 0) & (cj < nfy)
        out = np.zeros(len(ci), dtype=bool)
        out[inside] = leaf[ci[inside], cj[inside]] < level
        return out

    return np.column_stack([
        finer(i0, j0 - 1),  # bottom neighbour
        finer(i0 + s, j0),  # right neighbour
        finer(i0, j0 + s),  # top neighbour
        finer(i0 - 1, j0),  # left neighbour
    ])


def _fan(centre: np.ndarray, ring: np.ndarray, hanging: np.ndarray) -> list[np.ndarray]:
    """Fans around leaf centres: one triangle per pair of consecutive present ring points.

    Parameters
    ----------
    centre : (c, 2) int64
    ring : (c, 8, 2) int64
        Corners and side midpoints counter-clockwise from the first corner.
    hanging : (c, 4) bool
        Sides whose midpoint is a node (a finer neighbour is there).

    Returns
    -------
    list of (t, 3, 2) int64
        Eight arrays, the triangles starting at ring point 0, 1, ... 7.
    """
    present = np.ones((len(ring), 8), dtype=bool)
    present[:, 1::2] = hanging
    parts = []
    for k in range(8):
        nxt = np.full(len(ring), -1)
        for step in range(7, 0, -1):
            cand = (k + step) % 8
            nxt = np.where(present[:, cand], cand, nxt)
        rows = np.flatnonzero(present[:, k])
        parts.append(np.stack([centre[rows], ring[rows, k], ring[rows, nxt[rows]]], axis=1))
    return parts


def _numbered_footprint(fine: Lattice, tri_ij: np.ndarray, sizes: np.ndarray) -> Footprint:
    """Number the lattice nodes the triangles use; triangles (t, 3, 2) of lattice indices become node indices."""
    keys = tri_ij[:, :, 0] * fine.shape[1] + tri_ij[:, :, 1]
    unique_keys, inverse = unique_bounded(keys, fine.n_nodes)
    node_ij = np.column_stack([unique_keys // fine.shape[1], unique_keys % fine.shape[1]])
    triangles = inverse.astype(np.int64)
    return Footprint(fine, node_ij.astype(np.int64), triangles, sizes.astype(np.float64))


def boundary_edges(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges used by one triangle only.

    Parameters
    ----------
    triangles : (t, 3) int64

    Returns
    -------
    triangle : (b,) int64
        The triangle owning each boundary edge.
    local_edge : (b,) int64
        0 for edge (0, 1), 1 for (1, 2), 2 for (2, 0).
    """
    if len(triangles) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    _, inverse, counts = edge_incidence(triangles, int(triangles.max()) + 1)
    rows = np.flatnonzero(counts[inverse.ravel()] == 1)
    return rows // 3, rows % 3


def triangle_components(triangles: np.ndarray, n_nodes: int, closed_keys: np.ndarray | None = None) -> np.ndarray:
    """(t,) int64: connected-component label of each triangle (sharing edges), numbered by smallest triangle.

    ``closed_keys`` (k,) int64: edge keys (``min_node * n_nodes + max_node``)
    across which triangles are not joined (a seal line).
    """
    t = len(triangles)
    if t == 0:
        return np.zeros(0, dtype=np.int64)
    keys, inverse, _ = edge_incidence(triangles, n_nodes)
    inverse = inverse.ravel()
    # Join each triangle to the first triangle using the same edge.
    order = np.argsort(inverse, kind="stable")
    sorted_edges = inverse[order]
    starts = np.r_[True, sorted_edges[1:] != sorted_edges[:-1]]
    first = np.maximum.accumulate(np.where(starts, np.arange(len(order)), 0))
    a, b = order // 3, order[first] // 3
    joined = a != b
    if closed_keys is not None and len(closed_keys):
        joined &= ~np.isin(keys, closed_keys)[sorted_edges]
    return connected_components(t, a[joined], b[joined])


def refine_cells_where(coarse: Lattice, points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(ncx, ncy) bool: base cells to refine because a surface projects there.

    A cell is refined when any of its corners, or a corner of one of its four
    edge neighbours, sees the surface along z: the band of refined cells then
    reaches one cell beyond the surface's outline.

    Parameters
    ----------
    coarse : Lattice
        Corners of the base grid (see :func:`coarse_lattice`).
    points : (n, 3) float64
        The surface's vertices in the local frame (mm).
    triangles : (m, 3) int64
    """
    all_nodes = np.arange(coarse.n_nodes, dtype=np.int64).reshape(coarse.shape)
    hits = cast_z_rays(points, triangles, coarse, all_nodes)
    hit = np.zeros(coarse.n_nodes, dtype=bool)
    hit[hits.query] = True
    hit = hit.reshape(coarse.shape)
    corner_any = hit[:-1, :-1] | hit[1:, :-1] | hit[:-1, 1:] | hit[1:, 1:]
    padded = np.pad(corner_any, 1)
    return padded[1:-1, 1:-1] | padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]


def segment_k(bounds_xy: np.ndarray, grid_mm: float, refine_mm: float | None,
              refine_points: np.ndarray, refine_triangles: np.ndarray) -> Footprint:
    """Segment K over ``bounds_xy``, refined where the given surface projects.

    Parameters
    ----------
    bounds_xy : (2, 2) float64
        ``[[xmin, ymin], [xmax, ymax]]`` in the local frame (mm).
    grid_mm, refine_mm : float
        Base cell size and refined size (``grid / 2**k``; None: uniform).
    refine_points : (n, 3) float64
        Vertices (local frame) of the surface whose projection is refined.
    refine_triangles : (m, 3) int64

    Raises
    ------
    ParameterError
        Bad sizes, or a lattice that would not fit in memory.
    """
    from .resources import BYTES_PER_LATTICE_NODE, check_memory

    coarse = coarse_lattice(bounds_xy, grid_mm)
    n_refine = refinement_levels(grid_mm, refine_mm)
    n_lattice = coarse.n_nodes * 4 ** n_refine
    check_memory(n_lattice * BYTES_PER_LATTICE_NODE, f"Segment K of {n_lattice} lattice nodes")
    refine = refine_cells_where(coarse, refine_points, refine_triangles) if n_refine else None
    return build_footprint(coarse, n_refine, refine)
