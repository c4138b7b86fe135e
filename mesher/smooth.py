"""Taubin lambda/mu smoothing of the node heights, along z only (paper 2.5).

Nodes move only along z, so the wedges' side faces stay vertical and planar.
Node classes follow Boyd and Mueller as the paper describes them:

* fixed: nodes on surface 1, surface 2 and zone interfaces (moving them along
  z would take them off their surface), and nodes the guard below has frozen;
* surface: nodes of columns on the lateral boundary; they only listen to
  neighbours that are also on the boundary (or fixed);
* interior: all others; they listen to their lateral neighbours at the same
  level (the base triangulation's edges) and to the nodes above and below.

Two methods (``Smoothing.method``):

* ``"taubin"``, the paper's: each iteration is a shrinking step (``lambda``)
  and an un-shrinking step (``mu``), with uniform weights ``1/k`` over the
  ``k`` neighbours. A guard keeps every wedge valid: a column whose step
  would bring two of its levels closer than ``min_height_mm`` keeps its old
  heights for that step (the paper fixes nodes whose edges get too short).
  It makes about half of the cells more skewed (measured on the shared NIOSH
  pair), some over flat surfaces from 0.3 to 0.85.
* ``"quality"`` (the default): :mod:`mesher.smooth_quality`, z-only moves that
  lower the skewness of the level faces around each node, the Laplacian's
  (``lambda``) step among the heights tried, and never a wedge more skewed
  than before smoothing.
"""

from __future__ import annotations

from typing import Callable

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .column_skewness import cells_of_faces, face_terms, plan_triangles
from .edges import edge_incidence, split_keys
from .tolerances import MIN_EDGE_HEIGHT_MM

#: Smoothing methods: no cell more skewed than before (the default), or the paper's Taubin.
SMOOTHING_METHODS = ("quality", "taubin")


@dataclass(frozen=True)
class Smoothing:
    """Settings of the Taubin smoothing.

    Attributes
    ----------
    iterations : int
        Shrink/un-shrink pairs, or sweeps of the quality method (0 turns
        smoothing off).
    lam : float
        Shrinking factor, 0 < lam < 1.
    mu : float
        Un-shrinking factor, -1 < mu < -lam.
    vertical : bool
        Include the neighbours above and below (equalises layer heights; off
        for graded layers, whose heights must stay graded).
    min_height_mm : float
        No step may bring two levels of a column closer than this (mm).
    min_fraction : float
        Nor closer than this fraction of their distance before smoothing, so
        that thin layers are not squashed into slivers.
    method : {"quality", "taubin"}
        ``"quality"``: moves that lower the skewness, no wedge more skewed
        than before smoothing; ``"taubin"``: the paper's Taubin smoothing.
    """

    iterations: int = 10
    lam: float = 0.5
    mu: float = -0.53
    vertical: bool = True
    min_height_mm: float = MIN_EDGE_HEIGHT_MM
    min_fraction: float = 0.5
    method: str = "quality"

    def __post_init__(self):
        if self.method not in SMOOTHING_METHODS:
            raise ParameterError(f"smoothing method {self.method!r}; expected one of {', '.join(SMOOTHING_METHODS)}")
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, (int, np.integer)) or not (0 <= self.iterations <= 10000):
            raise ParameterError(f"smoothing iterations {self.iterations!r}; expected a whole number from 0 to 10000")
        if not (0.0 < self.lam < 1.0):
            raise ParameterError(f"Taubin lambda {self.lam}; expected 0 < lambda < 1 (paper 2.5)")
        if not (-1.0 < self.mu < -self.lam):
            raise ParameterError(f"Taubin mu {self.mu}; expected -1 < mu < -lambda = {-self.lam:g} (paper 2.5)")
        if not (0.0 <= self.min_fraction < 1.0):
            raise ParameterError(f"smoothing min_fraction {self.min_fraction}; expected 0 <= fraction < 1")
        if not (self.min_height_mm > 0):
            raise ParameterError(f"minimum height {self.min_height_mm} mm; expected a positive number")


@dataclass(frozen=True)
class ColumnGraph:
    """Who listens to whom among the columns: the directed pairs (listener,
    speaker) of :func:`column_graph`, and the lateral-boundary mask.

    Summing the speakers' values per listener is a ``numpy.bincount``, which
    needs no sparse matrix (``scipy.sparse`` costs 0.14 s to import, a
    quarter of a small mesh's whole command).

    Attributes
    ----------
    listener, speaker : (p,) int64
        Column indices of each directed pair.
    on_boundary : (c,) bool
    n_cols : int
    """

    listener: np.ndarray
    speaker: np.ndarray
    on_boundary: np.ndarray
    n_cols: int

    def counts(self) -> np.ndarray:
        """(c,) float64: how many columns each column listens to."""
        return np.bincount(self.listener, minlength=self.n_cols).astype(np.float64)

    def neighbour_sums(self, values: np.ndarray) -> np.ndarray:
        """(L, c) float64: per row of ``values`` (L, c), the sum over each column's speakers."""
        out = np.empty(values.shape, dtype=np.float64)
        for row, level in zip(out, values):
            row[:] = np.bincount(self.listener, weights=level[self.speaker], minlength=self.n_cols)
        return out


def column_graph(triangles: np.ndarray, n_cols: int) -> ColumnGraph:
    """Lateral neighbour graph of the columns and the lateral-boundary mask.

    Surface-class columns keep only their neighbours along the boundary.
    """
    keys, inverse, counts = edge_incidence(triangles, n_cols)
    edges = split_keys(keys, n_cols)
    is_b_edge = counts == 1
    on_boundary = np.zeros(n_cols, dtype=bool)
    on_boundary[edges[is_b_edge].ravel()] = True
    # A boundary column listens only along boundary edges; others to all edges.
    rows, cols = [], []
    for a, b in ((0, 1), (1, 0)):
        listener, speaker = edges[:, a], edges[:, b]
        keep = ~on_boundary[listener] | is_b_edge
        rows.append(listener[keep])
        cols.append(speaker[keep])
    return ColumnGraph(np.concatenate(rows), np.concatenate(cols), on_boundary, n_cols)


def smooth_levels(xy: np.ndarray, levels: np.ndarray, triangles: np.ndarray, fixed_levels,
                  settings: Smoothing, checkpoint: Callable[[], None] | None = None) -> tuple[np.ndarray, dict]:
    """Smooth the node heights of a column mesh along z, by ``settings.method``.

    Parameters
    ----------
    xy : (c, 2) float64
        Column positions (mm); the columns are vertical.
    levels : (c, n + 1) float64
        Node heights (mm); rows increase.
    triangles : (t, 3) int64
        Base triangles joining the columns, counter-clockwise.
    fixed_levels : sequence of int
        Levels that never move (0, n and zone interfaces).
    settings : Smoothing
    checkpoint : callable, optional
        Called between iterations; raises to stop (``StageClock.checkpoint``, Cancel).

    Returns
    -------
    levels : (c, n + 1) float64
        Smoothed heights, still increasing by at least ``min_height_mm``.
    info : dict
        ``method``; ``frozen_steps``: column steps the Taubin guard refused;
        ``max_move_mm``; ``cells_worse``, ``cells_better``: wedges more and
        less skewed than before smoothing; ``max_skewness_before``,
        ``max_skewness_after``.
    """
    z = np.array(levels, dtype=np.float64, copy=True)
    checkpoint = checkpoint or _no_checkpoint
    if settings.iterations == 0 or z.shape[1] <= 2:
        return z, {"method": settings.method, "frozen_steps": 0, "max_move_mm": 0.0}
    n_cols, n_levels = z.shape
    graph = column_graph(triangles, n_cols)
    movable = np.ones(n_levels, dtype=bool)
    movable[list(fixed_levels)] = False
    # Level-major (n + 1, c) arrays: each level is one contiguous row, so the
    # vertical neighbours and the gap test stream through memory.
    zt = np.ascontiguousarray(z.T)
    start = zt.copy()
    gap = np.maximum(settings.min_height_mm, settings.min_fraction * np.diff(zt, axis=0))
    plan = plan_triangles(xy, triangles)
    terms = face_terms(plan, start)
    before = cells_of_faces(terms)
    laplacian = _laplacian(graph, settings.vertical)
    zt, frozen_steps = _taubin(zt, movable, gap, laplacian, settings, checkpoint)
    if settings.method == "quality":
        from .smooth_quality import improve_cells

        zt = improve_cells(plan, start, terms, zt, movable, gap, laplacian, settings, checkpoint)
    after = cells_of_faces(face_terms(plan, zt))
    info = {"method": settings.method, "frozen_steps": frozen_steps, "max_move_mm": float(np.abs(zt - start).max()),
            "cells_worse": int((after > before + 1e-12).sum()), "cells_better": int((after < before - 1e-12).sum()),
            "max_skewness_before": float(before.max()), "max_skewness_after": float(after.max())}
    return np.ascontiguousarray(zt.T), info


def _no_checkpoint() -> None:
    """No Cancel to honour."""


def _taubin(zt: np.ndarray, movable: np.ndarray, gap: np.ndarray, laplacian, settings: Smoothing,
            checkpoint: Callable[[], None] = _no_checkpoint):
    """The paper's Taubin iterations on level-major heights (L, c); returns them and the column steps refused."""
    frozen_steps = 0
    for _ in range(settings.iterations):
        checkpoint()
        for factor in (settings.lam, settings.mu):
            step = laplacian(zt)
            step *= factor
            step[~movable] = 0.0
            trial = zt + step
            bad = (np.diff(trial, axis=0) < gap).any(axis=0)
            if bad.any():
                trial[:, bad] = zt[:, bad]
            frozen_steps += int(bad.sum())
            zt = trial
    return zt, frozen_steps


def _laplacian(graph: ColumnGraph, vertical: bool):
    """``laplacian(zt) -> (L, c)``: the mean of each node's neighbours (lateral, and above and below
    if ``vertical``) less its own height, on level-major heights (L, c)."""
    count = graph.counts() + (2.0 if vertical else 0.0)
    count[count == 0] = 1.0

    def laplacian(zz):
        total = graph.neighbour_sums(zz)
        if vertical:
            total[1:-1] += zz[:-2]
            total[1:-1] += zz[2:]
            total[0] += 2 * zz[0]
            total[-1] += 2 * zz[-1]
        total /= count
        total -= zz
        return total

    return laplacian
