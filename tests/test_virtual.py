"""The virtual (bone) surface (issue 4, item 4).

MediaPipe landmarks: see ``test_landmarks.MEDIAPIPE`` (MediaPipe vertex numbers).
"""

from __future__ import annotations

import itertools

import numpy as np

from mesher.landmark_meeting import MEET_RADII
import pytest
from scipy.interpolate import RBFInterpolator

from mesher.errors import ParameterError
from mesher.landmarks import LandmarkSet, snap_landmarks
from mesher.surface import surface_from_arrays
from mesher.virtual import VirtualSurfaceBuilder, _xy_signed_area, virtual_surface
from test_landmarks import mediapipe_face, mediapipe_landmarks


def landmark_vertices(face, landmarks):
    """Face vertex index of each landmark (they are placed at vertices)."""
    return np.array([np.argmin(np.linalg.norm(face.points - p, axis=1)) for p in landmarks.positions])


@pytest.mark.parametrize("method", ["paper", "smooth"])
def test_constant_depth_along_z_is_a_uniform_layer(method):
    face = mediapipe_face()
    v = virtual_surface(face, mediapipe_landmarks(face, 5.0), method=method, offset="z")
    if method == "smooth":
        np.testing.assert_allclose(v.thickness_mm, 5.0, atol=1e-9)
        np.testing.assert_allclose(face.points - v.surface.points, np.tile([0, 0, 5.0], (face.n_points, 1)), atol=1e-9)
    else:
        # The paper's zero-depth corners taper the depth; inside the landmarks' hull it is not constant either.
        assert v.thickness_mm.max() <= 5.0 + 1e-9 and v.thickness_mm.min() >= 0.0
    np.testing.assert_array_equal(v.surface.triangles, face.triangles)


def test_constant_depth_along_the_normal_is_uniform_along_the_offset():
    face = mediapipe_face()
    v = virtual_surface(face, mediapipe_landmarks(face, 5.0), method="smooth", offset="normal")
    np.testing.assert_allclose(v.thickness_mm, 5.0, atol=1e-9)
    offset = face.points - v.surface.points
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), 5.0, atol=1e-9)
    # Along the (smoothed, possibly turned) normal: never against the skin's outward side.
    assert (offset[:, 2] > 0).all()
    assert v.report["min_thickness_mm"] == pytest.approx(5.0) and v.report["max_thickness_mm"] == pytest.approx(5.0)


def _brute_force_delaunay_interpolation(control_xy, control_depth, point):
    """Linear interpolation in the Delaunay triangle holding ``point``, found by the
    empty-circumcircle rule over all triples (independent of scipy's Delaunay)."""
    for i, j, k in itertools.combinations(range(len(control_xy)), 3):
        a, b, c = control_xy[[i, j, k]]
        matrix = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
        if abs(np.linalg.det(matrix)) < 1e-12:
            continue
        s, t = np.linalg.solve(matrix, point - a)
        if s < -1e-12 or t < -1e-12 or s + t > 1 + 1e-12:
            continue
        # circumcircle of a, b, c
        d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        ux = ((a @ a) * (b[1] - c[1]) + (b @ b) * (c[1] - a[1]) + (c @ c) * (a[1] - b[1])) / d
        uy = ((a @ a) * (c[0] - b[0]) + (b @ b) * (a[0] - c[0]) + (c @ c) * (b[0] - a[0])) / d
        r = np.hypot(a[0] - ux, a[1] - uy)
        others = np.delete(np.arange(len(control_xy)), [i, j, k])
        if (np.hypot(control_xy[others, 0] - ux, control_xy[others, 1] - uy) > r + 1e-9).all():
            weights = np.array([1 - s - t, s, t])
            return float(weights @ control_depth[[i, j, k]])
    raise AssertionError("no Delaunay triangle holds the point")


def test_paper_method_is_linear_interpolation_of_the_delaunay_triangles():
    face = mediapipe_face()
    depths = [7.0, 6.0, 4.5, 8.0, 11.0, 11.5, 9.0, 9.5]
    ls = mediapipe_landmarks(face)
    for name, d in zip(ls.names, depths):
        ls = ls.with_depth(name, d)
    v = virtual_surface(face, ls, method="paper", offset="z")
    lo, hi = face.points[:, :2].min(axis=0), face.points[:, :2].max(axis=0)
    margin = 0.01 * (hi - lo) + 1e-9
    lo, hi = lo - margin, hi + margin
    control = np.vstack([ls.positions[:, :2], [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]])
    control_depth = np.r_[depths, 0, 0, 0, 0]
    rng = np.random.default_rng(0)
    for vertex in rng.choice(face.n_points, 25, replace=False):
        expected = _brute_force_delaunay_interpolation(control, control_depth, face.points[vertex, :2])
        assert v.thickness_mm[vertex] == pytest.approx(expected, abs=1e-9)
    # Hand-checked point: the pronasale itself carries its own depth.
    assert v.thickness_mm[landmark_vertices(face, ls)[0]] == pytest.approx(7.0, abs=1e-9)


def test_smooth_method_is_the_thin_plate_spline_exact_at_landmarks():
    face = mediapipe_face()
    depths = np.array([7.0, 6.0, 4.5, 8.0, 11.0, 11.5, 9.0, 9.5])
    ls = mediapipe_landmarks(face)
    for name, d in zip(ls.names, depths):
        ls = ls.with_depth(name, d)
    builder = VirtualSurfaceBuilder(face, ls, method="smooth", offset="z")
    reference = RBFInterpolator(ls.positions[:, :2], depths, kernel="thin_plate_spline", degree=1)(face.points[:, :2])
    np.testing.assert_allclose(builder.weights @ depths, reference, atol=1e-8)
    v = builder.evaluate(depths)
    np.testing.assert_allclose(v.thickness_mm, np.clip(reference, depths.min(), depths.max()), atol=1e-8)
    np.testing.assert_allclose(v.thickness_mm[landmark_vertices(face, ls)], depths, atol=1e-9)
    assert v.report["min_thickness_mm"] == pytest.approx(depths.min())
    assert v.report["max_at"]["nearest_landmark"] in ls.names


def test_builder_reuses_positions_for_new_depths():
    face = mediapipe_face()
    ls = mediapipe_landmarks(face)
    builder = VirtualSurfaceBuilder(face, ls, method="smooth", offset="normal")
    changed = ls.with_depth("menton", 9.0)
    assert builder.matches(changed)
    fresh = virtual_surface(face, changed, method="smooth", offset="normal")
    np.testing.assert_array_equal(builder.evaluate(changed.depths).surface.points, fresh.surface.points)
    assert not builder.matches(changed.removed("menton"))


def ridge(radius=10.0, n=40):
    """A convex half-cylinder ridge along y (bulging to +z, like a nose): curvature radius ``radius``."""
    angles = np.linspace(-0.8 * np.pi / 2, 0.8 * np.pi / 2, n + 1)
    ys = np.linspace(0, 40, 21)
    x = radius * np.sin(angles)
    z = radius * np.cos(angles)
    points = np.array([[xi, y, zi] for y in ys for xi, zi in zip(x, z)])
    m = n + 1
    tris = []
    for j in range(len(ys) - 1):
        for i in range(n):
            a = j * m + i
            tris += [[a, a + 1, a + m + 1], [a, a + m + 1, a + m]]
    return surface_from_arrays(points, np.array(tris), name="ridge")


def test_normal_offset_deeper_than_the_curvature_radius_is_fixed_not_folded():
    surface = ridge(radius=10.0)
    picks = np.array([[0, 5, 10], [-7, 35, 7], [7, 35, 7], [0, 20, 10]], dtype=float)
    ls = snap_landmarks(surface, ["a", "b", "c", "d"], picks, [15.0] * 4, max_distance_mm=5)
    builder = VirtualSurfaceBuilder(surface, ls, method="smooth", offset="normal")
    skin = builder.face  # the ridge with the four landmarks as vertices
    plain = skin.points - 15.0 * builder.directions  # the plain normal offset, unfixed
    skin_area = _xy_signed_area(skin.points[skin.triangles])
    assert (np.sign(_xy_signed_area(plain[skin.triangles])) != np.sign(skin_area)).any()
    v = virtual_surface(surface, ls, method="smooth", offset="normal")
    # A 15 mm normal offset of a 10 mm convex radius passes the axis and folds;
    # the fix turns it towards -z, and reports how much.
    assert any("turned towards -z" in w for w in v.warnings)
    assert 0 < v.report["turned"]["vertices"] < skin.n_points and v.report["turned"]["max_angle_deg"] > 0
    bone_area = _xy_signed_area(v.surface.points[skin.triangles])
    assert (np.sign(bone_area) == np.sign(skin_area)).all()
    # 15 mm along the (turned) direction everywhere, except where the bone was moved along z near a
    # landmark the fold guard released, so that the landmark's depth is still along its normal.
    released = v.report["turned"]["landmarks"]
    assert v.report["turned"]["met_along_normal"] == released and not v.report["turned"]["not_met"]
    distance = np.linalg.norm(skin.points - v.surface.points, axis=1)
    moved = np.abs(distance - 15.0) > 1e-9
    if released:
        at = np.array([picks[["a", "b", "c", "d"].index(n)] for n in released])
        near = np.linalg.norm(skin.points[:, None, :2] - at[None, :, :2], axis=2).min(axis=1)
        assert near[moved].max(initial=0.0) < MEET_RADII[-1] * 15.0 + 15.0
        targets = v.skin.points[v.landmark_vertices] - 15.0 * v.landmark_directions
        np.testing.assert_allclose(v.landmark_bone_points(), targets, atol=1e-9)
    else:
        assert not moved.any()


def test_too_few_collinear_or_sparse_landmarks():
    face = mediapipe_face()
    ls = mediapipe_landmarks(face)
    with pytest.raises(ParameterError, match="2 landmark\\(s\\); expected at least 3"):
        virtual_surface(face, LandmarkSet(ls.landmarks[:2]))
    midline = LandmarkSet(tuple(ls.by_name(n) for n in ("pronasale", "nasion", "forehead", "menton")))
    with pytest.raises(ParameterError, match="on one line"):
        virtual_surface(face, midline)
    with pytest.raises(ParameterError, match="unknown virtual surface method"):
        virtual_surface(face, ls, method="cubic")
    small = LandmarkSet(tuple(ls.by_name(n) for n in ("pronasale", "cheek R", "cheek L")))
    v = virtual_surface(face, small)
    assert any("cover" in w and "extrapolated" in w for w in v.warnings)
