"""pentamesh's OpenFOAM figures against checkMesh itself, on the same meshes."""

import pytest

from judges import checkmesh
from mesher.demo import demo_cup, demo_face
from mesher.export import write_mesh
from mesher.pipeline import MeshSettings, mesh_two_surfaces
from mesher.quality_report import quality_report
from mesher.surface_io import read_surface

pytestmark = pytest.mark.judge


def _compare(mesh, tmp_path):
    ours = quality_report(mesh)["openfoam"]
    write_mesh(mesh, tmp_path / "m.msh", "gmsh22")
    judge = checkmesh(tmp_path / "m.msh", "gmshToFoam", tmp_path / "case")
    assert judge.ok, judge.text[-2000:]
    # checkMesh prints about 12 significant digits.
    assert ours["max_skewness"] == pytest.approx(judge.max_skewness, rel=1e-6)
    assert ours["max_non_orthogonality_deg"] == pytest.approx(judge.max_non_orthogonality, rel=1e-6)
    assert ours["max_aspect_ratio"] == pytest.approx(judge.max_aspect_ratio, rel=1e-6)
    assert ours["highly_skew_faces"] == 0
    return ours


def test_openfoam_figures_match_checkmesh_on_the_demo(tmp_path):
    result = mesh_two_surfaces(demo_face(), demo_cup(), MeshSettings(grid_mm=3.0))
    _compare(result.mesh, tmp_path)


@pytest.mark.parametrize("grid_mm", [2.0, 1.0])
def test_openfoam_figures_match_checkmesh_on_the_niosh_pair(tmp_path, shared_data, grid_mm):
    head = read_surface(shared_data / "headforms" / "niosh_medium_20k.stl")
    mask = read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl")
    result = mesh_two_surfaces(head, mask, MeshSettings(grid_mm=grid_mm))
    ours = _compare(result.mesh, tmp_path)
    # The pipeline's own repair summary agrees with the report.
    assert result.report["openfoam_checks"]["max_skewness"] == pytest.approx(ours["max_skewness"])
