"""The respirator's walls over each column: inner and outer side of a shell.

A respirator is given as one file, either

* a **closed shell** with wall thickness (a printable mask): along a z-ray
  above the headform the crossings alternate "into the wall" (the inner side,
  facing the head) and "out of the wall" (the outer side); or
* an **open surface** (one side of the medium): it is the inner side, and the
  outer side is the surface offset away from the head by a thickness.

Instead of two new triangle surfaces, the walls are heights on the footprint's
columns: wall ``k`` of a column runs from ``bottom[:, k]`` (inner side) to
``top[:, k]`` (outer side). What real masks showed, and the rules here:

* **Several walls per column.** The NIOSH "Invert" mask has an inward-turned
  sealing lip: around the rim a ray crosses the lip and then the cup (four
  crossings above the skin). Walls are counted **from the top**: the topmost
  wall (the cup) goes to the last slot, the lip to the one below, so a slot
  holds the same sheet of the mask on both sides of the lip's edge and the
  interfaces stay continuous. With more walls than slots, the lowest walls are
  merged into the lowest slot (air never passes through medium), and the
  columns are counted.
* **Walls that touch.** Where two walls have less than ``min_gap_mm`` of air
  between them (where the lip joins the cup), both keep their slots and the
  upper one is *joined*: it starts at the lower one's outer side, and the air
  slot between them is medium. So the air above the lip ends where the lip
  meets the cup, on every column: no slot passes from above the lip to below
  it through the junction.
* **Contact.** Where the skin lies inside a wall (the lip pressed into the
  head), the wall starts at the skin: ``bottom`` is the head height and
  ``contact`` is set. A wall whose inner side is less than ``min_gap_mm``
  above the skin is also ``contact`` (the air gap is too thin to mesh).
  A wall whose outer side is less than ``min_gap_mm + min_wall_mm`` above the
  skin is buried and left out.
* **Thin walls.** Where the shell closes (its rim, the valve hole's edge) the
  wall thickness goes to zero; walls thinner than ``min_wall_mm`` are widened
  to it about their middle, so that no wedge is flat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .project import RayHits

#: Steepest surface (|n_z| at least this) an open respirator is offset along z;
#: steeper triangles get the thickness of this slope (about 78 degrees).
MIN_OFFSET_NORMAL_Z = 0.2


@dataclass(frozen=True)
class Walls:
    """Respirator walls above the head in each column, right-aligned in slots.

    Attributes
    ----------
    bottom, top : (c, w) float64
        Inner and outer side of the wall in each slot (mm, local frame); NaN
        where the slot is empty. Slot ``w - 1`` is the topmost wall.
    present : (c, w) bool
    contact : (c, w) bool
        The wall starts at (or too near) the skin; ``bottom`` is then the head
        height and the air gap below it is not meshed as air.
    n_walls : (c,) int64
        Walls found above the head (after joining touching walls).
    merged : (c,) bool
        Columns with more walls than slots (the lowest were merged).
    malformed : (c,) bool
        Columns whose crossings do not alternate in and out (a torn or
        self-intersecting shell); they have no walls.
    widened : (c, w) bool
        Walls thinner than ``min_wall_mm`` that were widened.
    joined : (c, w) bool
        The wall starts at the outer side of the wall in the slot below (less
        than ``min_gap_mm`` of air between them); ``bottom`` is that height.
    """

    bottom: np.ndarray
    top: np.ndarray
    present: np.ndarray
    contact: np.ndarray
    n_walls: np.ndarray
    merged: np.ndarray
    malformed: np.ndarray
    widened: np.ndarray
    joined: np.ndarray

    @property
    def n_slots(self) -> int:
        return self.bottom.shape[1]

    def counts(self) -> dict:
        """Column counts for the report."""
        return {
            "with_respirator": int(self.present.any(axis=1).sum()),
            "contact": int((self.contact & self.present).any(axis=1).sum()),
            "walls_joined": int(self.joined.any(axis=1).sum()),
            "walls_merged": int(self.merged.sum()),
            "malformed": int(self.malformed.sum()),
            "walls_widened": int(self.widened.sum()),
            "max_walls": int(self.n_walls.max(initial=0)),
        }


def _walls_from_pairs(bottom_k, top_k, contact_k, z_head, max_walls, min_gap_mm, min_wall_mm,
                      malformed) -> Walls:
    """Join touching walls, merge extras, drop buried walls, right-align into slots.

    ``bottom_k``, ``top_k`` : (c, K) walls from the bottom (NaN where there are fewer).
    """
    n_cols, k_max = bottom_k.shape
    bottom = bottom_k.copy()
    top = top_k.copy()
    contact = contact_k.copy()
    present = ~np.isnan(bottom)
    # Walls separated by too thin an air gap are joined: the upper one starts
    # at the lower one's outer side (a loop over wall ranks, not cells).
    joined = np.zeros_like(present)
    for k in range(1, k_max):
        joined[:, k] = present[:, k] & present[:, k - 1] & (bottom[:, k] - top[:, k - 1] < min_gap_mm)
        bottom[joined[:, k], k] = top[joined[:, k], k - 1]
    # Buried walls (outer side hardly above the skin) are left out; inner sides
    # too near the skin start at the skin.
    buried = present & (top - z_head[:, None] < min_gap_mm + min_wall_mm)
    present &= ~buried
    joined[:, 1:] &= present[:, :-1]
    joined &= present
    near = present & ~joined & (bottom - z_head[:, None] < min_gap_mm)
    contact = (contact | near) & present
    bottom = np.where(contact, z_head[:, None], bottom)
    # Compact the walls of each column to the top (stable: keeps their order).
    order = np.argsort(present, axis=1, kind="stable")
    bottom = np.take_along_axis(bottom, order, axis=1)
    top = np.take_along_axis(top, order, axis=1)
    contact = np.take_along_axis(contact, order, axis=1)
    joined = np.take_along_axis(joined, order, axis=1)
    present = np.take_along_axis(present, order, axis=1)
    n_walls = present.sum(axis=1)
    if k_max < max_walls:
        pad = max_walls - k_max
        bottom = np.pad(bottom, ((0, 0), (pad, 0)), constant_values=np.nan)
        top = np.pad(top, ((0, 0), (pad, 0)), constant_values=np.nan)
        contact = np.pad(contact, ((0, 0), (pad, 0)))
        joined = np.pad(joined, ((0, 0), (pad, 0)))
        present = np.pad(present, ((0, 0), (pad, 0)))
    merged = n_walls > max_walls
    w = max_walls
    if merged.any():
        # The lowest kept slot takes the bottom (and contact) of the lowest wall.
        lowest = np.argmax(present, axis=1)
        rows = np.flatnonzero(merged)
        first_kept = bottom.shape[1] - w
        bottom[rows, first_kept] = bottom[rows, lowest[rows]]
        contact[rows, first_kept] = contact[rows, lowest[rows]]
        joined[rows, first_kept] = False
    bottom, top = bottom[:, -w:].copy(), top[:, -w:].copy()
    contact, present, joined = contact[:, -w:].copy(), present[:, -w:].copy(), joined[:, -w:].copy()
    # Widen thin walls about their middle (the shell's closing edges).
    thickness = top - bottom
    widened = present & (thickness < min_wall_mm)
    middle = 0.5 * (top + bottom)
    lo = np.maximum(middle - 0.5 * min_wall_mm, z_head[:, None])
    lo = np.where(joined, bottom, lo)
    bottom = np.where(widened, lo, bottom)
    top = np.where(widened, lo + min_wall_mm, top)
    for k in range(1, w):  # a joined wall starts where the (maybe widened) wall below ends
        rows = joined[:, k]
        bottom[rows, k] = top[rows, k - 1]
        top[rows, k] = np.maximum(top[rows, k], bottom[rows, k] + min_wall_mm)
    bottom[~present] = np.nan
    top[~present] = np.nan
    contact &= present
    joined &= present
    return Walls(bottom, top, present, contact, n_walls.astype(np.int64), merged, malformed, widened, joined)


def _above_head(hits: RayHits, z_head: np.ndarray):
    """Rows of the hits above each column's head height and their rank there."""
    head = np.where(np.isnan(z_head), np.inf, z_head)
    rows = np.flatnonzero(hits.z > head[hits.query])
    q = hits.query[rows]
    starts = np.searchsorted(q, np.arange(hits.n_queries))
    rank = np.arange(len(rows)) - starts[q]
    return rows, q, rank


def shell_walls(hits: RayHits, z_head: np.ndarray, outward: int, max_walls: int = 2,
                min_gap_mm: float = 0.5, min_wall_mm: float = 0.3) -> Walls:
    """Walls of a closed shell above the head in every column.

    Parameters
    ----------
    hits : RayHits
        Crossings of the columns' rays with the shell (seams already closed,
        see :func:`mesher.project.close_shell_seams`).
    z_head : (c,) float64
        Head height of each column (mm); NaN: no head (all crossings count).
    outward : int
        +1 if the shell's normals point out of the material, -1 if in.
    max_walls : int
        Slots: the most walls one column keeps (see the module docstring).
    min_gap_mm, min_wall_mm : float
        Thinnest air gap and wall (mm).

    Returns
    -------
    Walls
    """
    _check(max_walls, min_gap_mm, min_wall_mm)
    n = hits.n_queries
    head = np.where(np.isnan(z_head), -np.inf, z_head)
    rows, q, rank = _above_head(hits, z_head)
    leaving = hits.facing[rows] * outward > 0
    # A first crossing that leaves the material means the skin lies inside the wall.
    first = rank == 0
    starts_inside = np.zeros(n, dtype=bool)
    starts_inside[q[first]] = leaving[first]
    position = rank + starts_inside[q]
    role_ok = leaving == (position % 2 == 1)
    count = np.bincount(q, minlength=n) + starts_inside
    malformed = np.zeros(n, dtype=bool)
    malformed[q[~role_ok]] = True
    malformed |= count % 2 == 1
    k_max = max(int(count.max(initial=0)) // 2, 1)
    bottom = np.full((n, k_max), np.nan)
    top = np.full((n, k_max), np.nan)
    good = ~malformed[q]
    wall = position // 2
    enter = good & ~leaving
    leave = good & leaving
    bottom[q[enter], wall[enter]] = hits.z[rows[enter]]
    top[q[leave], wall[leave]] = hits.z[rows[leave]]
    contact = np.zeros((n, k_max), dtype=bool)
    inside_cols = np.flatnonzero(starts_inside & ~malformed)
    bottom[inside_cols, 0] = head[inside_cols]
    contact[inside_cols, 0] = True
    return _walls_from_pairs(bottom, top, contact, np.where(np.isnan(z_head), -np.inf, z_head),
                             max_walls, min_gap_mm, min_wall_mm, malformed)


def offset_walls(hits: RayHits, z_head: np.ndarray, normal_z: np.ndarray, thickness_mm: float,
                 min_gap_mm: float = 0.5, min_wall_mm: float = 0.3) -> Walls:
    """One wall per column: an open surface offset away from the head.

    The surface's first crossing above the head is the inner side; the outer
    side is the surface moved by ``thickness_mm`` along its normal, which over
    a locally planar surface is ``thickness_mm / |n_z|`` higher along z.

    Parameters
    ----------
    hits : RayHits
        Crossings with the open surface.
    z_head : (c,) float64
    normal_z : (m,) float64
        z component of each triangle's unit normal.
    thickness_mm : float
        Wall thickness along the normal (mm).
    min_gap_mm, min_wall_mm : float

    Returns
    -------
    Walls
    """
    _check(1, min_gap_mm, min_wall_mm)
    if not (np.isfinite(thickness_mm) and thickness_mm > 0):
        raise ParameterError(f"respirator thickness {thickness_mm} mm; expected a positive number")
    n = hits.n_queries
    rows, q, rank = _above_head(hits, z_head)
    first = rank == 0
    bottom = np.full((n, 1), np.nan)
    top = np.full((n, 1), np.nan)
    r = rows[first]
    nz = np.maximum(np.abs(normal_z[hits.triangle[r]]), MIN_OFFSET_NORMAL_Z)
    bottom[q[first], 0] = hits.z[r]
    top[q[first], 0] = hits.z[r] + thickness_mm / nz
    head = np.where(np.isnan(z_head), -np.inf, z_head)
    return _walls_from_pairs(bottom, top, np.zeros((n, 1), dtype=bool), head,
                             1, min_gap_mm, min_wall_mm, np.zeros(n, dtype=bool))


def _check(max_walls, min_gap_mm, min_wall_mm):
    if isinstance(max_walls, bool) or not isinstance(max_walls, (int, np.integer)) or not 1 <= max_walls <= 8:
        raise ParameterError(f"respirator wall slots {max_walls!r}; expected a whole number from 1 to 8")
    for name, value in (("minimum air gap", min_gap_mm), ("minimum wall thickness", min_wall_mm)):
        if not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} {value} mm; expected a positive number")
