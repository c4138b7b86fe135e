"""The repair loop: what it lets through is within its limits, judged from scratch."""

import numpy as np
import pytest

from mesher.demo import demo_cup, demo_face
from mesher.foam_checks import foam_summary
from mesher.pipeline import MeshSettings, mesh_two_surfaces
from mesher.quality import cell_quality
from mesher.column_checks import column_regular
from mesher.surface_io import read_surface
from mesher.tolerances import CFD_MAX_ASPECT_RATIO, CFD_MAX_SKEWNESS, CFD_MAX_SQUISH, REPAIR_MAX_FOAM_SKEWNESS

LIMITS = dict(max_cell_skewness=CFD_MAX_SKEWNESS, max_aspect_ratio=CFD_MAX_ASPECT_RATIO, max_squish=CFD_MAX_SQUISH)


@pytest.fixture(scope="module")
def niosh_pair(shared_data):
    return (read_surface(shared_data / "headforms" / "niosh_medium_20k.stl"),
            read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl"))


@pytest.mark.parametrize("grid_mm", [2.0, 1.0])
def test_cells_screened_as_regular_are_within_the_fluent_limits(niosh_pair, grid_mm):
    """column_regular skips the Fluent metrics; a full computation must agree."""
    result = mesh_two_surfaces(*niosh_pair, MeshSettings(grid_mm=grid_mm))
    mesh, n = result.mesh, result.report["counts"]["layers"]
    # The mesh's own columns: node column * (n + 1) + level, cell triangle * n + layer.
    regular = column_regular(mesh.points[::n + 1, :2], mesh.wedges[::n, :3] // (n + 1),
                             mesh.points[:, 2].reshape(-1, n + 1)).ravel()
    assert regular.mean() > 0.3  # the screen saves work at all
    quality = cell_quality(mesh.points, mesh.wedges[regular])
    assert quality.skewness.max() <= CFD_MAX_SKEWNESS
    assert quality.aspect_ratio.max() <= CFD_MAX_ASPECT_RATIO
    assert quality.squish.max() <= CFD_MAX_SQUISH


@pytest.mark.parametrize("surfaces", ["demo", "niosh"])
def test_repaired_mesh_meets_every_limit_from_scratch(niosh_pair, surfaces):
    s1, s2 = (demo_face(), demo_cup()) if surfaces == "demo" else niosh_pair
    result = mesh_two_surfaces(s1, s2, MeshSettings(grid_mm=2.0, **LIMITS))
    mesh = result.mesh
    quality = cell_quality(mesh.points, mesh.wedges)
    assert quality.skewness.max() <= CFD_MAX_SKEWNESS
    assert quality.aspect_ratio.max() <= CFD_MAX_ASPECT_RATIO
    assert quality.squish.max() <= CFD_MAX_SQUISH
    foam = foam_summary(mesh.points, mesh.wedges)
    assert foam["max_skewness"] <= REPAIR_MAX_FOAM_SKEWNESS
    # The report's maxima are the mesh's, not those of a subset.
    assert result.report["openfoam_checks"]["max_skewness"] == pytest.approx(foam["max_skewness"])
    fluent = result.report["fluent_checks"]
    assert fluent["max_skewness"] == pytest.approx(quality.skewness.max())


def test_without_limits_nothing_fluent_is_rejected_and_the_mesh_is_larger(niosh_pair):
    plain = mesh_two_surfaces(*niosh_pair, MeshSettings(grid_mm=2.0))
    strict = mesh_two_surfaces(*niosh_pair, MeshSettings(grid_mm=2.0, **LIMITS))
    assert strict.mesh.n_cells <= plain.mesh.n_cells
    assert np.isin(np.unique(strict.mesh.cell_column), np.unique(plain.mesh.cell_column)).all()
