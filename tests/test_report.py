"""One typed report for every problem (issue 13, item 4): MeshReport, its dict form, one printer, the GUI's lines."""

from __future__ import annotations

import dataclasses
import json

import pytest

from app.view.report import mesh_report_lines
from mesher.demo import demo_cup, demo_face
from mesher.pipeline import mesh_two_surfaces
from mesher.report import MeshReport, left_out, summary_lines
from mesher.settings import CfdSettings, MeshSettings
from mesher.stack import mesh_cfd
from mesher.surface_io import read_surface

#: The sections every report has, whatever the problem.
SHARED = {"problem", "inputs", "settings", "frame", "counts", "areas_mm2", "volume_mm3", "zone_volume_mm3",
          "layer_height_mm", "openfoam_checks", "fluent_checks", "smoothing", "seconds", "warnings",
          "pentamesh_version"}


@pytest.fixture(scope="module")
def reports(shared_data):
    head = read_surface(shared_data / "headforms" / "niosh_medium_20k.stl")
    mask = read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl")
    return {
        "two_surfaces": mesh_two_surfaces(demo_face(), demo_cup(), MeshSettings(grid_mm=3.0)).report,
        "cfd": mesh_cfd(head, mask, CfdSettings(grid_mm=16.0, refine_mm=8.0)).report,
    }


@pytest.mark.parametrize("problem", ["two_surfaces", "cfd"])
def test_every_problem_has_one_report_shape(reports, problem):
    report = reports[problem]
    assert isinstance(report, MeshReport) and report.problem == problem
    data = report.as_dict()
    assert SHARED <= set(data)
    json.dumps(data, allow_nan=False)
    assert report["counts"] == data["counts"] and dict(report) == data  # reads like its dict form
    assert sum(report.zone_volume_mm3.values()) == pytest.approx(report.volume_mm3, rel=1e-12)


def test_left_out_areas_by_reason_largest_first():
    areas = {"meshed": 100.0, "segment_k": 300.0, "columns_contact": 5.0, "columns_no_surface1": 90.0,
             "steep": 0.0, "rejected_by_checks": 12.0}
    assert list(left_out(areas).items()) == [("rejected_by_checks", 12.0), ("contact", 5.0)]


def test_one_printer_for_every_problem(reports):
    two = summary_lines(reports["two_surfaces"], "m.vtu", "vtu")
    assert "wedges" in two[0] and "-> m.vtu (vtu)" in two[0] and any(line.startswith("gap ") for line in two)
    cfd = summary_lines(reports["cfd"])
    assert any(line.startswith("zones: deadspace") for line in cfd)
    left = reports["cfd"].left_out_mm2()
    assert any(line.startswith("left out (mm^2): ") for line in cfd) == bool(left)


def test_the_gui_shows_areas_left_out_and_warnings(reports):
    report = dataclasses.replace(reports["cfd"], warnings=("x" * 100,))
    lines = mesh_report_lines(report, width=60)
    assert lines[-1].startswith("warning: x") and lines[-1].endswith("...") and len(lines[-1]) == 60
    if report.left_out_mm2():
        assert lines[0].startswith("left out (mm^2): ")


def test_details_may_not_hide_a_field(reports):
    with pytest.raises(ValueError, match="clash"):
        dataclasses.replace(reports["cfd"], details={"counts": {}}).as_dict()
