"""Connected components of an undirected graph given by its edges, in numpy alone.

scipy's ``csgraph.connected_components`` costs 0.1 s to import on top of
scipy.sparse, on every command that reads a surface; this gives the same
labels (components numbered in the order of their smallest node, as scipy's
search numbers them) with hooking and pointer jumping: each round, every
component's root takes the smallest root across the component's edges, then
every node jumps to its root; a few rounds for meshes (logarithmic in the
graph's diameter in practice).
"""

from __future__ import annotations

import numpy as np


def connected_components(n_nodes: int, a: np.ndarray, b: np.ndarray, numbered: bool = True) -> np.ndarray:
    """(n,) int64: the component of each node, numbered by each component's smallest node.

    Parameters
    ----------
    n_nodes : int
    a, b : (e,) int
        The two ends of each edge (any order; self loops and repeats allowed).
    numbered : bool
        False: each node gets its component's smallest node instead (no
        renumbering, which sorts the nodes; enough to tell whether two
        nodes are joined).

    Returns
    -------
    (n,) int64
        Equal to ``scipy.sparse.csgraph.connected_components(graph, directed=False)[1]``.
    """
    label = np.arange(n_nodes, dtype=np.int64)
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    if len(a):
        while True:
            la, lb = label[a], label[b]
            if np.array_equal(la, lb):
                break
            low = np.minimum(la, lb)
            np.minimum.at(label, la, low)
            np.minimum.at(label, lb, low)
            while True:  # every node to its root (roots point to themselves)
                jumped = label[label]
                if np.array_equal(jumped, label):
                    break
                label = jumped
    if not numbered:
        return label
    _, numbers = np.unique(label, return_inverse=True)
    return numbers.astype(np.int64)
