"""Face topology of a wedge mesh: every face once, with its owner and neighbour.

Used by the face-based exporters (Fluent), by the quality metrics that need
neighbour cells (orthogonal quality), and by the tests of conformity (every
interior face shared by exactly two cells).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .indexing import index_dtype
from .wedge import WEDGE_FACES


@dataclass(frozen=True)
class FaceTopology:
    """Unique faces of a wedge mesh.

    Triangles and quads are kept apart; within each, faces are in the order of
    ``np.unique`` over their sorted node keys.

    Attributes
    ----------
    tri_nodes : (t, 3) int32 or int64
        Triangle faces, ordered outward from ``tri_owner``.
    tri_owner, tri_neighbour : (t,) int32 or int64
        Cells on either side; ``tri_neighbour`` is -1 on the boundary.
    tri_owner_face : (t,) int32 or int64
        Local face index (0 to 4) of the face in its owner.
    quad_nodes, quad_owner, quad_neighbour, quad_owner_face
        The same for quad faces, ``(q, 4)`` and ``(q,)``.

    Indices are int32 when every node and cell number fits
    (:func:`mesher.indexing.index_dtype`): half the memory of the largest arrays of a mesh.
    overused : int
        Faces used by more than two cells (0 in a valid mesh).
    """

    tri_nodes: np.ndarray
    tri_owner: np.ndarray
    tri_neighbour: np.ndarray
    tri_owner_face: np.ndarray
    quad_nodes: np.ndarray
    quad_owner: np.ndarray
    quad_neighbour: np.ndarray
    quad_owner_face: np.ndarray
    overused: int = 0

    @property
    def n_faces(self) -> int:
        return len(self.tri_nodes) + len(self.quad_nodes)

    @property
    def n_boundary(self) -> int:
        return int((self.tri_neighbour < 0).sum() + (self.quad_neighbour < 0).sum())


def _unique_faces(wedges: np.ndarray, local_faces: tuple[int, ...]):
    n_cells = len(wedges)
    nodes = np.concatenate([wedges[:, list(WEDGE_FACES[f])] for f in local_faces])
    cells = np.tile(np.arange(n_cells, dtype=np.int64), len(local_faces))
    local = np.repeat(np.asarray(local_faces, dtype=np.int64), n_cells)
    keys = np.sort(nodes, axis=1)
    n_nodes = int(wedges.max()) + 1 if len(wedges) else 1
    if n_nodes ** 3 < 2 ** 62:
        # Three distinct nodes name a face (triangle or quad): pack them in one
        # int64 and sort that, four times faster than sorting rows.
        packed = (keys[:, 0] * n_nodes + keys[:, 1]) * n_nodes + keys[:, 2]
        order = np.argsort(packed, kind="stable")
        sorted_packed = packed[order]
        new_face = np.ones(len(order), dtype=bool)
        new_face[1:] = sorted_packed[1:] != sorted_packed[:-1]
    else:
        order = np.lexsort(keys.T[::-1])
        sorted_keys = keys[order]
        new_face = np.ones(len(order), dtype=bool)
        new_face[1:] = (sorted_keys[1:] != sorted_keys[:-1]).any(axis=1)
    starts = np.flatnonzero(new_face)
    counts = np.diff(np.append(starts, len(order)))
    owner_rows = order[starts]
    neighbour = np.full(len(starts), -1, dtype=np.int64)
    shared = counts >= 2
    neighbour[shared] = cells[order[starts[shared] + 1]]
    return (
        nodes[owner_rows],
        cells[owner_rows],
        neighbour,
        local[owner_rows],
        int((counts > 2).sum()),
    )


def face_topology(wedges: np.ndarray) -> FaceTopology:
    """Find every face of a wedge mesh once, with the cells on both sides.

    Parameters
    ----------
    wedges : (k, 6) int64
        Gmsh prism order.

    Returns
    -------
    FaceTopology
    """
    wedges = np.asarray(wedges, dtype=np.int64)
    tri = _unique_faces(wedges, (0, 1))
    quad = _unique_faces(wedges, (2, 3, 4))
    dtype = index_dtype(int(wedges.max()) + 1 if len(wedges) else 0, len(wedges))
    arrays = [np.asarray(a, dtype=dtype) for a in (*tri[:4], *quad[:4])]
    return FaceTopology(*arrays, overused=tri[4] + quad[4])
