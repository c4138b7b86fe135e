"""The sealed deadspace: caps over openings, air split by connectivity (mesher.sealed).

An analytic cup on a plane (its sealed air is known exactly) and the shared
NIOSH head with its placed mask, judged by an independent voxel flood fill
(``deadspace_voxels``: Open3D's rays, scipy's labels, VTK's cell locator).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deadspace_voxels import covered_by
from judges import checkmesh
from mesher.export import write_mesh
from mesher.levels import Graded
from mesher.report import summary_lines
from mesher.sealed import opening_triangles
from mesher.settings import CfdSettings
from mesher.smooth import Smoothing
from mesher.stack import DEADSPACE, MEDIUM, OUTSIDE, mesh_cfd
from mesher.surface_io import read_surface
from mesher.volume import VolumeMesh
from synthetic import cup_surface, grid_triangles, plane_surface


def cup_settings(**overrides) -> CfdSettings:
    base = dict(grid_mm=2.0, refine_mm=1.0, bounds_xy=[[-40, -40], [40, 40]], exterior_distance_mm=20.0,
                max_walls=1, outside_layers=Graded(0.5, 1.0, 12, "bottom", 4), smoothing=Smoothing(0, vertical=False))
    base.update(overrides)
    return CfdSettings(**base)


@pytest.fixture(scope="module")
def cup_mesh():
    head = plane_surface(z=0.0, size=100.0, n=10, name="head")
    return mesh_cfd(head, cup_surface(), cup_settings())


def test_cup_seals_its_inner_box_with_the_port_capped(cup_mesh):
    mesh, report = cup_mesh.mesh, cup_mesh.report
    volume = report["zone_volume_mm3"]["deadspace"]
    # The inner box is 34.6 mm square, 10.3 mm high; its side walls lie between
    # the 1 mm columns, so the cells end between 34 and 35 mm.
    assert 34 ** 2 * 10.3 < volume < 35 ** 2 * 10.3
    assert volume == pytest.approx(34.6 ** 2 * 10.3, rel=0.03)
    assert mesh.face_set_kinds["opening_0"] == "interface"
    cap = mesh.face_sets["opening_0"]
    below = mesh.cell_zone[cap[:, 0]]
    above = mesh.cell_zone[cap[:, 0] + 1]
    assert (below == DEADSPACE).all() and (above == OUTSIDE).all()
    # The port is 10.6 mm square; its cap covers the base triangles the top wall does not.
    area = report["openings_mm2"]["opening_0"]
    assert 10 ** 2 <= area <= 12 ** 2
    assert "sealed deadspace 12.1 cm^3; openings capped: opening_0" in "\n".join(summary_lines(report))


def test_cup_deadspace_touches_only_head_walls_and_cap(cup_mesh):
    """No deadspace cell has a face on the domain's outside, and none shares a face with outside air
    except through the cap."""
    mesh = cup_mesh.mesh
    topo = mesh.topology
    zone = mesh.cell_zone
    for own, nei in ((topo.tri_owner, topo.tri_neighbour), (topo.quad_owner, topo.quad_neighbour)):
        own, nei = own.astype(np.int64), nei.astype(np.int64)
        inner = nei >= 0
        pair = np.sort(np.column_stack([zone[own[inner]], zone[nei[inner]]]), axis=1)
        mixed = (pair[:, 0] == DEADSPACE) & (pair[:, 1] == OUTSIDE)
        if own is topo.quad_owner:
            assert not mixed.any()
        else:
            cap_cells = set(mesh.face_sets["opening_0"][:, 0].tolist())
            low = np.minimum(own[inner], nei[inner])[mixed]
            assert set(low.tolist()) <= cap_cells
    for name in ("exterior", "lateral"):
        assert (zone[mesh.face_sets[name][:, 0]] != DEADSPACE).all()


def test_cup_checkmesh(cup_mesh, tmp_path):
    path = tmp_path / "cup.msh"
    write_mesh(cup_mesh.mesh, path, "fluent")
    result = checkmesh(path, "fluent3DMeshToFoam", tmp_path / "case")
    assert result.ok, result.text[-3000:]
    assert result.cell_zones == ["deadspace", "medium", "outside"]


def test_floating_cup_seals_nothing_and_says_so():
    head = plane_surface(z=0.0, size=100.0, n=10, name="head")
    lifted = cup_surface(bottom=2.0, name="lifted cup")
    result = mesh_cfd(head, lifted, cup_settings())
    assert result.report["zone_volume_mm3"]["deadspace"] == 0
    assert "opening_0" not in result.mesh.face_sets
    assert any("seals no air" in w for w in result.report["warnings"])
    assert (np.bincount(result.mesh.cell_zone, minlength=3)[[MEDIUM, OUTSIDE]] > 0).all()


def test_openings_are_holes_of_the_top_wall_inside_its_outline():
    # 6 x 6 squares; the top wall covers the middle 4 x 4 but for one square in it.
    tri = grid_triangles(6, 6)
    n_nodes = 49
    centre = np.array([[(tri[t] % 7).mean(), (tri[t] // 7).mean()] for t in range(len(tri))])
    inside = (np.abs(centre - 3.0) < 2.0).all(axis=1)
    hole = (np.abs(centre - np.array([2.5, 2.5])) < 0.5).all(axis=1)
    nodes = np.arange(n_nodes)
    border = (nodes % 7 == 0) | (nodes % 7 == 6) | (nodes // 7 == 0) | (nodes // 7 == 6)
    labels = opening_triangles(tri, inside & ~hole, border, np.ones(len(tri)))
    assert (labels[hole] == 0).all()
    assert (labels[~hole] == -1).all()


def test_reference_voxels_give_the_published_sealed_volume(niosh_voxels):
    # ../shared/DESIGN.md: 229.7 cm^3, port cap 282 mm^2 (0.4 mm voxels; 0.8 mm agrees to 0.2 %).
    assert niosh_voxels.volume_mm3 / 1000 == pytest.approx(229.7, rel=0.005)
    assert niosh_voxels.cap.sum() * 0.8 ** 2 == pytest.approx(282, rel=0.05)


def test_niosh_deadspace_zone_lies_in_the_sealed_air(shared_data, niosh_voxels, tmp_path):
    """The CFD stack's deadspace zone against the voxel flood fill (measured: 80 % covered, 1.3 % outside).

    Guards what is reached today; the target of 99 % needs the steep walls and
    the lip's turn resolved between columns (see the README's status).
    """
    head = read_surface(shared_data / "headforms" / "niosh_medium_20k.stl")
    mask = read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl")
    result = mesh_cfd(head, mask, CfdSettings())
    mesh = result.mesh
    assert "opening_0" in mesh.face_sets
    keep = mesh.cell_zone == DEADSPACE
    zone = VolumeMesh(mesh.points, mesh.wedges[keep], mesh.cell_zone[keep], mesh.cell_layer[keep],
                      mesh.cell_column[keep])
    path = tmp_path / "deadspace.vtu"
    write_mesh(zone, path, "vtu-linear")
    sealed = niosh_voxels.sealed
    covered = covered_by(path, niosh_voxels.centres(sealed)).mean()
    outside = covered_by(path, niosh_voxels.centres(~sealed)).sum() * 0.8 ** 3
    assert covered > 0.75
    assert outside < 0.02 * niosh_voxels.volume_mm3


def _tilted(surface, degrees: float):
    """The surface turned about the y axis (its walls then lean against z)."""
    a = np.radians(degrees)
    turn = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    return dataclasses.replace(surface, points=surface.points @ turn.T)


@pytest.mark.parametrize("degrees", [0.0, 20.0])
def test_thin_cup_leaning_against_z_keeps_its_sealed_air(degrees):
    """A 1 mm wall leaning 20 degrees off z runs between the corners of many base triangles, so one
    cell holds air on both sides of it. Before such cells were split by the shell, the air leaked
    through them to the outside and the whole deadspace was lost (121 of 12,331 mm^3); measured
    now 98.5 % upright and 93 % leaning (the cells the wall passes through go to one side)."""
    inner = 17.3
    head = _tilted(plane_surface(z=0.0, size=100.0, n=10, name="head"), degrees)
    cup = _tilted(cup_surface(outer=inner + 1.0, wall=1.0), degrees)
    result = mesh_cfd(head, cup, cup_settings(bounds_xy=[[-45, -40], [45, 40]]))
    box = (2 * inner) ** 2 * 10.3
    volume = result.report["zone_volume_mm3"]["deadspace"]
    assert 0.9 * box < volume < 1.02 * box
    # The deadspace touches the outside air only through the port's cap.
    mesh = result.mesh
    topo = mesh.topology
    for owner, neighbour in ((topo.tri_owner, topo.tri_neighbour), (topo.quad_owner, topo.quad_neighbour)):
        inner_face = neighbour >= 0
        zones = np.sort(np.column_stack([mesh.cell_zone[owner[inner_face]],
                                         mesh.cell_zone[neighbour[inner_face]]]), axis=1)
        between = (zones[:, 0] == DEADSPACE) & (zones[:, 1] == OUTSIDE)
        capped = set(map(tuple, np.sort(np.column_stack([mesh.face_sets["opening_0"][:, 0],
                                                         mesh.face_sets["opening_0"][:, 0] + 1]), axis=1).tolist()))
        pairs = np.sort(np.column_stack([owner[inner_face], neighbour[inner_face]]), axis=1)[between]
        assert all(tuple(p) in capped for p in pairs.tolist())
