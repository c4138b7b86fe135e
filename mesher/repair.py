"""Leave out the columns whose cells a solver would reject: one loop for every mesher.

The mesh is built once. Its cells are judged by OpenFOAM's face checks
(:func:`mesher.foam_checks.foam_cell_worst`: skewness and non-orthogonality,
what ``checkMesh`` rejects) and, optionally, by Fluent's cell metrics
(equiangle skewness, aspect ratio, squish; :func:`mesher.quality.cell_quality`).
The base triangles under a rejected cell are left out and the mesh is rebuilt
over the rest by the caller's ``build(active, previous)``, which keeps the
heights of the columns that stay (no re-levelling, no re-smoothing): the kept
cells do not move, so

* their Fluent metrics (which depend on the cell alone) stay as they were and
  are judged once, in the first round;
* only the faces of the cells next to what was cut out can change (they may
  have become boundary faces), and only those are checked again, on a build
  of just those cells and one ring of neighbours around them; the whole mesh
  is built again once, after the last round.

Cells that are regular by construction (gentle level slopes, heights neither
thin nor tall against the cell's width, see :func:`regular_cells`) skip the
Fluent metrics; OpenFOAM's face checks see every face of the first build,
since a face between two regular cells can still be skewed. The worst
figures are tracked per base triangle, so the maxima reported are those of the
final mesh.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import NoVolumeError
from .foam_checks import FOAM_MAX_NON_ORTHOGONALITY_DEG, FOAM_MAX_SKEWNESS, foam_cell_worst
from .indexing import index_dtype
from .tolerances import (REGULAR_MAX_HEIGHT_CELLS, REGULAR_MAX_SLOPE, REGULAR_MIN_HEIGHT_CELLS,
                         REPAIR_MAX_FOAM_SKEWNESS, REPAIR_MAX_ROUNDS)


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


def regular_cells(points: np.ndarray, wedges: np.ndarray) -> np.ndarray:
    """(k,) bool: wedges with vertical sides that no check can reject.

    A wedge is regular when its bottom and top slope at most
    ``REGULAR_MAX_SLOPE`` along each base edge and its three side edges are
    between ``REGULAR_MIN_HEIGHT_CELLS`` and ``REGULAR_MAX_HEIGHT_CELLS``
    times its longest base edge: its angles, its aspect ratio and the offset
    of its centre from its faces are then bounded. Faces between two regular
    cells are left unjudged; a face with a suspect cell on either side is judged.

    Parameters
    ----------
    points : (n, 3) float64
    wedges : (k, 6) int64

    Returns
    -------
    (k,) bool
    """
    ok = np.empty(len(wedges), dtype=bool)
    x, y, z = (np.ascontiguousarray(points[:, axis]) for axis in range(3))
    for start in range(0, len(wedges), REGULAR_BLOCK_CELLS):
        block = slice(start, start + REGULAR_BLOCK_CELLS)
        ok[block] = _regular_block(x, y, z, np.ascontiguousarray(wedges[block].T))
    return ok


#: Cells per block of :func:`regular_cells`: bounded temporaries, cache-sized.
REGULAR_BLOCK_CELLS = 65536


def _regular_block(x, y, z, columns) -> np.ndarray:
    """:func:`regular_cells` of one block; ``columns`` (6, b) are its wedges' nodes by slot."""
    zz = np.take(z, columns)  # (6, b)
    xb, yb = np.take(x, columns[:3]), np.take(y, columns[:3])
    length2 = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        dx, dy = xb[a] - xb[b], yb[a] - yb[b]
        length2.append(dx * dx + dy * dy)
    size2 = np.maximum(np.maximum(length2[0], length2[1]), length2[2])
    heights = zz[3:] - zz[:3]  # (3, b)
    low, high = heights.min(axis=0), heights.max(axis=0)
    ok = low * low >= REGULAR_MIN_HEIGHT_CELLS ** 2 * size2
    ok &= high * high <= REGULAR_MAX_HEIGHT_CELLS ** 2 * size2
    slope2 = REGULAR_MAX_SLOPE ** 2
    for (a, b), l2 in zip(((0, 1), (1, 2), (2, 0)), length2):
        limit = slope2 * l2
        for shift in (0, 3):
            dz = zz[a + shift] - zz[b + shift]
            ok &= dz * dz <= limit
    return ok


#: Fields of a build that hold its cells and faces (see ``build`` in :func:`repair_columns`).
CELL_FIELDS = ("local_points", "wedges", "cell_zone", "cell_layer", "cell_column", "face_sets", "topology")


def heights_only(built):
    """A build (a dataclass) without its cells and faces: what later builds over fewer columns reuse."""
    names = {f.name for f in dataclasses.fields(built)}
    return dataclasses.replace(built, **{name: None for name in CELL_FIELDS if name in names})


def _fluent_metrics(points: np.ndarray, wedges: np.ndarray, names) -> dict:
    """Fluent's cell-local metrics of some wedges (no neighbour terms)."""
    from .quality import cell_quality
    from .topology import FaceTopology

    none = np.zeros(0, dtype=np.int64)
    no_faces = FaceTopology(np.zeros((0, 3), np.int64), none, none, none, np.zeros((0, 4), np.int64), none, none, none, 0)
    quality = cell_quality(points, wedges, topology=no_faces)
    return {name: getattr(quality, name) for name in names}


def _with_neighbours(tri: np.ndarray, active: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(t,) bool: active triangles sharing a node with any of ``rows`` (including them)."""
    touched = np.zeros(int(tri.max()) + 1, dtype=bool)
    touched[tri[rows].ravel()] = True
    return active & touched[tri].any(axis=1)


def repair_columns(triangles: np.ndarray, active: np.ndarray,
                   build: Callable[[np.ndarray, object], object],
                   limits: RepairLimits = RepairLimits(),
                   prune: Callable[[np.ndarray], tuple] | None = None,
                   max_rounds: int = REPAIR_MAX_ROUNDS, enabled: bool = True) -> RepairResult:
    """Build, judge, leave out the base triangles of rejected cells, rebuild.

    Parameters
    ----------
    triangles : (t, 3) int64
        The footprint's base triangles.
    active : (t,) bool
        Those to mesh (not changed).
    build : callable
        ``build(active, previous)`` returns a dataclass with ``local_points``
        (n, 3), ``wedges`` (k, 6), ``topology`` (FaceTopology) and
        ``cell_column`` (k,) (the index of each cell's base triangle among
        ``np.flatnonzero(active)``). ``previous`` is None the first time,
        then the first build, over a superset of ``active``, whose column
        heights the new build must keep; once judged, the first build's
        :data:`CELL_FIELDS` are dropped (:func:`heights_only`). Later builds
        are of small regions around each cut, and of the whole mesh once at
        the end.
    limits : RepairLimits
    prune : callable, optional
        ``prune(active) -> (active, dropped, n_pieces)``, applied after each
        repair (e.g. to drop pieces cut off by it).
    max_rounds : int
        Rounds of leaving out and judging again at most; cells still failing
        after them stay.
    enabled : bool
        False: build and judge once, leave nothing out.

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

    def judge_faces(built, rows, cells):
        """Record the worst face figures per base triangle; return the triangles next to a rejected face."""
        # Base triangle of each cell, in the narrowest index type.
        cell_tri = rows.astype(index_dtype(len(tri), 0))[built.cell_column]
        around = foam_cell_worst(built.local_points, built.wedges, built.topology, cells,
                                 groups=cell_tri, n_groups=len(tri))
        np.maximum(worst["foam_skewness"], around.skewness, out=worst["foam_skewness"])
        np.maximum(worst["foam_non_orthogonality_deg"], around.non_orthogonality_deg,
                   out=worst["foam_non_orthogonality_deg"])
        return around.bad_cells(limits.foam_skewness, limits.foam_non_orthogonality_deg)

    # Round 0: the whole mesh. Fluent's metrics depend on the cell alone and
    # the cells that stay never move, so they are judged here only.
    first = build(active, None)
    rows = np.flatnonzero(active)
    bad = np.zeros(len(first.wedges), dtype=bool)
    judged = 0
    if fluent:
        suspects = np.flatnonzero(~regular_cells(first.local_points, first.wedges))
        judged = len(suspects)
        metrics = _fluent_metrics(first.local_points, first.wedges[suspects], fluent)
        cell_tri = rows[first.cell_column[suspects]]
        for name, limit in fluent.items():
            np.maximum.at(worst[name], cell_tri, metrics[name])
            bad[suspects[metrics[name] > limit]] = True
    # OpenFOAM's face checks see every face in the first round: a face
    # between two regular cells can still be skewed (seen on the NIOSH pair).
    bad_tri = np.union1d(rows[np.unique(first.cell_column[bad])], judge_faces(first, rows, None))
    if not enabled or len(bad_tri) == 0:
        return RepairResult(first, active, rejected, dropped, n_pieces, 0, worst, judged)
    # Later builds need only the column heights of the first: let its cells go.
    first = heights_only(first)

    # Later rounds: leave out the rejected triangles, then judge again only the
    # faces that can have changed, those of the cells next to the cut, on a
    # small build of them and one ring around (so each of their faces has
    # both its cells); the whole mesh is built once more at the end.
    attempt = 0
    while len(bad_tri) and attempt < max_rounds:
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
        local = build(region, first)
        local_rows = np.flatnonzero(region)
        cells = recheck[local_rows][local.cell_column]
        bad_tri = judge_faces(local, local_rows, cells)
    return RepairResult(build(active, first), active, rejected, dropped, n_pieces, attempt, worst, judged)
