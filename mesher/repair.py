"""Leave out the columns whose cells a solver would reject: one loop for every mesher.

The columns' node heights are laid out once. Their cells are judged, before
any wedge is built, by OpenFOAM's face checks
(:func:`mesher.column_checks.column_foam_worst`: skewness and
non-orthogonality, what ``checkMesh`` rejects) and, optionally, by Fluent's
cell metrics (equiangle skewness, aspect ratio, squish;
:func:`mesher.quality.cell_quality`). The base triangles under a rejected
cell are left out, and the heights of the columns that stay are kept as they
are (no re-levelling, no re-smoothing): the kept cells do not move, so

* their Fluent metrics (which depend on the cell alone) stay as they were and
  are judged once, in the first round;
* only the faces of the cells next to what was cut out can change (they may
  have become boundary faces), and only those are judged again, over those
  cells and one ring of neighbours around them.

The caller's ``build(active, previous, with_cells)`` lays out the columns
(``with_cells`` False) or builds the mesh; the mesh is built once, after the
last round. Cells that are regular by construction (gentle level slopes,
heights neither thin nor tall against the cell's width, see
:func:`mesher.column_checks.column_regular`) skip the Fluent metrics; OpenFOAM's face checks see
every face in the first round, since a face between two regular cells can
still be skewed. The worst figures are tracked per base triangle, so the
maxima reported are those of the final mesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import NoVolumeError
from .foam_checks import FOAM_MAX_NON_ORTHOGONALITY_DEG, FOAM_MAX_SKEWNESS
from .tolerances import REPAIR_MAX_FOAM_SKEWNESS, REPAIR_MAX_ROUNDS


@dataclass(frozen=True)
class RepairLimits:
    """What the repair rejects; a limit of None is not checked.

    Attributes
    ----------
    foam_skewness : float
        OpenFOAM face skewness (checkMesh: 4).
    foam_non_orthogonality_deg : float
        OpenFOAM non-orthogonality (checkMesh: 90 degrees).
    skewness, aspect_ratio, squish : float, optional
        Fluent's cell metrics (see :mod:`mesher.quality`).
    """

    foam_skewness: float = REPAIR_MAX_FOAM_SKEWNESS
    foam_non_orthogonality_deg: float = FOAM_MAX_NON_ORTHOGONALITY_DEG
    skewness: float | None = None
    aspect_ratio: float | None = None
    squish: float | None = None

    def fluent(self) -> dict:
        """``{metric: limit}`` of the Fluent metrics that are checked."""
        return {name: getattr(self, name) for name in ("skewness", "aspect_ratio", "squish")
                if getattr(self, name) is not None}


@dataclass(frozen=True)
class RepairResult:
    """The mesh after repair and what the repair saw.

    Attributes
    ----------
    built : object
        The caller's last build.
    active : (t,) bool
        Base triangles meshed.
    rejected : (t,) bool
        Left out because a cell over them failed a limit.
    dropped : (d,) int64
        Left out by ``prune`` after a repair (pieces cut off).
    n_pieces : int or None
        What ``prune`` last returned (None without repairs).
    rounds : int
        Rounds of leaving out and judging again after the first judgement.
    worst : dict of str to (t,) float64
        Worst figure of each judged metric over the cells (or faces) of each
        base triangle: ``foam_skewness``, ``foam_non_orthogonality_deg`` and
        the Fluent metrics checked; 0 where nothing was judged.
    judged_cells : int
        Cells whose Fluent metrics were judged in the first round (the others
        are regular; 0 when no Fluent limit is set).
    """

    built: object
    active: np.ndarray
    rejected: np.ndarray
    dropped: np.ndarray
    n_pieces: int | None
    rounds: int
    worst: dict
    judged_cells: int

    def foam_summary(self) -> dict:
        """JSON-ready OpenFOAM figures of the meshed triangles (the report's ``openfoam_checks``)."""
        skew = self.worst["foam_skewness"][self.active]
        non_orth = self.worst["foam_non_orthogonality_deg"][self.active]
        return {
            "max_skewness": float(skew.max(initial=0.0)),
            "max_non_orthogonality_deg": float(non_orth.max(initial=0.0)),
            "base_triangles_over_limit": int(((skew > FOAM_MAX_SKEWNESS) | (non_orth > FOAM_MAX_NON_ORTHOGONALITY_DEG)).sum()),
            "repair_rounds": self.rounds,
            "judged_cells": self.judged_cells,
        }

    def fluent_summary(self, limits: RepairLimits) -> dict:
        """JSON-ready maxima of the Fluent metrics judged, and base triangles beyond each limit."""
        out = {}
        for name, limit in limits.fluent().items():
            kept = self.worst[name][self.active]
            out[f"max_{name}"] = float(kept.max(initial=0.0))
            out[f"limit_{name}"] = float(limit)
            out[f"base_triangles_over_{name}"] = int((kept > limit).sum())
        return out


def _fluent_metrics(points: np.ndarray, wedges: np.ndarray, names) -> dict:
    """Fluent's cell-local metrics of some wedges (no neighbour terms)."""
    from .quality import cell_quality
    from .topology import FaceTopology

    none = np.zeros(0, dtype=np.int64)
    no_faces = FaceTopology(np.zeros((0, 3), np.int64), none, none, none, np.zeros((0, 4), np.int64), none, none, none, 0)
    quality = cell_quality(points, wedges, topology=no_faces)
    return {name: getattr(quality, name) for name in names}


def _judge_fluent(layout, rows: np.ndarray, fluent: dict, worst: dict) -> tuple[np.ndarray, int]:
    """Fluent's cell metrics of a layout's cells that are not regular by construction.

    Records the worst figure per base triangle in ``worst`` (updated in place).

    Returns
    -------
    bad : (b,) int64
        Base triangles (rows of the footprint) with a cell beyond a limit.
    judged : int
        Cells judged.
    """
    if not fluent:
        return np.zeros(0, dtype=np.int64), 0
    suspects = np.flatnonzero(~layout.regular())
    metrics = _fluent_metrics(*layout.cells(suspects), fluent)
    cell_tri = rows[suspects // layout.n_layers]
    bad = np.zeros(0, dtype=np.int64)
    for name, limit in fluent.items():
        np.maximum.at(worst[name], cell_tri, metrics[name])
        bad = np.union1d(bad, cell_tri[metrics[name] > limit])
    return bad, len(suspects)


def _judge_faces(layout, rows: np.ndarray, checked, limits: RepairLimits, worst: dict) -> np.ndarray:
    """OpenFOAM's face figures of a layout's cells, worst per base triangle into ``worst``.

    Returns
    -------
    (b,) int64
        Base triangles (rows of the footprint) next to a face that checkMesh would reject.
    """
    around = layout.foam_worst(checked)
    worst["foam_skewness"][rows] = np.maximum(worst["foam_skewness"][rows], around.skewness)
    worst["foam_non_orthogonality_deg"][rows] = np.maximum(worst["foam_non_orthogonality_deg"][rows],
                                                           around.non_orthogonality_deg)
    return rows[around.bad_triangles(limits.foam_skewness, limits.foam_non_orthogonality_deg)]


def _with_neighbours(tri: np.ndarray, active: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(t,) bool: active triangles sharing a node with any of ``rows`` (including them)."""
    touched = np.zeros(int(tri.max()) + 1, dtype=bool)
    touched[tri[rows].ravel()] = True
    return active & touched[tri].any(axis=1)


def repair_columns(triangles: np.ndarray, active: np.ndarray,
                   build: Callable[[np.ndarray, object, bool], object],
                   limits: RepairLimits = RepairLimits(),
                   prune: Callable[[np.ndarray], tuple] | None = None,
                   max_rounds: int = REPAIR_MAX_ROUNDS, enabled: bool = True,
                   checkpoint: Callable[[], None] | None = None) -> RepairResult:
    """Lay out the columns, judge their cells, leave out the base triangles of rejected cells, build.

    Parameters
    ----------
    triangles : (t, 3) int64
        The footprint's base triangles.
    active : (t,) bool
        Those to mesh (not changed).
    build : callable
        ``build(active, previous, with_cells)`` returns an object whose
        ``layout`` is the :class:`mesher.layout.ColumnLayout` of the active
        triangles (in the order of ``np.flatnonzero(active)``); with
        ``with_cells`` also its cells (see :mod:`mesher.assembly`).
        ``previous`` is None the first time, then that first layout, over a
        superset of ``active``, whose column heights the new build must keep.
        Only the last build has cells.
    limits : RepairLimits
    prune : callable, optional
        ``prune(active) -> (active, dropped, n_pieces)``, applied after each
        repair (e.g. to drop pieces cut off by it).
    max_rounds : int
        Rounds of leaving out and judging again at most; cells still failing
        after them stay.
    enabled : bool
        False: judge once, leave nothing out.
    checkpoint : callable, optional
        Called between the steps (layout, judgements, rounds, the final
        build); raises to stop (Cancel).

    Returns
    -------
    RepairResult

    Raises
    ------
    NoVolumeError
        Nothing is left.
    """
    tri = triangles
    active = active.copy()
    rejected = np.zeros(len(tri), dtype=bool)
    dropped = np.zeros(0, dtype=np.int64)
    n_pieces = None
    fluent = limits.fluent()
    worst = {name: np.zeros(len(tri)) for name in ("foam_skewness", "foam_non_orthogonality_deg", *fluent)}

    # Round 0: every column. Fluent's metrics depend on the cell alone and
    # the cells that stay never move, so they are judged here only.
    check = checkpoint or (lambda: None)
    first = build(active, None, False)
    check()
    rows = np.flatnonzero(active)
    bad_tri, judged = _judge_fluent(first.layout, rows, fluent, worst)
    check()
    # OpenFOAM's face checks see every face in the first round: a face
    # between two regular cells can still be skewed (seen on the NIOSH pair).
    bad_tri = np.union1d(bad_tri, _judge_faces(first.layout, rows, None, limits, worst))
    check()
    if not enabled or len(bad_tri) == 0:
        return RepairResult(build(active, first, True), active, rejected, dropped, n_pieces, 0, worst, judged)

    # Later rounds: leave out the rejected triangles, then judge again only the
    # faces that can have changed, those of the cells next to the cut, over
    # them and one ring around (so each of their faces has both its cells).
    attempt = 0
    while len(bad_tri) and attempt < max_rounds:
        check()
        attempt += 1
        rejected[bad_tri] = True
        before = active.copy()
        active[bad_tri] = False
        if prune is not None:
            active, more, n_pieces = prune(active)
            dropped = np.union1d(dropped, more)
        if not active.any():
            raise NoVolumeError("no volume left after leaving out the cells that the quality checks reject")
        recheck = _with_neighbours(tri, active, np.flatnonzero(before & ~active))
        if not recheck.any():
            break
        worst["foam_skewness"][recheck] = 0.0
        worst["foam_non_orthogonality_deg"][recheck] = 0.0
        region = _with_neighbours(tri, active, np.flatnonzero(recheck))
        local_rows = np.flatnonzero(region)
        bad_tri = _judge_faces(build(region, first, False).layout, local_rows, recheck[local_rows], limits, worst)
    check()
    return RepairResult(build(active, first, True), active, rejected, dropped, n_pieces, attempt, worst, judged)
