"""Hit selection: which crossing of each ray bounds the volume (paper 2.3).

The paper trims the headform by hand so that each ray meets each surface once.
pentamesh takes closed or thick surfaces as they are:

* surface 1 is its last crossing (the one facing surface 2: the front of a
  closed head);
* surface 2 is its first crossing above that, and for a closed shell (a mask
  with wall thickness) it must be a crossing into the shell (its inner side);
  finding the way out of the shell first means surface 1 lies inside the wall:
  contact.

Rays that cross a surface more often than an open sheet (once) or a closed
surface (twice) does are folds (the nose or chin seen along z): they are
counted and kept out rather than meshed as tangled columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .project import RayHits

#: Status code of each column.
VALID, NO_SURFACE1, NO_SURFACE2, FOLD1, FOLD2, CONTACT, THIN = range(7)
STATUS_NAMES = ("valid", "no_surface1", "no_surface2", "fold_surface1", "fold_surface2", "contact", "thin")


@dataclass(frozen=True)
class Columns:
    """The two bounding heights of every column and why a column is left out.

    Attributes
    ----------
    z1, z2 : (c,) float64
        Heights of surface 1 and surface 2 (mm, local frame); NaN where absent.
    status : (c,) int8
        One of :data:`STATUS_NAMES` by index; ``VALID`` columns are meshed.
    hits1, hits2 : (c,) int64
        Number of crossings of each ray with each surface.
    triangle1, triangle2 : (c,) int64
        The triangle of each surface the bounding crossing lies on (-1 if none).
    """

    z1: np.ndarray
    z2: np.ndarray
    status: np.ndarray
    hits1: np.ndarray
    hits2: np.ndarray
    triangle1: np.ndarray
    triangle2: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        return self.status == VALID

    @property
    def thickness(self) -> np.ndarray:
        return self.z2 - self.z1


def select_columns(hits1: RayHits, hits2: RayHits, closed1: bool, closed2: bool,
                   outward1: int, outward2: int, min_thickness_mm: float) -> Columns:
    """Pick the bounding crossings of each ray and classify the column.

    Parameters
    ----------
    hits1, hits2 : RayHits
        Crossings with surface 1 and surface 2, for the same queries.
    closed1, closed2 : bool
        Whether each surface is closed (watertight).
    outward1, outward2 : int
        +1 if a closed surface's normals point outward, -1 if inward.
    min_thickness_mm : float
        Columns with a smaller gap are ``THIN``.

    Returns
    -------
    Columns
    """
    n = hits1.n_queries
    c1, c2 = hits1.counts(), hits2.counts()
    s1 = hits1.starts()
    z1 = np.full(n, np.nan)
    has1 = c1 > 0
    last1 = s1[1:][has1] - 1
    z1[has1] = hits1.z[last1]
    triangle1 = np.full(n, -1, dtype=np.int64)
    triangle1[has1] = hits1.triangle[last1]
    facing1 = np.zeros(n, dtype=np.int8)
    facing1[has1] = hits1.facing[last1] * outward1

    # First crossing of surface 2 above surface 1 in each column.
    above = hits2.z > np.where(np.isnan(z1), np.inf, z1)[hits2.query]
    n_above = np.bincount(hits2.query[above], minlength=n)
    first_rows = np.flatnonzero(above)
    uq, first_index = np.unique(hits2.query[above], return_index=True)
    z2 = np.full(n, np.nan)
    facing2 = np.zeros(n, dtype=np.int8)
    z2[uq] = hits2.z[first_rows[first_index]]
    triangle2 = np.full(n, -1, dtype=np.int64)
    triangle2[uq] = hits2.triangle[first_rows[first_index]]
    facing2[uq] = hits2.facing[first_rows[first_index]] * outward2

    status = np.full(n, VALID, dtype=np.int8)
    thickness = z2 - z1
    # Later rules override earlier ones where several apply.
    status[c2 == 0] = NO_SURFACE2
    # Surface 2 only at or below surface 1: contact (a mask pressed into the skin).
    status[(c2 > 0) & (n_above == 0)] = CONTACT
    if closed2:
        # Leaving the shell first means surface 1 is inside the wall. Parts of
        # the shell below surface 1 (a seal flap inside the head) do not matter.
        status[(n_above > 0) & (facing2 > 0)] = CONTACT
        folded2 = n_above > 2
    else:
        folded2 = c2 > 1
    valid_now = status == VALID
    status[valid_now & (thickness < min_thickness_mm)] = THIN
    # Folds only matter where the other surface is there too.
    status[has1 & folded2] = FOLD2
    folded1 = c1 > (2 if closed1 else 1)
    if closed1:
        folded1 |= has1 & (facing1 < 0)
    status[folded1 & (c2 > 0)] = FOLD1
    status[~has1] = NO_SURFACE1
    return Columns(z1, z2, status, c1.astype(np.int64), c2.astype(np.int64), triangle1, triangle2)


def facing_sheets(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m,) int64: the sheet of each triangle, -1 for triangles seen edge-on.

    A sheet is a connected piece of the surface whose triangles all face the
    same way along z (the normal's z component has one sign); silhouette
    edges, where a surface turns away from the rays, separate sheets. Two
    neighbouring columns whose bounding crossings lie on different sheets take
    the surface from different layers of it (a seal flap in one column, the
    cup behind it in the other): no wedge may join them.
    """
    from .components import connected_components
    from .edges import edge_incidence

    p = points[triangles]
    nz = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    sign = np.sign(nz).astype(np.int8)
    m = len(triangles)
    _, inverse, _ = edge_incidence(triangles, len(points))
    flat = inverse.ravel()
    order = np.argsort(flat, kind="stable")
    sorted_edges = flat[order]
    pair = sorted_edges[1:] == sorted_edges[:-1]
    a, b = order[:-1][pair] // 3, order[1:][pair] // 3
    same = (sign[a] == sign[b]) & (sign[a] != 0)
    labels = connected_components(m, a[same], b[same])
    labels[sign == 0] = -1
    return labels
