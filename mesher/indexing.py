"""Unique values of integer arrays whose range is known, without sorting.

Node numbers, lattice keys and base-triangle numbers are integers below a
known bound. Marking them in a table of that size and counting gives what
``np.unique(..., return_inverse=True)`` gives, in one pass instead of a sort.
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
