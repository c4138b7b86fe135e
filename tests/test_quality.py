"""Cell quality: hand-made wedges with analytic answers, VTK as the judge, the report and the CLI.

VTK wedge order (measured here with vtk 9.7.2, see
``test_vtk_97_takes_gmsh_order_as_positive``): vtkMeshQuality gives a positive
volume and Jacobian to a wedge in Gmsh / meshio order (bottom triangle
counter-clockwise seen from the top, node k + 3 above node k), and negative
ones to the old VTK order (0, 2, 1, 3, 5, 4). So the grids below are built
from our wedges unchanged.
"""

from __future__ import annotations

import json
import math

import meshio
import numpy as np
import pytest
import vtk
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy

from mesher.cli import main
from mesher.export import write_mesh
from mesher.quality import METRICS, cell_quality
from mesher.quality_report import PAPER_FIGURES, format_quality_summary, quality_report, write_histogram_png
from mesher.topology import face_topology
from mesher.volume import VolumeMesh, wedge_volumes
from synthetic import block_wedge_mesh, inverted

SQ3 = math.sqrt(3.0)
#: Unit equilateral triangle, counter-clockwise seen from +z.
EQUILATERAL = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, SQ3 / 2]])

#: vtkMeshQuality measure for each of our metrics whose definitions match.
VTK_MEASURES = {
    "scaled_jacobian": "ScaledJacobian",
    "edge_ratio": "EdgeRatio",
    "skewness": "EquiangleSkew",
    "volume": "Volume",
}


# --------------------------------------------------------------------------- helpers


def vtk_quality(points, wedges, measure: str, order=(0, 1, 2, 3, 4, 5)) -> np.ndarray:
    """vtkMeshQuality's wedge measure for every wedge, nodes passed in ``order``."""
    grid = vtk.vtkUnstructuredGrid()
    vtk_points = vtk.vtkPoints()
    vtk_points.SetData(numpy_to_vtk(np.ascontiguousarray(points, dtype=float), deep=True))
    grid.SetPoints(vtk_points)
    cells = np.asarray(wedges, dtype=np.int64)[:, list(order)]
    offsets = np.arange(0, 6 * len(cells) + 1, 6, dtype=np.int64)
    cell_array = vtk.vtkCellArray()
    cell_array.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                       numpy_to_vtkIdTypeArray(np.ascontiguousarray(cells.ravel()), deep=True))
    grid.SetCells(vtk.VTK_WEDGE, cell_array)
    quality = vtk.vtkMeshQuality()
    quality.SetInputData(grid)
    getattr(quality, f"SetWedgeQualityMeasureTo{measure}")()
    quality.Update()
    return vtk_to_numpy(quality.GetOutput().GetCellData().GetArray("Quality")).copy()


def assert_matches_vtk(points, wedges, quality=None):
    quality = quality or cell_quality(points, wedges)
    for name, measure in VTK_MEASURES.items():
        np.testing.assert_allclose(
            getattr(quality, name), vtk_quality(points, wedges, measure), rtol=1e-9, atol=1e-12, err_msg=name
        )
    return quality


def prism(base=EQUILATERAL, height=1.0, top_shift=(0.0, 0.0), twist_deg=0.0):
    """One wedge: a triangle at z = 0 and its copy at z = height, shifted and twisted."""
    base = np.asarray(base, dtype=float)
    centre = base.mean(axis=0)
    angle = math.radians(twist_deg)
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    top = (base - centre) @ rotation.T + centre + np.asarray(top_shift)
    points = np.vstack([np.column_stack([base, np.zeros(3)]), np.column_stack([top, np.full(3, height)])])
    return points, np.array([[0, 1, 2, 3, 4, 5]])


def single(points, wedges):
    """The metrics of a one-cell mesh as a dict of floats."""
    quality = cell_quality(points, wedges)
    return {name: float(values[0]) for name, values in quality.as_dict().items()}, quality


def wavy_column_mesh(nx=25, ny=20, nz=10, seed=0) -> VolumeMesh:
    """About 10,000 wedges: a jittered triangle grid extruded between two wavy surfaces.

    Columns stay vertical (as pentamesh builds them), the layers follow a wavy
    bottom and a thickness that varies across the footprint.
    """
    mesh = block_wedge_mesh(nx, ny, nz, size=(50.0, 40.0, 1.0))
    points = np.array(mesh.points)
    rng = np.random.default_rng(seed)
    columns = len(points) // (nz + 1)
    jitter = rng.uniform(-0.3, 0.3, size=(columns, 2))
    interior = ~(np.isclose(points[:: nz + 1, 0], 0) | np.isclose(points[:: nz + 1, 0], 50)
                 | np.isclose(points[:: nz + 1, 1], 0) | np.isclose(points[:: nz + 1, 1], 40))
    points[:, :2] += np.repeat(jitter * interior[:, None], nz + 1, axis=0)
    x, y, t = points[:, 0], points[:, 1], points[:, 2]
    bottom = 3.0 * np.sin(x / 7.0) * np.cos(y / 5.0)
    thickness = 4.0 + 2.0 * np.sin(x / 11.0 + y / 13.0)
    points[:, 2] = bottom + thickness * t**1.3
    return VolumeMesh(points, mesh.wedges, mesh.cell_zone, mesh.cell_layer, mesh.cell_column,
                      mesh.zone_names, mesh.face_sets, mesh.face_set_kinds)


# --------------------------------------------------------------------------- VTK convention


def test_vtk_97_takes_gmsh_order_as_positive():
    points, wedges = prism()
    assert vtk.vtkVersion.GetVTKVersion().startswith("9.7")
    gmsh_order = [vtk_quality(points, wedges, m)[0] for m in ("Volume", "Jacobian", "ScaledJacobian")]
    old_order = [vtk_quality(points, wedges, m, order=(0, 2, 1, 3, 5, 4))[0] for m in ("Volume", "Jacobian", "ScaledJacobian")]
    assert gmsh_order == pytest.approx([SQ3 / 4, SQ3 / 2, 1.0], rel=1e-12)
    assert old_order == pytest.approx([-SQ3 / 4, -SQ3 / 2, -1.0], rel=1e-12)


# --------------------------------------------------------------------------- hand-made cells


def test_regular_right_prism():
    points, wedges = prism()
    values, quality = single(points, wedges)
    # Centroid (0.5, sqrt(3)/6, 0.5): 1/2 to the triangles, inradius sqrt(3)/6 to
    # the quads, sqrt(1/3 + 1/4) to the nodes, so the aspect ratio is sqrt(7).
    assert values["skewness"] == pytest.approx(0.0, abs=1e-12)
    assert values["aspect_ratio"] == pytest.approx(math.sqrt(7.0), rel=1e-12)
    assert values["squish"] == pytest.approx(0.0, abs=1e-12)
    assert values["orthogonal_quality"] == pytest.approx(1.0, rel=1e-12)
    assert values["scaled_jacobian"] == pytest.approx(1.0, rel=1e-12)
    assert values["edge_ratio"] == pytest.approx(1.0, rel=1e-12)
    assert values["volume"] == pytest.approx(SQ3 / 4, rel=1e-12)
    np.testing.assert_allclose(quality.centroid[0], [0.5, SQ3 / 6, 0.5], atol=1e-12)
    assert not quality.nonpositive[0]
    assert_matches_vtk(points, wedges)


@pytest.mark.parametrize("height", [0.25, 3.0])
def test_right_prism_aspect_ratio_follows_height(height):
    points, wedges = prism(height=height)
    values, _ = single(points, wedges)
    node = math.sqrt(1.0 / 3.0 + height**2 / 4)
    assert values["aspect_ratio"] == pytest.approx(node / min(height / 2, SQ3 / 6), rel=1e-12)
    assert values["edge_ratio"] == pytest.approx(max(height, 1 / height), rel=1e-12)
    assert values["scaled_jacobian"] == pytest.approx(1.0, rel=1e-12)


def test_right_isosceles_prism():
    points, wedges = prism(base=[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    values, _ = single(points, wedges)
    # Angles 90, 45, 45: (90 - 60) / 120 = (60 - 45) / 60 = 0.25.
    assert values["skewness"] == pytest.approx(0.25, rel=1e-12)
    # Nearest face: the hypotenuse at (1/3) / sqrt(2); farthest node (1, 0, 0).
    far = math.sqrt((2 / 3) ** 2 + (1 / 3) ** 2 + 0.25)
    assert values["aspect_ratio"] == pytest.approx(far / (1 / 3 / math.sqrt(2)), rel=1e-12)
    # 45 degree corners: sin 45 * 2 / sqrt(3).
    assert values["scaled_jacobian"] == pytest.approx(math.sqrt(0.5) * 2 / SQ3, rel=1e-12)
    assert values["edge_ratio"] == pytest.approx(math.sqrt(2.0), rel=1e-12)
    assert values["volume"] == pytest.approx(0.5, rel=1e-12)
    assert_matches_vtk(points, wedges)


def test_sheared_prism():
    shift = 0.5
    points, wedges = prism(top_shift=(shift, 0.0))
    values, quality = single(points, wedges)
    phi = math.atan(shift)  # side edges lean by phi from the vertical
    # Quad (0, 1, 4, 3) holds the edge along x: its angles are 90 +- phi.
    assert values["skewness"] == pytest.approx(math.degrees(phi) / 90.0, rel=1e-12)
    assert values["scaled_jacobian"] == pytest.approx(math.cos(phi), rel=1e-12)
    assert values["edge_ratio"] == pytest.approx(math.hypot(1.0, shift), rel=1e-12)
    assert values["volume"] == pytest.approx(SQ3 / 4, rel=1e-12)  # shear keeps the volume
    # Top and bottom: the centroid sits half the shift off their centroids.
    assert values["squish"] == pytest.approx(1 - 1 / math.hypot(1.0, shift), rel=1e-12)
    np.testing.assert_allclose(quality.centroid[0], [0.5 + shift / 2, SQ3 / 6, 0.5], atol=1e-12)
    assert_matches_vtk(points, wedges)


def test_flattened_prism_has_huge_aspect_ratio():
    height = 1e-3
    points, wedges = prism(height=height)
    values, quality = single(points, wedges)
    assert values["aspect_ratio"] == pytest.approx(math.sqrt(1 / 3 + height**2 / 4) / (height / 2), rel=1e-9)
    assert values["aspect_ratio"] > 1000
    assert values["edge_ratio"] == pytest.approx(1000.0, rel=1e-9)
    assert values["scaled_jacobian"] == pytest.approx(1.0, rel=1e-9)  # flat but not distorted
    assert values["skewness"] == pytest.approx(0.0, abs=1e-9)
    assert not quality.nonpositive[0]
    assert_matches_vtk(points, wedges)


def test_twisted_prism():
    points, wedges = prism(twist_deg=30.0)
    values, quality = single(points, wedges)
    # The quads are warped: worse angles and Jacobians than the right prism.
    assert 0.0 < values["skewness"] < 1.0
    assert 0.0 < values["scaled_jacobian"] < 1.0
    assert 0.0 < values["volume"] < SQ3 / 4 * 1.01
    assert not quality.nonpositive[0]
    assert_matches_vtk(points, wedges)


def test_inverted_prism():
    points, wedges = prism()
    wedges = wedges[:, [3, 4, 5, 0, 1, 2]]
    values, quality = single(points, wedges)
    assert values["volume"] == pytest.approx(-SQ3 / 4, rel=1e-12)
    assert values["scaled_jacobian"] == pytest.approx(-1.0, rel=1e-12)
    assert quality.nonpositive[0]
    assert values["squish"] == 1.0 and values["orthogonal_quality"] == 0.0
    assert_matches_vtk(points, wedges)


def test_collapsed_prism_gets_the_worst_values():
    points, wedges = prism(height=0.0)
    values, quality = single(points, wedges)
    assert quality.nonpositive[0]
    assert values["volume"] == 0.0
    assert values["skewness"] == 1.0
    assert values["scaled_jacobian"] == 0.0
    assert values["squish"] == 1.0 and values["orthogonal_quality"] == 0.0
    assert values["aspect_ratio"] == math.inf and values["edge_ratio"] == math.inf


def test_concave_quad_skewness_follows_verdict():
    # Pull node 4 into the plane y = 0 so that quad (0, 1, 4, 3) is concave at
    # node 4: Verdict takes its reflex angle, 360 - 126.5 degrees, and the
    # skewness exceeds 1.
    points, wedges = prism()
    points[4] = [0.3, 0.0, 0.2]
    values, quality = single(points, wedges)
    to_1, to_3 = points[1] - points[4], points[3] - points[4]
    unsigned = math.degrees(math.acos(to_1 @ to_3 / np.linalg.norm(to_1) / np.linalg.norm(to_3)))
    assert values["skewness"] == pytest.approx((360.0 - unsigned - 90.0) / 90.0, rel=1e-12)
    assert values["skewness"] > 1.0 and not quality.nonpositive[0]
    assert_matches_vtk(points, wedges)


@pytest.mark.parametrize("quad", [(0, 1, 4, 3), (1, 2, 5, 4), (2, 0, 3, 5)])
def test_concave_quads_at_every_corner_follow_verdict(quad):
    # cell_quality tests two corner normals of each quad against its normal
    # and reads the other two off the diagonal splits: make each corner of
    # the quad reflex in turn (one cell each) by pulling it across the
    # diagonal of its neighbours, in the quad's plane.
    base, _ = prism()
    cells = []
    for i, node in enumerate(quad):
        points = base.copy()
        middle = 0.5 * (base[quad[i - 1]] + base[quad[(i + 1) % 4]])
        points[node] = middle + 0.3 * (middle - base[node])
        cells.append(points)
    points = np.concatenate(cells)
    quality = assert_matches_vtk(points, np.arange(len(points)).reshape(-1, 6))
    assert (quality.skewness > 1.0).all()


def test_random_wedges_match_vtk_and_wedge_volumes():
    rng = np.random.default_rng(7)
    points, _ = prism()
    cells = 6000
    jittered = (points[None] + rng.normal(scale=0.25, size=(cells, 6, 3))).reshape(-1, 3)
    wedges = np.arange(6 * cells).reshape(cells, 6)
    quality = assert_matches_vtk(jittered, wedges)
    exported_test = wedge_volumes(jittered, wedges) <= 0
    assert exported_test.any()  # the sample does contain inverted cells
    np.testing.assert_array_equal(quality.nonpositive, exported_test)


# --------------------------------------------------------------------------- neighbours


def stacked_pair(shift=1.0) -> tuple[np.ndarray, np.ndarray]:
    """A right prism with a sheared one on top (its top shifted by ``shift`` in x)."""
    base = np.column_stack([EQUILATERAL, np.zeros(3)])
    points = np.vstack([base, base + [0, 0, 1], base + [shift, 0, 2]])
    return points, np.array([[0, 1, 2, 3, 4, 5], [3, 4, 5, 6, 7, 8]])


def test_orthogonal_quality_uses_the_neighbour_centroid():
    points, wedges = stacked_pair(shift=1.0)
    quality = cell_quality(points, wedges)
    # The lower cell's own faces are all orthogonal; across its top face the
    # centroids differ by (1/2, 0, 1): cos = 1 / sqrt(1.25).
    assert quality.squish[0] == pytest.approx(0.0, abs=1e-12)
    assert quality.orthogonal_quality[0] == pytest.approx(1 / math.sqrt(1.25), rel=1e-12)
    # The upper cell: its top and bottom seen from its centroid at 45 degrees.
    assert quality.orthogonal_quality[1] == pytest.approx(1 / math.sqrt(2.0), rel=1e-12)
    assert quality.squish[1] == pytest.approx(1 - 1 / math.sqrt(2.0), rel=1e-12)
    given = cell_quality(points, wedges, topology=face_topology(wedges))
    np.testing.assert_array_equal(given.orthogonal_quality, quality.orthogonal_quality)


@pytest.mark.judge
def test_neighbour_term_agrees_with_checkmesh(tmp_path):
    from judges import checkmesh

    points, wedges = stacked_pair(shift=1.0)
    mesh = VolumeMesh(points, wedges, np.zeros(2), np.arange(2), np.zeros(2))
    write_mesh(mesh, tmp_path / "pair.msh", fmt="gmsh22")
    result = checkmesh(tmp_path / "pair.msh", "gmshToFoam", tmp_path / "case")
    quality = cell_quality(mesh)
    # OpenFOAM's non-orthogonality of the one interior face is the angle between
    # its normal and the centroid-to-centroid vector: our lower cell's term.
    assert math.cos(math.radians(result.max_non_orthogonality)) == pytest.approx(
        quality.orthogonal_quality[0], abs=1e-5)


# --------------------------------------------------------------------------- meshes


def test_ten_thousand_wedges_match_vtk():
    mesh = wavy_column_mesh()
    assert mesh.n_cells == 10000
    quality = assert_matches_vtk(mesh.points, mesh.wedges, cell_quality(mesh))
    assert not quality.nonpositive.any()
    # Planar faces (vertical columns): Verdict's volume is exact, and the total
    # is the volume between the two surfaces as the 3-tetrahedra split gives it.
    np.testing.assert_allclose(quality.volume, mesh.cell_volumes(), rtol=1e-9)
    assert (quality.orthogonal_quality <= 1.0 - quality.squish + 1e-12).all()
    assert np.isfinite(np.column_stack(list(quality.as_dict().values()))).all()


def test_block_threads_give_the_same_numbers():
    mesh = wavy_column_mesh(seed=3)
    one = cell_quality(mesh, workers=1).as_dict()
    two = cell_quality(mesh, workers=2).as_dict()
    for name in one:
        np.testing.assert_array_equal(one[name], two[name], err_msg=name)


def test_real_headform_mesh_matches_vtk(shared_data):
    from mesher.levels import UniformCount
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from mesher.surface_io import read_surface

    head = read_surface(shared_data / "headforms" / "niosh_medium_20k.stl", "mm")
    mask = read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl", "mm")
    mesh = mesh_two_surfaces(head, mask, MeshSettings(grid_mm=2.0, layers=UniformCount(4))).mesh
    assert mesh.n_cells > 5000
    quality = assert_matches_vtk(mesh.points, mesh.wedges, cell_quality(mesh))
    assert not quality.nonpositive.any()
    assert quality.skewness.max() < 0.95 and quality.squish.max() < 0.99


# --------------------------------------------------------------------------- report


def test_report_counts_and_worst_cells():
    mesh = inverted(block_wedge_mesh(4, 3, 2), cells=(5,))
    report = quality_report(mesh)
    json.dumps(report, allow_nan=False)  # JSON-ready, no NaN or Infinity
    assert report["cells"] == mesh.n_cells
    assert report["nonpositive_volume"] == 1
    assert report["limits"]["non-positive volume"] == 1
    volume = report["metrics"]["volume"]
    assert volume["worst_cells"][0]["cell"] == 5
    assert volume["min"] == pytest.approx(-volume["max"])
    assert report["metrics"]["scaled_jacobian"]["worst_cells"][0]["cell"] == 5
    assert report["metrics"]["squish"]["beyond_limit"] == 1
    for info in METRICS:
        summary = report["metrics"][info.name]
        assert sum(summary["histogram"]["counts"]) == mesh.n_cells - summary["non_finite"]
        assert len(summary["worst_cells"]) == 10
        assert summary["min"] <= summary["mean"] <= summary["max"]
    assert report["comparison"]["skewness"]["two_surface_cfd"] == 0.945
    assert report["comparison"]["aspect_ratio"]["face_model"] == 38.0
    assert report["paper"] == PAPER_FIGURES
    text = format_quality_summary(report)
    assert "equiangle skewness" in text and "0.945" in text and "342" in text


def test_report_of_a_degenerate_mesh_is_json_ready():
    points, wedges = prism(height=0.0)
    mesh = VolumeMesh(points, wedges, np.zeros(1), np.zeros(1), np.zeros(1))
    report = quality_report(mesh)
    json.dumps(report, allow_nan=False)
    assert report["metrics"]["aspect_ratio"]["non_finite"] == 1
    assert report["metrics"]["aspect_ratio"]["max"] is None
    assert report["metrics"]["aspect_ratio"]["beyond_limit"] == 1


def test_histogram_png(tmp_path):
    mesh = wavy_column_mesh()
    target = tmp_path / "q.png"
    write_histogram_png(cell_quality(mesh), target)
    data = target.read_bytes()
    assert data.startswith(b"\x89PNG") and len(data) > 10_000
    assert list(tmp_path.iterdir()) == [target]  # no temporary left behind


# --------------------------------------------------------------------------- command line


@pytest.mark.parametrize("name, fmt", [("mesh.vtu", "vtu"), ("mesh.msh", "gmsh22")])
def test_quality_command(tmp_path, capsys, name, fmt):
    mesh = wavy_column_mesh()
    path = tmp_path / name
    write_mesh(mesh, path, fmt=fmt)
    status = main(["quality", str(path), "--json", str(tmp_path / "q.json"), "--png", str(tmp_path / "q.png")])
    out = capsys.readouterr().out
    assert status == 0
    assert "equiangle skewness" in out
    report = json.loads((tmp_path / "q.json").read_text())
    assert report["cells"] == mesh.n_cells and report["nonpositive_volume"] == 0
    expected = cell_quality(mesh)
    assert report["metrics"]["skewness"]["max"] == pytest.approx(expected.skewness.max(), rel=1e-9)
    png = (tmp_path / "q.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


def test_quality_command_missing_file(tmp_path, capsys):
    assert main(["quality", str(tmp_path / "nothing.vtu")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nothing.vtu" in err


def test_quality_command_mesh_without_wedges(tmp_path, capsys):
    path = tmp_path / "tets.vtu"
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    meshio.write(path, meshio.Mesh(points, [("tetra", np.array([[0, 1, 2, 3]]))]))
    assert main(["quality", str(path), "--json", str(tmp_path / "q.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "tets.vtu" in err
    assert not (tmp_path / "q.json").exists()
