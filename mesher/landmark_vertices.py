"""Every landmark a vertex of the skin (problem 2), so its depth is applied exactly there.

The virtual surface moves skin vertices by their depth: a landmark between
vertices gets the interpolated depth only at the vertices around it, and the
peak of the depth field, at the landmark, is cut. Here each landmark becomes a
vertex of the skin at its own position (its triangle split, see
:mod:`mesher.point_insertion`; never a vertex moved), so the depth field, exact
at the landmarks, is applied at them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .point_insertion import insert_point
from .surface import Surface


@dataclass(frozen=True)
class LandmarkVertices:
    """A skin with its landmarks as vertices.

    Attributes
    ----------
    surface : Surface
        The skin; the input's vertices first (same indices), new ones after.
    vertices : (p,) int64
        The vertex of each landmark.
    kinds : tuple of str
        How each landmark became a vertex (:class:`~mesher.point_insertion.Insertion` kinds).
    min_angle_deg : float
        Smallest angle of the triangles changed (degrees).
    origin : (m,) int64
        The input's triangle each triangle of ``surface`` lies in (a painted
        tissue region names the input's triangles).
    """

    surface: Surface
    vertices: np.ndarray
    kinds: tuple
    min_angle_deg: float
    origin: np.ndarray


def _barycentric(corners: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(k, 3) float64: barycentric coordinates of ``point`` (3,) in triangles (k, 3, 3), in their planes."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    v0, v1, v2 = b - a, c - a, point - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    denom = np.where(np.abs(d00 * d11 - d01 * d01) > 0, d00 * d11 - d01 * d01, 1e-300)
    v = (d11 * d20 - d01 * d21) / denom
    w = (d00 * d21 - d01 * d20) / denom
    return np.column_stack([1.0 - v - w, v, w])


def skin_with_landmarks(face: Surface, triangles: np.ndarray, positions: np.ndarray) -> LandmarkVertices:
    """Insert every landmark into the skin as a vertex.

    Parameters
    ----------
    face : Surface
        The skin (mm).
    triangles : (p,) int64
        The face triangle each landmark lies on.
    positions : (p, 3) float64
        The landmarks (mm), on their triangles.

    Returns
    -------
    LandmarkVertices
    """
    points, tri = face.points, face.triangles
    origin = np.arange(len(tri))  # the face triangle each current row lies in
    vertices, kinds, angles = [], [], []
    for t0, point in zip(np.asarray(triangles, dtype=np.int64), np.asarray(positions, dtype=np.float64)):
        # The fan of an earlier landmark near an edge of t0 reaches a sliver into t0
        # from its neighbour: look in the rows from t0 and its edge neighbours.
        near = np.flatnonzero((np.isin(face.triangles, face.triangles[t0]).sum(axis=1) >= 2))
        rows = np.flatnonzero(np.isin(origin, near))
        bary = _barycentric(points[tri[rows]], point)
        t = int(rows[np.argmax(bary.min(axis=1))])
        step = insert_point(points, tri, t, point)
        points, tri = step.points, step.triangles
        origin = origin[step.parent]
        vertices.append(step.vertex)
        kinds.append(step.kind)
        angles.append(step.min_angle_deg)
    surface = Surface(points, tri, name=face.name, source=face.source, units=face.units, cleanup=face.cleanup)
    return LandmarkVertices(surface, np.array(vertices, dtype=np.int64), tuple(kinds), float(min(angles, default=180.0)),
                            origin.astype(np.int64))
