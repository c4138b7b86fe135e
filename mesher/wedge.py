"""The linear 6-node wedge: its local faces and its exact volume.

The lowest layer of the mesh modules: :mod:`mesher.topology`,
:mod:`mesher.quality` and :mod:`mesher.volume` all build on it and it imports
none of them, so that the dependencies between those three point one way
(``volume`` -> ``quality`` -> ``topology`` -> ``wedge``).

Node order is meshio's / Gmsh's prism order: bottom triangle (0, 1, 2)
counter-clockwise seen from +z, node ``k + 3`` above node ``k``. Local faces
follow Abaqus C3D6 numbering (S1 to S5), written 0 to 4 (the table in
:mod:`mesher.volume`).
"""

from __future__ import annotations

import numpy as np

#: Node indices (within a wedge) of each local face, outward by right-hand rule.
WEDGE_FACES = (
    (0, 2, 1),
    (3, 4, 5),
    (0, 1, 4, 3),
    (1, 2, 5, 4),
    (2, 0, 3, 5),
)

#: The three tetrahedra a wedge is split into (exact for planar quad faces).
WEDGE_TETRAHEDRA = ((0, 1, 2, 3), (1, 2, 3, 4), (2, 3, 4, 5))


def wedge_volumes(points: np.ndarray, wedges: np.ndarray) -> np.ndarray:
    """Exact volumes of linear wedges (mm^3), negative when inverted.

    The wedge is split into three tetrahedra along its bilinear quad faces'
    diagonals in a consistent way; for wedges with planar faces (all of
    pentamesh's, whose side edges are parallel to one axis) this is exact.

    Parameters
    ----------
    points : (n, 3) float64
    wedges : (k, 6) int64

    Returns
    -------
    (k,) float64
    """
    p = points[wedges]

    def tet(a, b, c, d):
        return np.einsum("ij,ij->i", p[:, b] - p[:, a], np.cross(p[:, c] - p[:, a], p[:, d] - p[:, a])) / 6.0

    return sum(tet(*corners) for corners in WEDGE_TETRAHEDRA)
