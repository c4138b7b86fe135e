"""The one-stack core meshes today's cases as the code before it did (issue 13, item 1).

``tests/data/stack_regression.json`` holds the figures of the two-surface
pipeline, the CFD stack and the tissue layer as they were before the core was
shared (written by ``python tests/regression_cases.py`` on that code): node
and wedge counts, volume per zone, face-set sizes, left-out areas by reason,
the OpenFOAM maximum and a digest of the nodes, wedges and zones.
"""

from __future__ import annotations

import json

import pytest

from conftest import shared_data_path
from regression_cases import STORED, case_figures


@pytest.fixture(scope="module")
def figures():
    return case_figures(shared_data_path())


STORED_FIGURES = json.loads(STORED.read_text())


@pytest.mark.parametrize("case", sorted(STORED_FIGURES))
def test_case_is_meshed_as_before(figures, case):
    before, now = STORED_FIGURES[case], figures[case]
    assert now["nodes"] == before["nodes"] and now["wedges"] == before["wedges"]
    assert now["zone_names"] == before["zone_names"]
    assert now["face_sets"] == before["face_sets"]
    assert now["zone_volume_mm3"] == pytest.approx(before["zone_volume_mm3"], rel=1e-12)
    assert now["areas_mm2"] == pytest.approx(before["areas_mm2"], rel=1e-12, abs=1e-9)
    assert now["openfoam_max_skewness"] == pytest.approx(before["openfoam_max_skewness"], rel=1e-12)
    assert now["digest"] == before["digest"]
