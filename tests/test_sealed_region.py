"""``region="sealed"``: problem 1 over the air a respirator seals against the head (mesher.sealed_region).

An analytic cup with an inward lip and a port on a plane (its sealed air is
known exactly), and the shared NIOSH head with its placed mask judged by an
independent voxel flood fill (``deadspace_voxels``), checkMesh, and VTK's
and meshio's own readers.
"""

from __future__ import annotations

import re

import meshio
import numpy as np
import pytest

from deadspace_voxels import covered_by
from judges import checkmesh, vtk_read_volumes
from mesher.cli import main
from mesher.errors import NoVolumeError, ParameterError
from mesher.export import write_mesh
from mesher.levels import UniformCount, UniformSpacing
from mesher.pipeline import mesh_two_surfaces
from mesher.report import summary_lines
from mesher.sealed_region import SEAL_NAME, region_cells
from mesher.settings import MeshSettings, TissueSettings
from mesher.stack import DEADSPACE, mesh_cfd
from mesher.surface_io import read_surfaces, write_surface
from synthetic import cup_surface, plane_surface

#: The lip of the analytic cup: a flange from z = 2 to 3 mm reaching 5 mm in from the inner sides.
LIP = (2.0, 3.0, 5.0)
INNER = 17.3  # half width of the cup's inner box (mm)
CEILING = 10.3
SEALED_MM3 = (2 * INNER) ** 2 * CEILING - ((2 * INNER) ** 2 - (2 * (INNER - LIP[2])) ** 2) * (LIP[1] - LIP[0])


def head():
    return plane_surface(z=0.0, size=100.0, n=10, name="head")


@pytest.fixture(scope="module")
def lipped_cup():
    return mesh_two_surfaces(head(), cup_surface(lip=LIP), MeshSettings(grid_mm=1.0, region="sealed"))


def boundary_faces(mesh):
    """Sorted (cell, local face) rows of every boundary face, from the wedges alone."""
    topo = mesh.topology
    rows = []
    for owner, neighbour, face in ((topo.tri_owner, topo.tri_neighbour, topo.tri_owner_face),
                                   (topo.quad_owner, topo.quad_neighbour, topo.quad_owner_face)):
        out = neighbour < 0
        rows.append(np.column_stack([owner[out], face[out]]))
    rows = np.concatenate(rows).astype(np.int64)
    return rows[np.lexsort((rows[:, 1], rows[:, 0]))]


def test_lipped_cup_holds_the_air_above_its_lip(lipped_cup):
    """The air above the lip is meshed (a ray from the skin meets the lip first), to within the cells
    the steep-wall rule and the 1 mm columns take at the vertical sides."""
    volume = lipped_cup.report["volume_mm3"]
    between = mesh_two_surfaces(head(), cup_surface(lip=LIP), MeshSettings(grid_mm=1.0)).report["volume_mm3"]
    assert between < 0.4 * SEALED_MM3  # the first gap only: under the lip, and inside it
    assert volume == pytest.approx(SEALED_MM3, rel=0.08)
    mesh = lipped_cup.mesh
    centres = mesh.points[mesh.wedges].mean(axis=1)
    # Over the lip, 1 mm in from its edge: measured 78 % of the band's air (the steep-wall rule
    # lowers the ceiling by up to 2 mm along the vertical sides).
    band = INNER - LIP[2] + 1
    above_lip = (np.abs(centres[:, :2]).max(axis=1) > band) & (centres[:, 2] > LIP[1])
    assert mesh.cell_volumes()[above_lip].sum() > 0.75 * ((2 * INNER) ** 2 - (2 * band) ** 2) * (CEILING - LIP[1])
    # Nothing beyond the cup's inner box, and nothing inside the lip.
    assert np.abs(centres[:, :2]).max() < INNER + 1.0
    in_lip = (np.abs(centres[:, :2]).max(axis=1) > INNER - LIP[2] + 0.5) & (centres[:, 2] > LIP[0] + 0.2) \
        & (centres[:, 2] < LIP[1] - 0.2) & (np.abs(centres[:, :2]).max(axis=1) < INNER - 0.5)
    assert not in_lip.any()


def test_every_boundary_face_is_in_exactly_one_named_set(lipped_cup):
    mesh = lipped_cup.mesh
    rows = np.concatenate(list(mesh.face_sets.values()))
    rows = rows[np.lexsort((rows[:, 1], rows[:, 0]))]
    np.testing.assert_array_equal(rows, boundary_faces(mesh))
    assert set(mesh.face_sets) <= {"surface1", "surface2", SEAL_NAME, "opening_0", "lateral"}
    assert {"surface1", "surface2", "opening_0"} <= set(mesh.face_sets)
    assert mesh.face_set_kinds["opening_0"] == "patch" and mesh.face_set_kinds["surface2"] == "wall"
    assert mesh.zone_names == ("volume",) and (mesh.cell_volumes() > 0).all()
    # The cap spans the 10.6 mm port at the ceiling.
    area = lipped_cup.report["region"]["face_area_mm2"]["opening_0"]
    assert 10 ** 2 <= area <= 12 ** 2
    assert "sealed deadspace 1" in "\n".join(summary_lines(lipped_cup.report))


def test_region_cells_takes_the_deadspace_zone_of_the_stack():
    """The same cells, nodes and volume as the stack's deadspace zone."""
    from mesher.sealed_region import sealed_settings

    settings = MeshSettings(grid_mm=2.0, region="sealed")
    stack = mesh_cfd(head(), cup_surface(), sealed_settings(settings))
    keep = stack.mesh.cell_zone == DEADSPACE
    mesh = region_cells(stack.mesh, keep, ("skin", "mask"), "air")
    assert mesh.n_cells == keep.sum()
    assert mesh.cell_volumes().sum() == pytest.approx(stack.report["zone_volume_mm3"]["volume"], rel=1e-12)
    np.testing.assert_allclose(np.sort(mesh.points, axis=0),
                               np.sort(np.unique(stack.mesh.points[stack.mesh.wedges[keep]].reshape(-1, 3), axis=0),
                                       axis=0))
    assert {"skin", "mask", "opening_0"} <= set(mesh.face_sets)


def assert_checkmesh_ok(result, tmp_path):
    """The region through Fluent's file and fluent3DMeshToFoam: "Mesh OK.", every wedge, its named patches."""
    path = tmp_path / "region.msh"
    write_mesh(result.mesh, path, "fluent")
    checked = checkmesh(path, "fluent3DMeshToFoam", tmp_path / "case")
    assert checked.ok, checked.text[-3000:]
    assert "Mesh OK." in checked.text
    assert checked.n_cells == result.mesh.n_cells
    assert {"surface1", "surface2", "opening_0"} <= set(checked.patches)


@pytest.mark.judge
def test_lipped_cup_passes_checkmesh_with_its_cap_a_patch(lipped_cup, tmp_path):
    assert_checkmesh_ok(lipped_cup, tmp_path)


def test_other_readers_see_the_region_as_written(lipped_cup, tmp_path):
    """VTK's reader gives the report's volume; meshio's Gmsh reader the wedges and named boundaries."""
    vtu = tmp_path / "cup.vtu"
    write_mesh(lipped_cup.mesh, vtu, "vtu-linear")
    volumes = vtk_read_volumes(vtu)
    assert (volumes > 0).all()
    assert volumes.sum() == pytest.approx(lipped_cup.report["volume_mm3"], rel=1e-9)
    msh = tmp_path / "cup.msh"
    write_mesh(lipped_cup.mesh, msh, "gmsh")
    read = meshio.read(msh)
    assert sum(len(b.data) for b in read.cells if b.type == "wedge") == lipped_cup.mesh.n_cells
    assert {"surface1", "surface2", "opening_0"} <= set(read.field_data)


def test_a_cup_that_seals_nothing_is_refused_or_the_hole_named():
    """2 mm above the skin, the cup seals nothing. At 2 mm the columns under its rim are left out
    (their cells fail the checks) and their ring closes the air: the summary says so."""
    lifted = cup_surface(bottom=2.0, name="lifted cup")
    with pytest.raises(NoVolumeError, match="lifted cup seals no air against head"):
        mesh_two_surfaces(head(), lifted, MeshSettings(grid_mm=1.0, region="sealed"))
    coarse = mesh_two_surfaces(head(), lifted, MeshSettings(grid_mm=2.0, region="sealed"))
    assert any("sealed by the hole" in w for w in coarse.report["warnings"])


def test_region_settings_are_checked():
    with pytest.raises(ParameterError, match="region 'inside'; expected one of between, sealed"):
        MeshSettings(region="inside")
    with pytest.raises(ParameterError, match="takes a layer count"):
        MeshSettings(region="sealed", layers=UniformSpacing(1.0))
    with pytest.raises(ParameterError, match="tissue layer is the whole volume"):
        TissueSettings(region="sealed", layers=UniformCount(5))
    assert MeshSettings.from_dict(MeshSettings(region="sealed").as_dict()).region == "sealed"


def test_cli_region_sealed_and_its_refusals(capsys, tmp_path):
    s1, s2 = tmp_path / "head.obj", tmp_path / "cup.obj"
    write_surface(head(), s1)
    write_surface(cup_surface(lip=LIP), s2)
    out_file = tmp_path / "air.vtu"
    assert main(["mesh", str(s1), str(s2), "-o", str(out_file), "--grid", "2", "--region", "sealed"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"sealed deadspace \d+\.\d cm\^3 meshed", out) and out_file.is_file()
    lifted = tmp_path / "lifted.obj"
    write_surface(cup_surface(bottom=2.0, name="lifted"), lifted)
    for argv, fragment in (
            (["mesh", str(s1), str(lifted), "-o", str(tmp_path / "x.vtu"), "--grid", "1", "--region", "sealed"],
             "seals no air"),
            (["mesh", str(s1), str(s2), "-o", str(tmp_path / "x.vtu"), "--spacing", "1", "--region", "sealed"],
             "takes a layer count")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and fragment in err[0], err
        assert not (tmp_path / "x.vtu").exists()


@pytest.fixture(scope="module")
def niosh_sealed(shared_data):
    s1, s2 = read_surfaces([shared_data / "headforms" / "niosh_medium_20k.stl",
                            shared_data / "respirators" / "invert_m_on_niosh_medium.stl"])
    return mesh_two_surfaces(s1, s2, MeshSettings(grid_mm=2.0, region="sealed"))


def test_niosh_sealed_region_against_the_voxel_flood_fill(niosh_sealed, niosh_voxels, tmp_path):
    """Measured at 2 mm: 98.6 % of the sealed air meshed (between: 73 %), 2.9 cm^3 (1.3 %) outside it
    (99.3 % and 1.0 % at 1 mm, benchmarks/sealed_coverage.py).

    Guards what is reached. What is missed and what lies outside at 2 mm are
    the cells a 1 mm shell passes through (each goes to the side most of it
    lies on): half a 2 mm cell along every wall.
    """
    voxels = niosh_voxels
    path = tmp_path / "sealed.vtu"
    write_mesh(niosh_sealed.mesh, path, "vtu-linear")
    covered = covered_by(path, voxels.centres(voxels.sealed)).mean()
    outside = covered_by(path, voxels.centres(~voxels.sealed)).sum() * voxels.size_mm ** 3
    assert covered > 0.98
    assert outside < 0.016 * voxels.volume_mm3
    assert niosh_sealed.report["region"]["sealed_mm3"] == pytest.approx(niosh_sealed.mesh.cell_volumes().sum())


@pytest.mark.judge
def test_niosh_sealed_region_passes_checkmesh(niosh_sealed, tmp_path):
    assert_checkmesh_ok(niosh_sealed, tmp_path)


def test_between_reports_how_much_of_it_is_sealed():
    """The lipped cup's first gaps lie inside its sealed air; the summary gives both volumes."""
    cup = cup_surface(lip=LIP)
    between = mesh_two_surfaces(head(), cup, MeshSettings(grid_mm=1.0, report_sealed=True))
    sealed = mesh_two_surfaces(head(), cup, MeshSettings(grid_mm=1.0, region="sealed"))
    region = between.report["region"]
    assert region["name"] == "between"
    assert region["sealed_mm3"] == pytest.approx(sealed.report["volume_mm3"], rel=0.02)
    # The air under and inside the lip is sealed; the first gap over the port is not only (it ends at the cap).
    assert 0.9 * between.report["volume_mm3"] < region["sealed_in_mesh_mm3"] <= between.report["volume_mm3"]
    line = [l for l in summary_lines(between.report) if l.startswith("of which sealed")]
    assert line and f"{region['sealed_mm3'] / 1000:.1f} cm^3" in line[0]
    assert "sealed_share" in between.report["seconds"]
    plain = mesh_two_surfaces(head(), cup, MeshSettings(grid_mm=1.0))
    assert "region" not in plain.report and plain.mesh.n_cells == between.mesh.n_cells


def test_region_counts_its_columns_and_base_triangles(lipped_cup):
    """Columns are the Segment K nodes under the region's base triangles, not its nodes."""
    counts, mesh = lipped_cup.report["counts"], lipped_cup.mesh
    triangles = np.unique(mesh.cell_column)
    assert counts["base_triangles"] == len(triangles)
    assert counts["columns"] == len(np.unique(lipped_cup.footprint.triangles[triangles]))
    assert counts["columns"] < mesh.n_points
