"""Problem 1 end to end: two surfaces in, a layered wedge mesh out.

Used alike by the command line, the GUI and problem 2 (which builds a virtual
surface and then calls :func:`mesh_two_surfaces`). Each stage is a function of
its own module; this one only wires them together, times them, reports
progress and honours cancellation between stages.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from . import __version__
from .columns import STATUS_NAMES, VALID, Columns, facing_sheets, select_columns
from .errors import MesherError, NoVolumeError, ParameterError
from .extrude import column_face_topology, column_wedge_volumes, extrude_columns
from .footprint import Footprint, refinement_levels, segment_k, triangle_components
from .frame import Frame, frame_from_axis, identity_frame, oriented_toward, pca_frame
from .indexing import unique_bounded
from .levels import Graded, UniformCount, UniformSpacing, column_levels
from .project import cast_z_rays_each, close_shell_seams, surface_orientation
from .repair import RepairLimits, repair_columns
from .resources import BYTES_PER_WEDGE, check_memory
from .smooth import Smoothing, taubin_smooth_levels
from .stages import Cancelled, StageClock
from .surface import Surface
from .tolerances import MAX_SLOPE, MIN_THICKNESS_MM
from .volume import VolumeMesh

__all__ = ["Cancelled", "MeshResult", "MeshSettings", "mesh_two_surfaces", "resolve_frame"]


@dataclass(frozen=True)
class MeshSettings:
    """Everything that decides the mesh of problem 1.

    Attributes
    ----------
    grid_mm : float
        Base grid cell size of Segment K (mm).
    refine_mm : float, optional
        Cell size where surface 2 projects (``grid_mm / 2**k``); None: uniform.
    layers : UniformCount, UniformSpacing or Graded
        Node distribution along the columns.
    smoothing : Smoothing
        Taubin settings; ``Smoothing(iterations=0)`` turns it off.
    min_thickness_mm : float
        Columns with a thinner gap are left out and reported as thin (mm).
    max_slope : float
        Base triangles on which either surface is steeper than this
        (|dz/dxy|, 4 is about 76 degrees) are left out and reported as steep.
    frame : "input", "pca", Frame, or (3,) axis
        The projection frame; +z is turned to point from surface 1 to surface 2.
    surface_names : (str, str)
        Names of the face sets on surface 1 and surface 2.
    zone_name : str
    min_component_cells : int
        Connected pieces of Segment K with fewer base triangles are dropped.
    bounds_xy : (2, 2) array_like, optional
        Segment K as ``[[xmin, ymin], [xmax, ymax]]`` in the local frame;
        default: where the two projections overlap.
    wall_layer_cells : float, optional
        The layers on the two surfaces are at most this many local cell sizes
        tall (see :func:`mesher.levels.cap_wall_layers`); None keeps the
        rule's distribution exactly (the paper's), which fails checkMesh on
        steep, deep regions.
    keep_pieces : {"largest", "all"}
        Keep only the largest connected piece of the mesh (one region for the
        solver) or every piece of at least ``min_component_cells``.
    max_cell_skewness, max_aspect_ratio, max_squish : float, optional
        Fluent's cell metrics (:mod:`mesher.quality`) beyond which a cell's
        columns are left out, like the cells checkMesh would reject; None
        (the default for problem 1) checks only OpenFOAM's criteria.
    """

    grid_mm: float = 1.0
    refine_mm: float | None = None
    layers: object = field(default_factory=lambda: UniformCount(5))
    smoothing: Smoothing = field(default_factory=Smoothing)
    min_thickness_mm: float = MIN_THICKNESS_MM
    max_slope: float = MAX_SLOPE
    frame: object = "input"
    surface_names: tuple = ("surface1", "surface2")
    zone_name: str = "volume"
    min_component_cells: int = 8
    bounds_xy: object = None
    wall_layer_cells: float | None = 2.0
    keep_pieces: str = "largest"
    max_cell_skewness: float | None = None
    max_aspect_ratio: float | None = None
    max_squish: float | None = None

    def __post_init__(self):
        if not (np.isfinite(self.grid_mm) and self.grid_mm > 0):
            raise ParameterError(f"grid size {self.grid_mm} mm; expected a positive number")
        refinement_levels(self.grid_mm, self.refine_mm)
        if not isinstance(self.layers, (UniformCount, UniformSpacing, Graded)):
            raise ParameterError(f"layers {self.layers!r}; expected UniformCount, UniformSpacing or Graded")
        if not (np.isfinite(self.min_thickness_mm) and self.min_thickness_mm > 0):
            raise ParameterError(f"minimum thickness {self.min_thickness_mm} mm; expected a positive number")
        if not (np.isfinite(self.max_slope) and self.max_slope > 0):
            raise ParameterError(f"maximum slope {self.max_slope}; expected a positive number")
        if self.wall_layer_cells is not None and not (np.isfinite(self.wall_layer_cells) and self.wall_layer_cells > 0):
            raise ParameterError(f"wall layer limit {self.wall_layer_cells} cells; expected a positive number")
        if self.bounds_xy is not None:
            bounds = np.asarray(self.bounds_xy, dtype=float) if np.size(self.bounds_xy) == 4 else None
            if bounds is None or not np.isfinite(bounds).all() or np.any(bounds.reshape(2, 2)[1] <= bounds.reshape(2, 2)[0]):
                raise ParameterError(
                    f"bounds_xy {self.bounds_xy!r}; expected [[xmin, ymin], [xmax, ymax]] with finite numbers and min < max"
                )
        for name in ("max_cell_skewness", "max_aspect_ratio", "max_squish"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ParameterError(f"{name} {value!r}; expected a positive number or None")
        if self.keep_pieces not in ("largest", "all"):
            raise ParameterError(f"keep_pieces {self.keep_pieces!r}; expected 'largest' or 'all'")
        if len(self.surface_names) != 2 or len(set(self.surface_names)) != 2 or "lateral" in self.surface_names:
            raise ParameterError(f"surface names {self.surface_names!r}; expected two different names other than 'lateral'")

    def as_dict(self) -> dict:
        """Every setting as JSON-ready values (see :mod:`mesher.settings_io`)."""
        from .settings_io import frame_to_json, settings_to_dict

        return {**settings_to_dict(self), "frame": frame_to_json(self.frame)}

    @classmethod
    def from_dict(cls, data: dict, where: str = "settings") -> "MeshSettings":
        """The inverse of :meth:`as_dict`; raises ParameterError for bad values."""
        from .settings_io import settings_from_dict

        data = dict(data)
        return settings_from_dict(data, data.pop("frame", "input"), where)


@dataclass(frozen=True)
class MeshResult:
    """A mesh and everything learned while making it.

    Attributes
    ----------
    mesh : VolumeMesh
        In the coordinates of the input surfaces.
    report : dict
        JSON-ready: counts, areas (mm^2), seconds per stage, warnings.
    frame : Frame
        The projection frame used (local +z from surface 1 to surface 2).
    footprint : Footprint
        Segment K, all of it (also the columns left out).
    columns : Columns
        Bounding heights and status of every footprint node.
    """

    mesh: VolumeMesh
    report: dict
    frame: Frame
    footprint: Footprint
    columns: Columns


def resolve_frame(frame, s1: Surface, s2: Surface) -> tuple[Frame, bool]:
    """The projection frame from a setting, turned so +z runs from s1 to s2."""
    if isinstance(frame, Frame):
        base = frame
    elif isinstance(frame, str):
        if frame == "input":
            base = identity_frame()
        elif frame == "pca":
            base = pca_frame(np.concatenate([s1.points, s2.points]))
        else:
            raise ParameterError(f"frame {frame!r}; expected 'input', 'pca' or an axis")
    else:
        base = frame_from_axis(frame)
    return oriented_toward(base, s1.points, s2.points, arbitrary_sign=isinstance(frame, str) and frame == "pca")


def dual_areas(footprint: Footprint) -> np.ndarray:
    """(p,) float64: a third of the area of the triangles around each node (mm^2)."""
    areas = footprint.triangle_areas()
    return np.bincount(footprint.triangles.ravel(), weights=np.repeat(areas / 3.0, 3), minlength=footprint.n_nodes)


def triangle_slopes(xy: np.ndarray, z: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(t,) float64: |grad z| of the plane through each triangle's three heights."""
    p = xy[triangles]
    zz = z[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    dz1, dz2 = zz[:, 1] - zz[:, 0], zz[:, 2] - zz[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    gx = (dz1 * e2[:, 1] - dz2 * e1[:, 1]) / det
    gy = (e1[:, 0] * dz2 - e2[:, 0] * dz1) / det
    return np.hypot(gx, gy)


def mesh_two_surfaces(s1: Surface, s2: Surface, settings: MeshSettings | None = None,
                      progress: Callable[[float, str], None] | None = None,
                      cancel: Callable[[], bool] | None = None) -> MeshResult:
    """Mesh the volume between surface 1 (below) and surface 2 (above) with wedges.

    Parameters
    ----------
    s1, s2 : Surface
        In mm; open or closed. Surface 2 is the one +z points toward.
    settings : MeshSettings
    progress : callable, optional
        ``progress(fraction, stage)``, called after each stage.
    cancel : callable, optional
        Checked between stages; when it returns True, :class:`Cancelled` is raised.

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
    warnings_out: list[str] = list(s1.cleanup.warnings) + list(s2.cleanup.warnings)
    stage = StageClock(progress, cancel)
    seconds = stage.seconds

    frame, flipped = resolve_frame(settings.frame, s1, s2)
    p1, p2 = frame.to_local(s1.points), frame.to_local(s2.points)
    if flipped:
        warnings_out.append("surface 2 lay below surface 1 along the axis; the frame was turned so +z points from surface 1 to surface 2")

    if settings.bounds_xy is not None:
        bounds = np.asarray(settings.bounds_xy, dtype=np.float64).reshape(2, 2)
    else:
        lo = np.maximum(p1[:, :2].min(axis=0), p2[:, :2].min(axis=0))
        hi = np.minimum(p1[:, :2].max(axis=0), p2[:, :2].max(axis=0))
        if np.any(hi <= lo):
            raise NoVolumeError(
                f"{s1.source or s1.name} and {s2.source or s2.name} do not overlap in projection "
                "along the axis; expected surface 2 to lie over surface 1"
            )
        bounds = np.array([lo, hi])
    footprint = segment_k(bounds, settings.grid_mm, settings.refine_mm, p2, s2.triangles)
    stage("footprint", 0.1)

    query = footprint.query_grid()
    hits1, hits2 = cast_z_rays_each([(p1, s1.triangles), (p2, s2.triangles)], footprint.lattice, query)
    stage("rays", 0.4)

    closed1, closed2 = s1.is_closed(), s2.is_closed()
    out1 = surface_orientation(p1, s1.triangles) if closed1 else 1
    out2 = surface_orientation(p2, s2.triangles) if closed2 else 1
    if closed1:
        hits1 = close_shell_seams(hits1, out1)
    if closed2:
        hits2 = close_shell_seams(hits2, out2)
    columns = select_columns(hits1, hits2, closed1, closed2, out1, out2, settings.min_thickness_mm)
    xy = footprint.xy
    tri = footprint.triangles
    tri_valid = columns.valid[tri].all(axis=1)
    z1f = np.nan_to_num(columns.z1)
    z2f = np.nan_to_num(columns.z2)
    steep = np.zeros(len(tri), dtype=bool)
    steep[tri_valid] = (
        (triangle_slopes(xy, z1f, tri[tri_valid]) > settings.max_slope)
        | (triangle_slopes(xy, z2f, tri[tri_valid]) > settings.max_slope)
    )
    sheets1 = facing_sheets(p1, s1.triangles)[columns.triangle1]
    sheets2 = facing_sheets(p2, s2.triangles)[columns.triangle2]
    sheet_change = tri_valid & (
        (sheets1[tri].min(axis=1) != sheets1[tri].max(axis=1)) | (sheets2[tri].min(axis=1) != sheets2[tri].max(axis=1))
    )
    steep &= ~sheet_change
    active = tri_valid & ~steep & ~sheet_change
    active, dropped_small, n_pieces = keep_pieces(tri, active, settings, footprint.n_nodes)
    if not active.any():
        counts = {STATUS_NAMES[k]: int(v) for k, v in enumerate(np.bincount(columns.status, minlength=len(STATUS_NAMES)))}
        raise NoVolumeError(
            f"no volume to mesh between {s1.source or s1.name} and {s2.source or s2.name}: "
            f"column status counts {counts} (grid {settings.grid_mm} mm, minimum thickness "
            f"{settings.min_thickness_mm} mm); expected surface 2 above surface 1 somewhere"
        )
    stage("columns", 0.5)

    rule = settings.layers
    smoothing = settings.smoothing
    if isinstance(rule, Graded) and smoothing.vertical:
        smoothing = replace(smoothing, vertical=False)
    # Build, judge by the solvers' own criteria, and leave out the few base
    # triangles whose cells checkMesh (or the Fluent limits set) would reject.
    limits = RepairLimits(skewness=settings.max_cell_skewness, aspect_ratio=settings.max_aspect_ratio,
                          squish=settings.max_squish)
    repaired = repair_columns(
        tri, active, lambda act, previous, with_cells: _build_columns(footprint, columns, act, rule, smoothing, settings,
                                                          previous, with_cells),
        limits, prune=lambda act: keep_pieces(tri, act, settings, footprint.n_nodes))
    built, active, rejected = repaired.built, repaired.active, repaired.rejected
    dropped_small = np.union1d(dropped_small, repaired.dropped)
    n_pieces = n_pieces if repaired.n_pieces is None else repaired.n_pieces
    stage("build", 0.9)
    z1, z2, levels, n_layers, capped, smooth_info = built.z1, built.z2, built.levels, built.n_layers, built.capped, built.smooth_info
    used_nodes = built.used_nodes
    points = frame.to_global(built.local_points)
    name1, name2 = settings.surface_names
    face_sets = {name1: built.face_sets["bottom"], name2: built.face_sets["top"], "lateral": built.face_sets["lateral"]}
    mesh = VolumeMesh(
        points=points,
        wedges=built.wedges,
        cell_zone=np.zeros(len(built.wedges), dtype=np.int32),
        cell_layer=built.cell_layer,
        cell_column=np.flatnonzero(active)[built.cell_column],
        zone_names=(settings.zone_name,),
        face_sets=face_sets,
        face_set_kinds={name1: "wall", name2: "wall", "lateral": "patch"},
    )
    # The structured topology is the mesh's topology (faces in another order).
    volumes = column_wedge_volumes(built.column_xy, built.local_tri, levels)
    mesh.seed(topology=built.topology, volumes=volumes)
    if volumes.min() <= 0:
        raise MesherError(f"internal error: {int((volumes <= 0).sum())} wedges with non-positive volume; please report")
    foam_summary = repaired.foam_summary()
    stage("assemble", 1.0)

    dual = dual_areas(footprint)
    status_area = np.bincount(columns.status, weights=dual, minlength=len(STATUS_NAMES))
    tri_area = footprint.triangle_areas()
    thickness = z2 - z1
    layer_heights = np.diff(levels, axis=1)
    report = {
        "pentamesh_version": __version__,
        "inputs": [surface_summary(s1), surface_summary(s2)],
        "settings": settings.as_dict(),
        "frame": {**frame.as_dict(), "turned": flipped},
        "counts": {
            "nodes": mesh.n_points,
            "wedges": mesh.n_cells,
            "layers": int(n_layers),
            "columns": int(len(used_nodes)),
            "base_triangles": int(active.sum()),
            "segment_k_nodes": int(footprint.n_nodes),
            "face_sets": {name: int(len(rows)) for name, rows in face_sets.items()},
            "pieces": n_pieces,
            "columns_wall_layers_capped": int(capped.sum()),
        },
        "areas_mm2": {
            "meshed": float(tri_area[active].sum()),
            "segment_k": float(tri_area.sum()),
            **{f"columns_{STATUS_NAMES[k]}": float(status_area[k]) for k in range(len(STATUS_NAMES)) if k != VALID},
            "steep": float(tri_area[steep].sum()),
            "sheet_change": float(tri_area[sheet_change].sum()),
            "rejected_by_checks": float(tri_area[rejected].sum()),
            "small_pieces": float(tri_area[dropped_small].sum()),
        },
        "column_counts": {STATUS_NAMES[k]: int(v) for k, v in enumerate(np.bincount(columns.status, minlength=len(STATUS_NAMES)))},
        "thickness_mm": {"min": float(thickness.min()), "max": float(thickness.max()), "mean": float(thickness.mean())},
        "layer_height_mm": {"min": float(layer_heights.min()), "max": float(layer_heights.max())},
        "volume_mm3": float(volumes.sum()),
        "openfoam_checks": foam_summary,
        "fluent_checks": repaired.fluent_summary(limits),
        "smoothing": smooth_info,
        "seconds": seconds,
        "warnings": warnings_out,
    }
    return MeshResult(mesh, report, frame, footprint, columns)


def keep_pieces(tri, active, settings, n_nodes):
    """Drop small (or all but the largest) connected pieces of the active triangles.

    Parameters
    ----------
    tri : (t, 3) int64
        Footprint triangles.
    active : (t,) bool
    settings : object
        With ``min_component_cells`` and ``keep_pieces`` ("largest" or "all").
    n_nodes : int
        Footprint nodes.

    Returns
    -------
    active : (t,) bool
    dropped : (d,) int64
        Triangles dropped here.
    n_pieces : int
        Pieces kept.
    """
    active = active.copy()
    labels = triangle_components(tri[active], n_nodes)
    if len(labels) == 0:
        return active, np.zeros(0, dtype=np.int64), 0
    sizes = np.bincount(labels)
    keep_piece = sizes >= settings.min_component_cells
    if settings.keep_pieces == "largest":
        keep_piece = np.arange(len(sizes)) == np.argmax(sizes)
    rows = np.flatnonzero(active)
    dropped = rows[~keep_piece[labels]]
    active[dropped] = False
    return active, dropped, int(keep_piece.sum())


@dataclass(frozen=True)
class _Built:
    """Columns over the active base triangles and, once built, their wedges (local frame).

    The fields from ``local_points`` on are None in a layout without cells
    (see :func:`mesher.repair.repair_columns`).
    """

    used_nodes: np.ndarray
    column_xy: np.ndarray
    local_tri: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    levels: np.ndarray
    n_layers: int
    capped: np.ndarray
    smooth_info: dict
    local_points: np.ndarray | None = None
    wedges: np.ndarray | None = None
    cell_layer: np.ndarray | None = None
    cell_column: np.ndarray | None = None
    face_sets: dict | None = None
    topology: object = None


def _build_columns(footprint, columns, active, rule, smoothing, settings, previous: _Built | None = None,
                   with_cells: bool = True) -> _Built:
    """Levels, smoothing and (``with_cells``) wedges over the active base triangles (local frame).

    With ``previous`` (a layout over a superset of the active triangles,
    during repair) its node heights are kept as they are: the columns left
    are a subset, their levels stay valid, and re-smoothing would only move
    cells that already passed the checks.
    """
    tri = footprint.triangles
    used_nodes, local_tri = unique_bounded(tri[active], footprint.n_nodes)
    xy = footprint.xy[used_nodes]
    z1, z2 = columns.z1[used_nodes], columns.z2[used_nodes]
    if previous is not None:
        rows = np.searchsorted(previous.used_nodes, used_nodes)
        levels, n_layers, capped, smooth_info = previous.levels[rows], previous.n_layers, previous.capped[rows], previous.smooth_info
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
        levels, smooth_info = taubin_smooth_levels(levels, local_tri, (0, n_layers), smoothing)
    layout = _Built(used_nodes, xy, local_tri, z1, z2, levels, n_layers, capped, smooth_info)
    if not with_cells:
        return layout
    extruded = extrude_columns(xy, local_tri, levels)
    topology = column_face_topology(extruded.wedges, local_tri, n_layers)
    return replace(layout, local_points=extruded.points, wedges=extruded.wedges, cell_layer=extruded.cell_layer,
                   cell_column=extruded.cell_column, face_sets=extruded.face_sets, topology=topology)


def surface_summary(surface: Surface) -> dict:
    """JSON-ready description of an input surface for reports."""
    return {
        "name": surface.name,
        "source": surface.source,
        "units": surface.units,
        "vertices": surface.n_points,
        "triangles": surface.n_triangles,
        "closed": surface.is_closed(),
        "cleanup": surface.cleanup.as_dict(),
    }
