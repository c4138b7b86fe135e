"""The built-in demo surfaces: committed files match the generator; shapes are as promised."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np
import pytest

from mesher import demo
from mesher.surface import edge_use_counts
from mesher.surface_io import read_surface
from synthetic import z_ray_hits

ASSETS = Path(__file__).resolve().parents[1] / "assets" / "demo"


@pytest.fixture(scope="module")
def face():
    return demo.demo_face()


@pytest.fixture(scope="module")
def cup():
    return demo.demo_cup()


def raw_stl_corners(path) -> np.ndarray:
    """(m, 3, 3) triangle corner coordinates of an STL, as stored (no welding)."""
    mesh = meshio.read(path, file_format="stl")
    return np.asarray(mesh.points)[mesh.cells_dict["triangle"]]


@pytest.mark.parametrize("name, make", [("face.stl", demo.demo_face), ("cup.stl", demo.demo_cup)])
def test_committed_files_match_the_generator(tmp_path, name, make):
    committed = ASSETS / name
    assert committed.is_file(), f"{committed} missing; run python -m mesher.demo assets/demo"
    demo.write_demo_assets(tmp_path)
    fresh = raw_stl_corners(tmp_path / name)
    stored = raw_stl_corners(committed)
    assert stored.shape == fresh.shape
    np.testing.assert_allclose(stored, fresh, atol=1e-4)
    # And the generator's own arrays (float32 in the STL, so 1e-4 mm).
    surface = make()
    np.testing.assert_allclose(stored, surface.points[surface.triangles], atol=1e-4)


def test_committed_files_are_binary_stl():
    for name in ("face.stl", "cup.stl"):
        data = (ASSETS / name).read_bytes()
        count = int(np.frombuffer(data[80:84], dtype="<u4")[0])
        assert len(data) == 84 + 50 * count


def test_committed_files_load_with_the_expected_counts():
    face = read_surface(ASSETS / "face.stl")
    cup = read_surface(ASSETS / "cup.stl")
    assert (face.n_points, face.n_triangles) == (2791, 5400)
    assert (cup.n_points, cup.n_triangles) == (2522, 5040)
    assert face.cleanup.warnings == () and cup.cleanup.warnings == ()


def test_generator_is_deterministic():
    a, b = demo.demo_cup(), demo.demo_cup()
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)


def test_disk_mesh_counts_and_orientation():
    uv, triangles, boundary = demo.disk_mesh(4)
    assert len(uv) == 1 + 3 * 4 * 5
    assert len(triangles) == 6 * 16
    assert len(boundary) == 24
    np.testing.assert_allclose(np.hypot(*uv[boundary].T), 1.0)
    p = uv[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert (area > 0).all()
    # The triangles tile the polygon of the boundary ring exactly (no overlap).
    polygon = 0.5 * 24 * np.sin(2 * np.pi / 24)
    assert area.sum() == pytest.approx(polygon)
    counts = edge_use_counts(triangles)
    assert (counts <= 2).all() and (counts == 1).sum() == 24


def test_face_is_open_with_one_boundary_loop(face):
    assert not face.is_closed()
    counts = edge_use_counts(face.triangles)
    assert (counts <= 2).all()
    assert (counts == 1).sum() == 6 * demo.FACE_RINGS
    assert (face.triangle_normals()[:, 2] > 0).all(), "face normals should point anterior (+z)"


def test_face_size_and_nose(face):
    lo, hi = face.bounds
    np.testing.assert_allclose(hi[:2] - lo[:2], [150.0, 200.0])
    assert 40 < hi[2] - lo[2] < 90
    tip = face.points[np.argmax(face.points[:, 2])]
    assert np.abs(tip).max() < 5.0, tip
    assert 1500 < face.n_triangles < 10000


def test_cup_is_a_closed_outward_shell(cup):
    assert cup.is_closed()
    edges = cup.triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    directed = {tuple(e) for e in edges}
    assert len(directed) == len(edges), "a directed edge is used twice: inconsistent orientation"
    assert all((b, a) in directed for a, b in directed)
    p = cup.points[cup.triangles]
    volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    area = cup.area_mm2()
    assert volume > 0, "normals point inward"
    # A thin shell: volume is about area / 2 * thickness.
    assert volume == pytest.approx(0.5 * area * demo.CUP_WALL_MM, rel=0.05)


def test_cup_size(cup):
    lo, hi = cup.bounds
    size = hi - lo
    assert 85 < size[0] < 110 and 100 < size[1] < 130 and 30 < size[2] < 80
    assert 1500 < cup.n_triangles < 10000


def test_cup_wall_thickness(cup):
    n = len(demo.disk_mesh(demo.CUP_RINGS)[0])
    inner, outer = cup.points[:n], cup.points[n:]
    np.testing.assert_allclose(np.linalg.norm(outer - inner, axis=1), demo.CUP_WALL_MM)


def test_cup_rim_touches_the_face_in_a_quarter_and_floats_elsewhere(cup):
    uv, _, boundary = demo.disk_mesh(demo.CUP_RINGS)
    rim = cup.points[boundary]
    gap = rim[:, 2] - demo.face_height(rim[:, 0], rim[:, 1])
    assert -1.5 < gap.min() < 0, "some of the rim should dip slightly into the skin"
    assert 3.0 < gap.max() < 6.0, "the rest of the rim should float a few mm off"
    assert 0.2 < (gap < 0).mean() < 0.3
    # Away from the rim the inner wall clears the face.
    inner = cup.points[: len(uv)]
    clearance = inner[:, 2] - demo.face_height(inner[:, 0], inner[:, 1])
    r = np.hypot(*uv.T)
    assert clearance[r < 0.9].min() > 1.0
    assert demo.cup_inner_height(0.0, 3.33) - demo.face_height(0.0, 3.33) > 5.0, "nose tip well inside"


def _rays(n=4000, seed=7):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-80, 80, n), rng.uniform(-115, 95, n)])


def test_rays_meet_the_face_once_inside_its_outline(face):
    xy = _rays()
    e = (xy[:, 0] / 75.0) ** 2 + ((xy[:, 1] + 10.0) / 100.0) ** 2
    hits = np.array([len(z) for z, _ in z_ray_hits(face, xy)])
    assert (hits[e < 0.995] == 1).all()
    assert (hits[e > 1.0] == 0).all()


def test_rays_meet_the_cup_inner_then_outer_wall(cup):
    xy = _rays()
    u = (xy[:, 0] - demo.CUP_CENTER_MM[0]) / demo.CUP_SEMI_AXES_MM[0]
    v = (xy[:, 1] - demo.CUP_CENTER_MM[1]) / demo.CUP_SEMI_AXES_MM[1]
    r = np.hypot(u, v)
    results = z_ray_hits(cup, xy)
    counts = np.array([len(z) for z, _ in results])
    assert (counts[r < 0.995] == 2).all()
    assert set(np.unique(counts)) <= {0, 2}, "a fold: some ray meets the cup 1 or 3+ times"
    assert (r < 0.995).sum() > 500
    for i in np.flatnonzero(counts == 2):
        z, normal_z = results[i]
        assert normal_z[0] < 0 < normal_z[1], "first hit should face the face (-z), the second away"
        if r[i] < 0.9:
            # Through the wall, not the rim strip: at least the wall thickness apart.
            assert z[1] - z[0] > 0.95 * demo.CUP_WALL_MM


def test_cup_lies_over_the_face(face, cup):
    """The cup's footprint is inside the face outline; the outer wall is in front of the face."""
    lo, hi = cup.bounds
    e = (cup.points[:, 0] / 75.0) ** 2 + ((cup.points[:, 1] + 10.0) / 100.0) ** 2
    assert e.max() < 0.8
    n = len(demo.disk_mesh(demo.CUP_RINGS)[0])
    outer = cup.points[n:]
    assert (outer[:, 2] > demo.face_height(outer[:, 0], outer[:, 1])).all()


def test_main_writes_the_files(tmp_path, capsys):
    assert demo.main([str(tmp_path)]) == 0
    assert (tmp_path / "face.stl").is_file() and (tmp_path / "cup.stl").is_file()
    assert demo.main([]) == 2
