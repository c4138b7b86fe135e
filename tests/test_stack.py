"""The multi-zone CFD stack (mesher.stack, mesher.respirator, ``pentamesh cfd``).

Analytic cases: a flat head plane under a closed slab (a 3 mm wall) or an open
plate offset by 3 mm: exact zone volumes, interfaces on their planes. Real
case: the NIOSH head with the Invert mask, judged by OpenFOAM's checkMesh
through both converters, and its quality beside the paper's figures.
"""

from __future__ import annotations

import numpy as np
import pytest
from judges import checkmesh
from synthetic import closed_box_surface, plane_surface

from mesher.cli import main
from mesher.errors import ParameterError
from mesher.export import write_mesh
from mesher.levels import Graded
from mesher.project import RayHits
from mesher.respirator import offset_walls, shell_walls
from mesher.smooth import Smoothing
from mesher.cfd_interfaces import fit_intervals, screened_fill
from mesher.settings import CfdSettings
from mesher.stack import DEADSPACE, MEDIUM, mesh_cfd
from mesher.surface_io import read_surface
from mesher.topology import face_topology

SLAB = dict(lo=(-20.0, -20.0, 10.0), hi=(20.0, 20.0, 13.0))


def flat_settings(**overrides) -> CfdSettings:
    base = dict(grid_mm=4.0, refine_mm=2.0, margin_mm=30.0, exterior_distance_mm=27.0, max_walls=1,
                outside_layers=Graded(0.5, 1.0, 12, "bottom", 4), smoothing=Smoothing(0, vertical=False))
    base.update(overrides)
    return CfdSettings(**base)


def head_and_slab():
    head = plane_surface(z=0.0, size=100.0, n=10, name="head")
    slab = closed_box_surface(**SLAB, name="slab")
    return head, slab


# --------------------------------------------------------------------------- respirator walls

def _hits(rows):
    """RayHits from ``[(query, z, facing), ...]`` sorted by query then z."""
    rows = sorted(rows)
    q = np.array([r[0] for r in rows], dtype=np.int64)
    return RayHits(q, np.array([r[1] for r in rows], float), np.array([r[2] for r in rows], np.int8),
                   np.zeros(len(rows), np.int64), int(q.max()) + 1)


def test_shell_walls_lip_and_cup_contact_and_merge():
    # Column 0: one wall 10..12. Column 1: lip 3..4 and cup 10..12 (walls from the top).
    # Column 2: the skin (z=5) inside the lip 3..6: contact, wall starts at the skin.
    # Column 3: walls 10..12 and 12.2..14 touch (gap 0.2 < 0.5): both kept, the upper
    # joined to the lower (it starts at 12, no air between).
    # Column 4: three walls into two slots: the lowest two merge.
    hits = _hits([
        (0, 10, -1), (0, 12, 1),
        (1, 3, -1), (1, 4, 1), (1, 10, -1), (1, 12, 1),
        (2, 3, -1), (2, 6, 1), (2, 10, -1), (2, 12, 1),
        (3, 10, -1), (3, 12, 1), (3, 12.2, -1), (3, 14, 1),
        (4, 2, -1), (4, 3, 1), (4, 5, -1), (4, 6, 1), (4, 10, -1), (4, 12, 1),
    ])
    z_head = np.array([0.0, 0.0, 5.0, 0.0, 0.0])
    w = shell_walls(hits, z_head, outward=1, max_walls=2, min_gap_mm=0.5, min_wall_mm=0.3)
    np.testing.assert_array_equal(w.present, [[False, True], [True, True], [True, True], [True, True], [True, True]])
    np.testing.assert_allclose(w.bottom[:, 1], [10, 10, 10, 12, 10])
    np.testing.assert_allclose([w.bottom[3, 0], w.top[3, 0]], [10, 12])
    assert w.joined[:, 1].tolist() == [False, False, False, True, False] and not w.joined[:, 0].any()
    np.testing.assert_allclose(w.top[:, 1], [12, 12, 12, 14, 12])
    np.testing.assert_allclose(w.bottom[1:3, 0], [3, 5])
    np.testing.assert_allclose(w.top[1:3, 0], [4, 6])
    assert w.contact[2, 0] and not w.contact[1, 0]
    assert w.merged.tolist() == [False, False, False, False, True]
    np.testing.assert_allclose([w.bottom[4, 0], w.top[4, 0]], [2, 6])


def test_shell_walls_widen_thin_and_flag_malformed():
    hits = _hits([(0, 10, -1), (0, 10.1, 1), (1, 10, -1), (1, 11, -1), (1, 12, 1), (1, 13, 1)])
    w = shell_walls(hits, np.zeros(2), outward=1, max_walls=1, min_wall_mm=0.3)
    np.testing.assert_allclose([w.bottom[0, 0], w.top[0, 0]], [9.9, 10.2])
    assert w.widened[0, 0] and w.malformed.tolist() == [False, True] and not w.present[1, 0]


def test_offset_walls_along_the_normal():
    # A plane tilted 45 degrees: 3 mm along the normal is 3 * sqrt(2) along z.
    hits = _hits([(0, 10.0, 1)])
    w = offset_walls(hits, np.zeros(1), np.array([np.sqrt(0.5)]), 3.0)
    np.testing.assert_allclose([w.bottom[0, 0], w.top[0, 0]], [10.0, 10.0 + 3.0 * np.sqrt(2.0)])
    with pytest.raises(ParameterError):
        offset_walls(hits, np.zeros(1), np.ones(1), -1.0)


# --------------------------------------------------------------------------- blending and fitting

def test_screened_fill_holds_known_and_decays_to_far():
    # A path of 41 nodes 1 mm apart; node 0 known at 10, far value 0.
    n = 41
    edges = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    known = np.zeros(n, bool)
    known[0] = True
    u = screened_fill(edges, np.ones(n - 1), n, known, np.full(n, 10.0), 0.0, blend_mm=5.0)
    assert u[0] == 10.0 and np.all(np.diff(u) < 0) and np.all(u > 0)
    # Continuous solution of u'' = u / 25: decays like exp(-x / 5) (slightly slower on the graph).
    assert 0.2 * 10 * np.exp(-2) < u[10] < 10 * np.exp(-1.5)


def test_fit_intervals_keeps_anchors_and_positive_intervals():
    heights = np.array([[0.0, 8.0, 9.0, 5.0, 20.0],   # desired virtual 8, 9 above an anchor at 5: squeezed
                        [0.0, 1.0, 2.0, 5.0, 20.0]])  # fits as desired
    anchored = np.array([[True, False, False, True, True], [True, False, False, True, True]])
    out = fit_intervals(heights, anchored, np.array([0.5, 0.1, 0.5, 1.0]))
    np.testing.assert_allclose(out[:, [0, 3, 4]], heights[:, [0, 3, 4]])
    assert np.all(np.diff(out, axis=1) > 0)
    np.testing.assert_allclose(out[1], heights[1])
    assert out[0, 3] - out[0, 2] >= 0.5 - 1e-12


# --------------------------------------------------------------------------- analytic stack

def test_slab_zone_volumes_and_interfaces_exact():
    head, slab = head_and_slab()
    result = mesh_cfd(head, slab, flat_settings())
    mesh = result.mesh
    vol = mesh.cell_volumes()
    assert vol.min() > 0
    by_zone = np.bincount(mesh.cell_zone, weights=vol, minlength=3)
    # 40 x 40 mm slab 10 mm above the head: it seals nothing (the air below it
    # is open to the sides), so no deadspace; medium 3 mm, the rest outside.
    assert by_zone[DEADSPACE] == 0
    assert by_zone[MEDIUM] == pytest.approx(40 * 40 * 3, rel=1e-9)
    z_ext = 13.0 + 27.0
    assert vol.sum() == pytest.approx(100 * 100 * z_ext, rel=1e-9)
    z = mesh.points[:, 2]
    assert np.allclose(z[mesh.node_set("respirator_inner")], 10.0)
    assert np.allclose(z[mesh.node_set("respirator_outer")], 13.0)
    assert np.allclose(z[mesh.node_set("headform")], 0.0)
    assert np.allclose(z[mesh.node_set("exterior")], z_ext)
    # Slab top and bottom at 2 mm refinement: 400 squares, 800 triangles each; 4 sides x 20 quads.
    assert len(mesh.face_sets["respirator_inner"]) == 800 == len(mesh.face_sets["respirator_outer"])
    assert len(mesh.face_sets["respirator_edge"]) == 4 * 20
    assert mesh.face_set_kinds["respirator_inner"] == "interface" and mesh.face_set_kinds["exterior"] == "patch"
    assert mesh.zone_names == ("deadspace", "medium", "outside")
    assert result.report["counts"]["slot_layers"] == [5, 1, 12]


def test_slab_mesh_is_conforming_and_boundary_layers_graded():
    head, slab = head_and_slab()
    result = mesh_cfd(head, slab, flat_settings())
    mesh = result.mesh
    topo = face_topology(mesh.wedges)
    assert topo.overused == 0
    # Every boundary face is in exactly one boundary set; interfaces are interior.
    n_boundary_sets = sum(len(mesh.face_sets[k]) for k in ("headform", "exterior", "lateral"))
    assert n_boundary_sets == topo.n_boundary
    assert "cut" not in mesh.face_sets
    # Over the slab's middle, the outside layers start at 0.5 mm.
    xy = result.footprint.xy[result.columns]
    middle = np.flatnonzero(np.hypot(xy[:, 0], xy[:, 1]) < 10)
    first_out = result.interface_levels[-2]
    levels = mesh.points[:, 2].reshape(len(result.columns), -1)
    np.testing.assert_allclose(levels[middle, first_out + 1] - levels[middle, first_out], 0.5, rtol=1e-9)
    # Far from it (30 mm, 1.5 blend lengths) the column's layers tend to equal heights.
    def spread(rows):
        heights = np.diff(levels[rows], axis=1)
        return (heights.max(axis=1) / heights.min(axis=1)).max()

    far = np.flatnonzero(np.abs(xy).max(axis=1) > 48)
    assert spread(far) < 2.5 < 5.0 < spread(middle)


def test_open_plate_offset_gives_the_same_medium():
    head = plane_surface(z=0.0, size=100.0, n=10, name="head")
    plate = plane_surface(z=10.0, size=40.0, n=4, name="plate")
    result = mesh_cfd(head, plate, flat_settings(respirator_thickness_mm=3.0))
    vol = result.mesh.cell_volumes()
    by_zone = np.bincount(result.mesh.cell_zone, weights=vol, minlength=3)
    assert by_zone[MEDIUM] == pytest.approx(40 * 40 * 3, rel=1e-9)
    assert by_zone[DEADSPACE] == 0


def test_slab_with_two_slots_keeps_lower_slot_as_air():
    head, slab = head_and_slab()
    result = mesh_cfd(head, slab, flat_settings(max_walls=2))
    mesh = result.mesh
    by_zone = np.bincount(mesh.cell_zone, weights=mesh.cell_volumes(), minlength=3)
    assert by_zone[MEDIUM] == pytest.approx(4800, rel=1e-9)
    assert by_zone[DEADSPACE] == 0
    assert result.report["counts"]["slot_layers"] == [5, 1, 5, 1, 12]
    assert np.diff(mesh.points[:, 2].reshape(len(result.columns), -1), axis=1).min() > 0


def test_exterior_too_low_is_refused():
    head, slab = head_and_slab()
    with pytest.raises(ParameterError, match="exterior"):
        mesh_cfd(head, slab, flat_settings(exterior_distance_mm=0.5))


def test_slab_checkmesh_both_converters(tmp_path):
    head, slab = head_and_slab()
    mesh = mesh_cfd(head, slab, flat_settings(max_walls=2)).mesh
    for fmt, converter in (("fluent", "fluent3DMeshToFoam"), ("gmsh22", "gmshToFoam")):
        path = tmp_path / f"slab_{fmt}.msh"
        write_mesh(mesh, path, fmt)
        result = checkmesh(path, converter, tmp_path / f"case_{fmt}")
        assert result.ok, result.text[-3000:]
        assert {"headform", "exterior", "lateral"} <= set(result.patches)
        # The slab floats: it seals no air, so the deadspace zone has no cells.
        assert result.cell_zones == ["medium", "outside"]
        assert result.n_cells == mesh.n_cells


# --------------------------------------------------------------------------- real data

@pytest.fixture(scope="module")
def niosh_cfd(shared_data):
    head = read_surface(shared_data / "headforms" / "niosh_medium_20k.stl")
    mask = read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl")
    return mesh_cfd(head, mask, CfdSettings(grid_mm=8.0, refine_mm=4.0))


def test_niosh_mask_zones_and_interfaces(niosh_cfd):
    mesh, report = niosh_cfd.mesh, niosh_cfd.report
    assert mesh.cell_volumes().min() > 0
    assert face_topology(mesh.wedges).overused == 0
    counts = np.bincount(mesh.cell_zone, minlength=3)
    assert (counts > 0).all()
    # The Invert mask's sealing lip under the cup: two walls in many columns.
    assert report["counts"]["respirator_columns"]["max_walls"] >= 2
    assert report["counts"]["respirator_columns"]["contact"] > 0
    for name in ("respirator_inner", "respirator_outer", "respirator_edge"):
        assert len(mesh.face_sets[name]) > 0
    # Interfaces separate medium from air.
    inner = mesh.face_sets["respirator_inner"][:, 0]
    assert (mesh.cell_zone[inner] != MEDIUM).all()
    assert report["openfoam_checks"]["base_triangles_over_limit"] == 0
    # The medium's volume is about the mask's wall area times its thickness (1.8 mm cup):
    # well under a tenth of the deadspace's.
    zone_volume = report["zone_volume_mm3"]
    assert 0.01 < zone_volume["medium"] / zone_volume["deadspace"] < 0.3


@pytest.mark.parametrize("fmt, converter", [("fluent", "fluent3DMeshToFoam"), ("gmsh22", "gmshToFoam")])
def test_niosh_mask_checkmesh(niosh_cfd, tmp_path, fmt, converter):
    path = tmp_path / "niosh_cfd.msh"
    write_mesh(niosh_cfd.mesh, path, fmt)
    result = checkmesh(path, converter, tmp_path / "case")
    assert result.ok, result.text[-4000:]
    assert {"headform", "exterior", "lateral"} <= set(result.patches)
    assert result.cell_zones == ["deadspace", "medium", "outside"]
    assert result.n_cells == niosh_cfd.mesh.n_cells


def test_niosh_quality_beside_the_paper(niosh_cfd):
    from mesher.quality_report import format_quality_summary, quality_report

    report = quality_report(niosh_cfd.mesh)
    comparison = report["comparison"]
    for metric in ("skewness", "squish", "aspect_ratio"):
        ours = comparison[metric]["ours_max"]
        assert ours is not None and np.isfinite(ours)
        assert comparison[metric]["two_surface_cfd"] > 0
    assert report["nonpositive_volume"] == 0
    print(format_quality_summary(report))


# --------------------------------------------------------------------------- command line

def test_cfd_command(tmp_path, shared_data, capsys):
    head = shared_data / "headforms" / "niosh_medium_20k.stl"
    mask = shared_data / "respirators" / "invert_m_on_niosh_medium.stl"
    out = tmp_path / "cfd.vtu"
    assert main(["cfd", str(head), str(mask), "-o", str(out), "--grid", "8", "--refine", "4",
                 "--exterior-distance", "30", "--report", str(tmp_path / "r.json")]) == 0
    assert out.stat().st_size > 0
    text = capsys.readouterr().out
    assert "wedges" in text and "deadspace" in text
    import json

    report = json.loads((tmp_path / "r.json").read_text())
    assert report["exterior_z_mm"]["rule"].startswith("plane 30")
    assert "quality" in report


def test_cfd_command_bad_refine_and_preset(tmp_path, shared_data, capsys):
    head = shared_data / "headforms" / "niosh_medium_20k.stl"
    mask = shared_data / "respirators" / "invert_m_on_niosh_medium.stl"
    assert main(["cfd", str(head), str(mask), "-o", str(tmp_path / "x.msh"), "--grid", "5", "--refine", "2"]) == 2
    assert "power of two" in capsys.readouterr().err
    assert not (tmp_path / "x.msh").exists()
    from mesher.commands.cfd import settings_from_args
    from mesher.cli import build_parser

    args = build_parser().parse_args(["cfd", "h.stl", "r.stl", "-o", "x.msh", "--preset", "paper"])
    settings = settings_from_args(args)
    assert settings.size_xy == (232.0, 251.0) and settings.grid_mm == 4.0 and settings.refine_mm == 2.0
    assert settings.domain_depth_mm == 160.0 and settings.outside_layers.n == 26
    assert (settings.max_skewness, settings.max_aspect_ratio, settings.max_squish, settings.max_wall_slope) == (
        0.94, 300.0, 0.95, 5.0)
    args = build_parser().parse_args(["cfd", "h.stl", "r.stl", "-o", "x.msh", "--max-cell-skewness", "0.9",
                                      "--max-aspect-ratio", "200", "--max-squish", "0.9", "--keep-steep-walls"])
    settings = settings_from_args(args)
    assert (settings.max_skewness, settings.max_aspect_ratio, settings.max_squish, settings.max_wall_slope) == (
        0.9, 200.0, 0.9, None)
    args = build_parser().parse_args(["cfd", "h.stl", "r.stl", "-o", "x.msh", "--max-wall-slope", "3"])
    assert settings_from_args(args).max_wall_slope == 3.0
    with pytest.raises(SystemExit):
        build_parser().parse_args(["cfd", "h.stl", "r.stl", "-o", "x.msh", "--max-wall-slope", "3", "--keep-steep-walls"])


def test_seeded_volumes_and_topology_equal_the_generic_ones():
    """The stack hands its mesh the structured topology and column volumes; they must be exact."""
    from mesher.volume import wedge_volumes

    head, slab = head_and_slab()
    mesh = mesh_cfd(head, slab, flat_settings()).mesh
    np.testing.assert_allclose(mesh.cell_volumes(), wedge_volumes(mesh.points, mesh.wedges), rtol=1e-12, atol=1e-12)
    generic, seeded = face_topology(mesh.wedges), mesh.topology
    assert seeded.overused == 0 and seeded.n_faces == generic.n_faces
    centroids = mesh.points[mesh.wedges].mean(axis=1)
    for shape in ("tri", "quad"):
        faces = {}
        for topo in (generic, seeded):
            nodes, owner = getattr(topo, f"{shape}_nodes"), getattr(topo, f"{shape}_owner")
            neighbour = getattr(topo, f"{shape}_neighbour")
            faces[id(topo)] = sorted((tuple(k), min(o, n) if n >= 0 else -1, max(o, n))
                                     for k, o, n in zip(np.sort(nodes, axis=1), owner, neighbour))
            # Nodes run outward from the owner: the face normal points away from its centroid.
            p = mesh.points[nodes]
            normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            assert np.all(np.einsum("ij,ij->i", normal, p.mean(axis=1) - centroids[owner]) > 0)
        assert faces[id(generic)] == faces[id(seeded)]
