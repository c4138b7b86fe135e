"""The virtual (bone) surface: landmarks with soft-tissue depths -> a surface below the skin.

Two methods (paper section 2.6 and a smoother one):

``"paper"``
    Delaunay triangulation, in xy, of the landmarks plus four zero-depth
    corner points at the face's xy bounding box (enlarged by 1 %), depth
    interpolated linearly in each triangle. Beyond the landmarks the depth
    tapers linearly to zero at the corners.
``"smooth"``
    Thin-plate spline (kernel r^2 log r, plus a linear polynomial) of depth
    over the xy positions of the landmarks, exact at the landmarks. Beyond the
    landmarks the spline continues with its linear trend, and every depth is
    clamped to the range [smallest, largest] landmark depth, so the layer is
    never thinner than the thinnest landmark or thicker than the thickest one
    anywhere (also where the spline would overshoot between landmarks).

The depth at every face vertex is a linear function of the landmark depths,
``d = W @ depths`` (then clamped for ``"smooth"``); :class:`VirtualSurfaceBuilder`
computes ``W`` once for fixed landmark positions (:mod:`mesher.depth_interpolation`),
so a depth change costs one small matrix product plus the fold checks.

Offset: ``"z"`` moves each skin vertex by its depth along -z (the paper);
``"normal"`` moves it along minus its vertex normal (area-weighted, oriented
towards +z, averaged over a few rings), so the depth is the thickness
measured perpendicular to the skin.

Folds and crossings. A z offset of a skin that is a height field over xy can
never fold. A normal offset folds where the skin's radius of curvature is
smaller than the depth. Checked after every evaluation: (a) a bone triangle
whose xy orientation differs from its skin triangle's (the mesher sees the
bone along z, so it must stay a height field over xy); (b) a crossing: the
offset from a skin vertex passes through another part of the skin (an ear, the
far side of the nose, a thin scan) before it reaches its depth. Skin triangles
steeper than ``tolerances.STEEP_SKIN_SLOPE`` (seen edge-on along z) or facing
-z are left out of both checks. Fix of folds: the normals are first averaged
over ``NORMAL_SMOOTHING_ROUNDS`` rings; where a fold or crossing remains, the
lateral (xy) part of the offset direction is scaled down to zero at those
vertices and ramps back to full over ``FOLD_RAMP`` times the largest depth,
repeatedly, until nothing folds (pure -z never folds); if a fold remains,
:class:`~mesher.errors.SurfaceError` refuses. The direction at a landmark is
kept (its depth is along its normal, exactly: every landmark is a skin vertex,
:mod:`mesher.landmark_vertices`), and near it the turned directions lean towards
the landmark's (:data:`LANDMARK_LEAN`); only where the folds around a landmark
cannot be fixed otherwise is it released and turned like the rest. The report's
``turned`` gives the vertices turned, their fraction, those turned to pure -z,
the largest angle turned and the landmarks released. Crossings are never refused: the
depth of such a vertex is clamped to half its distance to the skin on the other
side (the layer of each side then reaches at most half way through the body
part), and the report lists how many vertices were clamped, by how much and
near which landmarks. Crossings at steep or overhanging skin (under the nose
tip, the sides of the face) are inherited from the skin and reported as
warnings.

Region. With a :class:`~mesher.tissue_region.TissueRegion` the depth is kept
inside the landmarks' hull and tapers to zero across its margin
(:mod:`mesher.tissue_region`), with the triangles the user painted in or out
(:meth:`VirtualSurfaceBuilder.paint_region`); without one it covers the whole face.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .depth_interpolation import paper_weights, tps_weights
from .landmark_vertices import skin_with_landmarks
from .errors import ParameterError, SurfaceError
from .surface import Surface, facing_sign, facing_vertex_normals
from .tissue_region import TissueRegion, landmark_region, painted_region
from .tolerances import MIN_THICKNESS_MM, STEEP_SKIN_SLOPE
from .tolerances import COLLINEAR_RATIO, MIN_COVERAGE

METHODS = ("paper", "smooth")
OFFSETS = ("z", "normal")

#: Fewer landmarks than this cannot define a depth field over a surface.
MIN_LANDMARKS = 3



#: Blend rounds of the fold fix before refusing.
FOLD_FIX_ROUNDS = 40

#: The lateral part of the normal offset ramps from 0 at a fold to full over
#: this many times the largest depth.
FOLD_RAMP = 1.5

#: Around a landmark whose direction the fold guard keeps, turned directions lean
#: towards the landmark's, fully at it and not at all beyond this many times its depth.
LANDMARK_LEAN = 1.0

#: Vertex normals are averaged over this many rings of neighbours, so the
#: normal offset follows the face at the scale of the tissue, not of a triangle.
NORMAL_SMOOTHING_ROUNDS = 10

#: The clearance rays start this far inside the skin (mm): well above the float32
#: rounding of Open3D's ray caster at head coordinates (about 1e-5 mm), so that a
#: ray does not hit its own vertex's triangles, and well below any tissue depth.
CLEARANCE_START_MM = 0.01


@dataclass(frozen=True)
class VirtualSurface:
    """The bone side of a tissue layer.

    Attributes
    ----------
    surface : Surface
        The virtual surface (mm): the skin's triangles, moved vertices.
    thickness_mm : (n,) float64
        Depth at each face vertex (mm): the distance from skin vertex to bone
        vertex, along the offset direction except where the bone was moved
        along z near a landmark the fold guard released.
    report : dict
        JSON-ready: method, offset, min/max thickness (inside the landmarks' hull
        when there is a region) with vertex, position and
        nearest landmark, coverage, vertices whose offset was turned towards -z,
        vertices whose depth was clamped, the region.
    warnings : tuple of str
    region : TissueRegion, optional
        Where the layer is (None: the whole face).
    skin : Surface, optional
        The skin the bone is the offset of: the face with every landmark a
        vertex (:mod:`mesher.landmark_vertices`); ``surface`` has its triangles.
    landmark_vertices : (p,) int64
        The skin vertex of each landmark.
    landmark_directions : (p, 3) float64
        The unit offset direction chosen at each landmark (+z, or its
        smoothed normal): the bone point of landmark ``i`` is
        ``skin.points[v] - thickness_mm[v] * landmark_directions[i]``
        unless ``landmark_turned[i]``; then the bone surface is moved near it
        so that it passes through the point at its depth along that direction
        (``landmark_bone``, :mod:`mesher.landmark_meeting`) where it can be.
    landmark_turned : (p,) bool
        Landmarks whose direction the fold guard had to turn (see ``report["turned"]``).
    landmark_bone : (p, 3) float64, optional
        The point of the bone surface on each landmark's offset line at its
        depth (None: each landmark's own bone vertex).
    clamped : (n,) bool, optional
        The skin vertices whose depth was clamped to half their distance to
        the skin on the other side (``report["clamped"]`` counts them); None
        when none was.
    """

    surface: Surface
    thickness_mm: np.ndarray
    report: dict = field(default_factory=dict)
    warnings: tuple = ()
    region: TissueRegion | None = None
    skin: Surface | None = None
    landmark_vertices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    landmark_directions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    landmark_turned: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    clamped: np.ndarray | None = None
    landmark_bone: np.ndarray | None = None

    def landmark_bone_points(self) -> np.ndarray:
        """(p, 3) float64: the bone point under each landmark (mm): on its offset line at its
        depth (its own bone vertex, or where a released landmark's bone was moved to)."""
        if self.landmark_bone is not None:
            return self.landmark_bone
        return self.surface.points[self.landmark_vertices]


def vertex_normals(surface: Surface, at: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) float64: unit area-weighted vertex normals, oriented so that most
    point towards +z (anterior for a face), or, with ``at`` (vertex indices,
    such as those nearest to the landmarks), so that those do (a closed head's
    normals sum to zero); +z where a vertex has none."""
    normals = facing_vertex_normals(surface.points, surface.triangles, at)
    normals[~normals.any(axis=1)] = (0.0, 0.0, 1.0)
    return normals


def _hull_area(xy: np.ndarray) -> float:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return float(ConvexHull(xy).volume)
    except (QhullError, ValueError):
        return 0.0


class VirtualSurfaceBuilder:
    """Precomputed depth interpolation for one face and fixed landmark positions.

    Parameters
    ----------
    face : Surface
        The skin (mm), +z anterior.
    landmarks : LandmarkSet
        Landmarks on ``face``; their positions fix the interpolation, their
        depths are ignored here (pass depths to :meth:`evaluate`).
    method : {"paper", "smooth"}
    offset : {"z", "normal"}
    region_margin_mm : float, optional
        Keep the depth to the landmarks' hull, tapering to zero over this
        margin (:func:`mesher.tissue_region.landmark_region`); None: the whole face.
    region_paint : (added, removed), optional
        Triangles of ``face`` painted into and out of that region
        (:meth:`paint_region`); ignored without a margin.

    Raises
    ------
    ParameterError
        Unknown method or offset, fewer than three landmarks, landmarks on
        one line in xy, a margin that is not a positive number, or a painted
        region the layer cannot lie under (:func:`mesher.tissue_region.painted_region`).
    """

    def __init__(self, face: Surface, landmarks, method: str = "smooth", offset: str = "z",
                 region_margin_mm: float | None = None, region_paint=((), ())):
        if method not in METHODS:
            raise ParameterError(f"unknown virtual surface method {method!r}; expected one of {', '.join(METHODS)}")
        if offset not in OFFSETS:
            raise ParameterError(f"unknown offset {offset!r}; expected one of {', '.join(OFFSETS)}")
        if len(landmarks) < MIN_LANDMARKS:
            raise ParameterError(
                f"{len(landmarks)} landmark(s); expected at least {MIN_LANDMARKS} to define the tissue depth"
            )
        landmarks.check_surface(face)
        # Every landmark a skin vertex, so that its depth is applied at it (mesher.landmark_vertices).
        inserted = skin_with_landmarks(face, np.array([item.triangle for item in landmarks.landmarks]),
                                       landmarks.positions)
        face = inserted.surface
        self.face = face
        self.landmark_insertion = inserted
        self.method = method
        self.offset = offset
        self.names = landmarks.names
        self.positions = landmarks.positions.copy()
        xy = self.positions[:, :2]
        spread = np.linalg.svd(xy - xy.mean(axis=0), compute_uv=False)
        if spread[0] == 0 or spread[1] < COLLINEAR_RATIO * spread[0]:
            raise ParameterError(
                f"the {len(xy)} landmarks lie (nearly) on one line in the projection (xy): their spread across "
                f"that line is {spread[1] / max(spread[0], 1e-300):.2g} of their spread along it; expected them "
                "spread over the face"
            )
        vertices_xy = face.points[:, :2]
        self.weights = (paper_weights(xy, vertices_xy, vertices_xy) if method == "paper"
                        else tps_weights(xy, vertices_xy))
        self._landmark_vertices = inserted.vertices
        self._margin_region = (None if region_margin_mm is None
                               else landmark_region(face.points, face.triangles, self.positions, region_margin_mm))
        self.region = self._margin_region
        self._paint = ((), ())
        self.paint_region(*region_paint)
        self.directions = (self._smoothed_normals() if offset == "normal"
                           else np.tile([0.0, 0.0, 1.0], (face.n_points, 1)))
        self._last_fixed = None
        corners = face.points[face.triangles]
        self._skin_xy_area = _xy_signed_area(corners)
        self._skin_normals = face.triangle_normals()
        # Steep or overhanging skin (steeper than the mesher meshes, or facing -z):
        # folds and crossings there come from the skin itself, not from the depths.
        unit_nz = self._skin_normals[:, 2] / np.maximum(np.linalg.norm(self._skin_normals, axis=1), 1e-300)
        facing = facing_sign(face.points, face.triangles, self._landmark_vertices)
        self._steep = facing * unit_nz < 1.0 / np.sqrt(1.0 + STEEP_SKIN_SLOPE ** 2)
        self._skin_folded_vertex = np.zeros(face.n_points, bool)
        self._skin_folded_vertex[face.triangles[self._steep]] = True
        self._neighbours = None
        self._scene = None
        face_area = float(np.abs(self._skin_xy_area).sum())
        self.coverage = _hull_area(xy) / face_area if face_area > 0 else 0.0
        self._nearest = None
        self._kept = np.zeros(face.n_points, bool)  # landmark vertices whose direction the fold guard keeps
        self._pull = np.zeros(face.n_points)  # how far turned directions lean towards the nearest landmark's

    def paint_region(self, added=(), removed=()) -> None:
        """Use the margin's region with triangles of the face as read added and removed
        (no triangles: the margin's region); the interpolation is kept.

        Raises
        ------
        ParameterError
            As :func:`mesher.tissue_region.painted_region`; the region is then unchanged.
        """
        paint = (tuple(added or ()), tuple(removed or ()))
        if self._margin_region is None or paint == self._paint:
            return
        self.region = painted_region(self._margin_region, self.face.points, self.face.triangles,
                                     self.landmark_insertion.origin, *paint, self._landmark_vertices, self.names)
        self._paint = paint
        self._last_fixed = None

    # -- evaluation ---------------------------------------------------------------------

    def matches(self, landmarks) -> bool:
        """True if ``landmarks`` has this builder's names and positions (only depths may differ)."""
        return landmarks.names == self.names and np.array_equal(landmarks.positions, self.positions)

    def depth_field(self, depths) -> np.ndarray:
        """(n,) float64: depth at each face vertex (mm) for landmark depths (p,) mm."""
        depths = np.asarray(depths, dtype=np.float64).reshape(-1)
        if depths.shape != (len(self.names),):
            raise ParameterError(f"{depths.size} depths for {len(self.names)} landmarks")
        if not np.isfinite(depths).all() or (depths < 0).any():
            raise ParameterError(f"landmark depths must be finite and >= 0 mm; got {depths}")
        field_mm = np.einsum("ij,j->i", self.weights, depths, optimize=False)  # not BLAS: see tps_weights
        if self.method == "smooth":
            field_mm = np.clip(field_mm, depths.min(), depths.max())
        if self.region is not None:
            field_mm = field_mm * self.region.taper
        return np.maximum(field_mm, 0.0)

    def evaluate(self, depths, warm: bool = False) -> VirtualSurface:
        """The virtual surface for landmark depths ``depths`` (p,) mm.

        Parameters
        ----------
        depths : (p,) array_like of float
        warm : bool
            Start the fold fix from the places found by the previous call (the
            GUI's live preview: fast, but may differ slightly from a fresh
            evaluation; sessions and meshes always evaluate fresh).

        Raises
        ------
        SurfaceError
            The offset surface folds and cannot be fixed (crossings are
            clamped, never refused).
        """
        depth = self.depth_field(depths)
        self._kept[:] = False
        self._kept[self._landmark_vertices] = True
        if self.offset == "normal":
            nearest = self._nearest_landmark()
            reach = LANDMARK_LEAN * np.asarray(depths, float)[nearest]
            gap = np.linalg.norm(self.face.points - self.positions[nearest], axis=1)
            self._pull = np.clip(1.0 - gap / np.maximum(reach, 1e-9), 0.0, 1.0)
        notes = []
        lateral = np.ones(self.face.n_points)
        fixed = self._last_fixed.copy() if (warm and self._last_fixed is not None) else np.zeros(self.face.n_points, bool)
        if fixed.any():
            lateral = self._lateral_fraction(fixed, depth)
        bone, clearance = self._bone(depth, lateral)
        folds, crossing = self._problems(bone, depth, clearance)
        rounds = 0
        while self.offset == "normal" and rounds < FOLD_FIX_ROUNDS:
            bad = np.zeros(self.face.n_points, bool)
            bad[self.face.triangles[folds].ravel()] = True
            bad |= crossing & ~self._skin_folded_vertex
            if not bad.any():
                break
            # The direction at a landmark is kept (its depth is along its normal) unless
            # turning the skin around it cannot stop the fold: a folded triangle whose
            # other corners are turned fully has the landmark as a corner; then it is
            # released (and reported).
            if not (bad & ~fixed & ~self._kept).any():
                stuck = np.zeros(self.face.n_points, bool)
                stuck[self.face.triangles[folds].ravel()] = True
                if not (stuck & self._kept).any():
                    # Folds where the directions lean towards a landmark's: release that landmark.
                    leaning = stuck & (self._pull > 0)
                    stuck = np.zeros(self.face.n_points, bool)
                    stuck[self._landmark_vertices[np.unique(self._nearest_landmark()[leaning])]] = True
                    if not (stuck & self._kept).any():
                        break
                self._kept &= ~stuck
            bad &= ~self._kept
            rounds += 1
            fixed |= bad
            lateral = self._lateral_fraction(fixed, depth)
            bone, clearance = self._bone(depth, lateral)
            folds, crossing = self._problems(bone, depth, clearance)
        self._last_fixed = fixed
        if folds.any():
            where = self.face.points[self.face.triangles[np.flatnonzero(folds)[0], 0]]
            raise SurfaceError(
                f"the virtual surface folds in {int(folds.sum())} triangles (first near "
                f"({where[0]:.1f}, {where[1]:.1f}, {where[2]:.1f}) mm) even after turning the "
                f"{self.offset} offset towards -z; reduce the depths there or use offset 'z'"
            )
        inherited = crossing & self._skin_folded_vertex
        # Never through the skin: at most half way to the skin on the other side.
        clamped = (depth > 0.5 * clearance) & ~self._skin_folded_vertex
        clamp = self._clamp_report(clamped, depth - 0.5 * clearance)
        if clamped.any():
            depth = np.where(clamped, 0.5 * clearance, depth)
            bone = self._bone(depth, lateral)[0]
            notes.append(_clamp_note(clamp))
        if inherited.any():
            notes.append(
                f"{int(inherited.sum())} bone vertices lie above the skin along z where the skin itself "
                "overhangs along z (under the nose tip) or is seen edge-on along z (tolerances.STEEP_SKIN_SLOPE)"
            )
        bone, landmark_bone, met = self._meet_released(bone, depth, lateral, clearance)
        if met is not None:
            depth = np.linalg.norm(self.face.points - bone, axis=1)
        turn = self._turn_report(lateral, met)
        if turn["vertices"]:
            notes.append(
                f"the normal offset of {turn['vertices']} of {self.face.n_points} vertices "
                f"({100 * turn['fraction']:.0f}%) was turned towards -z (near a landmark, towards its direction), by up to {turn['max_angle_deg']:.0f} degrees "
                f"(to pure -z at {turn['to_pure_z']}) so that the virtual surface does not fold"
                + (f"; also at landmarks {', '.join(turn['landmarks'])}" if turn["landmarks"] else "; never at a landmark")
                + (f"; the bone was moved near {', '.join(turn['met_along_normal'])} so that their depth is still "
                   "along their normal" if turn["met_along_normal"] else "")
                + (f"; the depth of {', '.join(turn['not_met'])} is not along their normal" if turn["not_met"] else "")
            )
        if self.region is None and self.coverage < MIN_COVERAGE:
            notes.append(
                f"the landmarks cover {100 * self.coverage:.0f}% of the face's projected area (expected at least "
                f"{100 * MIN_COVERAGE:.0f}%); the depths elsewhere are extrapolated"
            )
        small = [n for n, d in zip(self.names, np.asarray(depths, float)) if d < MIN_THICKNESS_MM]
        if small:
            notes.append(f"landmarks {', '.join(small)} have a depth below {MIN_THICKNESS_MM:g} mm: no tissue layer there")
        surface = Surface(bone, self.face.triangles, name=f"{self.face.name} bone ({self.method}, {self.offset})",
                          source=None, units="mm")
        depth.setflags(write=False)
        report = self._report(depth, lateral, inherited, turn)
        report["clamped"] = clamp
        if self.region is not None:
            report["region"] = self.region.describe()
        report["warnings"] = list(notes)
        return VirtualSurface(surface, depth, report, tuple(notes), self.region, self.face,
                              self._landmark_vertices, self.directions[self._landmark_vertices],
                              lateral[self._landmark_vertices] < 1, clamped if clamped.any() else None,
                              landmark_bone)

    def _meet_released(self, bone: np.ndarray, depth: np.ndarray, lateral: np.ndarray, clearance: np.ndarray):
        """Move the bone through the point at each released landmark's depth along its normal
        (:mod:`mesher.landmark_meeting`).

        Returns
        -------
        bone : (n, 3) float64
            The bone vertices, moved along z near the released landmarks.
        points : (p, 3) float64 or None
            The bone point on each landmark's normal at its depth (its own bone
            vertex where its direction was kept, or where it was not met); None
            when no landmark was released.
        met : (p,) bool or None
            Landmarks whose depth is along their normal; None when none was released.
        """
        from .landmark_meeting import meet_targets

        vertices = self._landmark_vertices
        released = lateral[vertices] < 1
        if self.offset != "normal" or not released.any():
            return bone, None, None
        targets = self.face.points[vertices] - depth[vertices, None] * self.directions[vertices]
        # Never through the skin: as the clamp, at most half the way to the skin on the other side.
        limit = np.where(self._skin_folded_vertex, np.inf, np.maximum(0.5 * clearance, depth))

        def acceptable(trial: np.ndarray) -> bool:
            return bool((np.linalg.norm(self.face.points - trial, axis=1) <= limit + 1e-9).all())

        keep = np.zeros(self.face.n_points, bool)
        keep[vertices[~released]] = True
        moved, met_released = meet_targets(bone, self.face.triangles, targets[released], depth[vertices][released],
                                           acceptable, keep=keep)
        met = ~released
        met[released] = met_released
        points = moved[vertices].copy()
        points[released & met] = targets[released & met]
        return moved, points, met

    def _lateral_fraction(self, fixed: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(n,) float64 in [0, 1]: how much of the normal's lateral (xy) part each
        vertex keeps; 0 at fold places, rising linearly with distance to 1 over
        :data:`FOLD_RAMP` times the largest depth (a gentle ramp, since an abrupt
        change of direction folds the surface itself)."""
        from scipy.spatial import cKDTree

        if not fixed.any():
            return np.ones(self.face.n_points)
        distance = cKDTree(self.face.points[fixed]).query(self.face.points)[0]
        lateral = np.clip(distance / (FOLD_RAMP * max(float(depth.max()), 1e-9)), 0.0, 1.0)
        lateral[self._kept] = 1.0
        return lateral

    def _turned(self, lateral: np.ndarray) -> np.ndarray:
        """(n, 3) float64: the unit offset directions with their lateral (xy) parts scaled by ``lateral``."""
        directions = self.directions
        if (lateral < 1).any():
            mixed = np.column_stack([lateral[:, None] * directions[:, :2], directions[:, 2:]])
            mixed /= np.linalg.norm(mixed, axis=1, keepdims=True)
            if self._kept.any():
                # Near a kept landmark, lean towards its direction rather than -z: the skin
                # around it then moves along one direction, which does not fold it.
                nearest = self._nearest_landmark()
                lean = (1.0 - lateral) * self._pull * self._kept[self._landmark_vertices][nearest]
                target = directions[self._landmark_vertices][nearest]
                mixed = (1.0 - lean)[:, None] * mixed + lean[:, None] * target
                mixed /= np.linalg.norm(mixed, axis=1, keepdims=True)
            directions = mixed
        return directions

    def _bone(self, depth: np.ndarray, lateral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bone vertices (n, 3) mm and each skin vertex's clearance (n,) mm along its offset direction."""
        directions = self._turned(lateral)
        return self.face.points - depth[:, None] * directions, self._clearance(directions, depth)

    def _problems(self, bone: np.ndarray, depth: np.ndarray, clearance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(folded triangles (m,) bool, vertices whose offset passes through the skin (n,) bool)."""
        crossing = depth >= clearance
        if self.offset == "z":
            # A z offset keeps every xy projection: no folds.
            return np.zeros(self.face.n_triangles, bool), crossing
        # The mesher sees the bone along z: it must stay a height field with the
        # skin's orientation in xy (a flip there is a fold of the offset surface).
        return self._folded(bone), crossing

    def _folded(self, bone: np.ndarray) -> np.ndarray:
        """(m,) bool: bone triangles whose xy orientation differs from their skin triangle's
        (steep skin left out)."""
        xy_area = _xy_signed_area(bone[self.face.triangles])
        return ~self._steep & (np.sign(xy_area) != np.sign(self._skin_xy_area))

    def _clearance(self, directions: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(n,) float64: distance (mm) from each skin vertex along minus its offset
        direction to the next skin; inf where there is none (or the vertex does not move)."""
        import open3d as o3d

        clearance = np.full(self.face.n_points, np.inf)
        moved = np.flatnonzero(depth > 0)
        if len(moved) == 0:
            return clearance
        if self._scene is None:
            self._scene = o3d.t.geometry.RaycastingScene()
            self._scene.add_triangles(o3d.core.Tensor(self.face.points.astype(np.float32)),
                                      o3d.core.Tensor(self.face.triangles.astype(np.uint32)))
        inward = -directions[moved]
        rays = np.hstack([self.face.points[moved] + CLEARANCE_START_MM * inward, inward]).astype(np.float32)
        hit = self._scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64) + CLEARANCE_START_MM
        clearance[moved] = hit
        return clearance

    def _clamp_report(self, clamped: np.ndarray, reduction: np.ndarray) -> dict:
        """JSON-ready: clamped vertices, largest reduction (mm) over them, count per nearest landmark (most first).

        Parameters
        ----------
        clamped : (n,) bool
        reduction : (n,) float64
            How much each vertex's depth is reduced (mm; read only where clamped).
        """
        if not clamped.any():
            return {"vertices": 0, "max_reduction_mm": 0.0, "near_landmarks": {}}
        counts = np.bincount(self._nearest_landmark()[clamped], minlength=len(self.names))
        order = np.argsort(-counts, kind="stable")
        return {"vertices": int(clamped.sum()), "max_reduction_mm": float(reduction[clamped].max()),
                "near_landmarks": {self.names[i]: int(counts[i]) for i in order if counts[i]}}

    def _nearest_landmark(self) -> np.ndarray:
        """(n,) int64: index of the landmark nearest to each face vertex."""
        from scipy.spatial import cKDTree

        if self._nearest is None:
            self._nearest = cKDTree(self.positions).query(self.face.points)[1]
        return self._nearest

    def _smoothed_normals(self) -> np.ndarray:
        normals = vertex_normals(self.face, self._landmark_vertices)
        for _ in range(NORMAL_SMOOTHING_ROUNDS):
            normals = np.column_stack([self._smooth(normals[:, k]) for k in range(3)])
            normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return normals

    def _smooth(self, values: np.ndarray) -> np.ndarray:
        """One pass of averaging over triangle neighbours ."""
        total = np.zeros(self.face.n_points)
        count = np.zeros(self.face.n_points)
        tri_mean = values[self.face.triangles].mean(axis=1)
        for k in range(3):
            np.add.at(total, self.face.triangles[:, k], tri_mean)
            np.add.at(count, self.face.triangles[:, k], 1)
        return total / np.maximum(count, 1)

    def _report(self, depth: np.ndarray, lateral: np.ndarray, inherited: np.ndarray, turn: dict) -> dict:
        nearest = self._nearest_landmark()

        def at(index):
            return {"vertex": int(index), "position_mm": [float(v) for v in self.face.points[index]],
                    "nearest_landmark": self.names[int(nearest[index])]}

        # With a region, the figures of the part at full depth (the taper thins by design).
        within = (np.flatnonzero(self.region.taper == 1.0) if self.region is not None
                  else np.arange(len(depth)))
        if len(within) == 0:
            within = np.arange(len(depth))
        low, high = within[np.argmin(depth[within])], within[np.argmax(depth[within])]
        return {
            "method": self.method,
            "offset": self.offset,
            "landmarks": len(self.names),
            "min_thickness_mm": float(depth[low]),
            "min_at": at(low),
            "max_thickness_mm": float(depth[high]),
            "max_at": at(high),
            "mean_thickness_mm": float(depth[within].mean()),
            "coverage": float(self.coverage),
            "turned_vertices": int((lateral < 1).sum()),
            "turned": turn,
            "landmark_vertices": {"inserted": int(sum(k != "vertex" for k in self.landmark_insertion.kinds)),
                                  "min_angle_deg": self.landmark_insertion.min_angle_deg},
            "overhang_vertices": int(inherited.sum()),
        }

    def _turn_report(self, lateral: np.ndarray, met: np.ndarray | None = None) -> dict:
        """JSON-ready: how much of the surface the fold guard turned (count, fraction of the vertices,
        how many to pure -z, the largest angle turned in degrees, the landmarks released and the angle
        of their normals from +z, and which of those still have their depth along their normal, ``met``)."""
        turned = lateral < 1
        final = self._turned(lateral)
        cosine = np.einsum("ij,ij->i", final[turned], self.directions[turned])
        at_landmarks = [self.names[i] for i, v in enumerate(self._landmark_vertices) if turned[v]]
        # How steep the skin is at each of those: the angle of its offset direction from +z.
        tilt = {self.names[i]: float(np.degrees(np.arccos(np.clip(self.directions[v, 2], -1.0, 1.0))))
                for i, v in enumerate(self._landmark_vertices) if turned[v]}
        pure_z = turned & (np.hypot(final[:, 0], final[:, 1]) < 1e-12)
        return {"vertices": int(turned.sum()), "fraction": float(turned.mean()),
                "to_pure_z": int(pure_z.sum()), "landmarks": at_landmarks, "landmark_tilt_deg": tilt,
                "met_along_normal": [n for n in at_landmarks if met is not None and met[self.names.index(n)]],
                "not_met": [n for n in at_landmarks if met is None or not met[self.names.index(n)]],
                "max_angle_deg": float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))).max()) if turned.any() else 0.0}


def _clamp_note(clamp: dict) -> str:
    """The warning of clamped vertices (:meth:`VirtualSurfaceBuilder._clamp_report`): count, largest
    reduction and the landmarks they are near."""
    listed = ", ".join(f"{name} ({count})" for name, count in list(clamp["near_landmarks"].items())[:5])
    return (f"the depth of {clamp['vertices']} skin vertices was clamped to half their distance to the skin on "
            f"the other side (by up to {clamp['max_reduction_mm']:.1f} mm), so that the virtual surface stays "
            f"inside the body; nearest landmarks: {listed}")


def _xy_signed_area(corners: np.ndarray) -> np.ndarray:
    """(m,) float64: signed area of triangles (m, 3, 3) projected on xy (mm^2)."""
    a, b, c = corners[:, 0, :2], corners[:, 1, :2], corners[:, 2, :2]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def virtual_surface(face: Surface, landmarks, method: str = "smooth", offset: str = "z",
                    region_margin_mm: float | None = None, region_paint=((), ())) -> VirtualSurface:
    """The virtual (bone) surface of a face and landmarks with depths.

    Parameters
    ----------
    face : Surface
        Skin surface (mm), +z anterior.
    landmarks : LandmarkSet
        At least three landmarks on ``face``, not on one line in xy.
    method : {"paper", "smooth"}
    offset : {"z", "normal"}
    region_margin_mm : float, optional
        Keep the layer to the landmarks' hull grown by this (mm); None: the whole face.
    region_paint : (added, removed), optional
        Triangles of ``face`` painted into and out of that region.

    Returns
    -------
    VirtualSurface
    """
    return VirtualSurfaceBuilder(face, landmarks, method, offset, region_margin_mm,
                                 region_paint).evaluate(landmarks.depths)
