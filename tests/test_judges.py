"""The judges themselves: each passes a good hand-made mesh and fails a bad one.

The meshes here are written with meshio or VTK directly (not with pentamesh's
exporters) so that a fault in an exporter cannot hide a fault in a judge.
"""

from __future__ import annotations

import dataclasses

import meshio
import numpy as np
import pytest

from judges import (
    JudgeUnavailable,
    checkmesh,
    foam_available,
    run_calculix,
    static_step,
    unavailable,
    vtk_read_volumes,
)
from synthetic import block_wedge_mesh, inverted

pytestmark = pytest.mark.judge

#: Gmsh prism order -> the same wedge mirrored (negative volume, same geometry).
MIRROR = [0, 2, 1, 3, 5, 4]


def write_gmsh22_by_hand(mesh, path):
    """A Gmsh 2.2 ASCII file with one physical volume and one physical surface per face set."""
    cells = [("wedge", np.asarray(mesh.wedges))]
    physical = [np.full(mesh.n_cells, 1, dtype=np.int32)]
    field_data = {"volume": np.array([1, 3])}
    for tag, name in enumerate(mesh.face_sets, start=2):
        tris, quads = mesh.face_nodes(name)
        for kind, nodes in (("triangle", tris), ("quad", quads)):
            if len(nodes):
                cells.append((kind, nodes))
                physical.append(np.full(len(nodes), tag, dtype=np.int32))
        field_data[name] = np.array([tag, 2])
    out = meshio.Mesh(
        np.asarray(mesh.points), cells,
        cell_data={"gmsh:physical": physical, "gmsh:geometrical": physical},
        field_data=field_data,
    )
    meshio.write(path, out, file_format="gmsh22", binary=False)


def mirrored(mesh, cells=(0,)):
    wedges = np.array(mesh.wedges)
    wedges[list(cells)] = wedges[list(cells)][:, MIRROR]
    return dataclasses.replace(mesh, wedges=wedges)


def test_block_mesh_is_what_the_judges_are_given():
    mesh = block_wedge_mesh()
    assert mesh.n_cells == 16
    assert mesh.cell_volumes().sum() == pytest.approx(8.0)
    assert (mesh.cell_volumes() > 0).all()
    assert {k: len(v) for k, v in mesh.face_sets.items()} == {"surface1": 8, "surface2": 8, "lateral": 16}


# ---------------------------------------------------------------- OpenFOAM checkMesh

def test_foam_is_installed():
    if not foam_available():
        unavailable("OpenFOAM (gmshToFoam, checkMesh) missing: run scripts/install.sh")


def test_checkmesh_passes_a_good_wedge_block(tmp_path):
    path = tmp_path / "block.msh"
    write_gmsh22_by_hand(block_wedge_mesh(), path)
    result = checkmesh(path, "gmshToFoam", tmp_path / "case")
    assert result.ok, result.text
    assert result.failed_checks == 0
    assert result.n_cells == 16
    assert result.patches == {"surface1": 8, "surface2": 8, "lateral": 16}
    assert result.cell_zones == ["volume"]
    assert result.min_volume == pytest.approx(0.5)
    assert result.max_aspect_ratio == pytest.approx(2.0)
    # Right-angle prisms: skewness 1/3 and 26.57 degrees (atan(1/2)) exactly.
    assert result.max_skewness == pytest.approx(1 / 3, rel=1e-4)
    assert result.max_non_orthogonality == pytest.approx(np.degrees(np.arctan(0.5)), rel=1e-4)


def test_checkmesh_all_geometry_is_stricter(tmp_path):
    """-allGeometry adds the cell-determinant check, which a box of prisms fails.

    The two box corners whose triangle has two lateral edges give columns of
    cells whose internal faces span only a plane (determinant 0): 2 corners
    times 4 layers = 8 cells. The default check (no -allGeometry) passes them.
    """
    path = tmp_path / "block.msh"
    write_gmsh22_by_hand(block_wedge_mesh(3, 2, 4, size=(3.0, 2.0, 1.0)), path)
    strict = checkmesh(path, "gmshToFoam", tmp_path / "strict", all_geometry=True)
    assert strict.n_cells == 48
    assert "Face flatness" in strict.text
    assert not strict.ok and strict.failed_checks == 1
    assert "under-determined cells" in strict.text
    assert "number of cells: 8" in strict.text
    default = checkmesh(path, "gmshToFoam", tmp_path / "default")
    assert default.ok, default.text
    assert "Face flatness" not in default.text


@pytest.mark.parametrize("break_it", [mirrored, inverted], ids=["mirrored", "top-bottom-swapped"])
def test_checkmesh_fails_an_inverted_wedge(tmp_path, break_it):
    path = tmp_path / "bad.msh"
    write_gmsh22_by_hand(break_it(block_wedge_mesh(), [5]), path)
    result = checkmesh(path, "gmshToFoam", tmp_path / "case")
    assert not result.ok, result.text
    assert result.failed_checks > 0
    assert "Failed" in result.text


def test_checkmesh_reports_a_file_the_converter_rejects(tmp_path):
    path = tmp_path / "garbage.msh"
    path.write_text("$MeshFormat\nthis is not a mesh\n")
    result = checkmesh(path, "gmshToFoam", tmp_path / "case")
    assert not result.ok
    assert result.failed_checks == -1


def test_checkmesh_rejects_unknown_converter(tmp_path):
    with pytest.raises(ValueError, match="converter"):
        checkmesh(tmp_path / "x.msh", "starToFoam", tmp_path / "case")


def test_missing_program_fails_where_judges_are_required(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("PENTAMESH_REQUIRE_JUDGES", "1")
    with pytest.raises(JudgeUnavailable, match="gmshToFoam"):
        checkmesh(tmp_path / "x.msh", "gmshToFoam", tmp_path / "case")
    with pytest.raises(JudgeUnavailable, match="ccx"):
        run_calculix(tmp_path / "x.inp", tmp_path / "job", static_step())


def test_missing_program_skips_with_its_reason_elsewhere(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.delenv("PENTAMESH_REQUIRE_JUDGES", raising=False)
    with pytest.raises(pytest.skip.Exception, match="judge not installed: ccx is not installed"):
        run_calculix(tmp_path / "x.inp", tmp_path / "job", static_step())


# ---------------------------------------------------------------- CalculiX

def write_inp(mesh, path):
    from mesher.export.abaqus import write_abaqus

    write_abaqus(mesh, path)


def test_calculix_uniaxial_compression_is_exact(tmp_path):
    """Bottom on rollers, top pressed: uniform strain p / E, which linear wedges reproduce."""
    inp = tmp_path / "block.inp"
    write_inp(block_wedge_mesh(), inp)
    # Node (column * 3 + level) + 1: node 1 at (0, 0, 0), node 7 at (2, 0, 0).
    step = "\n".join([
        "*STEP", "*STATIC", "*BOUNDARY", "surface1, 3, 3", "1, 1, 2", "7, 2, 2",
        "*DLOAD", "surface2_SURF, P, 0.001",
        "*NODE PRINT, NSET=NALL", "U", "*END STEP", "",
    ])
    result = run_calculix(inp, tmp_path / "job", step)
    assert result.ok, result.text
    assert result.displacements.shape == (27, 3)
    points = block_wedge_mesh().points[result.node_ids - 1]
    # E = 0.1 MPa, p = 0.001 MPa: strain -0.01 along z, +0.0045 across.
    np.testing.assert_allclose(result.displacements[:, 2], -0.01 * points[:, 2], atol=1e-9)
    np.testing.assert_allclose(result.displacements[:, 0], 0.0045 * points[:, 0], atol=1e-9)
    np.testing.assert_allclose(result.displacements[:, 1], 0.0045 * points[:, 1], atol=1e-9)


def test_calculix_standard_step_with_pressure_and_cload(tmp_path):
    mesh = block_wedge_mesh()
    inp = tmp_path / "block.inp"
    write_inp(mesh, inp)
    # The standard step fixes NSET A: here the bottom nodes.
    with open(inp, "a") as out:
        out.write("*NSET, NSET=A\nsurface1\n")
    step = static_step("A", pressure=("surface2_SURF", 0.001), cload=("surface2", 3, -1e-4))
    result = run_calculix(inp, tmp_path / "job", step)
    assert result.ok, result.text
    fixed = np.isclose(mesh.points[result.node_ids - 1, 2], 0.0)
    assert np.abs(result.displacements[fixed]).max() == 0.0
    top = np.isclose(mesh.points[result.node_ids - 1, 2], 2.0)
    # Between the fully confined and the free uniaxial answers (p = 0.001 MPa, E = 0.1).
    uz = result.displacements[top, 2]
    assert (uz < -0.00527).all() and (uz > -0.03).all()


@pytest.mark.parametrize("break_it", [mirrored, inverted], ids=["mirrored", "top-bottom-swapped"])
def test_calculix_fails_an_inverted_wedge(tmp_path, break_it):
    inp = tmp_path / "bad.inp"
    write_inp(break_it(block_wedge_mesh(), [0]), inp)
    result = run_calculix(inp, tmp_path / "job", static_step("surface1", pressure=("surface2_SURF", 0.001)))
    assert not result.ok
    assert "nonpositive jacobian" in result.text.lower()


# ---------------------------------------------------------------- VTK

def write_vtu_with_vtk(points, wedges, path):
    """A VTU written by VTK itself, cells in the node order given."""
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkUnstructuredGrid
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

    vtk_points = vtkPoints()
    vtk_points.SetData(numpy_to_vtk(np.ascontiguousarray(points, dtype=np.float64), deep=True))
    cells = vtkCellArray()
    offsets = np.arange(0, 6 * len(wedges) + 1, 6, dtype=np.int64)
    cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_to_vtkIdTypeArray(np.ascontiguousarray(wedges, dtype=np.int64).ravel(), deep=True))
    grid = vtkUnstructuredGrid()
    grid.SetPoints(vtk_points)
    grid.SetCells(13, cells)  # VTK_WEDGE
    writer = vtkXMLUnstructuredGridWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    assert writer.Write() == 1


def test_vtk_volumes_of_a_good_block(tmp_path):
    mesh = block_wedge_mesh()
    path = tmp_path / "block.vtu"
    write_vtu_with_vtk(mesh.points, mesh.wedges, path)
    volumes = vtk_read_volumes(path)
    np.testing.assert_allclose(volumes, 0.5, rtol=1e-12)


def test_vtk_volumes_see_a_mirrored_wedge(tmp_path):
    mesh = mirrored(block_wedge_mesh(), [3])
    path = tmp_path / "bad.vtu"
    write_vtu_with_vtk(mesh.points, mesh.wedges, path)
    volumes = vtk_read_volumes(path)
    assert volumes[3] == pytest.approx(-0.5)
    assert (np.delete(volumes, 3) > 0).all()


def test_vtk_volumes_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        vtk_read_volumes(tmp_path / "none.vtu")


@pytest.mark.parametrize("fmt, cell_sizes", [("vtu", "vtk93_cell_sizes"), ("vtu-linear", "vtk_read_volumes")])
def test_pentamesh_vtu_has_positive_volumes_in_vtk(tmp_path, fmt, cell_sizes):
    """pentamesh's VTU, read by the VTK it is for: every wedge positive, total 8 mm^3.

    The default is for VTK 9.6 and older (every ParaView release through 6.1,
    here VTK 9.3), ``vtu-linear`` for VTK 9.7 (in this process).
    """
    import judges
    from mesher.export import write_mesh

    path = tmp_path / "block.vtu"
    write_mesh(block_wedge_mesh(), path, fmt=fmt)
    volumes = getattr(judges, cell_sizes)(path)
    assert len(volumes) == 16
    assert (volumes > 0).all(), f"VTK sees {int((volumes <= 0).sum())} of 16 wedges inverted"
    assert volumes.sum() == pytest.approx(8.0)
