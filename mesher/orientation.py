"""Consistent triangle winding: every piece of a surface faces one way.

Scans and exported CAD often mix clockwise and counter-clockwise triangles.
Ray hit selection reads a crossing's facing from the winding, so pentamesh
makes the winding consistent on load: within each edge-connected piece, two
triangles sharing an edge must run through it in opposite directions. Closed
pieces are turned to face outward, open pieces to the way most of their area
already faces.
"""

from __future__ import annotations

import numpy as np

from .components import connected_components
from .edges import edge_slots


def consistent_winding(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, int]:
    """Flip triangles so that each piece of the surface has one winding.

    Parameters
    ----------
    points : (n, 3) float64
    triangles : (m, 3) int64

    Returns
    -------
    triangles : (m, 3) int64
        Same triangles, some with two vertices swapped.
    flipped : int
        How many were flipped.

    Notes
    -----
    Vectorised as connected components of the doubled dual graph: each
    triangle has an "as is" and a "flipped" state; an edge used the same way
    by two triangles joins each one's "as is" to the other's "flipped", an edge
    used oppositely joins like to like. A piece that is orientable splits into
    two mirror components; picking one of them picks a winding. Non-manifold
    edges (more than two triangles) and non-orientable pieces are left as they
    are.
    """
    m = len(triangles)
    if m == 0:
        return triangles, 0
    first_slot, second_slot, counts = edge_slots(triangles)
    first, second = first_slot[counts == 2], second_slot[counts == 2]
    t1, t2 = first // 3, second // 3
    # Direction of the edge in each triangle: does it go from lower to higher vertex index?
    tail = triangles.ravel()
    head = np.roll(triangles, -1, axis=1).ravel()
    same_way = (tail[first] < head[first]) == (tail[second] < head[second])
    rows = np.concatenate([t1, t1 + m])
    cols = np.concatenate([np.where(same_way, t2 + m, t2), np.where(same_way, t2, t2 + m)])
    label = connected_components(2 * m, rows, cols)
    as_is, flipped_state = label[:m], label[m:]
    orientable = as_is != flipped_state
    # Of two mirror components, the one with the smaller label keeps its winding.
    flip = orientable & (as_is > flipped_state)

    # Each piece's overall facing: outward if closed; otherwise the one that
    # flips the least area.
    _, piece = np.unique(np.minimum(as_is, flipped_state), return_inverse=True)
    p = points[triangles]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = np.linalg.norm(normals, axis=1)
    signed_volume = np.einsum("ij,ij->i", p[:, 0], normals) / 6.0 * np.where(flip, -1.0, 1.0)
    on_boundary = np.zeros(m, dtype=bool)
    on_boundary[first_slot[counts == 1] // 3] = True
    closed = np.bincount(piece, weights=on_boundary.astype(float)) == 0
    inward = np.bincount(piece, weights=signed_volume) < 0
    mostly_flipped = np.bincount(piece, weights=np.where(flip, area, -area)) > 0
    turn = np.where(closed, inward, mostly_flipped)[piece] & orientable
    flip ^= turn
    result = triangles.copy()
    result[flip] = result[flip][:, [0, 2, 1]]
    return result, int(flip.sum())
