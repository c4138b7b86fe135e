"""Edges of triangle meshes as single int64 keys (fast 1-D unique instead of rows)."""

from __future__ import annotations

import numpy as np


def triangle_edge_keys(triangles: np.ndarray, n_vertices: int) -> np.ndarray:
    """(t, 3) int64: key ``min * n + max`` of edges (0,1), (1,2), (2,0) of each triangle."""
    a = triangles
    b = np.roll(triangles, -1, axis=1)
    return np.minimum(a, b) * np.int64(n_vertices) + np.maximum(a, b)


def split_keys(keys: np.ndarray, n_vertices: int) -> np.ndarray:
    """(e, 2) int64 vertex pairs of edge keys."""
    return np.column_stack([keys // n_vertices, keys % n_vertices])


def edge_incidence(triangles: np.ndarray, n_vertices: int):
    """Unique edges and how the triangles use them.

    Returns
    -------
    keys : (e,) int64
        Sorted unique edge keys.
    inverse : (t, 3) int64
        Edge index of each triangle edge.
    counts : (e,) int64
        Triangles using each edge.
    """
    flat = triangle_edge_keys(np.asarray(triangles, dtype=np.int64), n_vertices).ravel()
    keys, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    return keys, inverse.reshape(-1, 3), counts


def edge_sides(triangles: np.ndarray):
    """Every edge once, with the triangles on either side.

    One sort of the edge keys pairs the two triangles of every inner edge;
    the first in triangle order owns it (as ``np.unique`` would order them).

    Parameters
    ----------
    triangles : (t, 3) int

    Returns
    -------
    owner : (e,) int64
        Triangle owning each edge; the edge runs from its local vertex
        ``owner_edge`` to the next, counter-clockwise around it.
    owner_edge : (e,) int64
        0 for edge (0, 1), 1 for (1, 2), 2 for (2, 0).
    neighbour : (e,) int64
        The other triangle, or -1 on the boundary.
    counts : (e,) int64
        Triangles using each edge (more than 2: a non-manifold edge).
    """
    if len(triangles) == 0:
        none = np.zeros(0, dtype=np.int64)
        return none, none, none, none
    flat = triangle_edge_keys(np.asarray(triangles, dtype=np.int64), int(triangles.max()) + 1).ravel()
    order = np.argsort(flat, kind="stable")
    sorted_keys = flat[order]
    new_edge = np.ones(len(order), dtype=bool)
    new_edge[1:] = sorted_keys[1:] != sorted_keys[:-1]
    starts = np.flatnonzero(new_edge)
    counts = np.diff(np.append(starts, len(order)))
    first = order[starts]  # (triangle * 3 + local edge) owning each edge
    second = np.where(counts >= 2, order[np.minimum(starts + 1, len(order) - 1)] // 3, -1)
    return first // 3, first % 3, second, counts
