"""Height fields with a bounded slope: the least change that makes no edge steeper than a limit.

Seen along z, the side of a respirator cup can stand nearly vertical: a
column grid then samples a cliff, and the wedges on it are slivers that no
solver accepts (on the NIOSH mask at 1 mm cells, a ring of them all round the
cup cut the deadspace off the rest of the mesh). Lowering the top of such a
cliff just enough that no base edge rises more than ``max_slope`` times its
length (the largest ``max_slope``-Lipschitz minorant on the footprint graph,
:func:`lower_to_slope`; :func:`raise_to_slope` is its mirror) tilts it by a
few degrees from vertical and leaves every gentler part as it was. Both are
monotone (a field that lies below another stays below it), so interfaces
that were in order stay in order.
"""

from __future__ import annotations

import numpy as np


def raise_to_slope(edges: np.ndarray, lengths: np.ndarray, heights: np.ndarray, max_slope: float) -> np.ndarray:
    """The least heights ``>= heights`` with ``|z_i - z_j| <= max_slope * length_ij`` on every edge.

    Parameters
    ----------
    edges : (e, 2) int
        Node pairs of the footprint graph.
    lengths : (e,) float64
        Edge lengths (mm).
    heights : (n,) or (n, k) float64
        One height field per column of a 2-D array (mm).
    max_slope : float
        Largest |dz / dxy| along an edge.

    Returns
    -------
    ndarray, the shape of ``heights``
        Each node's height is the largest of its own and, over every other
        node, that node's height less ``max_slope`` times the shortest path
        between them.
    """
    out = np.array(heights, dtype=np.float64, copy=True)
    if len(edges) == 0:
        return out
    flat = out.reshape(len(out), -1)
    a, b = edges[:, 0], edges[:, 1]
    drop = (max_slope * lengths)[:, None]
    # Only nodes next to a too-steep edge can change, then their neighbours: iterate on the active edges.
    active = np.arange(len(edges))
    while len(active):
        ea, eb, d = a[active], b[active], drop[active]
        za, zb = flat[ea], flat[eb]
        lift_a = zb - d > za
        lift_b = za - d > zb
        steep = (lift_a | lift_b).any(axis=1)
        if not steep.any():
            break
        np.maximum.at(flat, ea, np.where(lift_a, zb - d, za))
        np.maximum.at(flat, eb, np.where(lift_b, za - d, zb))
        # Edges touching a raised node may now be too steep.
        moved = np.zeros(len(flat), dtype=bool)
        moved[ea[steep]] = True
        moved[eb[steep]] = True
        active = np.flatnonzero(moved[a] | moved[b])
    return out


def lower_to_slope(edges: np.ndarray, lengths: np.ndarray, heights: np.ndarray, max_slope: float) -> np.ndarray:
    """The greatest heights ``<= heights`` with no edge steeper than ``max_slope`` (see :func:`raise_to_slope`)."""
    return -raise_to_slope(edges, lengths, -np.asarray(heights, dtype=np.float64), max_slope)
