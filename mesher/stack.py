"""The multi-zone stack: headform, respirator walls and exterior on one footprint.

The paper's CFD application (section 3) meshes four surface pairs separately;
here one column structure carries every zone, so interfaces share their nodes
and the mesh is conforming by construction (every interior face is shared by
exactly two wedges). Columns stand on Segment K; along each column the
interfaces are, from the bottom,

``head, wall_0 inner, wall_0 outer, ..., wall_{W-1} inner, wall_{W-1} outer, exterior``

and the intervals between them are *slots* with a fixed layer count each:
``gap_w`` (air below wall ``w``, ``gap_layers``), ``wall_w`` (the medium,
``wall_layers``) and the top slot (outside air, ``outside_layers``, e.g. six
0.5 mm boundary layers then twenty growing to the exterior). Every column has
every slot, since a wedge joins the same levels of its three columns.

Rules where the respirator is not there
---------------------------------------
Real interfaces (*anchors*) are the head, the exterior and the walls the
respirator module found (:mod:`mesher.respirator`; for the NIOSH "Invert" mask
two slots: the sealing lip and the cup, counted from the top). Where a wall is
absent (outside the mask's footprint, in the valve hole, buried in the skin)
its two interfaces are *virtual*:

1. **Blend.** The height of each virtual interface above the head is the
   screened harmonic interpolation of its real heights (``(L + 1/blend^2) u
   = u_far / blend^2`` on the footprint graph, the real columns held): it
   continues the real wall smoothly across a hole and decays, over about
   ``blend_mm``, to a thin share far away (``virtual_gap_mm`` per air slot,
   ``virtual_wall_mm`` per wall slot), so outside the mask the lower slots
   become a stack of thin layers on the skin (a boundary layer on the head).
2. **Steep walls.** Where a wall's interface is steeper along z than
   ``max_wall_slope`` (5, about 79 degrees; a cup side seen edge-on), it
   is lowered just enough, by at most four local cells and 2.5 mm
   (:mod:`mesher.slope_limit`); the report says where and by how much.
3. **Fit.** Between two consecutive anchors of a column, every interval but
   the last keeps its blended thickness (at least ``n * min_layer_mm``) and
   the last takes what is left; if too little is left, the others shrink in
   proportion. No interval is ever flat or inverted.
4. **Zones.** A wall slot is medium where the wall is present at all three
   corners of the base triangle (the medium ends where the shell closes). The
   air slot below a wall is medium too where the wall starts at the skin
   (contact) or at the wall below (joined) at two corners or three: zone I
   has no cells there. The air is split by connectivity (:mod:`mesher.sealed`):
   *deadspace* is the air the respirator seals against the head, with caps
   over its openings (``opening_N``, a valve port) and no air passing
   sideways where the shell meets the skin or reaches into a side face
   between two columns; the rest is *outside*. A respirator that seals
   nothing (floating above the skin) leaves the deadspace empty, with a
   warning.
5. **Interfaces.** Faces between medium and air are interior face sets of
   kind ``"interface"``: ``respirator_inner`` (air below), ``respirator_outer``
   (air above) and ``respirator_edge`` (side faces where a wall ends); each
   cap between the deadspace and the outside is ``opening_N`` (0 the largest).
6. **Smoothing** (Taubin, along z, lateral neighbours only so the graded
   layers stay graded) keeps every interface level fixed, real or virtual;
   only the levels inside the slots move. It is off by default: inside thin
   slots on steep walls it moved levels until its guard (1e-3 mm) stopped
   them, and the interfaces are already smooth (surfaces or blends).

Boundary sets: ``headform`` (wall, the bottom), ``exterior`` (patch, the top),
``lateral`` (patch, the outer sides of the domain) and ``cut`` (wall, the sides
of holes inside the domain: columns left out for a head fold such as the nose
seen along z, a steep head, or the OpenFOAM repair).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from .cfd_interfaces import stack_levels
from .edges import edge_slots
from .errors import NoVolumeError
from .extrude import EDGE_TO_FACE
from .footprint import Footprint, triangle_components
from .frame import Frame
from .layout import ColumnLayout
from .project import RayHits, cast_z_rays
from .report import stack_report
from .respirator import Walls, offset_walls, shell_walls
from .sealed import EdgeSamples, opening_triangles, sample_edges, sealed_air
from .settings import CfdSettings
from .stack_core import StackCells, assemble, columns_over, dual_areas, extrude_cells, front_end, triangle_slopes
from .stages import StageClock
from .surface import Surface
from .volume import VolumeMesh

__all__ = ["DEADSPACE", "MEDIUM", "OUTSIDE", "StackResult", "head_heights", "mesh_cfd"]


#: Zone indices of :attr:`CfdSettings.zone_names`.
DEADSPACE, MEDIUM, OUTSIDE = 0, 1, 2


@dataclass(frozen=True)
class StackResult:
    """A multi-zone mesh and what was learned making it.

    Attributes
    ----------
    mesh : VolumeMesh
        Zones ``zone_names``; face sets ``headform``, ``exterior``, ``lateral``,
        ``cut`` and the ``respirator_*`` interfaces.
    report : dict
        JSON-ready counts, areas (mm^2), seconds per stage, quality checks.
    frame : Frame
    footprint : Footprint
    interfaces : (c, 2W + 2) float64
        Interface heights of the meshed columns (local frame, mm).
    anchored : (c, 2W + 2) bool
        Which of them are real surfaces.
    columns : (c,) int64
        Footprint node of each meshed column.
    interface_levels : (2W + 2,) int64
        Level index of each interface along the columns.
    """

    mesh: VolumeMesh
    report: dict
    frame: Frame
    footprint: Footprint
    interfaces: np.ndarray
    anchored: np.ndarray
    columns: np.ndarray
    interface_levels: np.ndarray


# --------------------------------------------------------------------------- helpers

def head_heights(hits: RayHits, closed: bool, outward: int, topmost: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Head height (its last crossing, facing the respirator) of each column.

    Parameters
    ----------
    hits : RayHits
    closed : bool
    outward : int
    topmost : bool
        Take the topmost sheet of a fold as the head (the air beneath it, under
        the chin, is left out): only a miss, or a closed head's last crossing
        entering it, is not ok.

    Returns
    -------
    z : (c,) float64
        NaN where the ray misses the head.
    ok : (c,) bool
        Exactly one sheet (open: one crossing; closed: two, the last leaving
        the head); other columns are folds (the nose seen along z) or misses.
    """
    n = hits.n_queries
    count = hits.counts()
    starts = hits.starts()
    z = np.full(n, np.nan)
    has = count > 0
    last = starts[1:][has] - 1
    z[has] = hits.z[last]
    if closed:
        facing = np.zeros(n, dtype=np.int8)
        facing[has] = hits.facing[last] * outward
        ok = (facing > 0) & ((count % 2 == 0) if topmost else (count == 2))
    else:
        ok = has if topmost else count == 1
    return z, ok


# --------------------------------------------------------------------------- the stack

def mesh_cfd(head: Surface, respirator: Surface, settings: CfdSettings | None = None,
             exterior: Surface | None = None, progress: Callable[[float, str], None] | None = None,
             cancel: Callable[[], bool] | None = None, floor_outside_seal_mm: float | None = None,
             topmost_head: bool = False) -> StackResult:
    """Mesh headform, respirator medium and outside air as one conforming stack.

    The stack of :mod:`mesher.stack_core` with the head, the respirator's
    walls and the exterior as anchors (see the module docstring).

    Parameters
    ----------
    head : Surface
        The headform (closed or open), in mm.
    respirator : Surface
        A closed shell with wall thickness, or an open surface (its inner
        side; offset by ``respirator_thickness_mm``).
    settings : CfdSettings
    exterior : Surface, optional
        The top of the domain; its first crossing above the respirator.
        Default: the plane ``exterior_distance_mm`` above everything.
    progress, cancel : callable, optional
        As for :func:`mesher.pipeline.mesh_two_surfaces`.
    floor_outside_seal_mm : float, optional
        Beyond the line where the respirator seals against the head, under
        a lower wall (a lip under the cup's side), raise the head to a floor
        this many mm below that wall (:func:`_floor_head`): the air there is
        outside, and the tall cells down to the side of the jaw had the
        checks leave out the columns, and the sealed air above the lip with
        them. Bottom faces there are the face set ``floor``. The sealed
        region's choice.
    topmost_head : bool
        Where the head folds (the chin over the neck, seen along z), its
        topmost sheet is the head (:func:`head_heights`); the sealed region's
        choice, since the air under the chin is not sealed.

    Returns
    -------
    StackResult

    Raises
    ------
    NoVolumeError
        Nothing to mesh (the surfaces do not overlap in projection).
    ParameterError
        Bad settings, an exterior that cuts the respirator, or too much memory.
    """
    settings = settings or CfdSettings()
    warnings_out: list[str] = list(head.cleanup.warnings) + list(respirator.cleanup.warnings)
    stage = StageClock(progress, cancel)

    front = front_end((head, respirator), settings.frame, lambda local: _segment_k_bounds(local[1], settings),
                      settings.grid_mm, settings.refine_mm, refine_on=1)
    frame, footprint, bounds = front.frame, front.footprint, front.bounds
    if front.turned:
        warnings_out.append("the respirator lay below the head along z; the frame was turned")
    anchors = _anchors(front, head, respirator, exterior, settings, topmost_head)
    stage("rays", 0.35)

    xy, tri = footprint.xy, footprint.triangles
    tri_ok = anchors.node_ok[tri].all(axis=1)
    steep = np.zeros(len(tri), dtype=bool)
    steep[tri_ok] = triangle_slopes(xy, np.nan_to_num(anchors.z_head), tri[tri_ok]) > settings.max_slope
    stage("columns", 0.45)

    # Build, judge by checkMesh's and Fluent's criteria, and leave out the
    # columns of the cells they reject (see mesher.repair).
    limits = settings.repair_limits()
    walls = anchors.walls
    openings = opening_triangles(tri, walls.present[:, -1][tri].all(axis=1), footprint.on_border(),
                                 footprint.triangle_areas())
    near = np.zeros(footprint.n_nodes, dtype=bool)
    near[tri[walls.present.any(axis=1)[tri].any(axis=1)]] = True
    seals = sample_edges(footprint, near, (front.local_points[0], head.triangles),
                         (front.local_points[1], respirator.triangles), front.outward[1] if front.closed[1] else 0,
                         settings.min_gap_mm)
    floored = np.zeros(footprint.n_nodes, dtype=bool)
    if floor_outside_seal_mm is not None:
        under_lip = beyond_seal(footprint, seals.seal_keys()) & (walls.present.sum(axis=1) >= 2)
        anchors, floored = _floor_head(anchors, under_lip, floor_outside_seal_mm)
        tri_ok = anchors.node_ok[tri].all(axis=1)
        steep[:] = False
        steep[tri_ok] = triangle_slopes(xy, np.nan_to_num(anchors.z_head), tri[tri_ok]) > settings.max_slope
        if floored.any():
            area = float(footprint.triangle_areas()[floored[tri].all(axis=1)].sum())
            warnings_out.append(f"beyond the seal, under the respirator's lip, a floor {floor_outside_seal_mm:g} mm "
                                f"below the lip stands in for the head over {area:.0f} mm^2 (face set 'floor'; "
                                "the air there is outside)")
    stage("seal", 0.4)
    assembled = assemble(
        frame, footprint, tri_ok & ~steep, settings,
        lambda act, previous, with_cells: _build(footprint, act, anchors.z_head, walls, anchors.z_ext, anchors.rule,
                                                 settings, openings, seals, previous, with_cells, floored,
                                                 stage.checkpoint),
        limits, settings.zone_names,
        lambda: (f"no columns to mesh: {head.source or head.name} is not under Segment K {bounds.tolist()} "
                 f"(or is steeper than slope {settings.max_slope} or folded everywhere)"),
        enabled=settings.repair, checkpoint=stage.checkpoint)
    stage("build", 0.9)
    stage("assemble", 1.0)
    built = assembled.built
    report = _report(front, (head, respirator, exterior), settings, assembled, anchors, steep, limits, stage.seconds,
                     warnings_out)
    return StackResult(assembled.mesh, report, frame, footprint, built.interfaces, built.anchored, built.layout.nodes,
                       built.interface_levels)


def _segment_k_bounds(respirator_local: np.ndarray, settings: CfdSettings) -> np.ndarray:
    """(2, 2) float64: Segment K from the settings (bounds, a size centred on the respirator, or a margin)."""
    lo_r, hi_r = respirator_local[:, :2].min(axis=0), respirator_local[:, :2].max(axis=0)
    if settings.bounds_xy is not None:
        return np.asarray(settings.bounds_xy, dtype=np.float64).reshape(2, 2)
    if settings.size_xy is not None:
        centre = 0.5 * (lo_r + hi_r)
        half = 0.5 * np.asarray(settings.size_xy, dtype=np.float64)
        return np.array([centre - half, centre + half])
    return np.array([lo_r - settings.margin_mm, hi_r + settings.margin_mm])


def _report(front, surfaces, settings: CfdSettings, assembled, anchors, steep, limits, seconds, warnings):
    """The CFD stack's MeshReport: areas left out by reason, zones, the steep-wall figures."""
    head, respirator, exterior = surfaces
    footprint, bounds = front.footprint, front.bounds
    built, mesh, rejected = assembled.built, assembled.mesh, assembled.repaired.rejected
    walls = anchors.walls
    tri = footprint.triangles
    dual = dual_areas(footprint)
    tri_area = footprint.triangle_areas()
    resp_tri = walls.present.any(axis=1)[tri].any(axis=1)
    left_out = {
        "no_head_or_fold": float(dual[~anchors.head_ok].sum()),
        "deeper_than_domain": float(dual[anchors.deep].sum()),
        "steep": float(tri_area[steep].sum()),
        "rejected_by_checks": float(tri_area[rejected].sum()),
        "rejected_under_respirator": float(tri_area[rejected & resp_tri].sum()),
        "small_pieces": float(tri_area[assembled.dropped_small].sum()),
    }
    openings = {name: float(tri_area[mesh.cell_column[rows[:, 0]]].sum())
                for name, rows in mesh.face_sets.items() if name.startswith(OPENING_NAME.format(""))}
    sealed_cells = int((mesh.cell_zone == DEADSPACE).sum())
    if sealed_cells == 0 and walls.present.any():
        warnings = list(warnings) + [
            f"{respirator.source or respirator.name} seals no air against {head.source or head.name} at this grid "
            "(its rim does not meet the skin all round): the deadspace zone is empty, all air is outside"]
    return stack_report(
        "cfd", tuple(s for s in (head, respirator, exterior) if s is not None), settings.as_dict(), front,
        assembled, limits, left_out, built.smooth_info, seconds, warnings,
        counts={
            "slot_layers": [int(n) for n in built.slot_layers],
            "interface_levels": [int(v) for v in built.interface_levels],
            "zone_cells": {name: int(c) for name, c in zip(settings.zone_names, np.bincount(mesh.cell_zone, minlength=3))},
            "respirator_columns": walls.counts(),
        },
        details={
            "segment_k_mm": bounds.tolist(),
            "openings_mm2": openings,
            "exterior_z_mm": built.exterior_summary,
            "respirator_slope_limit": {
                "max_wall_slope": settings.max_wall_slope,
                "columns_lowered": int((built.wall_lowered_mm[:, 0] > 1e-9).sum()),
                "max_lowered_mm": float(built.wall_lowered_mm[:, 0].max(initial=0.0)),
                "max_lowered_across_mm": float(built.wall_lowered_mm[:, 1].max(initial=0.0)),
            },
        })


@dataclass(frozen=True)
class _Anchors:
    """The real interfaces of every footprint node's column (local frame, mm).

    Attributes
    ----------
    z_head : (p,) float64
        The head's last crossing (NaN where missed).
    head_ok : (p,) bool
        One sheet of head (no fold).
    walls : Walls
        The respirator's wall slots.
    z_ext : (p,) float64
        The exterior.
    rule : str
        How the exterior was found.
    node_ok : (p,) bool
        Columns that can be meshed.
    deep : (p,) bool
        Columns left out as deeper than the domain.
    """

    z_head: np.ndarray
    head_ok: np.ndarray
    walls: Walls
    z_ext: np.ndarray
    rule: str
    node_ok: np.ndarray
    deep: np.ndarray


def _anchors(front, head: Surface, respirator: Surface, exterior: Surface | None, settings: CfdSettings,
             topmost_head: bool = False) -> _Anchors:
    """Head, respirator walls and exterior of every column (rules in the module docstring)."""
    footprint = front.footprint
    (hits_h, hits_r), (closed_h, closed_r), (out_h, out_r) = front.hits, front.closed, front.outward
    z_head, head_ok = head_heights(hits_h, closed_h, out_h, topmost_head)
    if closed_r:
        walls = shell_walls(hits_r, z_head, out_r, settings.max_walls, settings.min_gap_mm, settings.min_wall_mm)
    else:
        p = front.local_points[1][respirator.triangles]
        normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        normal_z = normal[:, 2] / np.maximum(np.linalg.norm(normal, axis=1), 1e-300)
        walls = offset_walls(hits_r, z_head, normal_z, settings.respirator_thickness_mm,
                             settings.min_gap_mm, settings.min_wall_mm)
        walls = _pad_slots(walls, settings.max_walls)
    node_ok = head_ok & ~walls.malformed
    floor = np.fmax(z_head, np.max(np.where(walls.present, walls.top, -np.inf), axis=1))
    if exterior is not None:
        pe = front.frame.to_local(exterior.points)
        hits_e = cast_z_rays(pe, exterior.triangles, footprint.lattice, footprint.query_grid())
        z_ext = _first_above(hits_e, floor)
        node_ok &= ~np.isnan(z_ext)
        rule = f"first crossing of {exterior.source or exterior.name} above the respirator"
    else:
        if not node_ok.any():
            raise NoVolumeError(f"{head.source or head.name} is nowhere under Segment K {front.bounds.tolist()}")
        z_ext = np.full(footprint.n_nodes, float(floor[node_ok].max()) + settings.exterior_distance_mm)
        rule = f"plane {settings.exterior_distance_mm:g} mm above the highest point"
    deep = np.zeros(footprint.n_nodes, dtype=bool)
    if settings.domain_depth_mm is not None:
        deep = node_ok & (z_head < z_ext - settings.domain_depth_mm)
        node_ok &= ~deep
    return _Anchors(z_head, head_ok, walls, z_ext, rule, node_ok, deep)


def beyond_seal(footprint: Footprint, seal_keys: np.ndarray) -> np.ndarray:
    """(p,) bool: nodes the border of Segment K reaches in projection without crossing a seal edge.

    Base triangles are joined across every edge but those along which the
    respirator touches the skin (:meth:`mesher.sealed.EdgeSamples.seal_keys`);
    a node is beyond the seal when all its triangles are in pieces that
    touch the border.
    """
    tri, n = footprint.triangles, footprint.n_nodes
    labels = triangle_components(tri, n, seal_keys)
    outer = np.zeros(len(tri), dtype=bool)
    outer[np.unique(labels[footprint.on_border()[tri].any(axis=1)])] = True
    beyond = np.ones(n, dtype=bool)
    np.logical_and.at(beyond, tri.ravel(), np.repeat(outer[labels], 3))
    return beyond


def _floor_head(anchors: _Anchors, nodes: np.ndarray, floor_mm: float) -> tuple[_Anchors, np.ndarray]:
    """Raise the head of some columns to a floor ``floor_mm`` below their lowest wall.

    Only where that floor lies above the head (it is never lowered), and
    where the column has a wall. The air between the head and the floor is
    left out of the stack.

    Parameters
    ----------
    anchors : _Anchors
    nodes : (p,) bool
        Footprint nodes whose head may be raised.
    floor_mm : float

    Returns
    -------
    anchors : _Anchors
        With the raised heights.
    floored : (p,) bool
        The raised nodes.
    """
    walls, z_head = anchors.walls, anchors.z_head
    floor = np.min(np.where(walls.present, walls.bottom, np.inf), axis=1) - floor_mm
    floored = nodes & anchors.node_ok & np.isfinite(floor) & (z_head < floor)
    z_new = z_head.copy()
    z_new[floored] = floor[floored]
    return replace(anchors, z_head=z_new), floored


def _pad_slots(walls: Walls, n_slots: int) -> Walls:
    """Right-align a one-slot :class:`Walls` into ``n_slots`` slots."""
    pad = n_slots - walls.n_slots
    if pad <= 0:
        return walls

    def left(a, value):
        return np.pad(a, ((0, 0), (pad, 0)), constant_values=value)

    return replace(walls, bottom=left(walls.bottom, np.nan), top=left(walls.top, np.nan),
                   present=left(walls.present, False), contact=left(walls.contact, False),
                   widened=left(walls.widened, False), joined=left(walls.joined, False))


def _first_above(hits: RayHits, floor: np.ndarray) -> np.ndarray:
    """(c,) float64: first crossing above ``floor`` per column (NaN: none)."""
    above = hits.z > np.where(np.isnan(floor), -np.inf, floor)[hits.query]
    rows = np.flatnonzero(above)
    q, first = np.unique(hits.query[rows], return_index=True)
    out = np.full(hits.n_queries, np.nan)
    out[q] = hits.z[rows[first]]
    return out


@dataclass(frozen=True)
class _Built:
    """Columns of the stack and, once built, their cells (local frame).

    ``wall_lowered_mm`` (c, 2) is how far the steep-wall rule lowered each
    column's real interfaces, along z and across the wall. ``cells`` is None
    in a layout without cells (see :func:`mesher.repair.repair_columns`).
    """

    layout: ColumnLayout
    interfaces: np.ndarray
    anchored: np.ndarray
    wall_lowered_mm: np.ndarray
    slot_layers: np.ndarray
    interface_levels: np.ndarray
    smooth_info: dict
    exterior_summary: dict
    cells: StackCells | None = None


def _medium_table(local_tri, walls: Walls) -> np.ndarray:
    """(t, 2W + 1) bool: the slots of each base triangle that are medium (module docstring, rule 4).

    A wall slot is medium where the wall is present at all three corners.
    The air slot below it is medium too where the wall starts at the skin
    (contact) or at the wall below (joined) at two corners or three: a seal
    or junction line one node wide still parts the air on its two sides.
    Below a wall in contact every slot is medium: the slots of absent walls
    under it (a cup's side pressed into the skin, with no lip in its column)
    lie inside the shell, not in air.
    """
    w = walls.n_slots
    present = walls.present[local_tri].all(axis=1)  # (t, w)
    at_corners = walls.present[local_tri]
    contact = (at_corners & walls.contact[local_tri]).sum(axis=1) >= 2
    joined = (at_corners & walls.joined[local_tri]).sum(axis=1) >= 2
    table = np.zeros((len(local_tri), 2 * w + 1), dtype=bool)
    table[:, 1:-1:2] = present
    table[:, 0:-1:2] = (contact | joined) & present
    # A wall in contact above slot s: every slot below it is inside the shell.
    buried = np.flip(np.logical_or.accumulate(np.flip(contact & present, axis=1), axis=1), axis=1)  # (t, w)
    table[:, 0:-1:2] |= buried
    table[:, 1:-2:2] |= buried[:, 1:]
    return table


#: Face-set kinds of the CFD stack.
_KINDS = {"headform": "wall", "floor": "wall", "exterior": "patch", "lateral": "patch", "cut": "wall",
          "respirator_inner": "interface", "respirator_outer": "interface", "respirator_edge": "interface"}

#: Name of the cap over opening ``i`` of the respirator (a valve port).
OPENING_NAME = "opening_{}"


def _build(footprint: Footprint, active, z_head_all, walls_all: Walls, z_ext_all, rule: str,
           settings: CfdSettings, openings: np.ndarray, seals: EdgeSamples, previous: _Built | None = None,
           with_cells: bool = True, floored: np.ndarray | None = None, checkpoint=None) -> _Built:
    """Interfaces, levels and (``with_cells``) wedges, zones and face sets over the active base triangles.

    ``openings`` (t,) int64 labels the base triangles under each cap
    (:func:`mesher.sealed.opening_triangles`, -1 elsewhere); ``seals`` are
    the rays along the base edges that tell which side faces no air crosses
    (:func:`mesher.sealed.sample_edges`); ``floored`` (p,) bool the footprint
    nodes whose head is a floor (:func:`_floor_head`): bottom faces with
    such a corner are the face set ``floor``. ``checkpoint`` is called during
    the smoothing (Cancel).

    With ``previous`` (a layout over a superset, during repair) its column
    heights are kept: the blends and fits are not redone, so the cells that
    stay do not move.
    """
    columns, xy, local_tri = columns_over(footprint, active)
    walls = Walls(*(getattr(walls_all, name)[columns] for name in
                    ("bottom", "top", "present", "contact", "n_walls", "merged", "malformed", "widened",
                     "joined")))
    if previous is not None:
        rows = previous.layout.rows_of(columns)
        interfaces, anchored, levels = previous.interfaces[rows], previous.anchored[rows], previous.layout.levels[rows]
        lowered = previous.wall_lowered_mm[rows]
        slot_layers, interface_levels = previous.slot_layers, previous.interface_levels
        smooth_info, exterior_summary = previous.smooth_info, previous.exterior_summary
    else:
        interfaces, anchored, lowered, levels, slot_layers, interface_levels, smooth_info, exterior_summary = stack_levels(
            xy, local_tri, z_head_all[columns], walls, z_ext_all[columns], rule, settings, checkpoint)
    layout = ColumnLayout(columns, xy, local_tri, levels)
    built = _Built(layout, interfaces, anchored, lowered, slot_layers, interface_levels, smooth_info, exterior_summary)
    if not with_cells:
        return built
    n_layers = layout.n_layers
    slot_of_layer = np.repeat(np.arange(len(slot_layers)), slot_layers)
    medium = _medium_table(local_tri, walls)[:, slot_of_layer].ravel()
    # Caps: the top face of the gap slot's last layer under the topmost wall, over each opening.
    opening = openings[np.flatnonzero(active)]
    cap_tri = np.flatnonzero(opening >= 0)
    cap_cells = cap_tri * n_layers + int(interface_levels[-3]) - 1
    under_respirator = walls.present[local_tri].any(axis=(1, 2))
    outer_side = {}

    def cell_zone(extruded_sets, topology):
        lateral = extruded_sets["lateral"]
        outer_side["hole"] = _hole_side(footprint, active, local_tri, lateral[:, 0] // n_layers, lateral[:, 1])
        # The outside is what the exterior or the domain's outer sides reach,
        # except sides under the respirator: there the domain is cut through
        # sealed air (the head folds away under the chin), not open to the outside.
        sides = lateral[~outer_side["hole"], 0]
        sides = sides[~under_respirator[sides // n_layers]]
        seeds = np.concatenate([extruded_sets["top"][:, 0], sides]).astype(np.int64)
        # Side faces between two air cells, on seal edges or reaching into the
        # shell. A side face joins levels k and k + 1 of two columns (layout
        # rows, sorted as their footprint nodes are).
        own, nei = topology.quad_owner.astype(np.int64), topology.quad_neighbour.astype(np.int64)
        faces = np.flatnonzero((nei >= 0) & ~medium[own] & ~medium[np.maximum(nei, 0)])
        nodes = topology.quad_nodes[faces].astype(np.int64)
        rows, level = nodes // (n_layers + 1), nodes % (n_layers + 1)
        row_a, row_b, k = rows.min(axis=1), rows.max(axis=1), level.min(axis=1)
        keys = columns[row_a] * np.int64(footprint.n_nodes) + columns[row_b]
        seal_keys = seals.seal_keys()
        at = np.minimum(np.searchsorted(seal_keys, keys), max(len(seal_keys) - 1, 0))
        blocked_here = (seal_keys[at] == keys) if len(seal_keys) else np.zeros(len(keys), dtype=bool)
        levels = layout.levels
        z_low = np.column_stack([levels[row_a, k], levels[row_b, k]])
        z_high = np.column_stack([levels[row_a, k + 1], levels[row_b, k + 1]])
        blocked_here |= seals.crossed(keys, z_low, z_high)
        blocked = np.zeros(len(own), dtype=bool)
        blocked[faces[blocked_here]] = True
        straddling = seals.straddling(columns[local_tri], layout.levels[local_tri]).ravel()
        # Air cells of the slots that lie in the shell's material (a wall whose
        # slot ends between two columns, seen from inside it) are medium.
        air = ~medium
        rows = np.flatnonzero(air & ~straddling & under_respirator.repeat(n_layers))
        in_shell = np.zeros(len(air), dtype=bool)
        in_shell[rows] = seals.inside(_cell_centroids(layout, rows))
        air &= ~in_shell
        sealed, enclosed = sealed_air(topology, air, seeds, cap_cells, blocked, straddling & air, layout.points(), seals)
        return np.where(~air | enclosed, MEDIUM, np.where(sealed, DEADSPACE, OUTSIDE)).astype(np.int32)

    def face_sets(extruded_sets, topology, zones):
        bottom = extruded_sets["bottom"]
        on_floor = (np.zeros(len(bottom), dtype=bool) if floored is None
                    else floored[columns][local_tri].any(axis=1)[bottom[:, 0] // n_layers])
        sets = {"headform": bottom[~on_floor], "floor": bottom[on_floor], "exterior": extruded_sets["top"]}
        lateral = extruded_sets["lateral"]
        on_hole = outer_side["hole"]
        sets["lateral"] = lateral[~on_hole]
        sets["cut"] = lateral[on_hole]
        # Level faces between layer k and k + 1 of one triangle: medium on one side, air on the other.
        is_medium = zones == MEDIUM
        below = is_medium.reshape(-1, n_layers)[:, :-1]
        above = is_medium.reshape(-1, n_layers)[:, 1:]
        t_idx, k_idx = np.nonzero(~below & above)
        sets["respirator_inner"] = np.column_stack([t_idx * n_layers + k_idx, np.ones(len(t_idx), np.int64)])
        t_idx, k_idx = np.nonzero(below & ~above)
        sets["respirator_outer"] = np.column_stack([t_idx * n_layers + k_idx, np.ones(len(t_idx), np.int64)])
        own, nei = topology.quad_owner, topology.quad_neighbour
        inner = nei >= 0
        zo = is_medium[own]
        zn = np.where(inner, is_medium[np.maximum(nei, 0)], False)
        edge = inner & (zo != zn)
        sets["respirator_edge"] = np.column_stack([own[edge], topology.quad_owner_face[edge]]).astype(np.int64)
        # A cap is an interface where it parts the sealed air from the outside.
        parts = (zones[cap_cells] == DEADSPACE) & (zones[cap_cells + 1] == OUTSIDE)
        for number in np.unique(opening[cap_tri[parts]]):
            cells = cap_cells[parts & (opening[cap_tri] == number)]
            sets[OPENING_NAME.format(int(number))] = np.column_stack([cells, np.ones(len(cells), np.int64)])
        return {k: v for k, v in sets.items() if len(v)}

    kinds = {**_KINDS, **{OPENING_NAME.format(int(i)): "interface" for i in np.unique(opening[opening >= 0])}}
    return replace(built, cells=extrude_cells(layout, cell_zone, face_sets, kinds))


def _cell_centroids(layout: ColumnLayout, cells: np.ndarray) -> np.ndarray:
    """(k, 3) float64: centroids of some cells of a vertical layout (mean of their six nodes, mm)."""
    t, k = np.divmod(cells, layout.n_layers)
    corners = layout.triangles[t]
    xy = layout.xy[corners].mean(axis=1)
    z = 0.5 * (layout.levels[corners, k[:, None]] + layout.levels[corners, k[:, None] + 1]).mean(axis=1)
    return np.column_stack([xy, z])


def _hole_side(footprint: Footprint, active, local_tri, local_cell_tri, local_face) -> np.ndarray:
    """(f,) bool: lateral faces that face a hole inside the domain, not its outer side.

    A hole is a connected piece of left-out base triangles that does not reach
    the border of Segment K.
    """
    tri = footprint.triangles
    n_nodes = footprint.n_nodes
    inactive = np.flatnonzero(~active)
    if len(inactive) == 0 or len(local_face) == 0:
        return np.zeros(len(local_face), dtype=bool)
    labels = triangle_components(tri[inactive], n_nodes)
    on_border = footprint.on_border()
    touches = np.zeros(labels.max() + 1, dtype=bool)
    np.logical_or.at(touches, labels, on_border[tri[inactive]].any(axis=1))
    hole_tri = np.zeros(len(tri), dtype=bool)
    hole_tri[inactive] = ~touches[labels]
    # The footprint triangle across each edge slot (3 * triangle + local edge).
    first, second, _ = edge_slots(tri)
    paired = second >= 0
    across = np.full(3 * len(tri), -1, dtype=np.int64)
    across[first[paired]] = second[paired] // 3
    across[second[paired]] = first[paired] // 3
    global_tri = np.flatnonzero(active)[local_cell_tri]
    other = across[3 * global_tri + np.searchsorted(EDGE_TO_FACE, local_face)]
    return (other >= 0) & hole_tri[np.maximum(other, 0)]
