"""The tissue layer has exactly the typed depth at every landmark (issue 17).

Judge: the exported mesh read back by meshio (Gmsh 2.2, the ``bone`` and
``skin`` physical groups), and rays cast with Open3D's RaycastingScene from
each landmark's skin point along its offset direction onto those faces; the
thickness between the two hits is compared with the landmark's depth. Plus
the pieces: point insertion and Segment K's pinned nodes on small
triangulations with known answers.
"""

from __future__ import annotations

import meshio
import numpy as np
import open3d as o3d
import pytest

from judges import checkmesh
from mesher.export import write_mesh
from mesher.footprint import build_footprint, coarse_lattice
from mesher.footprint_pins import pin_nodes
from mesher.landmark_vertices import skin_with_landmarks
from mesher.point_insertion import insert_point, triangle_min_angles
from mesher.tissue import mesh_tissue, tissue_settings
from mesher.virtual import VirtualSurfaceBuilder
from test_tissue import niosh_face, niosh_landmarks

#: The issue's bound on |thickness - depth| at a landmark (mm).
EXACT_MM = 0.01


@pytest.fixture(scope="module")
def face():
    return niosh_face()


@pytest.fixture(scope="module")
def landmarks(face):
    return niosh_landmarks(face)


def _faces(path, name):
    """(points (n, 3), triangles (t, 3)) of one physical group of a Gmsh 2.2 file, read by meshio."""
    mesh = meshio.read(path)
    tag = mesh.field_data[name][0]
    rows = [block.data[mesh.cell_data["gmsh:physical"][k] == tag] for k, block in enumerate(mesh.cells)
            if block.type == "triangle"]
    return mesh.points, np.concatenate(rows)


def _first_hit(points, triangles, origins, directions):
    shift = origins[0]
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor((points - shift).astype(np.float32)), o3d.core.Tensor(triangles.astype(np.uint32)))
    rays = np.hstack([origins - shift, directions]).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(float)


def _thickness(skin, bone, origins, directions):
    """(p,) bone hit minus skin hit along each ray; where a ray through a mesh vertex slips between
    the triangles, the mean over four rays 1e-3 mm to its sides that meet both faces (nan if none)."""
    def along(start):
        with np.errstate(invalid="ignore"):
            t = _first_hit(*bone, start, -directions) - _first_hit(*skin, start, -directions)
        return np.where(np.isfinite(t), t, np.nan)

    thickness = along(origins)
    a = np.cross(directions, [0.3, 0.5, 0.8])
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(directions, a)
    around = np.array([along(origins + 1e-3 * o) for o in (a, -a, b, -b)])
    with np.errstate(invalid="ignore"), __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("ignore", RuntimeWarning)
        fallback = np.nanmean(around, axis=0)
    return np.where(np.isfinite(thickness), thickness, fallback)


@pytest.mark.parametrize("method, grid, offset", [
    ("smooth", 5.0, "z"), ("smooth", 2.0, "z"), ("smooth", 5.0, "normal"), ("smooth", 2.0, "normal"),
    ("paper", 2.0, "z"), ("paper", 2.0, "normal")])
def test_thickness_at_every_landmark_is_its_depth(face, landmarks, method, grid, offset, tmp_path):
    result = mesh_tissue(face, landmarks, tissue_settings(grid_mm=grid), method=method, offset=offset)
    assert (result.mesh.cell_volumes() > 0).all()
    path = tmp_path / "tissue.msh"
    write_mesh(result.mesh, path, fmt="gmsh22")
    skin_points, skin_tri = _faces(path, "skin")
    bone_points, bone_tri = _faces(path, "bone")
    virtual = result.virtual
    at = virtual.skin.points[virtual.landmark_vertices]
    np.testing.assert_allclose(at, landmarks.positions, atol=1e-9)  # the landmarks are skin vertices
    if offset == "z":
        directions = np.tile([0.0, 0.0, 1.0], (len(at), 1))
    else:
        # Along each landmark's smoothed normal; exact where the fold guard kept it (the report names the others).
        builder = VirtualSurfaceBuilder(face, landmarks, method, "normal", tissue_settings().region_margin())
        directions = builder.directions[virtual.landmark_vertices]
        np.testing.assert_allclose(virtual.landmark_directions, directions, atol=1e-12)
    turn = result.report["virtual"]["turned"]
    turned = set(turn["landmarks"])
    kept = np.array([name not in turned for name in landmarks.names])
    assert kept.sum() >= len(landmarks) * 2 // 3
    assert list(np.array(landmarks.names)[virtual.landmark_turned]) == sorted(turned, key=landmarks.names.index)
    # Where the fold guard turned a landmark's direction, the bone was moved so that its depth is still along it.
    assert sorted(turn.get("met_along_normal", [])) == sorted(turned) and not turn.get("not_met")
    thickness = _thickness((skin_points, skin_tri), (bone_points, bone_tri), at + 1.0 * directions, directions)
    meshed = np.isfinite(thickness)
    check = result.report["virtual"]["landmark_error"]
    assert [n for n, ok in zip(landmarks.names, meshed) if not ok] == check["not_meshed"]
    # The menton and the gonia sit at steep skin, outside the tissue region. (The glabella, whose skin and
    # bone nodes are 0.18 mm apart with the normal offset, is meshed: rings of nodes grade the triangles.)
    assert meshed.sum() >= len(landmarks) - 3
    error = np.abs(thickness - landmarks.depths)
    exact = meshed & kept
    assert error[meshed].max() < EXACT_MM, dict(zip(np.array(landmarks.names)[meshed], error[meshed].round(4)))
    # Both sides' rays slip past a vertex differently and then look 1e-3 mm aside.
    assert check["max_error_mm"] == pytest.approx(error[meshed].max(), abs=1e-3)
    assert check["turned_by_fold_guard"] == sorted(turned, key=landmarks.names.index)
    assert check["max_error_kept_mm"] < EXACT_MM and check["kept_meshed"] == int(exact.sum())
    reported = {item["name"]: item["error_mm"] for item in check["per_landmark"] if item["error_mm"] is not None}
    np.testing.assert_allclose([reported[n] for n in np.array(landmarks.names)[meshed]], error[meshed], atol=1e-3)


@pytest.mark.judge
def test_checkmesh_passes_with_landmark_nodes_and_normal_offset(face, landmarks, tmp_path):
    result = mesh_tissue(face, landmarks, tissue_settings(grid_mm=2.0), method="smooth", offset="normal")
    assert result.report["pinned_nodes"]["points"] == 2 * len(landmarks)
    write_mesh(result.mesh, tmp_path / "face.msh", fmt="gmsh22")
    verdict = checkmesh(tmp_path / "face.msh", "gmshToFoam", tmp_path / "case")
    assert verdict.ok, verdict.text[-3000:]


# ------------------------------------------------------------------ the pieces

def _grid(n=4, h=1.0):
    fp = build_footprint(coarse_lattice(np.array([[0.0, 0.0], [n * h, n * h]]), h))
    return fp


def _interior_edges_shared_twice(triangles):
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return counts.max() <= 2


def test_insert_point_splits_moves_or_fans_and_keeps_area_and_orientation():
    fp = _grid()
    xy, tri = np.array(fp.xy), fp.triangles
    area = fp.triangle_areas().sum()
    t = 5
    centre = xy[tri[t]].mean(axis=0)
    split = insert_point(xy, tri, t, centre)
    assert split.kind in ("triangle", "edge") and split.vertex == len(xy)
    near_corner = xy[tri[t, 0]] + 0.05 * (centre - xy[tri[t, 0]])
    movable = np.ones(len(xy), dtype=bool)
    moved = insert_point(xy, tri, t, near_corner, movable)
    assert moved.kind == "moved" and np.allclose(moved.points[moved.vertex], near_corner)
    for step in (split, moved):
        corners = step.points[step.triangles]
        signed = 0.5 * ((corners[:, 1, 0] - corners[:, 0, 0]) * (corners[:, 2, 1] - corners[:, 0, 1])
                        - (corners[:, 1, 1] - corners[:, 0, 1]) * (corners[:, 2, 0] - corners[:, 0, 0]))
        assert (signed > 0).all() and signed.sum() == pytest.approx(area)
        assert _interior_edges_shared_twice(step.triangles)
        assert step.min_angle_deg > 10
    same = insert_point(xy, tri, t, xy[tri[t, 1]])
    assert same.kind == "vertex" and same.vertex == tri[t, 1] and same.triangles is tri


def test_pinned_nodes_are_nodes_conforming_and_not_slivers():
    fp = build_footprint(coarse_lattice(np.array([[0.0, 0.0], [50.0, 50.0]]), 5.0))
    rng = np.random.default_rng(17)
    points = rng.uniform(5.0, 45.0, size=(25, 2))
    pinned = pin_nodes(fp, points)
    out = pinned.footprint
    np.testing.assert_allclose(out.xy[pinned.nodes], points, atol=1e-12)
    assert (out.triangle_areas() > 0).all()
    assert out.triangle_areas().sum() == pytest.approx(fp.triangle_areas().sum())
    assert _interior_edges_shared_twice(out.triangles)
    assert pinned.report["min_angle_deg_after"] == pytest.approx(triangle_min_angles(out.xy[out.triangles]).min())
    assert pinned.report["min_angle_deg_after"] > 10
    # The border does not move, and the pinned nodes' rays are cast where they are.
    border = fp.on_border()
    assert np.array_equal(out.xy[: fp.n_nodes][border], fp.xy[border])
    grid = out.query_grid()
    assert not np.isin(out.pinned, grid).any()
    assert set(pinned.nodes.tolist()) <= set(out.pinned.tolist())


def test_skin_with_landmarks_keeps_the_surface(face, landmarks):
    inserted = skin_with_landmarks(face, np.array([m.triangle for m in landmarks.landmarks]), landmarks.positions)
    skin = inserted.surface
    np.testing.assert_array_equal(skin.points[: face.n_points], face.points)
    np.testing.assert_allclose(skin.points[inserted.vertices], landmarks.positions, atol=1e-12)
    area = lambda s: 0.5 * np.linalg.norm(s.triangle_normals(), axis=1).sum()  # noqa: E731
    # A fan across an edge bends the surface by far less than a micrometre of area per landmark.
    assert area(skin) == pytest.approx(area(face), rel=1e-5)
    assert _interior_edges_shared_twice(skin.triangles)


def test_a_point_on_a_border_edge_splits_its_triangle_in_two():
    fp = _grid(n=2)
    xy, tri = np.array(fp.xy), fp.triangles
    border = fp.on_border()
    # A triangle with a border edge, and a point at a third of that edge.
    t, (x, y) = next((t, (int(tri[t, k]), int(tri[t, (k + 1) % 3]))) for t in range(len(tri)) for k in range(3)
                     if border[tri[t, k]] and border[tri[t, (k + 1) % 3]]
                     and np.ptp(xy[[tri[t, k], tri[t, (k + 1) % 3]]], axis=0).min() == 0)
    step = insert_point(xy, tri, t, xy[x] + (xy[y] - xy[x]) / 3.0)
    assert step.kind == "edge" and len(step.triangles) == len(tri) + 1
    corners = step.points[step.triangles]
    signed = 0.5 * ((corners[:, 1, 0] - corners[:, 0, 0]) * (corners[:, 2, 1] - corners[:, 0, 1])
                    - (corners[:, 1, 1] - corners[:, 0, 1]) * (corners[:, 2, 0] - corners[:, 0, 0]))
    assert (signed > 0).all() and signed.sum() == pytest.approx(fp.triangle_areas().sum())
