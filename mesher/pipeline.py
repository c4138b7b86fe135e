"""Problem 1 end to end: two surfaces in, a layered wedge mesh out.

Used alike by the command line, the GUI and problem 2 (which builds a virtual
surface and then calls :func:`mesh_two_surfaces`). Each stage is a function of
its own module; this one only wires them together, times them, reports
progress and honours cancellation between stages.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from .columns import STATUS_NAMES, VALID, Columns, facing_sheets, select_columns
from .errors import NoVolumeError
from .layout import ColumnLayout
from .levels import Graded, column_levels
from .mesh_result import MeshResult
from .repair import RepairLimits
from .settings import MeshSettings
from .report import stack_report
from .resources import BYTES_PER_WEDGE, check_memory
from .smooth import smooth_levels
from .stack_core import (StackCells, assemble, columns_over, dual_areas, extrude_cells, front_end, overlap_bounds,
                         triangle_slopes)
from .stages import Cancelled, StageClock
from .surface import Surface

__all__ = ["Cancelled", "MeshResult", "MeshSettings", "mesh_two_surfaces"]


def mesh_two_surfaces(s1: Surface, s2: Surface, settings: MeshSettings | None = None,
                      progress: Callable[[float, str], None] | None = None,
                      cancel: Callable[[], bool] | None = None,
                      pinned_points: np.ndarray | None = None, refine_near: Surface | None = None) -> MeshResult:
    """Mesh the volume between surface 1 (below) and surface 2 (above) with wedges.

    The stack (:mod:`mesher.stack_core`) with one interval per column, from
    surface 1's last crossing to surface 2's first crossing into it above; with
    ``settings.region == "sealed"``, only the air surface 2 seals against
    surface 1 (:func:`mesher.sealed_region.mesh_sealed`).

    Parameters
    ----------
    s1, s2 : Surface
        In mm; open or closed. Surface 2 is the one +z points toward.
    settings : MeshSettings
    progress : callable, optional
        ``progress(fraction, stage)``, called after each stage.
    cancel : callable, optional
        Checked between stages; when it returns True, :class:`Cancelled` is raised.
    pinned_points : (k, 3) float64, optional
        Points (mm) a column must run through (problem 2's landmarks and their
        bone points): their projections become nodes of Segment K
        (:mod:`mesher.footprint_pins`; not with ``region == "sealed"``).
    refine_near : Surface, optional
        Refine Segment K (to ``settings.refine_mm``) where this surface projects
        instead of where surface 2 does (the contact model: under a respirator's seal).

    Returns
    -------
    MeshResult

    Raises
    ------
    NoVolumeError
        The surfaces do not overlap in projection or bound no volume.
    ParameterError
        Bad settings, or a request that would not fit in memory.
    """
    settings = settings or MeshSettings()
    if settings.region == "sealed":
        from .sealed_region import mesh_sealed

        return mesh_sealed(s1, s2, settings, progress=progress, cancel=cancel)
    warnings_out: list[str] = list(s1.cleanup.warnings) + list(s2.cleanup.warnings)
    stage = StageClock(progress, cancel)

    def bounds_for(local):
        if settings.bounds_xy is not None:
            return np.asarray(settings.bounds_xy, dtype=np.float64).reshape(2, 2)
        bounds = overlap_bounds(local)
        if bounds is None:
            raise NoVolumeError(
                f"{s1.source or s1.name} and {s2.source or s2.name} do not overlap in projection "
                "along the axis; expected surface 2 to lie over surface 1"
            )
        return bounds

    front = front_end((s1, s2), settings.frame, bounds_for, settings.grid_mm, settings.refine_mm,
                      refine_on=1 if refine_near is None else refine_near, pinned_points=pinned_points)
    frame, footprint = front.frame, front.footprint
    if front.turned:
        warnings_out.append("surface 2 lay below surface 1 along the axis; the frame was turned so +z points from surface 1 to surface 2")
    stage("rays", 0.4)

    columns = select_columns(*front.hits, *front.closed, *front.outward, settings.min_thickness_mm)
    areas = _anchor_areas(front, (s1, s2), columns, settings)
    stage("columns", 0.5)

    rule = settings.layers
    smoothing = settings.smoothing
    if isinstance(rule, Graded) and smoothing.vertical:
        smoothing = replace(smoothing, vertical=False)
    # Build, judge by the solvers' own criteria, and leave out the few base
    # triangles whose cells checkMesh (or the Fluent limits set) would reject.
    limits = RepairLimits(skewness=settings.max_cell_skewness, aspect_ratio=settings.max_aspect_ratio,
                          squish=settings.max_squish)

    def nothing_left():
        counts = {STATUS_NAMES[k]: int(v) for k, v in enumerate(np.bincount(columns.status, minlength=len(STATUS_NAMES)))}
        return (f"no volume to mesh between {s1.source or s1.name} and {s2.source or s2.name}: "
                f"column status counts {counts} (grid {settings.grid_mm} mm, minimum thickness "
                f"{settings.min_thickness_mm} mm); expected surface 2 above surface 1 somewhere")

    assembled = assemble(
        frame, footprint, areas.active, settings,
        lambda act, previous, with_cells: _build_columns(footprint, columns, act, rule, smoothing, settings,
                                                         previous, with_cells, stage.checkpoint),
        limits, (settings.zone_name,), nothing_left, checkpoint=stage.checkpoint)
    stage("build", 0.9)
    stage("assemble", 1.0)
    report = _report(front, (s1, s2), settings, columns, areas, assembled, limits, stage.seconds, warnings_out)
    result = MeshResult(assembled.mesh, report, frame, footprint, columns)
    if settings.report_sealed:
        from .sealed_region import with_sealed_share

        result = with_sealed_share(result, s1, s2, settings, front.bounds)
    return result


def _report(front, surfaces, settings: MeshSettings, columns: Columns, areas, assembled, limits, seconds, warnings):
    """Problem 1's MeshReport: areas left out by column status and reason, thickness, column counts."""
    footprint, built, repaired = front.footprint, assembled.built, assembled.repaired
    dual = dual_areas(footprint)
    status_counts = np.bincount(columns.status, minlength=len(STATUS_NAMES))
    status_area = np.bincount(columns.status, weights=dual, minlength=len(STATUS_NAMES))
    tri_area = footprint.triangle_areas()
    thickness = built.z2 - built.z1
    gap = np.nan_to_num(columns.z2 - columns.z1)[footprint.triangles[assembled.dropped_small]].mean(axis=1)
    left_out = {
        **{f"columns_{STATUS_NAMES[k]}": float(status_area[k]) for k in range(len(STATUS_NAMES)) if k != VALID},
        "steep": float(tri_area[areas.steep].sum()),
        "sheet_change": float(tri_area[areas.sheet_change].sum()),
        "rejected_by_checks": float(tri_area[repaired.rejected].sum()),
        "small_pieces": float(tri_area[assembled.dropped_small].sum()),
    }
    return stack_report(
        "two_surfaces", surfaces, settings.as_dict(), front, assembled, limits, left_out, built.smooth_info,
        seconds, warnings,
        counts={"columns_wall_layers_capped": int(built.capped.sum())},
        details={
            "column_counts": {STATUS_NAMES[k]: int(v) for k, v in enumerate(status_counts)},
            "thickness_mm": {"min": float(thickness.min()), "max": float(thickness.max()), "mean": float(thickness.mean())},
            "pieces_left_out_mm3": float((gap * tri_area[assembled.dropped_small]).sum()),
            **({"pinned_nodes": front.pins.report} if front.pins is not None else {}),
        })


@dataclass(frozen=True)
class _AnchorAreas:
    """Base triangles problem 1 can mesh and why the others are left out (before the repair).

    Attributes
    ----------
    active : (t,) bool
    steep : (t,) bool
        A surface steeper than ``max_slope``.
    sheet_change : (t,) bool
        The triangle's columns take a surface from different sheets.
    """

    active: np.ndarray
    steep: np.ndarray
    sheet_change: np.ndarray


def _anchor_areas(front, surfaces, columns: Columns, settings: MeshSettings) -> _AnchorAreas:
    """Which base triangles have both anchors on one sheet each and no cliff."""
    xy, tri = front.footprint.xy, front.footprint.triangles
    tri_valid = columns.valid[tri].all(axis=1)
    steep = np.zeros(len(tri), dtype=bool)
    steep[tri_valid] = (
        (triangle_slopes(xy, np.nan_to_num(columns.z1), tri[tri_valid]) > settings.max_slope)
        | (triangle_slopes(xy, np.nan_to_num(columns.z2), tri[tri_valid]) > settings.max_slope)
    )
    (p1, p2), (s1, s2) = front.local_points, surfaces
    sheets1 = facing_sheets(p1, s1.triangles)[columns.triangle1]
    sheets2 = facing_sheets(p2, s2.triangles)[columns.triangle2]
    sheet_change = tri_valid & (
        (sheets1[tri].min(axis=1) != sheets1[tri].max(axis=1)) | (sheets2[tri].min(axis=1) != sheets2[tri].max(axis=1))
    )
    steep &= ~sheet_change
    return _AnchorAreas(tri_valid & ~steep & ~sheet_change, steep, sheet_change)


@dataclass(frozen=True)
class _Built:
    """Columns over the active base triangles and, once built, their cells (local frame).

    ``cells`` is None in a layout without cells (see :func:`mesher.repair.repair_columns`).
    """

    layout: ColumnLayout
    z1: np.ndarray
    z2: np.ndarray
    capped: np.ndarray
    smooth_info: dict
    cells: StackCells | None = None


#: Face-set kinds of problem 1 by the extrusion's names.
_KINDS = {"bottom": "wall", "top": "wall", "lateral": "patch"}


def _build_columns(footprint, columns, active, rule, smoothing, settings, previous: _Built | None = None,
                   with_cells: bool = True, checkpoint=None) -> _Built:
    """Levels, smoothing and (``with_cells``) wedges over the active base triangles (local frame).

    With ``previous`` (a layout over a superset of the active triangles,
    during repair) its node heights are kept as they are: the columns left
    are a subset, their levels stay valid, and re-smoothing would only move
    cells that already passed the checks. ``checkpoint`` is called during the
    smoothing (Cancel).
    """
    used_nodes, xy, local_tri = columns_over(footprint, active)
    z1, z2 = columns.z1[used_nodes], columns.z2[used_nodes]
    if previous is not None:
        rows = previous.layout.rows_of(used_nodes)
        levels, capped, smooth_info = previous.layout.levels[rows], previous.capped[rows], previous.smooth_info
    else:
        n_layers = rule.n_layers(z2 - z1)
        check_memory(int(active.sum()) * n_layers * BYTES_PER_WEDGE, f"{int(active.sum()) * n_layers} wedges")
        wall_cap = None
        if settings.wall_layer_cells is not None:
            # Local cell size of a column: the smallest base cell it touches.
            local_size = np.full(len(used_nodes), np.inf)
            np.minimum.at(local_size, local_tri.ravel(), np.repeat(footprint.triangle_size_mm[active], 3))
            wall_cap = settings.wall_layer_cells * local_size
        levels, capped = column_levels(z1, z2, rule, n_layers, wall_cap)
        levels, smooth_info = smooth_levels(xy, levels, local_tri, (0, n_layers), smoothing, checkpoint)
    layout = ColumnLayout(used_nodes, xy, local_tri, levels)
    built = _Built(layout, z1, z2, capped, smooth_info)
    if not with_cells:
        return built
    name1, name2 = settings.surface_names
    names = {"bottom": name1, "top": name2, "lateral": "lateral"}
    cells = extrude_cells(layout, None, lambda sets, _topology, _zones: {names[k]: sets[k] for k in ("bottom", "top", "lateral")},
                          {names[k]: kind for k, kind in _KINDS.items()})
    return replace(built, cells=cells)
