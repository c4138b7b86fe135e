"""Node distribution along a column (paper section 2.3).

Every column of a connected wedge mesh must have the same number of layers:
a wedge joins the same two levels of its three columns. So each rule picks one
layer count for the whole mesh and then places the nodes of each column
between its two surfaces, the end nodes on the surfaces.

* :class:`UniformCount` - the paper's uniform number of nodes (its default).
* :class:`UniformSpacing` - the paper's uniform spacing: layers no thicker
  than the spacing where the gap is thickest (the count is the thickest gap
  over the spacing, rounded up); thinner columns get proportionally thinner
  layers, since a varying count would need pyramids or tetrahedra.
* :class:`Graded` - boundary layers: a first layer height and a growth ratio at
  either surface, the rest uniform (the paper's CFD zone III).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

#: A layer count beyond this is refused as absurd for a layered mesh.
MAX_LAYERS = 1000


def _check_count(n, what="layer count"):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not (1 <= n <= MAX_LAYERS):
        raise ParameterError(f"{what} {n!r}; expected a whole number from 1 to {MAX_LAYERS}")


@dataclass(frozen=True)
class UniformCount:
    """``n`` layers of equal height in every column."""

    n: int = 5

    def __post_init__(self):
        _check_count(self.n)

    def n_layers(self, thickness_mm: np.ndarray) -> int:
        return int(self.n)

    def offsets(self, thickness_mm: np.ndarray, n_layers: int) -> np.ndarray:
        """(c, n + 1) float64: node heights above surface 1 (mm)."""
        return np.asarray(thickness_mm, dtype=np.float64)[:, None] * (np.arange(n_layers + 1) / n_layers)

    def describe(self) -> dict:
        return {"rule": "uniform-count", "layers": int(self.n)}


@dataclass(frozen=True)
class UniformSpacing:
    """Layers at most ``spacing_mm`` thick; the count follows the thickest column."""

    spacing_mm: float = 1.0

    def __post_init__(self):
        if not (np.isfinite(self.spacing_mm) and self.spacing_mm > 0):
            raise ParameterError(f"layer spacing {self.spacing_mm} mm; expected a positive number")

    def n_layers(self, thickness_mm: np.ndarray) -> int:
        thickest = float(np.max(thickness_mm)) if len(thickness_mm) else 0.0
        n = max(1, math.ceil(thickest / self.spacing_mm - 1e-9))
        if n > MAX_LAYERS:
            raise ParameterError(
                f"spacing {self.spacing_mm} mm over a gap of up to {thickest:.4g} mm needs {n} layers; "
                f"at most {MAX_LAYERS} are supported (use a larger spacing)"
            )
        return n

    def offsets(self, thickness_mm, n_layers):
        return UniformCount(n_layers).offsets(thickness_mm, n_layers)

    def describe(self) -> dict:
        return {"rule": "uniform-spacing", "spacing_mm": float(self.spacing_mm)}


@dataclass(frozen=True)
class Graded:
    """Boundary layers growing from ``first_mm`` by ``growth``, the rest uniform.

    In each column of thickness ``t`` the first ``m`` layers (from ``side``)
    have heights ``first_mm * growth**k`` and the other ``n - m`` layers share
    what is left equally; ``m`` is the largest count (at most ``n_graded``)
    for which the graded layers stay no thicker than the uniform ones, so the
    heights never shrink away from the surface. Columns thinner than
    ``n * first_mm`` get ``n`` equal layers.

    Attributes
    ----------
    first_mm : float
        Height of the layer on the surface (mm).
    growth : float
        Ratio of each graded layer to the one before (>= 1).
    n : int
        Layers in every column.
    side : {"bottom", "top"}
        Surface 1 (``"bottom"``) or surface 2 (``"top"``) carries the first layer.
    n_graded : int, optional
        At most this many graded layers (default: all but one).
    """

    first_mm: float
    growth: float = 1.2
    n: int = 10
    side: str = "bottom"
    n_graded: int | None = None

    def __post_init__(self):
        _check_count(self.n)
        if not (np.isfinite(self.first_mm) and self.first_mm > 0):
            raise ParameterError(f"first layer height {self.first_mm} mm; expected a positive number")
        if not (np.isfinite(self.growth) and 1.0 <= self.growth <= 10.0):
            raise ParameterError(f"growth ratio {self.growth}; expected a number from 1 to 10")
        if self.side not in ("bottom", "top"):
            raise ParameterError(f"graded side {self.side!r}; expected 'bottom' or 'top'")
        if self.n_graded is not None:
            _check_count(self.n_graded, "graded layer count")

    def n_layers(self, thickness_mm) -> int:
        return int(self.n)

    def offsets(self, thickness_mm, n_layers):
        t = np.asarray(thickness_mm, dtype=np.float64)
        n = n_layers
        limit = n - 1 if self.n_graded is None else min(self.n_graded, n - 1)
        k = np.arange(n)
        graded_heights = self.first_mm * self.growth ** k  # (n,)
        prefix = np.concatenate([[0.0], np.cumsum(graded_heights)])  # prefix[m]: m graded layers
        best_m = np.zeros(len(t), dtype=np.int64)
        for m in range(1, limit + 1):
            uniform = (t - prefix[m]) / (n - m)
            ok = uniform >= graded_heights[m - 1] - 1e-12
            best_m = np.where(ok & (best_m == m - 1), m, best_m)
        heights = np.empty((len(t), n))
        uniform = (t - prefix[best_m]) / (n - best_m)
        graded_mask = k[None, :] < best_m[:, None]
        heights[:] = uniform[:, None]
        heights = np.where(graded_mask, graded_heights[None, :], heights)
        thin = t < n * self.first_mm
        heights[thin] = (t[thin] / n)[:, None]
        if self.side == "top":
            heights = heights[:, ::-1]
        offsets = np.concatenate([np.zeros((len(t), 1)), np.cumsum(heights, axis=1)], axis=1)
        offsets[:, -1] = t  # end node exactly on surface 2
        return offsets

    def describe(self) -> dict:
        return {"rule": "graded", "first_mm": float(self.first_mm), "growth": float(self.growth),
                "layers": int(self.n), "side": self.side, "n_graded": self.n_graded}


#: Layer rules by the names their dict form gives (:mod:`mesher.settings_json`).
LAYER_RULES = {cls.__name__: cls for cls in (UniformCount, UniformSpacing, Graded)}


def cap_wall_layers(offsets: np.ndarray, cap_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Limit the height of the first and last layer of each column.

    A tall cell on a steep surface has a boundary face whose centre lies far
    to the side of the cell centre: OpenFOAM's boundary skewness grows like
    ``2.5 tan(slope)`` once the layer is much taller than the cell is wide,
    and passes checkMesh's limit of 4 near 58 degrees. Keeping the layers on
    the surfaces no taller than about two cell widths bounds it below 2 at any
    slope. The levels in between are stretched linearly to fill the rest, so
    their order (and every wedge's sign) is kept.

    Parameters
    ----------
    offsets : (c, n + 1) float64
        Node heights above surface 1 (mm), increasing, ``offsets[:, 0] == 0``.
    cap_mm : (c,) float64
        Largest first and last layer height in each column (mm).

    Returns
    -------
    offsets : (c, n + 1) float64
    capped : (c,) bool
        Columns that were changed.
    """
    offsets = np.array(offsets, dtype=np.float64, copy=True)
    n = offsets.shape[1] - 1
    if n < 3:
        return offsets, np.zeros(len(offsets), dtype=bool)
    t = offsets[:, -1]
    first = offsets[:, 1]
    last = t - offsets[:, -2]
    new_first = np.minimum(first, cap_mm)
    new_last = np.minimum(last, cap_mm)
    capped = (new_first < first) | (new_last < last)
    old_lo, old_hi = offsets[:, 1], offsets[:, -2]
    new_lo, new_hi = new_first, t - new_last
    span = np.where(old_hi > old_lo, old_hi - old_lo, 1.0)
    inner = new_lo[:, None] + (offsets[:, 1:-1] - old_lo[:, None]) * ((new_hi - new_lo) / span)[:, None]
    offsets[capped, 1:-1] = inner[capped]
    return offsets, capped


def column_levels(z_bottom: np.ndarray, z_top: np.ndarray, rule, n_layers: int | None = None,
                  wall_cap_mm: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Node heights of every column between two surfaces.

    Parameters
    ----------
    z_bottom, z_top : (c,) float64
        Heights of surface 1 and surface 2 in each column (mm), ``z_top > z_bottom``.
    rule : UniformCount, UniformSpacing or Graded
    n_layers : int, optional
        Override the rule's count (used when zones must agree).
    wall_cap_mm : (c,) float64, optional
        Largest height of the layers on the two surfaces (see :func:`cap_wall_layers`).

    Returns
    -------
    levels : (c, n + 1) float64
        Height of each node, level 0 on surface 1 and level n on surface 2.
    capped : (c,) bool
        Columns whose wall layers were capped.
    """
    thickness = np.asarray(z_top, dtype=np.float64) - np.asarray(z_bottom, dtype=np.float64)
    n = rule.n_layers(thickness) if n_layers is None else n_layers
    offsets = rule.offsets(thickness, n)
    capped = np.zeros(len(thickness), dtype=bool)
    if wall_cap_mm is not None:
        offsets, capped = cap_wall_layers(offsets, np.broadcast_to(wall_cap_mm, thickness.shape))
    levels = np.asarray(z_bottom, dtype=np.float64)[:, None] + offsets
    levels[:, -1] = z_top
    return levels, capped
