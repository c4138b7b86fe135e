"""Landmarks, snapping, templates, depth tables and landmark files (issue 4, items 1-3 and 8).

MediaPipe face landmarks are given by MediaPipe's own vertex numbering of
``faces/mediapipe_canonical_face.obj`` (0-based, as in the file): 4 pronasale
(nose tip), 168 nasion, 10 forehead (mid-supraglabella), 152 menton,
205/425 cheeks, 234/454 the sides of the face. ``read_surface`` reorders
vertices while welding, so tests take the raw OBJ positions of those indices
and snap them (they are vertices, so they snap at distance 0).
"""

from __future__ import annotations

import csv

import meshio
import numpy as np
import pytest

from conftest import shared_data_path
from mesher.depth_tables import MissingDepthWarning, apply_table, load_table, load_template
from mesher.errors import InputFileError, ParameterError, SurfaceError
from mesher.landmark_io import read_landmark_records, read_landmarks, write_landmarks
from mesher.landmarks import LandmarkSet, landmark_on_surface, snap_landmarks
from mesher.surface import surface_from_arrays
from mesher.surface_io import read_surface
from mesher.surface_points import _closest_on_triangles, snap_to_surface

MEDIAPIPE = {"pronasale": 4, "nasion": 168, "forehead": 10, "menton": 152,
             "cheek R": 205, "cheek L": 425, "side R": 234, "side L": 454}


def mediapipe_face():
    return read_surface(shared_data_path() / "faces" / "mediapipe_canonical_face.obj", units="cm")


def mediapipe_points_mm(indices):
    raw = meshio.read(shared_data_path() / "faces" / "mediapipe_canonical_face.obj")
    return np.asarray(raw.points, dtype=np.float64)[list(indices)] * 10.0


def mediapipe_landmarks(face, depth=5.0):
    names = list(MEDIAPIPE)
    return snap_landmarks(face, names, mediapipe_points_mm(MEDIAPIPE.values()), [depth] * len(names),
                          max_distance_mm=1e-9)


def grid_surface(n=6, size=10.0):
    """A bumpy open grid surface, (n+1)^2 vertices."""
    x, y = np.meshgrid(np.linspace(0, size, n + 1), np.linspace(0, size, n + 1))
    z = np.sin(x / 3.0) * np.cos(y / 4.0)
    points = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    tris = np.vstack([np.column_stack([a, a + 1, a + n + 2]), np.column_stack([a, a + n + 2, a + n + 1])])
    return surface_from_arrays(points, tris, name="grid")


# ------------------------------------------------------------------ snapping

def test_snap_matches_brute_force():
    surface = grid_surface()
    rng = np.random.default_rng(1)
    points = rng.uniform([-3, -3, -3], [13, 13, 3], size=(200, 3))
    tri, bary, position, distance = snap_to_surface(surface, points)
    corners = surface.points[surface.triangles]
    m = len(corners)
    _, d2 = _closest_on_triangles(np.repeat(points, m, axis=0), np.tile(corners, (len(points), 1, 1)))
    brute = np.sqrt(d2.reshape(len(points), m).min(axis=1))
    np.testing.assert_allclose(distance, brute, atol=1e-12)
    np.testing.assert_allclose(bary.sum(axis=1), 1.0)
    assert (bary >= 0).all()
    np.testing.assert_allclose(np.einsum("pk,pkj->pj", bary, corners[tri]), position, atol=1e-12)


def test_snap_onto_plane_is_the_foot_of_the_perpendicular():
    plane = surface_from_arrays([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], [[0, 1, 2], [0, 2, 3]])
    _, _, position, distance = snap_to_surface(plane, [[2.0, 3.0, 4.0], [12.0, 5.0, 0.0]])
    np.testing.assert_allclose(position, [[2, 3, 0], [10, 5, 0]], atol=1e-12)
    np.testing.assert_allclose(distance, [4, 2], atol=1e-12)


def test_vertices_snap_to_themselves_on_mediapipe():
    face = mediapipe_face()
    points = mediapipe_points_mm(MEDIAPIPE.values())
    _, _, position, distance = snap_to_surface(face, points)
    assert distance.max() < 1e-9
    np.testing.assert_allclose(position[0], [0.0, -4.6, 75.9], atol=0.06)  # pronasale, README


# ------------------------------------------------------------------ data model

def test_landmark_set_edits_return_new_sets():
    face = mediapipe_face()
    ls = mediapipe_landmarks(face)
    assert ls.names[0] == "pronasale" and len(ls) == 8
    deeper = ls.with_depth("menton", 7.5)
    assert ls.by_name("menton").depth_mm == 5.0 and deeper.by_name("menton").depth_mm == 7.5
    assert deeper.by_name("menton").source == "user"
    fewer = deeper.removed("cheek R")
    assert "cheek R" not in fewer and "cheek R" in deeper and len(fewer) == 7
    moved = ls.moved("pronasale", face, 0, [1, 0, 0])
    np.testing.assert_array_equal(moved.by_name("pronasale").position, face.points[face.triangles[0, 0]])
    assert moved.by_name("pronasale").depth_mm == 5.0
    placed = ls.placed("extra", face, 3, [0.2, 0.3, 0.5], depth_mm=2.0, code="x")
    assert placed.names[-1] == "extra" and placed.by_name("extra").code == "x"
    replaced = placed.placed("extra", face, 4, [1, 0, 0])
    assert replaced.by_name("extra").triangle == 4 and replaced.by_name("extra").depth_mm == 2.0
    assert ls == mediapipe_landmarks(face) and ls != deeper


def test_bad_landmarks_are_refused():
    face = mediapipe_face()
    ls = mediapipe_landmarks(face)
    with pytest.raises(ParameterError, match="duplicate landmark names: pronasale"):
        LandmarkSet(ls.landmarks + (ls.landmarks[0],))
    with pytest.raises(ParameterError, match="NaN|nan"):
        ls.with_depth("menton", float("nan"))
    with pytest.raises(ParameterError, match="-1 mm; expected 0 mm or more"):
        ls.with_depth("menton", -1.0)
    with pytest.raises(ParameterError, match="triangle 99999"):
        landmark_on_surface(face, "x", 99999, [1, 0, 0], 1.0)
    with pytest.raises(SurfaceError, match=r"off the surface .*far \(\d"):
        snap_landmarks(face, ["far"], [[0, 0, 500.0]], [3.0])
    with pytest.raises(ParameterError, match="no landmark named"):
        ls.by_name("nope")


# ------------------------------------------------------------------ templates and tables

def _shared_rows(name):
    path = shared_data_path() / "soft_tissue" / name
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return list(csv.DictReader(lines))


def test_template_is_de_greefs_21_types():
    template = load_template("degreef2006")
    assert len(template.landmarks) == 21
    assert sum(item.bilateral for item in template.landmarks) == 11
    assert len(template.placements()) == 32
    assert "De Greef" in template.citation
    shared = _shared_rows("rhine1983_sw_native_american_female_via_rangel_de_lazaro.csv")
    assert [item.name for item in template.landmarks] == [row["de_greef_name"] for row in shared]
    assert template.lookup("Gonion L") == ("go", "L")


def test_typed_tables_agree_with_the_shared_transcriptions():
    rhine = load_table("rhine1983")
    for row in _shared_rows("rhine1983_sw_native_american_female_via_rangel_de_lazaro.csv"):
        assert rhine.depth(row["code"]) == (float(row["depth_mm"]), None)
    ttable = load_table("ttable2023")
    assert "Hona" in ttable.citation
    pair_to_code = {"n-se'": "n", "pr-ls'": "pr", "id-li'": "id", "mio-mio'": "or",
                    "ecm2-sM2'": "ecm2_sup", "ecm2-iM2'": "ecm2_inf"}
    shared = _shared_rows("hona_stephan_2024_ttable2023_adult_pooled.csv")
    assert len(ttable.depths) == len(shared) == 25
    for row in shared:
        code = pair_to_code.get(row["pair"], row["hard_tissue"])
        assert ttable.depth(code) == (float(row["mean_mm"]), float(row["sd_mm"]))


def test_table_missing_codes_error_or_warn():
    face = mediapipe_face()
    ls = mediapipe_landmarks(face)
    codes = ["pr", "n", "sg", "me", "zy", "zy", "go", "go"]
    ls = LandmarkSet(tuple(item.replace(code=c) for item, c in zip(ls, codes)))
    ttable = load_table("ttable2023")
    with pytest.raises(ParameterError, match="no depth for code\\(s\\) sg"):
        apply_table(ls, ttable)
    with pytest.warns(MissingDepthWarning, match="sg"):
        filled = apply_table(ls, ttable, missing="warn")
    assert filled.by_name("pronasale").depth_mm == 12.0 and filled.by_name("pronasale").sd_mm == 3.0
    assert filled.by_name("forehead").depth_mm == 5.0 and filled.by_name("forehead").source == "user"
    assert filled.by_name("side L").source == "ttable2023"


def test_user_table_csv(tmp_path):
    good = tmp_path / "mine.csv"
    good.write_text("# citation: my lab 2025\ncode,depth_mm,sd_mm\ng,4.0,0.5\nn,6.5,\n")
    table = load_table(good)
    assert table.citation == "my lab 2025" and table.depths == {"g": (4.0, 0.5), "n": (6.5, None)}
    bad = tmp_path / "bad.csv"
    bad.write_text("code,mean_mm\ng,-2\n")
    with pytest.raises(InputFileError, match="expected a finite depth >= 0"):
        load_table(bad)
    bad.write_text("landmark,value\ng,2\n")
    with pytest.raises(InputFileError, match="expected code and mean_mm"):
        load_table(bad)
    with pytest.raises(InputFileError, match="built-in tables: ttable2023, rhine1983"):
        load_table("nonexistent_table")


# ------------------------------------------------------------------ files

@pytest.mark.parametrize("ending", [".csv", ".json", ".mrk.json", ".fcsv", ".pp"])
@pytest.mark.parametrize("units", ["mm", "cm"])
def test_round_trip_every_format(tmp_path, ending, units):
    face = mediapipe_face()
    ls = mediapipe_landmarks(face)
    ls = ls.with_depth("menton", 7.25, sd_mm=1.5).updated(ls.by_name("side L").replace(side="L", code="zy"))
    path = tmp_path / f"marks{ending}"
    write_landmarks(ls, path, units=units)
    back = read_landmarks(path, face, units=units)
    assert back.names == ls.names
    np.testing.assert_allclose(back.positions, ls.positions, atol=1e-9)
    for a, b in zip(ls, back):
        assert (a.depth_mm, a.sd_mm, a.code, a.side, a.source) == (b.depth_mm, b.sd_mm, b.code, b.side, b.source)
    if ending == ".json":
        assert back == ls  # triangle and barycentric coordinates kept bit for bit


SLICER_DOC_EXAMPLE = """{"@schema": "https://raw.githubusercontent.com/Slicer/Slicer/main/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.0.json#",
"markups": [{"type": "Fiducial", "coordinateSystem": "%s", "controlPoints": [
    { "label": "Pronasale", "position": [%r, %r, %r] },
    { "label": "Menton", "position": [%r, %r, %r], "positionStatus": "defined" },
    { "label": "Nasion", "position": [%r, %r, %r] },
    { "label": "not placed", "position": [0, 0, 0], "positionStatus": "undefined" }
]}]}
"""


@pytest.mark.parametrize("system", ["LPS", "RAS"])
def test_hand_written_slicer_file_imports(tmp_path, system):
    """Written by hand after the example in Slicer's documentation
    (slicer.readthedocs.io, developer guide, Markups json file format)."""
    face = mediapipe_face()
    points = mediapipe_points_mm([4, 152, 168])
    flip = np.array([-1.0, -1.0, 1.0]) if system == "RAS" else np.ones(3)
    path = tmp_path / "hand.mrk.json"
    text = SLICER_DOC_EXAMPLE % ((system,) + tuple(float(v) for v in (points * flip).ravel()))
    path.write_text(text.replace('"label": "Pronasale",', '"label": "Pronasale", "description": "depth_mm=4.5",'))
    table = load_table("ttable2023")
    template = load_template("degreef2006")
    ls = read_landmarks(path, face, table=table, template=template)
    assert ls.names == ("Pronasale", "Menton", "Nasion")
    np.testing.assert_allclose(ls.positions, points, atol=1e-9)
    # Menton (an alias of "Beneath chin") and Nasion take T-Table depths; the pronasale's
    # depth comes from its description.
    assert ls.by_name("Menton").depth_mm == 7.0 and ls.by_name("Nasion").depth_mm == 6.0
    assert ls.by_name("Menton").code == "me" and ls.by_name("Menton").source == "ttable2023"
    assert ls.by_name("Pronasale").depth_mm == 4.5 and ls.by_name("Pronasale").source == "user"


def test_slicer_file_without_depths_and_no_table_value_is_refused(tmp_path):
    face = mediapipe_face()
    points = mediapipe_points_mm([4, 152, 168])
    path = tmp_path / "hand.mrk.json"
    path.write_text(SLICER_DOC_EXAMPLE % (("LPS",) + tuple(float(v) for v in points.ravel())))
    with pytest.raises(ParameterError, match="no depth for 1 landmark\\(s\\): Pronasale"):
        read_landmarks(path, face, table=load_table("ttable2023"))


def test_hand_written_meshlab_file_imports(tmp_path):
    face = mediapipe_face()
    p = mediapipe_points_mm([10, 152, 454])
    path = tmp_path / "picked.pp"
    path.write_text(
        "<!DOCTYPE PickedPoints>\n<PickedPoints>\n <DocumentData>\n  <DataFileName name=\"face.obj\"/>\n"
        "  <templateName name=\"\"/>\n </DocumentData>\n"
        f" <point x=\"{p[0,0]/10}\" y=\"{p[0,1]/10}\" z=\"{p[0,2]/10}\" name=\"Glabella\" active=\"1\"/>\n"
        f" <point x=\"{p[1,0]/10}\" y=\"{p[1,1]/10}\" z=\"{p[1,2]/10}\" name=\"Beneath chin\" active=\"1\"/>\n"
        f" <point x=\"{p[2,0]/10}\" y=\"{p[2,1]/10}\" z=\"{p[2,2]/10}\" name=\"Gonion L\" active=\"1\"/>\n"
        " <point x=\"0\" y=\"0\" z=\"0\" name=\"unused\" active=\"0\"/>\n</PickedPoints>\n"
    )
    ls = read_landmarks(path, face, table=load_table("rhine1983"), units="cm")
    assert ls.names == ("Glabella", "Beneath chin", "Gonion L")
    assert [item.code for item in ls] == ["g", "me", "go"]
    assert ls.by_name("Gonion L").side == "L" and ls.by_name("Gonion L").depth_mm == 10.5
    np.testing.assert_allclose(ls.positions, p, atol=1e-6)


def test_bad_landmark_files(tmp_path):
    face = mediapipe_face()
    p = mediapipe_points_mm([4, 152, 168])
    f = tmp_path / "m.csv"
    f.write_text("label,x,y\n")
    with pytest.raises(InputFileError, match="expected name,x,y,z,depth_mm"):
        read_landmarks(f, face)
    f.write_text(f"name,x,y,z,depth_mm\na,{p[0,0]},{p[0,1]},{p[0,2]},3\na,{p[1,0]},{p[1,1]},{p[1,2]},4\n")
    with pytest.raises(ParameterError, match="duplicate landmark names: a"):
        read_landmarks(f, face)
    f.write_text(f"name,x,y,z,depth_mm\na,{p[0,0]},{p[0,1]},{p[0,2]},nan\n")
    with pytest.raises(InputFileError, match="NaN"):
        read_landmarks(f, face)
    f.write_text(f"name,x,y,z,depth_mm\na,{p[0,0]},{p[0,1]},{p[0,2]},-3\n")
    with pytest.raises(ParameterError, match="expected 0 mm or more"):
        read_landmarks(f, face)
    f.write_text(f"name,x,y,z,depth_mm\na,{p[0,0]},{p[0,1]},{p[0,2] + 30},3\n")
    with pytest.raises(SurfaceError, match="off the surface"):
        read_landmarks(f, face)
    f.write_text(f"name,x,y,z,depth_mm\na,{p[0,0]/10},{p[0,1]/10},{p[0,2]/10},3\n")
    with pytest.raises(SurfaceError, match="other units"):
        read_landmarks(f, face)  # cm coordinates read as mm
    bad = tmp_path / "m.mrk.json"
    bad.write_text("{not json")
    with pytest.raises(InputFileError, match="not valid JSON"):
        read_landmark_records(bad)
    with pytest.raises(InputFileError, match="unknown landmark file ending"):
        read_landmark_records(tmp_path / "m.txt")


def test_failed_write_leaves_nothing(tmp_path):
    with pytest.raises(Exception, match="no landmarks to write"):
        write_landmarks(LandmarkSet(()), tmp_path / "x.csv")
    assert list(tmp_path.iterdir()) == []
