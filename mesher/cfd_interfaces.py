"""Where the CFD stack's interfaces and node levels go (rules 1 to 3 and 6 of :mod:`mesher.stack`).

The real interfaces of a column (head, the respirator's walls, the exterior)
come from its rays; here the virtual ones are filled in between (a screened
harmonic blend of the real heights), the respirator's steep walls are lowered
(:mod:`mesher.slope_limit`), the intervals are fitted so that none is flat or
inverted, and each slot is filled with its layers (the outside air graded from
the respirator, blended into uniform layers far from it), then smoothed along z.
"""

from __future__ import annotations

import numpy as np

from .edges import edge_incidence, split_keys
from .errors import InternalError, ParameterError
from .levels import UniformCount, column_levels
from .resources import CFD_BYTES_PER_WEDGE, check_memory
from .respirator import Walls
from .slope_limit import lower_to_slope
from .smooth import smooth_levels
from .stack_core import triangle_slopes
from .tolerances import WALL_SLOPE_MAX_LOWER_CELLS, WALL_SLOPE_MAX_LOWER_MM

#: Layer heights follow interface slopes up to this (|dz/dxy|, about 84 degrees;
#: steeper cells fail the skewness limit whatever their height).
MAX_ACROSS_SLOPE = 10.0


def edge_graph(xy: np.ndarray, triangles: np.ndarray):
    """Unique edges (e, 2) and their weights 1 / length^2 (mm^-2)."""
    n = len(xy)
    keys, _, _ = edge_incidence(triangles, n)
    edges = split_keys(keys, n)
    length2 = ((xy[edges[:, 0]] - xy[edges[:, 1]]) ** 2).sum(axis=1)
    return edges, 1.0 / length2


def screened_fill(edges: np.ndarray, weights: np.ndarray, n: int, known: np.ndarray, values: np.ndarray,
                  far_value: float, blend_mm: float) -> np.ndarray:
    """Fill unknown node values by the screened harmonic interpolation.

    Solves ``sum_j w_ij (u_i - u_j) + u_i / blend^2 = far / blend^2`` on the
    unknown nodes with the known ones held: continuous at the known nodes,
    decaying to ``far_value`` over about ``blend_mm``, and within the range of
    the known values and ``far_value`` (an M-matrix, so no overshoot).

    Parameters
    ----------
    edges : (e, 2) int64
    weights : (e,) float64
    n : int
    known : (n,) bool
    values : (n,) float64
        Used where ``known``.
    far_value : float or (n,) float64
    blend_mm : float

    Returns
    -------
    (n,) float64
    """
    from scipy.sparse import coo_matrix, diags
    from scipy.sparse.linalg import cg

    far = np.broadcast_to(np.asarray(far_value, dtype=np.float64), (n,))
    out = np.where(known, values, far).astype(np.float64)
    unknown = np.flatnonzero(~known)
    if len(unknown) == 0 or not known.any():
        return out
    beta = 1.0 / blend_mm ** 2
    a, b = edges[:, 0], edges[:, 1]
    adjacency = coo_matrix((np.concatenate([weights, weights]), (np.concatenate([a, b]), np.concatenate([b, a]))),
                           shape=(n, n)).tocsr()
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    sub = adjacency[unknown][:, unknown]
    diagonal = degree[unknown] + beta
    matrix = diags(diagonal) - sub
    rhs = beta * far[unknown] + adjacency[unknown][:, np.flatnonzero(known)] @ values[known]
    guess = far[unknown].copy()
    solution, info = cg(matrix, rhs, x0=guess, rtol=1e-9, maxiter=5000, M=diags(1.0 / diagonal))
    if info != 0:
        raise InternalError(f"the virtual-interface fill did not converge ({info})")
    out[unknown] = solution
    return out


def fit_intervals(heights: np.ndarray, anchored: np.ndarray, minimum: np.ndarray) -> np.ndarray:
    """Interface heights with every interval positive, anchors unchanged.

    Parameters
    ----------
    heights : (c, L) float64
        Real heights at anchors, desired heights elsewhere (mm).
    anchored : (c, L) bool
        First and last column entries must be anchors.
    minimum : (L - 1,) or (c, L - 1) float64
        Smallest thickness of each interval (mm), for all columns or per column.

    Returns
    -------
    (c, L) float64
        Between two consecutive anchors, each interval but the last keeps its
        desired thickness (at least its minimum), the last takes the rest; if
        the rest is below its minimum, the others shrink in proportion; if
        the span is below the sum of minimums, it is split in their ratio.
    """
    n_if = heights.shape[1]
    out = heights.copy()
    minimum = np.broadcast_to(np.asarray(minimum, dtype=np.float64), (len(heights), n_if - 1))
    for ia in range(n_if - 1):
        for ib in range(ia + 1, n_if):
            rows = anchored[:, ia] & anchored[:, ib]
            if ib > ia + 1:
                rows &= ~anchored[:, ia + 1:ib].any(axis=1)
            if ib == ia + 1 or not rows.any():
                continue
            h = heights[rows]
            low = minimum[rows, ia:ib]
            span = h[:, ib] - h[:, ia]
            desired = np.maximum(np.diff(h[:, ia:ib], axis=1), low[:, :-1])  # all but the last interval
            last_min = low[:, -1]
            total = desired.sum(axis=1)
            room = span - last_min
            scale = np.where(total > room, np.maximum(room, 0.0) / total, 1.0)
            thick = desired * scale[:, None]
            too_small = span < low.sum(axis=1)
            if too_small.any():
                share = low[too_small] / low[too_small].sum(axis=1, keepdims=True)
                thick[too_small] = span[too_small, None] * share[:, :-1]
            cumulative = h[:, ia:ia + 1] + np.cumsum(thick, axis=1)
            block = out[rows]
            block[:, ia + 1:ib] = cumulative
            out[rows] = block
    return out


def interface_heights(xy, local_tri, z_head, walls: Walls, z_ext, settings: CfdSettings):
    """Interface heights (c, 2W + 2), anchors, slot layers, the boundary-layer blend (c,) and how far
    slope limiting lowered each column's real interfaces (c, 2): along z and across the wall (mm)."""
    n, w = walls.bottom.shape
    n_if = 2 * w + 2
    slot_layers = np.array([settings.gap_layers, settings.wall_layers] * w + [settings.outside_layers.n_layers(z_ext - z_head)])
    heights = np.empty((n, n_if))
    anchored = np.zeros((n, n_if), dtype=bool)
    heights[:, 0], anchored[:, 0] = z_head, True
    heights[:, -1], anchored[:, -1] = z_ext, True
    heights[:, 1:-1:2] = walls.bottom
    heights[:, 2:-1:2] = walls.top
    anchored[:, 1:-1:2] = walls.present & ~walls.contact & ~walls.joined
    anchored[:, 2:-1:2] = walls.present
    # Fill, for each wall slot, its inner side's height above the head and its
    # thickness (both positive, so the blend keeps them positive); far away
    # every layer of the column has the same height.
    edges, weights = edge_graph(xy, local_tri)
    gap = z_ext - z_head
    level_share = np.concatenate([[0], np.cumsum(slot_layers)]) / slot_layers.sum()
    offsets = np.zeros((n, n_if))
    for k in range(w):
        # Contact walls count with their (tiny) height, so the slots stay thin
        # up to the contact line instead of jumping to the far thickness.
        real_wall = walls.present[:, k]
        bottom = screened_fill(edges, weights, n, real_wall, heights[:, 2 * k + 1] - z_head,
                               gap * level_share[2 * k + 1], settings.blend_mm)
        thickness = screened_fill(edges, weights, n, real_wall, walls.top[:, k] - walls.bottom[:, k],
                                  gap * (level_share[2 * k + 2] - level_share[2 * k + 1]), settings.blend_mm)
        offsets[:, 2 * k + 1] = bottom
        offsets[:, 2 * k + 2] = np.where(real_wall, heights[:, 2 * k + 2] - z_head, bottom + thickness)
    desired = np.where(anchored, heights, z_head[:, None] + offsets)
    lowered = np.zeros((n, 2))
    if settings.max_wall_slope is not None:
        limited = limit_wall_slopes(desired, anchored, edges, 1.0 / np.sqrt(weights), slot_layers * settings.min_layer_mm,
                                     settings.max_wall_slope)
        drop = np.where(anchored, desired - limited, 0.0)
        # Across the wall: the drop over sqrt(1 + slope^2) of the interface as found.
        slopes = np.column_stack([node_slopes(xy, local_tri, desired[:, k:k + 1]) for k in range(n_if)])
        lowered = np.stack([drop.max(axis=1), (drop / np.sqrt(1.0 + slopes ** 2)).max(axis=1)], axis=1)
        desired = limited
    # Layers are at least min_layer_mm thick across (along the normal), so a
    # thin layer over a steep interface is taller along z: its cells keep
    # their aspect ratio where the interfaces rise steeply.
    across = np.sqrt(1.0 + np.minimum(node_slopes(xy, local_tri, desired), MAX_ACROSS_SLOPE) ** 2)
    minimum = slot_layers[None, :] * settings.min_layer_mm * across[:, None]
    near = screened_fill(edges, weights, n, walls.present.any(axis=1), np.ones(n), 0.0, settings.blend_mm)
    return fit_intervals(desired, anchored, minimum), anchored, slot_layers, near, lowered


def limit_wall_slopes(desired, anchored, edges, lengths, slot_minimum, max_slope):
    """Lower the respirator's interfaces where they are steeper than ``max_slope`` (see :mod:`mesher.slope_limit`).

    Each interface but the head and the exterior is lowered to the largest
    field below it with no base edge steeper than ``max_slope``, by at most
    ``WALL_SLOPE_MAX_LOWER_CELLS`` times the shortest edge at the column and
    at most ``WALL_SLOPE_MAX_LOWER_MM``;
    real interfaces are then lifted back where needed to stay above the real
    one below them (with the slots' minimum thickness between, as far as
    the real heights allow), so the anchors stay in order and never rise.

    Parameters
    ----------
    desired : (c, L) float64
        Interface heights, the first and last anchored (mm).
    anchored : (c, L) bool
    edges : (e, 2) int
    lengths : (e,) float64
    slot_minimum : (L - 1,) float64
        Smallest thickness of each slot (mm).
    max_slope : float

    Returns
    -------
    (c, L) float64
    """
    out = desired.copy()
    # Never lower by more than a few local cells, nor by more than
    # WALL_SLOPE_MAX_LOWER_MM: along a wall this steep that is a fraction of
    # it across (the drop over sqrt(1 + slope^2)); where a slot's wall changes
    # between neighbours (the lip in one column, the cup in the next) the
    # drop would be deeper, and the repair judges what is left.
    local = np.full(len(out), np.inf)
    np.minimum.at(local, edges[:, 0], lengths)
    np.minimum.at(local, edges[:, 1], lengths)
    cap = np.minimum(WALL_SLOPE_MAX_LOWER_CELLS * local, WALL_SLOPE_MAX_LOWER_MM)
    out[:, 1:-1] = np.maximum(lower_to_slope(edges, lengths, desired[:, 1:-1], max_slope), desired[:, 1:-1] - cap[:, None])
    floor = out[:, 0].copy()  # the real interface below: the head first
    since = np.zeros(len(out))  # the slots' minimum thickness since that interface
    for k in range(1, out.shape[1] - 1):
        since += slot_minimum[k - 1]
        real = anchored[:, k]
        need = np.minimum(desired[:, k], floor + since)
        out[real, k] = np.maximum(out[real, k], need[real])
        floor[real] = out[real, k]
        since[real] = 0.0
    return out


def node_slopes(xy: np.ndarray, local_tri: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """(c,) float64: steepest slope (|grad z|) of any interface on the triangles around each column."""
    out = np.zeros(len(xy))
    for j in range(heights.shape[1]):
        slopes = triangle_slopes(xy, heights[:, j], local_tri)
        np.maximum.at(out, local_tri.ravel(), np.repeat(slopes, 3))
    return out


def stack_levels(xy, local_tri, z_head, walls: Walls, z_ext, rule: str, settings: CfdSettings, checkpoint=None):
    """Interfaces, anchors and node heights of the columns of one build (see the module docstring);
    ``checkpoint`` is called during the smoothing (Cancel)."""
    top_of_stuff = np.fmax(z_head, np.max(np.where(walls.present, walls.top, -np.inf), axis=1))
    n_out = settings.outside_layers.n_layers(z_ext - top_of_stuff)
    clearance = z_ext - top_of_stuff
    needed = n_out * settings.min_layer_mm * 10
    if clearance.min() < needed:
        raise ParameterError(
            f"the exterior ({rule}) passes within {clearance.min():.3g} mm of the head or respirator; "
            f"expected at least {needed:.3g} mm for {n_out} outside layers (raise the exterior distance)"
        )
    check_memory(len(local_tri) * (settings.max_walls * (settings.gap_layers + settings.wall_layers) + n_out)
                 * CFD_BYTES_PER_WEDGE, "the CFD mesh")
    interfaces, anchored, slot_layers, near, lowered = interface_heights(xy, local_tri, z_head, walls, z_ext, settings)
    # Zone III's boundary layers are measured across, along the normal of the
    # surface below them: taller along z where it is steep.
    across = np.sqrt(1.0 + np.minimum(node_slopes(xy, local_tri, interfaces[:, -2:-1]), MAX_ACROSS_SLOPE) ** 2)
    rules = [UniformCount(settings.gap_layers), UniformCount(settings.wall_layers)] * walls.n_slots + [settings.outside_layers]
    parts = []
    for j, rule_j in enumerate(rules):
        if j == len(rules) - 1 and not isinstance(rule_j, UniformCount):
            # The rule in units of the normal thickness, then back along z.
            base = interfaces[:, j]
            scaled, _ = column_levels(np.zeros_like(base), (interfaces[:, j + 1] - base) / across, rule_j, int(slot_layers[j]))
            levels_j = base[:, None] + scaled * across[:, None]
            levels_j[:, -1] = interfaces[:, j + 1]
        else:
            levels_j, _ = column_levels(interfaces[:, j], interfaces[:, j + 1], rule_j, int(slot_layers[j]))
        if j == len(rules) - 1 and not isinstance(rule_j, UniformCount):
            # Boundary layers on the respirator, uniform layers far from it.
            uniform, _ = column_levels(interfaces[:, j], interfaces[:, j + 1], UniformCount(int(slot_layers[j])))
            levels_j = near[:, None] * levels_j + (1.0 - near[:, None]) * uniform
        parts.append(levels_j if j == 0 else levels_j[:, 1:])
    levels = np.concatenate(parts, axis=1)
    interface_levels = np.concatenate([[0], np.cumsum(slot_layers)])
    levels, smooth_info = smooth_levels(xy, levels, local_tri, tuple(interface_levels), settings.smoothing, checkpoint)
    exterior_summary = {"rule": rule, "min": float(z_ext.min()), "max": float(z_ext.max())}
    return interfaces, anchored, lowered, levels, slot_layers, interface_levels, smooth_info, exterior_summary
