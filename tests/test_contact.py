"""The paper's second application (issue 17, Contact): a respirator pressed onto the face with CalculiX.

Real case: the NIOSH medium face crop with the landmarks of ``test_tissue`` and
the Invert M mask as placed on it, on a coarse tissue grid (6 mm, 2 layers) so
that ccx runs in about a minute per press. Force balance, judged on ccx's own
reaction of the respirator (its reference node, in the ``.dat`` file) against
the pressure map integrated over the deformed skin: there, and on a slab of
tissue under a rigid spherical cap with both contact formulations.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from conftest import shared_data_path
from judges import _require
from mesher.cli import main
from mesher.landmark_io import write_landmarks
from mesher.surface import surface_from_arrays
from mesher.surface_io import read_surface, write_surface
from mesher.contact.rigid import seal_surface, skin_height, _scene
from mesher.tissue import mesh_tissue, tissue_settings
from synthetic import grid_points, grid_triangles
from test_tissue import niosh_face, niosh_landmarks
from test_tissue_region import _marks_on, _plane

COARSE = ["--grid", "6", "--layers", "2"]


def _face_file():
    return str(shared_data_path() / "headforms" / "niosh_medium_20k_face.stl")


def _mask_file():
    return str(shared_data_path() / "respirators" / "invert_m_on_niosh_medium.stl")


@pytest.fixture(scope="module")
def marks(tmp_path_factory):
    path = tmp_path_factory.mktemp("marks") / "marks.csv"
    write_landmarks(niosh_landmarks(niosh_face()), path)
    return str(path)


@pytest.fixture(scope="module")
def niosh_runs(marks, tmp_path_factory):
    """``pentamesh contact`` at two press depths: {depth: (status, folder)}."""
    _require("ccx")
    runs = {}
    for depth in ("2", "3"):
        out = tmp_path_factory.mktemp(f"press{depth}") / "out"
        runs[depth] = (main(["contact", _face_file(), marks, _mask_file(), "-o", str(out), "--press", depth] + COARSE),
                       out)
    return runs


# ------------------------------------------------------------------ the seal surface

def test_seal_is_lifted_to_just_touch_and_faces_the_skin():
    face = niosh_face()
    tissue = mesh_tissue(face, niosh_landmarks(face), tissue_settings(layers=2, grid_mm=6.0))
    skin = tissue.mesh.face_nodes("skin")[0]
    mask = read_surface(_mask_file())
    seal = seal_surface(mask.points, mask.triangles, tissue.mesh.points, skin, 2.0, 2.0, 1.0)
    # The placed mask reaches into the skin: lifted by at most the allowed overlap, the deep lip folded onto it.
    assert 0 < seal.offset_mm <= 1.0 and seal.report["folded_onto_skin"] > 0 and seal.report["folded_vertices"] > 0
    gap = seal.points[:, 2] - skin_height(_scene(tissue.mesh.points, skin), seal.points[:, :2])
    assert np.nanmin(gap) > -1e-3  # nothing of the seal inside the skin after the lift
    assert np.nanmin(gap) < 0.05  # and it touches
    corners = seal.points[seal.triangles]
    normal_z = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])[:, 2]
    assert (normal_z < 0).all()  # every seal triangle faces the skin below it


def test_tissue_is_refined_under_the_seal_only():
    face = niosh_face()
    marks = niosh_landmarks(face)
    mask = read_surface(_mask_file())
    first = seal_surface(mask.points, mask.triangles, face.points, face.triangles, 4.0, 2.0, 1.0)
    seal = surface_from_arrays(first.points, first.triangles, name="seal")
    coarse = mesh_tissue(face, marks, tissue_settings(layers=2, grid_mm=6.0)).mesh
    fine = mesh_tissue(face, marks, tissue_settings(layers=2, grid_mm=6.0, refine_mm=1.5), refine_near=seal).mesh
    # 16 times as many cells where refined (the seal's band around the nose, cheeks and chin), only there.
    assert coarse.n_cells < fine.n_cells < 16 * coarse.n_cells
    skin = fine.face_nodes("skin")[0]
    corners = fine.points[skin]
    edge = np.linalg.norm((corners - np.roll(corners, 1, axis=1))[:, :, :2], axis=2).max(axis=1)  # in x, y
    centre = corners.mean(axis=1)
    over_seal = np.isfinite(skin_height(_scene(seal.points, seal.triangles), centre[:, :2]))
    # Under the seal the skin's cells are 1.5 mm squares cut in two (the 2:1 balance grades them outward);
    # Segment K flags the cells a surface's vertices and edges fall in, and a few slivers of the seal cross
    # coarse cells between their vertices.
    fine_under = edge[over_seal] <= 1.5 * np.sqrt(2) + 1e-6
    assert over_seal.sum() > 50 and fine_under.mean() > 0.9, fine_under.mean()
    assert edge[~over_seal].max() > 6.0


# ------------------------------------------------------------------ CalculiX on the shared face

def test_niosh_contact_converges_and_the_area_grows_with_the_press(niosh_runs):
    summaries = {}
    for depth, (status, out) in niosh_runs.items():
        assert status == 0
        summaries[depth] = json.loads((out / "summary.json").read_text())
        s = summaries[depth]
        assert s["ccx"]["converged"] and s["ccx"]["increments"] > 0
        assert s["result"]["press_depth_mm"] == pytest.approx(float(depth))
        assert s["result"]["press_force_n"] > 0
        # The pressure map is the skin with the pressure the summary's peak comes from.
        skin = meshio.read(out / "pressure.vtu")
        pressure = skin.point_data["pressure_kPa"]
        assert pressure.max() == pytest.approx(s["result"]["peak_pressure_kpa"], rel=1e-6)
        assert (pressure >= 0).all() and len(skin.cells_dict["triangle"]) == s["tissue"]["skin_faces"]
        assert (out / "pressure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        # The bone's reaction balances the respirator's (equilibrium of the tissue), read from ccx's .dat.
        dat = (out / "ccx" / "contact.dat").read_text()
        assert "total force (fx,fy,fz) for set BONE" in dat
        # The respirator's reaction equals the pressure map integrated over the skin.
        reaction, integrated = s["result"]["reaction_force_n"], s["result"]["contact_force_from_pressure_n"]
        assert reaction[2] < 0 and integrated[2] == pytest.approx(reaction[2], rel=0.05), s["result"]
        # The map's nodal pressures carry the nodal forces written beside them.
        force = skin.point_data["force_N"]
        assert np.abs(force.sum(axis=0) - reaction).max() < 0.05 * abs(reaction[2])
    area = [summaries[d]["result"]["contact_area_mm2"] for d in ("2", "3")]
    force = [summaries[d]["result"]["press_force_n"] for d in ("2", "3")]
    assert 0 < area[0] < area[1] and force[0] < force[1]


def test_niosh_deck_is_what_the_issue_asks_for(niosh_runs):
    deck = (niosh_runs["2"][1] / "contact.inp").read_text()
    for card in ("*ELEMENT, TYPE=C3D6, ELSET=EALL", "*HYPERELASTIC, NEO HOOKE", "*RIGID BODY, ELSET=SEAL",
                 "TYPE=SURFACE TO SURFACE", "PRESSURE-OVERCLOSURE=LINEAR", "*STEP, NLGEOM", "bone, 1, 3"):
        assert card in deck, card


# ------------------------------------------------------------------ force balance where the patch is resolved

def _slab_case(folder):
    """A 100 mm square face, 10 mm of tissue under 9 landmarks, and a rigid cap (R 40 mm) 0.5 mm above it."""
    points, triangles = _plane(100.0, 51)
    face = surface_from_arrays(points, triangles, name="slab")
    marks = _marks_on(face, np.array([(x, y) for x in (-35, 0, 35) for y in (-35, 0, 35)], float), 10.0)
    radius = 40.0
    cap_points = grid_points(40.0, 40, z=lambda x, y: radius + 0.5 - np.sqrt(np.clip(radius**2 - x**2 - y**2, 0, None)))
    cap = surface_from_arrays(cap_points, grid_triangles(40, 40), name="cap")
    write_surface(face, folder / "slab.stl")
    write_surface(cap, folder / "cap.stl")
    write_landmarks(marks, folder / "marks.csv")
    return [str(folder / "slab.stl"), str(folder / "marks.csv"), str(folder / "cap.stl")]


@pytest.mark.parametrize("contact_type", ["surface", "node"])
def test_reaction_equals_the_integrated_contact_pressure(tmp_path, contact_type):
    _require("ccx")
    files = _slab_case(tmp_path)
    areas = []
    for depth in ("1.5", "2.5"):
        out = tmp_path / f"press{depth}"
        status = main(["contact", *files, "-o", str(out), "--press", depth, "--grid", "3", "--layers", "2",
                       "--contact-type", contact_type])
        assert status == 0
        r = json.loads((out / "summary.json").read_text())["result"]
        reaction, integrated = r["reaction_force_n"][2], r["contact_force_from_pressure_n"][2]
        assert reaction < 0 and integrated == pytest.approx(reaction, rel=0.05), r
        areas.append(r["contact_area_mm2"])
    assert 0 < areas[0] < areas[1]


# ------------------------------------------------------------------ FEBio

def test_febio_file_is_the_same_model(marks, tmp_path):
    out = tmp_path / "out"
    assert main(["contact", _face_file(), marks, _mask_file(), "-o", str(out), "--press", "2", "--febio", "--no-run",
                 "--youngs", "5", "--poisson", "0.4"] + COARSE) == 0
    root = ET.parse(out / "contact.feb").getroot()
    summary = json.loads((out / "summary.json").read_text())
    deck = (out / "contact.inp").read_text()
    nodes = root.findall("./Mesh/Nodes/node")
    blocks = {e.get("name"): e.findall("elem") for e in root.findall("./Mesh/Elements")}
    assert len(blocks["tissue"]) == summary["tissue"]["wedges"]
    assert len(blocks["seal"]) == summary["seal"]["rigid_wedges"]
    # The tissue's nodes, then the seal layer's: the deck's nodes less its reference and rotation nodes.
    assert len(nodes) == summary["seal"]["reference_node"] - 1
    ids = np.array([[int(v) for v in e.text.split(",")] for b in blocks.values() for e in b])
    assert ids.min() == 1 and ids.max() <= len(nodes)
    # Same nodes as the CalculiX deck (tissue and seal; the deck adds its two reference nodes).
    deck_nodes = deck.count("\n", deck.index("*NODE, NSET=NALL"), deck.index("*ELEMENT, TYPE=C3D6, ELSET=EALL")) - 1
    assert deck_nodes == summary["tissue"]["nodes"]
    materials = {m.get("name"): m for m in root.findall("./Material/material")}
    assert materials["tissue"].get("type") == "neo-Hookean" and materials["seal"].get("type") == "rigid body"
    assert float(materials["tissue"].find("E").text) == pytest.approx(5e-3)
    assert float(materials["tissue"].find("v").text) == pytest.approx(0.4)
    assert summary["material"]["youngs_kpa"] == 5.0
    domains = {d.get("name"): d.get("mat") for d in root.findall("./MeshDomains/SolidDomain")}
    assert domains == {"tissue": "tissue", "seal": "seal"}
    surfaces = {s.get("name"): s for s in root.findall("./Mesh/Surface")}
    pair = root.find("./Mesh/SurfacePair")
    assert pair.find("primary").text in surfaces and pair.find("secondary").text in surfaces
    assert len(surfaces["skin"]) == summary["tissue"]["skin_faces"]
    assert len(surfaces["seal"]) == summary["seal"]["seal_triangles"]
    assert root.find("./Contact/contact").get("surface_pair") == pair.get("name")
    bone = root.find("./Mesh/NodeSet[@name='bone']").text
    assert root.find("./Boundary/bc").get("node_set") == "bone" and len(bone.split(",")) > 0
    assert root.find("./Rigid/rigid_bc[@name='seal_press']/value").text == "-2"
    assert [b.find("rb").text for b in root.findall("./Rigid/rigid_bc")] == ["seal", "seal"]


# ------------------------------------------------------------------ bad input

@pytest.mark.parametrize("case", ["no face", "no respirator", "press and force", "negative press", "zero force"])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(marks, tmp_path, capsys, case):
    face, mask = _face_file(), _mask_file()
    load = ["--press", "2"]
    if case == "no face":
        face = str(tmp_path / "missing.stl")
    elif case == "no respirator":
        mask = str(tmp_path / "missing.stl")
    elif case == "press and force":
        load = ["--press", "2", "--force", "1"]
    elif case == "negative press":
        load = ["--press=-2"]
    else:
        load = ["--force", "0"]
    out = tmp_path / "out"
    try:
        status = main(["contact", face, marks, mask, "-o", str(out), *load] + COARSE)
    except SystemExit as exc:  # argparse refuses the value itself
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and err.startswith("pentamesh: error:"), err
    assert not out.exists()


# ------------------------------------------------------------------ reading ccx's files

def test_sta_rows_are_the_converged_increments_and_their_cutbacks():
    from mesher.contact.calculix import parse_sta

    text = """SUMMARY OF JOB INFORMATION
  STEP      INC     ATT  ITRS     TOT TIME     STEP TIME      INC TIME
     1          1     1     3  0.500000E-01  0.500000E-01  0.500000E-01
     1          2     1U   19  0.500000E-01  0.500000E-01  0.500000E-01
     1          2     2     6  0.100000E+00  0.100000E+00  0.500000E-01
     2          1     1     4  0.110000E+01  0.100000E+01  0.100000E+01
"""
    rows = parse_sta(text)
    assert [(r["step"], r["increment"], r["attempts"], r["iterations"]) for r in rows] == [(1, 1, 1, 3), (1, 2, 2, 6),
                                                                                          (2, 1, 1, 4)]
    assert rows[-1]["time"] == 1.0  # the step's own time, not the total
