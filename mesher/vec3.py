"""Vector arithmetic on component-first ``(3, ...)`` arrays.

Geometry over many cells or faces keeps x, y and z in separate contiguous
rows: every operation then streams through memory, where slicing columns of
``(n, 3)`` arrays strides and runs several times slower.
"""

from __future__ import annotations

import numpy as np


def gather(points_t: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(3, m) float64: the points ``index`` (m,) of ``points_t`` (3, n)."""
    return np.take(points_t, index, axis=1)


def dot(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(...) dot products of (3, ...) vectors, written to ``out`` if given."""
    # einsum sums in its inner loop: twice as fast as a * b summed, no (3, ...) temporary.
    return np.einsum("i...,i...->...", a, b, out=out)


def norm(a: np.ndarray) -> np.ndarray:
    """(...) lengths of (3, ...) vectors."""
    return np.sqrt(dot(a, a))


def cross(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(3, ...) cross products of (3, ...) vectors, written to ``out`` if given."""
    shape = np.broadcast_shapes(a.shape, b.shape)
    if out is None:
        out = np.empty(shape)
    scratch = np.empty(shape[1:])
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        np.multiply(a[j], b[k], out=out[i])
        np.multiply(a[k], b[j], out=scratch)
        out[i] -= scratch
    return out
