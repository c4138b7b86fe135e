"""Index arrays: their narrowest type, and their unique values without np.unique's slow paths.

Node numbers, lattice keys and base-triangle numbers are integers below a
known bound. Marking them in a table of that size and counting gives what
``np.unique(..., return_inverse=True)`` gives, in one pass instead of a sort;
rows of integers are made unique by a lexsort instead of record sorting.
"""

from __future__ import annotations

import numpy as np


def unique_bounded(values: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Sorted unique values and the inverse, for integers in ``[0, size)``.

    Parameters
    ----------
    values : (...) int
        Every value in ``[0, size)``.
    size : int
        The bound (the table marked has this many entries).

    Returns
    -------
    unique : (u,) int64
        Sorted distinct values.
    inverse : values.shape int64
        ``unique[inverse] == values``.
    """
    values = np.asarray(values)
    used = np.zeros(int(size), dtype=bool)
    used[values.ravel()] = True
    unique = np.flatnonzero(used)
    rank = np.cumsum(used, dtype=np.int64) - 1
    return unique, rank[values]


def index_dtype(n_nodes: int, n_cells: int) -> type:
    """np.int32 when node and cell numbers (and -1) fit in it, else np.int64."""
    return np.int32 if max(n_nodes, n_cells) < 2 ** 31 - 1 else np.int64


def unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First occurrence and inverse of the unique rows of an integer table.

    The same as ``np.unique(rows, axis=0, return_index=True,
    return_inverse=True)[1:]`` (unique rows in lexicographic order, the first
    occurrence of each), by a stable lexsort of the columns, which is
    several times faster than sorting rows as records.

    Parameters
    ----------
    rows : (n, c) int64

    Returns
    -------
    first : (u,) int64
        Row index of the first occurrence of each unique row.
    inverse : (n,) int64
        Unique row of each row.
    """
    if len(rows) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.lexsort(rows.T[::-1])
    ordered = rows[order]
    new = np.ones(len(rows), dtype=bool)
    new[1:] = (ordered[1:] != ordered[:-1]).any(axis=1)
    group = np.cumsum(new) - 1
    inverse = np.empty(len(rows), dtype=np.int64)
    inverse[order] = group
    return order[new], inverse
