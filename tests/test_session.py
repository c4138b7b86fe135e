"""Session files (issue 4, item 6): save, load, clear errors, bit-for-bit rebuild."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from conftest import shared_data_path
from mesher.cli import main
from mesher.errors import InputFileError
from mesher.landmarks import snap_landmarks
from mesher.levels import Graded
from mesher.session import load_session, run_session, save_session, tissue_session, two_surface_session
from mesher.settings import TissueSettings
from mesher.surface_io import read_surface
from mesher.tissue import mesh_tissue, tissue_settings
from test_landmarks import MEDIAPIPE, mediapipe_points_mm


@pytest.fixture
def case(tmp_path):
    """A copy of the MediaPipe face (cm) with landmarks of varied depths, and its session."""
    face_path = tmp_path / "face.obj"
    shutil.copy(shared_data_path() / "faces" / "mediapipe_canonical_face.obj", face_path)
    face = read_surface(face_path, units="cm")
    names = list(MEDIAPIPE)
    landmarks = snap_landmarks(face, names, mediapipe_points_mm(MEDIAPIPE.values()),
                               [7.0, 6.0, 4.5, 8.0, 11.0, 11.5, 9.0, 9.5], max_distance_mm=1e-9)
    settings = tissue_settings(grid_mm=4.0)
    session = tissue_session(face_path, landmarks, settings.replace(method="smooth", offset="normal"), units="cm",
                             table="ttable2023", output=tmp_path / "out.vtu")
    return face, landmarks, settings, session, tmp_path


def same_mesh(a, b):
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.wedges, b.wedges)
    assert a.face_sets.keys() == b.face_sets.keys()
    for name in a.face_sets:
        np.testing.assert_array_equal(a.face_sets[name], b.face_sets[name])


def test_save_load_run_is_bit_for_bit(case):
    face, landmarks, settings, session, folder = case
    direct = mesh_tissue(face, landmarks, settings, method="smooth", offset="normal")
    save_session(session, folder / "s.json")
    data = json.loads((folder / "s.json").read_text())
    assert data["inputs"][0]["path"] == "face.obj" and data["inputs"][0]["units"] == "cm"
    assert len(data["inputs"][0]["sha256"]) == 64 and data["version"] == 1
    loaded = load_session(folder / "s.json")
    assert loaded.landmarks == landmarks
    same_mesh(run_session(loaded).mesh, direct.mesh)


def test_session_folder_can_move_as_a_whole(case, tmp_path_factory):
    _, _, _, session, folder = case
    save_session(session, folder / "s.json")
    moved = tmp_path_factory.mktemp("moved") / "project"
    shutil.copytree(folder, moved)
    assert load_session(moved / "s.json").input("face")["path"] == str(moved / "face.obj")


def test_settings_round_trip_every_field():
    settings = tissue_settings(grid_mm=2.5, refine_mm=1.25, min_thickness_mm=0.3, keep_pieces="all")
    settings = settings.__class__(**{**settings.__dict__, "layers": Graded(0.2, 1.3, 6)})
    again = TissueSettings.from_dict(json.loads(json.dumps(settings.as_dict())))
    assert again == settings


def test_moved_changed_and_malformed_sessions(case):
    _, _, _, session, folder = case
    path = folder / "s.json"
    save_session(session, path)
    good = json.loads(path.read_text())

    def write(data):
        path.write_text(json.dumps(data))

    (folder / "face.obj").rename(folder / "elsewhere.obj")
    with pytest.raises(InputFileError, match="face .*face.obj is missing \\(moved or deleted\\?\\)"):
        load_session(path)
    (folder / "elsewhere.obj").rename(folder / "face.obj")
    with open(folder / "face.obj", "a") as handle:
        handle.write("# edited\n")
    with pytest.raises(InputFileError, match="has changed since the session was saved"):
        load_session(path)
    assert load_session(path, check_inputs=False).mode == "tissue"
    write({**good, "version": 99})
    with pytest.raises(InputFileError, match="session version 99; this pentamesh .* reads version 1"):
        load_session(path)
    write({k: v for k, v in good.items() if k != "settings"})
    with pytest.raises(InputFileError, match="missing key\\(s\\) settings"):
        load_session(path)
    write({**good, "inputs": "face.obj"})
    with pytest.raises(InputFileError, match="inputs is str; expected a list"):
        load_session(path)
    path.write_text("{")
    with pytest.raises(InputFileError, match="not valid JSON"):
        load_session(path)


def test_cli_run_rebuilds_the_same_file(case):
    _, _, _, session, folder = case
    save_session(session, folder / "s.json")
    assert main(["run", str(folder / "s.json")]) == 0
    first = (folder / "out.vtu").read_bytes()
    assert main(["run", str(folder / "s.json"), "-o", str(folder / "again.vtu")]) == 0
    assert (folder / "again.vtu").read_bytes() == first


def test_two_surface_session_round_trip(tmp_path):
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from mesher.levels import UniformCount

    face = shared_data_path() / "headforms" / "niosh_medium_20k_face.stl"
    mask = shared_data_path() / "respirators" / "invert_m_on_niosh_medium.stl"
    settings = MeshSettings(grid_mm=4.0, layers=UniformCount(3))
    session = two_surface_session(face, mask, settings)
    save_session(session, tmp_path / "s.json")
    rebuilt = run_session(load_session(tmp_path / "s.json"))
    same_mesh(rebuilt.mesh, mesh_two_surfaces(read_surface(face), read_surface(mask), settings).mesh)
