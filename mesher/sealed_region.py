"""Problem 1 over the sealed deadspace: ``region="sealed"`` of :class:`MeshSettings`.

A ray from the skin meets a respirator's inward-turned lip before the air
above it ends, and the air under the mask's outer flare lies beyond the seal:
the sealed deadspace is not one gap per column. It is meshed here on the
multi-zone stack (:func:`mesher.stack.mesh_cfd`), whose columns carry every
air slot and wall of the respirator and whose deadspace zone is the air
sealed against the head, found by connectivity (:mod:`mesher.sealed`). The
deadspace cells are then taken out as a mesh of their own, with the face sets
of problem 1 and those only the sealed air has:

==============  ======  ==========================================================
face set        kind    where
==============  ======  ==========================================================
surface 1       wall    the skin (``surface_names[0]``)
surface 2       wall    the respirator's inner side, its lip and edges (``surface_names[1]``)
``seal``        wall    where the respirator's rim meets the skin between columns
``opening_N``   patch   a cap over opening ``N`` of the respirator (a valve port)
``lateral``     patch   sides where the domain was cut (columns left out)
==============  ======  ==========================================================

The stack keeps every piece of sealed air. Its grid, layer count (per air
slot), frame and cell limits come from the :class:`MeshSettings`; Segment K is
where the two surfaces overlap in projection, as for ``"between"``, grown by a
margin so that the air beyond the rim reaches the outside.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from .errors import InternalError, NoVolumeError, ParameterError
from .levels import UniformCount
from .report import MeshReport
from .settings import CfdSettings, MeshSettings
from .surface import Surface
from .volume import WEDGE_FACES, VolumeMesh

__all__ = ["SEAL_NAME", "mesh_sealed", "region_cells", "sealed_in", "sealed_settings", "with_sealed_share"]

#: Face set of the region's sides where the respirator's rim meets the skin.
SEAL_NAME = "seal"

#: Segment K of the sealed region: the respirator's projection grown by this many base cells.
MARGIN_CELLS = 4

#: Rounds of judging the region's new boundary faces (see :func:`_checked_region`).
MAX_CHECK_ROUNDS = 6

#: Where the air under the respirator's lowest wall is outside (under a lip, beyond the seal), a floor
#: this far below that wall stands in for the head (mm): the checks then judge thin cells there, not
#: the tall ones down to the jaw's side that had them leave out the sealed air above the lip.
FLOOR_BELOW_WALL_MM = 2.0

#: Height of the stack's one layer of outside air above everything (mm): only its connectivity is used.
OUTSIDE_AIR_MM = 5.0


def sealed_settings(settings: MeshSettings) -> CfdSettings:
    """The stack's settings that mesh the sealed region of ``settings``.

    One layer of outside air (only its connectivity matters), one across the
    respirator's walls, the settings' layer count in each air slot, every
    piece kept, the respirator's walls as found (not lowered where steep: the
    region's cells split by the shell and its boundary judged again need no
    lowering, and lowering the cup's top lost the air in its corners), and the
    settings' grid, frame, slope and cell limits.
    """
    if not hasattr(settings.layers, "n"):
        raise ParameterError(f"layers {settings.layers!r} with region 'sealed'; expected a layer count")
    # The stack keeps its interfaces fixed and smooths its levels sideways only.
    smoothing = dataclasses.replace(settings.smoothing, vertical=False)
    return CfdSettings(
        grid_mm=settings.grid_mm, refine_mm=settings.refine_mm, bounds_xy=settings.bounds_xy,
        margin_mm=MARGIN_CELLS * settings.grid_mm, exterior_distance_mm=OUTSIDE_AIR_MM,
        gap_layers=int(settings.layers.n), wall_layers=1, outside_layers=UniformCount(1),
        smoothing=smoothing, max_slope=settings.max_slope, min_component_cells=settings.min_component_cells,
        keep_pieces="all", max_skewness=settings.max_cell_skewness, max_aspect_ratio=settings.max_aspect_ratio,
        max_squish=settings.max_squish, zone_names=(settings.zone_name, "medium", "outside"), frame=settings.frame,
        max_wall_slope=None)


def mesh_sealed(s1: Surface, s2: Surface, settings: MeshSettings,
                progress: Callable[[float, str], None] | None = None,
                cancel: Callable[[], bool] | None = None):
    """Mesh the air surface 2 seals against surface 1 (see the module docstring).

    Parameters
    ----------
    s1, s2 : Surface
        The head (below) and the respirator (above), in mm. A closed
        respirator is a shell with its wall thickness; an open one is its
        inner side.
    settings : MeshSettings
        With ``region == "sealed"``.
    progress, cancel : callable, optional
        As for :func:`mesher.pipeline.mesh_two_surfaces`.

    Returns
    -------
    MeshResult
        ``columns`` is None (the stack's columns are not problem 1's).

    Raises
    ------
    NoVolumeError
        No sealed air: the respirator does not meet the head all round.
    """
    from .mesh_result import MeshResult
    from .stack import DEADSPACE, mesh_cfd

    stack = mesh_cfd(s1, s2, sealed_settings(settings), progress=progress, cancel=cancel, topmost_head=True,
                     floor_outside_seal_mm=FLOOR_BELOW_WALL_MM)
    keep = stack.mesh.cell_zone == DEADSPACE
    if not keep.any():
        raise NoVolumeError(
            f"{s2.source or s2.name} seals no air against {s1.source or s1.name} at grid {settings.grid_mm:g} mm "
            "(its rim does not meet the skin all round); expected a respirator placed on the head, "
            "or use region 'between'")
    mesh, dropped = _checked_region(stack.mesh, keep, settings)
    report = _report(stack.report, mesh, settings, stack.footprint, dropped)
    return MeshResult(mesh, report, stack.frame, stack.footprint, None)


def with_sealed_share(between, s1: Surface, s2: Surface, settings: MeshSettings, bounds_xy: np.ndarray):
    """A ``"between"`` result with the sealed deadspace's volume and how much of the mesh lies in it.

    The sealed region is meshed on the same Segment K (``bounds_xy``, local
    frame) and frame, so that both meshes stand on the same base triangles;
    a cell of ``between`` lies in the sealed air when its centroid does
    (:func:`sealed_in`).

    Returns
    -------
    MeshResult
        ``between`` with ``report["region"]``: ``sealed_mm3`` and ``sealed_in_mesh_mm3``.
    """
    start = time.perf_counter()
    layers = settings.layers if hasattr(settings.layers, "n") else UniformCount(5)
    try:
        sealed = mesh_sealed(s1, s2, settings.replace(region="sealed", report_sealed=False, layers=layers,
                                                      bounds_xy=np.asarray(bounds_xy).tolist(), frame=between.frame))
    except NoVolumeError:
        sealed_mm3, inside_mm3 = 0.0, 0.0
    else:
        sealed_mm3 = float(sealed.mesh.cell_volumes().sum())
        inside = sealed_in(between, sealed)
        inside_mm3 = float(between.mesh.cell_volumes()[inside].sum())
    region = {"name": "between", "sealed_mm3": sealed_mm3, "sealed_in_mesh_mm3": inside_mm3}
    seconds = {**between.report.seconds, "sealed_share": time.perf_counter() - start}
    report = dataclasses.replace(between.report, seconds=seconds, details={**between.report.details, "region": region})
    return dataclasses.replace(between, report=report)


def sealed_in(between, sealed) -> np.ndarray:
    """(k,) bool: the cells of one mesh whose centroids lie in the cells of another on the same base triangles.

    Parameters
    ----------
    between, sealed : MeshResult
        Meshes on the same footprint and frame (columns along local z): a
        centroid lies in a cell of its base triangle when its height is
        between the means of that cell's bottom and top nodes.

    Raises
    ------
    InternalError
        The two footprints differ.
    """
    if not (np.array_equal(between.footprint.xy, sealed.footprint.xy)
            and np.array_equal(between.footprint.triangles, sealed.footprint.triangles)):
        raise InternalError("the sealed region was meshed on another Segment K than the mesh it is compared with")
    frame = between.frame
    z_b = frame.to_local(between.mesh.points)[:, 2]
    z_s = frame.to_local(sealed.mesh.points)[:, 2]
    centre = z_b[between.mesh.wedges].mean(axis=1)
    low = z_s[sealed.mesh.wedges[:, :3]].mean(axis=1)
    high = z_s[sealed.mesh.wedges[:, 3:]].mean(axis=1)
    floor = min(centre.min(initial=0.0), low.min(initial=0.0)) - 1.0
    span = max(centre.max(initial=0.0), high.max(initial=0.0)) - floor + 1.0
    keys = sealed.mesh.cell_column * span + (low - floor)
    order = np.argsort(keys)
    wanted = between.mesh.cell_column * span + (centre - floor)
    at = np.searchsorted(keys[order], wanted, side="right") - 1
    cell = order[np.maximum(at, 0)]
    return (at >= 0) & (sealed.mesh.cell_column[cell] == between.mesh.cell_column) & (centre < high[cell])


def _checked_region(stack_mesh: VolumeMesh, keep: np.ndarray, settings: MeshSettings):
    """The region's mesh with the cells whose new boundary faces checkMesh would reject taken out.

    Inside the stack every face passed OpenFOAM's checks; a face that becomes
    a boundary of the region is judged again as a boundary face (OpenFOAM
    mirrors the owner's centre across it, so a skewed cell against a wall
    gives a skewed face). Its cell is left out, and the new faces judged, for
    at most :data:`MAX_CHECK_ROUNDS` rounds.

    Returns
    -------
    mesh : VolumeMesh
    dropped_mm3 : float
        Volume of the cells left out.
    """
    from .foam_checks import FOAM_MAX_NON_ORTHOGONALITY_DEG, foam_face_checks
    from .repair import RepairLimits

    limit = RepairLimits().foam_skewness
    keep = keep.copy()
    volumes = stack_mesh.cell_volumes()
    dropped = 0.0
    for _ in range(MAX_CHECK_ROUNDS):
        mesh = region_cells(stack_mesh, keep, settings.surface_names, settings.zone_name)
        # Faces inside the region passed in the stack; only the cells on its boundary can fail now.
        on_boundary = np.zeros(mesh.n_cells, dtype=bool)
        for rows in mesh.face_sets.values():
            on_boundary[rows[:, 0]] = True
        checks = foam_face_checks(mesh.points, mesh.wedges, mesh.topology, cells=on_boundary)
        bad = (checks.skewness > limit) | (checks.non_orthogonality_deg > FOAM_MAX_NON_ORTHOGONALITY_DEG)
        if not bad.any():
            break
        cells = np.unique(np.concatenate([checks.owner[bad], checks.neighbour[bad & (checks.neighbour >= 0)]]))
        old = np.flatnonzero(keep)[cells]
        dropped += float(volumes[old].sum())
        keep[old] = False
    return mesh, dropped


def region_cells(mesh: VolumeMesh, keep: np.ndarray, surface_names: tuple, zone_name: str) -> VolumeMesh:
    """The cells of one zone of a stack as a mesh of their own, with its boundary named.

    Parameters
    ----------
    mesh : VolumeMesh
        The stack (:func:`mesher.stack.mesh_cfd`): face sets ``headform``,
        ``lateral``, ``cut`` and ``opening_N``; medium cells in zone 1.
    keep : (k,) bool
        The cells to take.
    surface_names : (str, str)
        Names of the face sets on the head and on the respirator.
    zone_name : str

    Returns
    -------
    VolumeMesh
        One zone; face sets as in the module docstring. Every boundary face
        of the kept cells is in exactly one set.
    """
    from .stack import MEDIUM, OPENING_NAME

    topo = mesh.topology
    rows, across = [], []
    for owner, neighbour, owner_face, nodes in (
            (topo.tri_owner, topo.tri_neighbour, topo.tri_owner_face, topo.tri_nodes),
            (topo.quad_owner, topo.quad_neighbour, topo.quad_owner_face, topo.quad_nodes)):
        owner, neighbour, owner_face = (np.asarray(a, dtype=np.int64) for a in (owner, neighbour, owner_face))
        kept_owner = keep[owner]
        kept_neighbour = (neighbour >= 0) & keep[np.maximum(neighbour, 0)]
        mine = kept_owner & ~kept_neighbour
        rows.append(np.column_stack([owner[mine], owner_face[mine]]))
        across.append(neighbour[mine])
        theirs = np.flatnonzero(~kept_owner & kept_neighbour)
        cells = neighbour[theirs]
        rows.append(np.column_stack([cells, _local_face(mesh.wedges[cells], nodes[theirs])]))
        across.append(owner[theirs])
    rows, across = np.concatenate(rows), np.concatenate(across)
    name1, name2 = surface_names
    # Name each boundary face: by its set in the stack (head, sides, caps), else by what lies across.
    set_names = list(mesh.face_sets)
    own_set = _set_of(rows, [mesh.face_sets[name] for name in set_names])
    renamed = {"headform": name1, "lateral": "lateral", "cut": "lateral", "floor": "lateral"}
    name_of = np.full(len(rows), "", dtype=object)
    for index, name in enumerate(set_names):
        if name in renamed or name.startswith(OPENING_NAME.format("")):
            name_of[own_set == index] = renamed.get(name, name)
    zone_across = np.where(across >= 0, mesh.cell_zone[np.maximum(across, 0)], -1)
    name_of[(name_of == "") & (zone_across == MEDIUM)] = name2
    name_of[name_of == ""] = SEAL_NAME
    cells = np.flatnonzero(keep)
    new_cell = np.full(mesh.n_cells, -1, dtype=np.int64)
    new_cell[cells] = np.arange(len(cells))
    nodes, wedges = _used_nodes(mesh.wedges[cells], mesh.n_points)
    face_sets, kinds = {}, {}
    for name in _ordered(set(name_of.tolist()), surface_names):
        pick = rows[name_of == name]
        pick = pick[np.lexsort((pick[:, 1], pick[:, 0]))]
        face_sets[name] = np.column_stack([new_cell[pick[:, 0]], pick[:, 1]])
        kinds[name] = "wall" if name in (name1, name2, SEAL_NAME) else "patch"
    return VolumeMesh(
        points=mesh.points[nodes], wedges=wedges.reshape(-1, 6), cell_zone=np.zeros(len(cells), dtype=np.int32),
        cell_layer=mesh.cell_layer[cells], cell_column=mesh.cell_column[cells], zone_names=(zone_name,),
        face_sets=face_sets, face_set_kinds=kinds, known_volumes=mesh.cell_volumes()[cells])


def _used_nodes(wedges: np.ndarray, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(wedges, return_inverse=True)`` for node indices, by a mask instead of a sort.

    Returns
    -------
    nodes : (m,) int64
        The nodes ``wedges`` (k, 6) uses, sorted.
    wedges : (k, 6) int64
        ``wedges`` numbered in ``nodes``.
    """
    used = np.zeros(n_points, dtype=bool)
    used[wedges] = True
    number = np.cumsum(used) - 1
    return np.flatnonzero(used), number[wedges]


def _set_of(rows: np.ndarray, sets: list) -> np.ndarray:
    """(f,) int64: index into ``sets`` of the set holding each ``(cell, local_face)`` row (-1: none).

    Rows held by two sets take the later one.
    """
    keys = np.concatenate([s[:, 0] * 5 + s[:, 1] for s in sets]) if sets else np.zeros(0, dtype=np.int64)
    which = np.repeat(np.arange(len(sets)), [len(s) for s in sets])
    order = np.argsort(keys, kind="stable")
    keys, which = keys[order], which[order]
    wanted = rows[:, 0] * 5 + rows[:, 1]
    at = np.searchsorted(keys, wanted, side="right") - 1
    found = (at >= 0) & (keys[np.maximum(at, 0)] == wanted) if len(keys) else np.zeros(len(rows), dtype=bool)
    return np.where(found, which[np.maximum(at, 0)], -1)


def _ordered(names: set, surface_names: tuple) -> list:
    """The region's face-set names in a fixed order: the two surfaces, seal, openings, lateral."""
    first = [n for n in (*surface_names, SEAL_NAME) if n in names]
    openings = sorted((n for n in names if n.startswith("opening_")), key=lambda n: int(n.split("_")[1]))
    return first + openings + [n for n in sorted(names) if n not in first and n not in openings]


def _local_face(wedges: np.ndarray, face_nodes: np.ndarray) -> np.ndarray:
    """(f,) int64: which local face (0 to 4) of each wedge has these nodes.

    Parameters
    ----------
    wedges : (f, 6) int64
    face_nodes : (f, 3) or (f, 4) int
        One face of each wedge.
    """
    candidates = (0, 1) if face_nodes.shape[1] == 3 else (2, 3, 4)
    target = np.sort(face_nodes, axis=1)
    out = np.full(len(wedges), -1, dtype=np.int64)
    for local in candidates:
        match = (np.sort(wedges[:, list(WEDGE_FACES[local])], axis=1) == target).all(axis=1)
        out[match] = local
    if (out < 0).any():
        raise ValueError(f"{int((out < 0).sum())} faces are not faces of the wedges given")
    return out


def _report(stack_report: MeshReport, mesh: VolumeMesh, settings: MeshSettings, footprint,
            dropped_mm3: float) -> MeshReport:
    """The stack's report, told of the sealed region only."""
    stack = stack_report.as_dict()
    volumes = mesh.cell_volumes()
    counts = {
        **{k: stack["counts"][k] for k in ("layers", "segment_k_nodes", "slot_layers")},
        "nodes": mesh.n_points, "wedges": mesh.n_cells,
        "columns": int(len(np.unique(footprint.triangles[np.unique(mesh.cell_column)]))),
        "base_triangles": int(len(np.unique(mesh.cell_column))),
        "face_sets": {name: int(len(rows)) for name, rows in mesh.face_sets.items()},
        "pieces": _pieces(mesh),
        "respirator_columns": stack["counts"]["respirator_columns"],
    }
    areas = dict(stack["areas_mm2"])
    areas["meshed"] = float(footprint.triangle_areas()[np.unique(mesh.cell_column)].sum())
    region = {
        "name": "sealed",
        "sealed_mm3": float(volumes.sum()),
        "outside_air_mm3": float(stack["zone_volume_mm3"].get("outside", 0.0)),
        "face_area_mm2": {name: float(_face_area(mesh, name)) for name in mesh.face_sets},
        "left_out_for_checks_mm3": dropped_mm3,
    }
    warnings = list(stack_report.warnings)
    cut = region["face_area_mm2"].get("lateral", 0.0)
    if cut > 0:
        warnings.append(f"the sealed region meets columns left out over {cut:.0f} mm^2 of side faces "
                        "(no head there, or cells the checks reject): if they ring the region, it is sealed "
                        "by the hole, not by the respirator; a finer --grid resolves the rim")
    if dropped_mm3 > 0:
        warnings.append(f"{dropped_mm3:.0f} mm^3 of sealed air left out: cells against the region's boundary "
                        "that checkMesh would reject")
    details = {k: v for k, v in stack.items() if k not in {f.name for f in dataclasses.fields(MeshReport)}}
    return dataclasses.replace(
        stack_report, problem="two_surfaces", settings=settings.as_dict(), counts=counts, areas_mm2=areas,
        volume_mm3=float(volumes.sum()), zone_volume_mm3={settings.zone_name: float(volumes.sum())},
        warnings=tuple(warnings), details={**details, "region": region})


def _pieces(mesh: VolumeMesh) -> int:
    """Connected pieces of a mesh's cells (through shared faces)."""
    from .components import connected_components

    topo = mesh.topology
    a = np.concatenate([topo.tri_owner, topo.quad_owner]).astype(np.int64)
    b = np.concatenate([topo.tri_neighbour, topo.quad_neighbour]).astype(np.int64)
    inner = b >= 0
    labels = connected_components(mesh.n_cells, a[inner], b[inner])
    return int(labels.max() + 1) if len(labels) else 0


def _face_area(mesh: VolumeMesh, name: str) -> float:
    """Area of a face set (mm^2); quads split along a diagonal."""
    tris, quads = mesh.face_nodes(name)
    total = 0.0
    for a, b, c in ((tris[:, 0], tris[:, 1], tris[:, 2]), (quads[:, 0], quads[:, 1], quads[:, 2]),
                    (quads[:, 0], quads[:, 2], quads[:, 3])):
        p0, p1, p2 = mesh.points[a], mesh.points[b], mesh.points[c]
        total += 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1).sum()
    return total
