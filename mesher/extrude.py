"""Columns to nodes to wedges (paper section 2.4), all layers in one broadcast.

Node ``column * (n_layers + 1) + level`` sits in ``column`` at ``level``. A
base triangle (a, b, c), counter-clockwise seen from +z, and a layer k give the
wedge ``[a_k, b_k, c_k, a_k+1, b_k+1, c_k+1]``: the paper's pseudo-hexahedron
split into two wedges, in meshio/Gmsh order and with positive volume wherever
every column's levels increase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .edges import edge_sides
from .footprint import boundary_edges
from .indexing import index_dtype
from .topology import FaceTopology

#: Local wedge face (see mesher.volume) on each base-triangle edge 0-1, 1-2, 2-0.
EDGE_TO_FACE = np.array([2, 3, 4], dtype=np.int64)


@dataclass(frozen=True)
class ExtrudedMesh:
    """Wedges over a footprint, in the local frame.

    Attributes
    ----------
    points : (p * (n + 1), 3) float64
        Node positions (mm, local frame).
    wedges : (t * n, 6) int32 or int64
        int32 when the node numbers fit (:func:`mesher.indexing.index_dtype`).
    cell_layer : (t * n,) int32
    cell_column : (t * n,) int64
        Base triangle of each wedge.
    face_sets : dict of str to (f, 2) int64
        ``bottom``, ``top``, ``lateral`` and ``interface<i>`` (top faces of the
        last layer of interval ``i``), rows ``(cell, local_face)``.
    """

    points: np.ndarray
    wedges: np.ndarray
    cell_layer: np.ndarray
    cell_column: np.ndarray
    face_sets: dict


def extrude_columns(xy: np.ndarray, triangles: np.ndarray, levels: np.ndarray,
                    interface_levels=()) -> ExtrudedMesh:
    """Build wedges from base triangles and per-column node heights.

    Parameters
    ----------
    xy : (p, 2) float64
        Column positions (mm, local frame).
    triangles : (t, 3) int64
        Base triangles, counter-clockwise.
    levels : (p, n + 1) float64
        Node heights of each column, increasing along each row.
    interface_levels : sequence of int
        Levels (0 < level < n) between zones; each gives a face set.

    Returns
    -------
    ExtrudedMesh
    """
    n_cols, n_levels = levels.shape
    n = n_levels - 1
    points = np.empty((n_cols * n_levels, 3), dtype=np.float64)
    points[:, 0] = np.repeat(xy[:, 0], n_levels)
    points[:, 1] = np.repeat(xy[:, 1], n_levels)
    points[:, 2] = levels.ravel()

    t = len(triangles)
    # Node numbers in the narrowest type that holds them: the builds of a
    # large mesh keep half the bytes (VolumeMesh makes them int64 at the end).
    dtype = index_dtype(n_cols * n_levels, t * n)
    base = triangles.astype(dtype) * dtype(n_levels)  # (t, 3)
    layer = np.arange(n, dtype=dtype)
    wedges = np.empty((t, n, 6), dtype=dtype)
    np.add(base[:, None, :], layer[None, :, None], out=wedges[:, :, :3])
    np.add(wedges[:, :, :3], dtype(1), out=wedges[:, :, 3:])
    wedges = wedges.reshape(-1, 6)
    cell_layer = np.tile(layer.astype(np.int32), t)
    cell_column = np.repeat(np.arange(t, dtype=np.int64), n)

    def layer_faces(k, local_face):
        cells = np.arange(t, dtype=np.int64) * n + k
        return np.column_stack([cells, np.full(t, local_face, dtype=np.int64)])

    face_sets = {"bottom": layer_faces(0, 0), "top": layer_faces(n - 1, 1)}
    for i, level in enumerate(interface_levels):
        face_sets[f"interface{i}"] = layer_faces(level - 1, 1)
    owner, edge = boundary_edges(triangles)
    cells = (owner[:, None] * n + layer[None, :]).ravel()
    faces = np.repeat(EDGE_TO_FACE[edge], n)
    face_sets["lateral"] = np.column_stack([cells, faces])
    return ExtrudedMesh(points, wedges, cell_layer, cell_column, face_sets)


def column_wedge_volumes(xy: np.ndarray, triangles: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """(t * n,) float64: exact volumes of the wedges of :func:`extrude_columns` (mm^3).

    A wedge with vertical side edges holds its base area times the mean of
    its three edge heights, whatever the tilt of its top and bottom.

    Parameters
    ----------
    xy : (p, 2) float64
    triangles : (t, 3) int64
    levels : (p, n + 1) float64
    """
    p = xy[triangles]
    area = 0.5 * ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    heights = np.diff(levels, axis=1)  # (p, n)
    mean_height = (heights[triangles[:, 0]] + heights[triangles[:, 1]] + heights[triangles[:, 2]]) / 3.0
    return (area[:, None] * mean_height).ravel()


def column_face_topology(wedges: np.ndarray, triangles: np.ndarray, n_layers: int):
    """The face topology of an extruded mesh, straight from its structure.

    Equal to :func:`mesher.topology.face_topology` up to face order, without
    sorting every face of the mesh: level triangles join layer k to k + 1 of
    the same base triangle, and side quads join two base triangles that share
    an edge, layer by layer.

    Parameters
    ----------
    wedges : (t * n, 6) int64
        As built by :func:`extrude_columns`.
    triangles : (t, 3) int64
        The base triangles.
    n_layers : int

    Returns
    -------
    FaceTopology
    """
    n = n_layers
    t = len(triangles)
    k = t * n
    # Arrays are made in their final index type: no int64 copy of the largest ones.
    dtype = index_dtype((int(triangles.max()) + 1) * (n + 1) if t else 0, k)
    layers = np.arange(n, dtype=dtype)
    # Triangles: the bottom of every column (outward: down), then the top of
    # every cell, owned by that cell; the cell above is its neighbour.
    tri_nodes = np.empty((t + k, 3), dtype=dtype)
    tri_nodes[:t] = wedges[::n][:, [0, 2, 1]]
    tri_nodes[t:] = wedges[:, 3:6]
    tri_owner = np.empty(t + k, dtype=dtype)
    tri_owner[:t] = np.arange(0, k, n)
    tri_owner[t:] = np.arange(k)
    tri_face = np.ones(t + k, dtype=dtype)
    tri_face[:t] = 0
    tri_neighbour = np.empty(t + k, dtype=dtype)
    tri_neighbour[:t] = -1
    tri_neighbour[t:] = np.arange(1, k + 1)
    tri_neighbour[t + n - 1::n] = -1

    # Side quads: one per base edge and layer, owned by the first triangle
    # using the edge (in the order np.unique would give).
    own_tri, own_edge, second, counts = edge_sides(triangles)
    quad_owner = (own_tri.astype(dtype)[:, None] * n + layers).ravel()
    quad_neighbour = np.where(second[:, None] >= 0, second.astype(dtype)[:, None] * n + layers, -1).ravel()
    quad_neighbour = quad_neighbour.astype(dtype, copy=False)
    quad_face = np.repeat(EDGE_TO_FACE[own_edge].astype(dtype), n)
    # Side quad of edge (a -> b) of the owner, layer k: (a_k, b_k, b_k+1, a_k+1),
    # which is the owner's local face 2, 3 or 4 in mesher.volume's order.
    a = (triangles[own_tri, own_edge] * (n + 1)).astype(dtype)
    b = (triangles[own_tri, (own_edge + 1) % 3] * (n + 1)).astype(dtype)
    quad_nodes = np.empty((len(own_tri) * n, 4), dtype=dtype)
    quad_nodes[:, 0] = (a[:, None] + layers).ravel()
    quad_nodes[:, 1] = (b[:, None] + layers).ravel()
    np.add(quad_nodes[:, 1], 1, out=quad_nodes[:, 2])
    np.add(quad_nodes[:, 0], 1, out=quad_nodes[:, 3])
    return FaceTopology(tri_nodes, tri_owner, tri_neighbour, tri_face, quad_nodes, quad_owner, quad_neighbour, quad_face,
                        overused=int((counts > 2).sum()))
