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


def edge_slots(triangles: np.ndarray):
    """The triangles' edge slots (``3 * triangle + local edge``) paired by edge.

    One stable sort of the edge keys: the edges come in key order (as
    ``np.unique`` orders them), each with the first two slots that use it, in
    triangle order.

    Parameters
    ----------
    triangles : (t, 3) int

    Returns
    -------
    first : (e,) int64
        The first slot using each edge; local edge 0 is (0, 1), 1 is (1, 2), 2 is (2, 0).
    second : (e,) int64
        The second slot, or -1 where one triangle uses the edge.
    counts : (e,) int64
        Triangles using each edge (more than 2: a non-manifold edge).
    """
    if len(triangles) == 0:
        none = np.zeros(0, dtype=np.int64)
        return none, none, none
    flat = triangle_edge_keys(np.asarray(triangles, dtype=np.int64), int(np.max(triangles)) + 1).ravel()
    order = np.argsort(flat, kind="stable")
    sorted_keys = flat[order]
    new_edge = np.ones(len(order), dtype=bool)
    new_edge[1:] = sorted_keys[1:] != sorted_keys[:-1]
    starts = np.flatnonzero(new_edge)
    counts = np.diff(np.append(starts, len(order)))
    second = np.where(counts >= 2, order[np.minimum(starts + 1, len(order) - 1)], -1)
    return order[starts], second, counts


def edge_sides(triangles: np.ndarray):
    """Every edge once, with the triangles on either side (see :func:`edge_slots`).

    Returns
    -------
    owner : (e,) int64
        The first triangle using each edge; the edge runs from its local
        vertex ``owner_edge`` to the next, counter-clockwise around it.
    owner_edge : (e,) int64
        0 for edge (0, 1), 1 for (1, 2), 2 for (2, 0).
    neighbour : (e,) int64
        The other triangle, or -1 on the boundary.
    counts : (e,) int64
        Triangles using each edge.
    """
    first, second, counts = edge_slots(triangles)
    return first // 3, first % 3, np.where(second >= 0, second // 3, -1), counts
