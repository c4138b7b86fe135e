"""3D Slicer and MeshLab landmark files as those programs write them (issue 12, items 9 and 10).

Slicer: point lists whose control points have no label (Slicer writes
``"label": ""``), legacy ``.fcsv`` files in LPS, RAS and with the numeric
coordinate system of older files, ``.mrk.json`` files holding only lines and
curves, ``coordinateUnits``, and the LPS/RAS mix-up named when landmarks are
off the surface. MeshLab: a ``.pp`` file whose DOCTYPE and root element share
one line. Files are written by hand after Slicer's markups schema
(``Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json``) and
its ``.fcsv`` storage node; the surface is the NIOSH medium face (mm, +z
anterior, x across and y up the face).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import shared_data_path
from mesher.cli import main
from mesher.depth_tables import load_table
from mesher.errors import InputFileError, SurfaceError
from mesher.landmark_io import read_landmark_records, read_landmarks, write_landmarks
from mesher.landmark_io.records import LandmarkFileWarning
from mesher.landmarks import LandmarkSet, landmark_on_surface
from mesher.surface_io import read_surface
from mesher.surface_points import drop_onto_surface, snap_to_surface
from mesher.tolerances import LANDMARK_SNAP_MM

FACE = "headforms/niosh_medium_20k_face.stl"

#: (x, y) in mm of a few De Greef sites on the NIOSH face (as in test_tissue.py).
SITES = {"Glabella": (0, 40), "Pronasale": (0, -52), "Beneath chin": (0, -110), "Orbit L": (35, 10),
         "Orbit R": (-35, 10), "Gonion L": (45, -75), "Gonion R": (-45, -75)}

FLIP = np.array([-1.0, -1.0, 1.0])


@pytest.fixture(scope="module")
def face():
    return read_surface(shared_data_path() / FACE)


@pytest.fixture(scope="module")
def marks(face):
    """The sites dropped onto the face, depth 5 mm each."""
    tri, bary, _ = drop_onto_surface(face, list(SITES.values()))
    return LandmarkSet(tuple(landmark_on_surface(face, name, t, b, 5.0) for name, t, b in zip(SITES, tri, bary)))


def midline_vertices(face, count=56):
    """``count`` face vertices near x = 0, from chin to forehead."""
    near = np.flatnonzero(np.abs(face.points[:, 0]) < 3.0)
    near = near[np.argsort(face.points[near, 1])]
    return face.points[near[np.linspace(0, len(near) - 1, count).astype(int)]]


def slicer_file(path, markups):
    path.write_text(json.dumps({
        "@schema": "https://raw.githubusercontent.com/Slicer/Slicer/main/Modules/Loadable/Markups/Resources/"
                   "Schema/markups-schema-v1.0.3.json#",
        "markups": markups}, indent=1))
    return path


def control_points(points, labels=None, description=""):
    """Control points as Slicer 5 writes them (empty strings where nothing was set)."""
    labels = labels or [""] * len(points)
    return [{"id": str(i + 1), "label": label, "description": description, "associatedNodeID": "",
             "position": [float(v) for v in p], "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
             "selected": True, "locked": False, "visibility": True, "positionStatus": "defined"}
            for i, (p, label) in enumerate(zip(points, labels))]


# ------------------------------------------------------------------ Slicer: unlabelled points

def test_unlabelled_slicer_list_is_named_after_the_list(tmp_path, face):
    points = midline_vertices(face)
    path = slicer_file(tmp_path / "scan.mrk.json", [{
        "type": "Fiducial", "coordinateSystem": "LPS", "coordinateUnits": "mm", "locked": False,
        "fixedNumberOfControlPoints": False, "labelFormat": "%N-%d", "lastUsedControlPointNumber": 56,
        "name": "midsag", "controlPoints": control_points(points, description="depth_mm=5")}])
    with pytest.warns(LandmarkFileWarning, match=r"scan\.mrk\.json: 56 control point\(s\) of point list 'midsag' "
                                                 r"have no label; named midsag-1, midsag-2, \.\.\., midsag-56"):
        ls = read_landmarks(path, face)
    assert ls.names == tuple(f"midsag-{i}" for i in range(1, 57))
    np.testing.assert_allclose(ls.positions, points, atol=1e-9)
    assert set(ls.depths) == {5.0}


def test_unlabelled_points_of_an_unnamed_list_take_the_file_name(tmp_path, face):
    points = midline_vertices(face, 3)
    cps = [{"label": label, "position": cp["position"]}  # the short form of Slicer's documentation
           for label, cp in zip(["", "Nasion", ""], control_points(points))]
    cps[1]["positionStatus"] = "undefined"  # skipped, but it keeps its place in the numbering
    path = slicer_file(tmp_path / "marks.mrk.json", [{"type": "Fiducial", "controlPoints": cps}])
    with pytest.warns(LandmarkFileWarning, match="point list 'marks' have no label; named marks-1, marks-3"):
        records = read_landmark_records(path)
    assert [r["name"] for r in records] == ["marks-1", "marks-3"]


# ------------------------------------------------------------------ Slicer: .fcsv

FCSV_ROWS = "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n" + "".join(
    f"{i + 1},{{{3 * i}!r}},{{{3 * i + 1}!r}},{{{3 * i + 2}!r}},0,0,0,1,1,1,0,{label},{desc},vtkMRMLModelNode4\n"
    for i, (label, desc) in enumerate([("Glabella", "depth_mm=6"), ("Pronasale", "depth_mm=4.5 sd_mm=1"),
                                       ('"Beneath chin, ""me"""', "depth_mm=6"), ("", "depth_mm=6")])
)


@pytest.mark.parametrize("system, flip", [("LPS", False), ("RAS", True), ("1", False), ("0", True)])
def test_fcsv_in_lps_ras_and_the_numeric_systems_of_older_files(tmp_path, face, marks, system, flip):
    points = marks.positions[:4] * (FLIP if flip else 1.0)
    path = tmp_path / "picked.fcsv"
    path.write_text(f"# Markups fiducial file version = 4.{'6' if system.isdigit() else '13'}\n"
                    f"# CoordinateSystem = {system}\n" + FCSV_ROWS.format(*points.ravel().tolist()))
    with pytest.warns(LandmarkFileWarning, match="picked.fcsv: 1 control point.*named picked-4"):
        ls = read_landmarks(path, face)
    assert ls.names == ("Glabella", "Pronasale", 'Beneath chin, "me"', "picked-4")
    np.testing.assert_allclose(ls.positions, marks.positions[:4], atol=1e-9)
    assert ls.by_name("Pronasale").depth_mm == 4.5 and ls.by_name("Pronasale").sd_mm == 1.0
    assert ls.by_name("Glabella").depth_mm == 6.0


def test_fcsv_of_slicer_3_in_cm(tmp_path, face, marks):
    """No version line: Slicer 3 columns label,x,y,z,sel,vis, RAS; the coordinates in the units given."""
    names = ["Glabella", "Beneath chin"]
    p = np.array([marks.by_name(n).position for n in names])
    path = tmp_path / "old.fcsv"
    path.write_text("# Fiducial List file old.fcsv\n# numPoints = 2\n# columns = label,x,y,z,sel,vis\n" + "".join(
        f"{n},{-x / 10!r},{-y / 10!r},{z / 10!r},1,1\n" for n, (x, y, z) in zip(names, p.tolist())))
    ls = read_landmarks(path, face, table=load_table("rhine1983"), units="cm")
    assert ls.names == tuple(names) and [item.code for item in ls] == ["g", "me"]
    np.testing.assert_allclose(ls.positions, p, atol=1e-9)


def test_bad_fcsv_files_say_what_they_expected(tmp_path):
    path = tmp_path / "bad.fcsv"
    path.write_text("# Markups fiducial file version = 4.11\n# CoordinateSystem = IJK\n1,0,0,0,0,0,0,1,1,1,0,a,,\n")
    with pytest.raises(InputFileError, match=r"bad\.fcsv: CoordinateSystem = 'IJK'; expected LPS, RAS, "
                                             r"0 \(RAS\) or 1 \(LPS\)"):
        read_landmark_records(path)
    path.write_text("# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n1,0,0\n")
    with pytest.raises(InputFileError, match=r"bad\.fcsv: line 3 has 3 field\(s\); expected id,x,y,z,"):
        read_landmark_records(path)
    path.write_text("# Markups fiducial file version = 4.11\n1,0,zero,0,0,0,0,1,1,1,0,a,,\n")
    with pytest.raises(InputFileError, match=r"bad\.fcsv: landmark a \(line 2\): coordinates .* are not numbers"):
        read_landmark_records(path)


# ------------------------------------------------------------------ Slicer: markups other than point lists

def test_lines_and_curves_only_say_what_the_file_holds(tmp_path):
    line = {"type": "Line", "coordinateSystem": "LPS", "controlPoints": control_points([[0, 0, 0], [1, 0, 0]])}
    curve = {"type": "Curve", "coordinateSystem": "LPS", "controlPoints": control_points([[0, 0, 0], [0, 1, 0]])}
    path = slicer_file(tmp_path / "lines.mrk.json", [line, curve, dict(line)])
    with pytest.raises(InputFileError, match=r"lines\.mrk\.json: holds markups of type Curve, Line; "
                                             r"only point lists \(Fiducial\) are read"):
        read_landmark_records(path)


def test_point_lists_beside_other_markups_are_read_with_a_warning(tmp_path, face, marks):
    plane = {"type": "Plane", "coordinateSystem": "LPS", "controlPoints": control_points([[0, 0, 0]])}
    points = {"type": "Fiducial", "coordinateSystem": "RAS", "name": "F",
              "controlPoints": control_points(marks.positions * FLIP, list(marks.names), "depth_mm=5")}
    path = slicer_file(tmp_path / "mixed.mrk.json", [plane, points])
    with pytest.warns(LandmarkFileWarning, match=r"skipped markups of type Plane; only point lists"):
        ls = read_landmarks(path, face)
    assert ls.names == marks.names
    np.testing.assert_allclose(ls.positions, marks.positions, atol=1e-9)


# ------------------------------------------------------------------ Slicer: units

def test_cm_export_is_written_in_mm_and_labelled_so(tmp_path, face, marks):
    path = tmp_path / "out.mrk.json"
    write_landmarks(marks, path, units="cm")
    markup, = json.loads(path.read_text())["markups"]
    assert markup["coordinateUnits"] == "mm" and markup["coordinateSystem"] == "LPS"
    np.testing.assert_array_equal([p["position"] for p in markup["controlPoints"]], marks.positions)
    for units in ("mm", "cm"):  # the file's own label decides, not the units of the surface
        np.testing.assert_allclose(read_landmarks(path, face, units=units).positions, marks.positions, atol=1e-9)


def test_um_coordinates_and_units_slicer_does_not_know(tmp_path, face, marks):
    markup = {"type": "Fiducial", "coordinateUnits": ["um", "UCUM", "micrometer"],
              "controlPoints": control_points(marks.positions * 1000.0, list(marks.names), "depth_mm=5")}
    path = slicer_file(tmp_path / "um.mrk.json", [markup])
    np.testing.assert_allclose(read_landmarks(path, face).positions, marks.positions, atol=1e-9)
    markup["coordinateUnits"] = "cm"
    slicer_file(path, [markup])
    with pytest.raises(InputFileError, match=r"um\.mrk\.json: coordinateUnits 'cm'; expected \"mm\" or \"um\""):
        read_landmark_records(path)


def test_mm_label_on_a_surface_given_in_cm_is_named(tmp_path, face, marks):
    """Slicer shows a surface file in cm as if it were mm and labels the points it gives mm."""
    path = slicer_file(tmp_path / "cm.mrk.json", [{
        "type": "Fiducial", "coordinateUnits": "mm",
        "controlPoints": control_points(marks.positions / 10.0, list(marks.names), "depth_mm=5")}])
    face_cm = read_surface(shared_data_path() / FACE, units="mm")  # the same numbers, said to be cm below
    with pytest.raises(SurfaceError, match=r"Read in cm \(the units given for the surface\) all 7 lie within 2 mm "
                                           r".*Slicer labels coordinates mm"):
        read_landmarks(path, face_cm, units="cm")


# ------------------------------------------------------------------ LPS/RAS mix-up

def test_off_surface_message_names_an_lps_ras_mix_up(tmp_path, face, marks):
    flipped = marks.positions * FLIP
    # The check in numbers: as given they are off the face, negated back they lie on it.
    assert snap_to_surface(face, flipped)[3].max() > LANDMARK_SNAP_MM
    assert snap_to_surface(face, flipped * FLIP)[3].max() <= LANDMARK_SNAP_MM
    csv_path = tmp_path / "ras.csv"
    csv_path.write_text("name,x,y,z,depth_mm\n" + "".join(
        f"{n},{x!r},{y!r},{z!r},5\n" for n, (x, y, z) in zip(marks.names, flipped.tolist())))
    # Slicer file said to be LPS although its points are RAS.
    json_path = slicer_file(tmp_path / "ras.mrk.json", [{"type": "Fiducial", "coordinateSystem": "LPS",
                                                         "controlPoints": control_points(flipped, list(marks.names),
                                                                                         "depth_mm=5")}])
    for path in (csv_path, json_path):
        with pytest.raises(SurfaceError) as info:
            read_landmarks(path, face)
        message = str(info.value)
        assert message.startswith(f"{path}: ") and "off the surface" in message
        assert "With x and y negated all 7 lie within 2 mm of the surface" in message and "LPS/RAS mix-up" in message


def test_no_lps_ras_hint_when_negating_does_not_help(tmp_path, face, marks):
    path = tmp_path / "far.csv"
    path.write_text("name,x,y,z,depth_mm\n" + "".join(
        f"{n},{x!r},{y!r},{z + 30!r},5\n" for n, (x, y, z) in zip(marks.names, marks.positions.tolist())))
    with pytest.raises(SurfaceError, match="off the surface") as info:
        read_landmarks(path, face)
    assert "negated" not in str(info.value)


# ------------------------------------------------------------------ MeshLab

def test_pp_with_doctype_and_root_on_one_line(tmp_path, face, marks):
    p = marks.positions
    path = tmp_path / "one_line.pp"
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<!DOCTYPE PickedPoints><PickedPoints><DocumentData>'
                    '<DataFileName name="face.stl"/><templateName name=""/></DocumentData>'
                    + "".join(f'<point x="{x!r}" y="{y!r}" z="{z!r}" name="{n}" active="1"/>'
                              for n, (x, y, z) in zip(marks.names, p.tolist()))
                    + "</PickedPoints>\n")
    records = read_landmark_records(path)
    assert [r["name"] for r in records] == list(marks.names)
    np.testing.assert_array_equal([r["point"] for r in records], p)


def test_pp_that_is_not_xml(tmp_path):
    path = tmp_path / "bad.pp"
    path.write_text("<!DOCTYPE PickedPoints>\n<PickedPoints><point x='1'></PickedPoints>\n")
    with pytest.raises(InputFileError, match=r"bad\.pp: not valid MeshLab picked points XML \(mismatched tag.*"
                                             r"expected <PickedPoints>"):
        read_landmark_records(path)


# ------------------------------------------------------------------ the command line

def test_cli_turns_a_bad_slicer_file_into_one_line(tmp_path, capsys):
    line = {"type": "Line", "controlPoints": control_points([[0, 0, 0], [1, 0, 0]])}
    bad = slicer_file(tmp_path / "line.mrk.json", [line])
    out = tmp_path / "tissue.msh"
    status = main(["tissue", str(shared_data_path() / FACE), str(bad), "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and not out.exists()
    assert err.count("\n") == 1
    assert err == (f"pentamesh: error: {bad}: holds markups of type Line; only point lists (Fiducial) are read\n")
