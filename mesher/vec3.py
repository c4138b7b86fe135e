"""Row-wise vector arithmetic on component-first ``(3, n)`` arrays.

Geometry over many cells or faces keeps x, y and z in separate contiguous
rows: every operation then streams through memory, where slicing columns of
``(n, 3)`` arrays strides and runs several times slower.
"""

from __future__ import annotations

import numpy as np


def gather(points_t: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(3, m) float64: the points ``index`` (m,) of ``points_t`` (3, n)."""
    return np.take(points_t, index, axis=1)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) dot products of (3, n) vectors."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out


def norm(a: np.ndarray) -> np.ndarray:
    """(n,) lengths of (3, n) vectors."""
    return np.sqrt(dot(a, a))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, n) cross products of (3, n) vectors."""
    out = np.empty_like(a)
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= a[1] * b[0]
    return out
