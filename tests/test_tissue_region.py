"""The tissue region (issue 16, item 1): the layer where the landmarks are, on a whole head too.

A bust-like case: the whole NIOSH medium head (closed, skull, neck and ears),
with the same landmarks as the face crop of ``test_tissue``. Before the region,
the virtual surface was refused on it ("crosses the skin at 31 vertices").
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import shared_data_path
from judges import checkmesh
from mesher.cli import main
from mesher.errors import ParameterError
from mesher.export import write_mesh
from mesher.landmark_io import write_landmarks
from mesher.landmarks import LandmarkSet, landmark_on_surface
from mesher.surface import surface_from_arrays
from mesher.surface_io import read_surface
from mesher.tissue import mesh_tissue, tissue_settings
from mesher.tissue_region import distance_outside, landmark_region
from mesher.virtual import virtual_surface
from synthetic import grid_points, grid_triangles
from test_tissue import THICKNESS_TOLERANCE_MM, niosh_landmarks, z_on


@pytest.fixture(scope="module")
def head():
    return read_surface(shared_data_path() / "headforms" / "niosh_medium_20k.stl")


@pytest.fixture(scope="module")
def head_landmarks(head):
    return niosh_landmarks(head)


def _plane(size=100.0, n=50, z=0.0, flip=False):
    points = grid_points(size, n, z=z)  # n x n squares: (n + 1)^2 points
    triangles = grid_triangles(n, n)
    return points, triangles[:, ::-1] if flip else triangles


def _marks_on(surface, xy, depth):
    """Landmarks dropped onto a surface at (x, y), all of one depth."""
    from mesher.surface_points import drop_onto_surface

    tri, bary, _ = drop_onto_surface(surface, [tuple(p) for p in xy])
    return LandmarkSet(tuple(landmark_on_surface(surface, f"m{k}", t, b, depth) for k, (t, b) in enumerate(zip(tri, bary))))


# ------------------------------------------------------------------ geometry

def test_distance_outside_a_convex_polygon_is_zero_inside_and_exact_outside():
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    points = np.array([[5.0, 5.0], [0.0, 0.0], [13.0, 5.0], [5.0, -2.0], [13.0, 14.0], [-3.0, -4.0]])
    np.testing.assert_allclose(distance_outside(points, square), [0, 0, 3, 2, 5, 5])


def test_taper_is_one_in_the_hull_zero_beyond_the_margin_and_monotone_between():
    points, triangles = _plane()
    marks = np.array([[-20.0, -20.0, 0.0], [20.0, -20.0, 0.0], [20.0, 20.0, 0.0], [-20.0, 20.0, 0.0]])
    region = landmark_region(points, triangles, marks, margin_mm=10.0)
    d = distance_outside(points[:, :2], region.hull_xy)
    assert (region.taper[d == 0] == 1.0).all()
    assert (region.taper[d >= 10.0] == 0.0).all()
    ring = (d > 0) & (d < 10.0)
    order = np.argsort(d[ring])
    assert (np.diff(region.taper[ring][order]) <= 1e-12).all() and (region.taper[ring] > 0).all()
    with pytest.raises(ParameterError, match="margin"):
        landmark_region(points, triangles, marks, margin_mm=0.0)


def test_region_leaves_skin_behind_the_face_alone(head, head_landmarks):
    region = landmark_region(head.points, head.triangles, head_landmarks.positions)
    depth_taken = region.taper > 0
    # The back of the head (same x, y as the face) keeps its skin; the region
    # ends on the sides of the jaw, where the skin turns away from +z.
    assert not depth_taken[head.points[:, 2] < -40].any()
    assert depth_taken[head.points[:, 2] > 60].sum() > 1000


# ------------------------------------------------------------------ crossings

def test_depth_through_a_thin_part_is_clamped_to_half_way_and_reported():
    # A 4 mm plate: two parallel sheets; 6 mm of tissue under the top one would leave through the bottom.
    top, tri = _plane(z=0.0)
    bottom, _ = _plane(z=-4.0, flip=True)
    plate = surface_from_arrays(np.vstack([top, bottom]), np.vstack([tri, tri[:, ::-1] + len(top)]), name="plate")
    marks = _marks_on(plate, [(-20, -20), (20, -20), (20, 20), (-20, 20)], 6.0)
    virtual = virtual_surface(plate, marks, "smooth", "z", region_margin_mm=10.0)
    inside = virtual.region.taper == 1.0
    assert inside.sum() > 100
    np.testing.assert_allclose(virtual.thickness_mm[inside], 2.0, atol=1e-4)
    clamped = virtual.report["clamped"]
    assert clamped["vertices"] >= inside.sum() and clamped["max_reduction_mm"] == pytest.approx(4.0, abs=1e-4)
    assert set(clamped["near_landmarks"]) == {"m0", "m1", "m2", "m3"}
    # The vertices the view marks are the ones counted, all on the top sheet under the landmarks.
    bottom_sheet = virtual.skin.points[:, 2] < -2.0
    assert virtual.clamped.shape == (virtual.skin.n_points,) and virtual.clamped.sum() == clamped["vertices"]
    assert virtual.clamped[inside].all() and not virtual.clamped[bottom_sheet].any()
    assert any("clamped to half" in w for w in virtual.warnings)
    # The bottom sheet is not under the landmarks: it keeps its place.
    np.testing.assert_array_equal(virtual.surface.points[len(top):], plate.points[len(top):])


# ------------------------------------------------------------------ the whole head

@pytest.mark.parametrize("offset", ["z", "normal"])
def test_whole_head_meshes_under_the_landmarks_only(head, head_landmarks, offset):
    result = mesh_tissue(head, head_landmarks, tissue_settings(grid_mm=2.0), method="smooth", offset=offset)
    mesh = result.mesh
    assert set(mesh.face_sets) == {"bone", "skin", "lateral"}
    assert (mesh.cell_volumes() > 0).all() and mesh.n_cells > 50000
    region = result.virtual.region
    hull_distance = distance_outside(mesh.points[:, :2], region.hull_xy)
    skin = result.virtual.skin  # the head with the landmarks as vertices: the region's triangles are its
    corners = skin.points[skin.triangles[region.triangles]]
    longest_edge = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max()
    # The skin is cut at the triangles touching the taper: at most one of them past it.
    assert hull_distance.max() <= region.margin_mm + longest_edge
    assert mesh.points[:, 2].min() > -40  # nothing behind the face
    assert result.report["virtual"]["region"]["margin_mm"] == 10.0
    if offset == "z":
        marks = head_landmarks
        with np.errstate(invalid="ignore"):
            thickness = (z_on(mesh.points, mesh.face_nodes("skin")[0], marks.positions[:, :2])
                         - z_on(mesh.points, mesh.face_nodes("bone")[0], marks.positions[:, :2]))
        meshed = np.isfinite(thickness)
        assert meshed.sum() >= len(marks) - 1, dict(zip(marks.names, meshed))
        error = np.abs(thickness[meshed] - marks.depths[meshed])
        assert error.max() < THICKNESS_TOLERANCE_MM, dict(zip(np.array(marks.names)[meshed], error.round(2)))


@pytest.mark.judge
def test_whole_head_tissue_passes_checkmesh(head, head_landmarks, tmp_path):
    result = mesh_tissue(head, head_landmarks, tissue_settings(), method="smooth", offset="z")
    write_mesh(result.mesh, tmp_path / "head.msh", fmt="gmsh22")
    check = checkmesh(tmp_path / "head.msh", "gmshToFoam", tmp_path / "case")
    assert check.ok, check.text[-3000:]


def test_whole_face_region_is_the_old_behaviour_on_a_crop():
    face = read_surface(shared_data_path() / "headforms" / "niosh_medium_20k_face.stl")
    marks = niosh_landmarks(face)
    whole = mesh_tissue(face, marks, tissue_settings(tissue_region="whole"))
    region = mesh_tissue(face, marks, tissue_settings())
    assert "region" not in whole.report["virtual"]
    # The region keeps the layer to the landmarks: a smaller mesh on the crop.
    assert region.mesh.n_cells < whole.mesh.n_cells


def test_cli_region_flags(head, head_landmarks, tmp_path, capsys):
    marks = tmp_path / "marks.csv"
    write_landmarks(head_landmarks, marks)
    head_file = str(shared_data_path() / "headforms" / "niosh_medium_20k.stl")
    out = tmp_path / "head.vtu"
    assert main(["tissue", head_file, str(marks), "-o", str(out), "--region-margin", "5"]) == 0 and out.is_file()
    capsys.readouterr()
    bad = tmp_path / "bad.vtu"
    with pytest.raises(SystemExit) as stop:
        main(["tissue", head_file, str(marks), "-o", str(bad), "--region-margin", "0"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "region-margin" in err and not bad.exists()


def test_sessions_from_before_the_region_rebuild_the_whole_face():
    from mesher.settings import TissueSettings

    old = TissueSettings().as_dict()
    del old["tissue_region"], old["region_margin_mm"]
    assert TissueSettings.from_dict(old).tissue_region == "whole"
    assert TissueSettings.from_dict(TissueSettings().as_dict()).tissue_region == "landmarks"
    assert TissueSettings.from_dict({"grid_mm": 2.0}).tissue_region == "landmarks"


@pytest.mark.parametrize("offset", ["z", "normal"])
def test_mediapipe_face_in_cm_meshes_under_the_landmarks(offset):
    # A second real face: the open MediaPipe canonical face, in centimetres; the
    # NIOSH sites scaled to its size.
    from test_tissue import mediapipe_face_with_sites

    face, marks = mediapipe_face_with_sites()
    region = mesh_tissue(face, marks, tissue_settings(grid_mm=2.0), offset=offset)
    whole = mesh_tissue(face, marks, tissue_settings(grid_mm=2.0, tissue_region="whole"), offset=offset)
    assert (region.mesh.cell_volumes() > 0).all() and region.mesh.n_cells > 50000
    assert region.mesh.n_cells < whole.mesh.n_cells
    hull_distance = distance_outside(region.mesh.points[:, :2], region.virtual.region.hull_xy)
    skin = region.virtual.skin
    corners = skin.points[skin.triangles[region.virtual.region.triangles]]
    longest_edge = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max()
    assert hull_distance.max() <= region.virtual.region.margin_mm + longest_edge


# ------------------------------------------------------------------ the painted region

@pytest.fixture(scope="module")
def crop():
    """The NIOSH face crop, its landmarks, their region with a 3 mm margin, and each face triangle's
    centroid (mm) and whether it lies in that region."""
    from mesher.landmark_vertices import skin_with_landmarks

    face = read_surface(shared_data_path() / "headforms" / "niosh_medium_20k_face.stl")
    marks = niosh_landmarks(face)
    settings = tissue_settings(region_margin_mm=3.0)
    base = mesh_tissue(face, marks, settings)
    inserted = skin_with_landmarks(face, np.array([m.triangle for m in marks.landmarks]), marks.positions)
    in_region = np.zeros(face.n_triangles, bool)
    in_region[inserted.origin[base.virtual.region.triangles]] = True
    centroids = face.points[face.triangles].mean(axis=1)
    return face, marks, settings, base, centroids, in_region


def test_painted_triangles_grow_and_shrink_the_meshed_footprint(crop):
    face, marks, settings, base, centroids, in_region = crop
    top = marks.positions[:, 1].max()
    facing = face.triangle_normals()[:, 2] > 0
    # A patch of forehead above the landmarks, beyond the 3 mm margin.
    added = np.flatnonzero(~in_region & facing & (centroids[:, 1] > top) & (centroids[:, 1] < top + 25)
                           & (np.abs(centroids[:, 0]) < 30))
    assert len(added) > 20
    grown = mesh_tissue(face, marks, settings.replace(region_added=tuple(added)))
    assert grown.virtual.region.describe()["painted_added"] == len(added)
    assert (grown.mesh.cell_volumes() > 0).all()
    assert grown.mesh.n_cells > base.mesh.n_cells + 200
    assert grown.mesh.points[:, 1].max() > base.mesh.points[:, 1].max() + 4.0  # meshed up into the patch
    # The landmarks keep their depths on the mesh.
    assert grown.report["virtual"]["landmark_error"]["mean_error_mm"] < 1e-3
    # Erasing skin of the upper face more than 10 mm from every landmark shrinks it: nothing is meshed there.
    from scipy.spatial import cKDTree

    clear = cKDTree(marks.positions[:, :2]).query(centroids[:, :2])[0] > 10.0
    removed = np.flatnonzero(in_region & clear & (centroids[:, 1] > top - 40) & (np.abs(centroids[:, 0]) < 40))
    shrunk = mesh_tissue(face, marks, settings.replace(region_removed=tuple(removed)))
    assert (shrunk.mesh.cell_volumes() > 0).all() and shrunk.mesh.n_cells < base.mesh.n_cells - 200
    cells_xy = shrunk.mesh.points[shrunk.mesh.wedges].mean(axis=1)[:, :2]
    erased = cKDTree(centroids[removed, :2]).query(cells_xy)[0] < 0.5
    assert not erased.any()
    # Painting nothing is the margin's region, exactly.
    same = mesh_tissue(face, marks, settings.replace(region_added=(), region_removed=()))
    np.testing.assert_array_equal(same.mesh.points, base.mesh.points)


def test_a_region_the_layer_cannot_lie_under_is_refused_with_where(crop):
    face, marks, settings, _, centroids, in_region = crop
    at_landmark = marks.landmarks[0].triangle
    with pytest.raises(ParameterError, match=f"{marks.names[0]} lies (outside|on the edge of) the painted tissue region"):
        mesh_tissue(face, marks, settings.replace(region_removed=(at_landmark,)))
    # An island of skin far from the rest holds no landmark.
    low = marks.positions[:, 1].min()
    island = np.flatnonzero(~in_region & (centroids[:, 1] < low - 8) & (face.triangle_normals()[:, 2] > 0))
    far = island[np.argsort(centroids[island, 1])[:3]]
    with pytest.raises(ParameterError, match="without a landmark"):
        mesh_tissue(face, marks, settings.replace(region_added=tuple(far)))
    # Skin facing away from +z cannot be the top of the layer.
    away = np.flatnonzero(~in_region & (face.triangle_normals()[:, 2] < 0))
    assert len(away)
    with pytest.raises(ParameterError, match="face away"):
        mesh_tissue(face, marks, settings.replace(region_added=tuple(away[:1])))
    with pytest.raises(ParameterError, match=f"the face has {face.n_triangles} triangles"):
        mesh_tissue(face, marks, settings.replace(region_added=(face.n_triangles + 5,)))
    with pytest.raises(ParameterError, match="triangle indices"):
        settings.replace(region_added=(-1,))


def test_a_painted_region_round_trips_a_session_and_pentamesh_run_rebuilds_it(crop, tmp_path):
    import json

    from mesher.session import load_session, save_session, tissue_session

    face, marks, settings, base, centroids, in_region = crop
    top = marks.positions[:, 1].max()
    added = np.flatnonzero(~in_region & (face.triangle_normals()[:, 2] > 0) & (centroids[:, 1] > top)
                           & (centroids[:, 1] < top + 20) & (np.abs(centroids[:, 0]) < 20))
    painted = settings.replace(region_added=tuple(added))
    direct = mesh_tissue(face, marks, painted)
    session_path, out = tmp_path / "painted.pentamesh", tmp_path / "painted.vtu"
    save_session(tissue_session(face.source, marks, painted, output=out), session_path)
    assert json.loads(session_path.read_text())["settings"]["region_added"] == added.tolist()
    assert load_session(session_path).settings["region_added"] == added.tolist()
    assert main(["run", str(session_path)]) == 0
    import meshio

    cells = sum(len(block.data) for block in meshio.read(out).cells if block.type == "wedge")
    assert cells == direct.mesh.n_cells != base.mesh.n_cells
