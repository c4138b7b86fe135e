"""State and controller without a window: every action, its undo and redo,
sessions, autosave and restore, the worker, export and errors (on the built-in demo)."""

import dataclasses
import json
import threading
from pathlib import Path

import numpy as np
import pytest

from mesher.errors import ParameterError
from mesher.levels import UniformCount, UniformSpacing
from mesher.session import load_session, run_session, session_settings
from mesher.settings import MeshSettings, TissueSettings

from app.backend import MesherBackend
from app.controller import Controller, NullView
from app.picking import SurfacePicker
from app.state import AppState
from app.view.report import mesh_report_lines, quality_table

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def ctl(tmp_path):
    state = AppState(autosave_path=tmp_path / "autosave.json")
    controller = Controller(state, MesherBackend(), NullView(), threaded=False)
    controller.open_demo()
    return controller


def hit_at(ctl, x, y):
    """The face point straight below (x, y), as a click would give it."""
    face = ctl.state.face_slot().surface
    return SurfacePicker(face.points, face.triangles).cast(np.array([[x, y, 500.0]]), np.array([[0, 0, -1.0]]))[0]


def place_three(ctl):
    for xy in [(0, 30), (-30, -10), (30, -40)]:
        ctl.place(hit_at(ctl, *xy))


def test_demo_opens_clean_with_the_template(ctl):
    s = ctl.state
    assert set(s.surfaces) == {"surface1", "surface2"}
    assert s.document.mode == "landmarks" and len(s.landmarks) >= 21
    assert not s.placed_landmarks() and not s.dirty and s.title() == "pentamesh"
    assert s.history_labels() == ["> open"]
    # Depths come from the table where it has the landmark's code.
    assert any(lm.source == "ttable2023" for lm in s.landmarks)


def test_place_selects_next_and_undo_redo_restores_each_step(ctl):
    s = ctl.state
    place_three(ctl)
    assert [lm.name for lm in s.placed_landmarks()] == [lm.name for lm in s.landmarks[:3]]
    assert s.selected == 3 and s.dirty and s.title() == "pentamesh *"
    first = s.landmarks[0]
    face = s.face_slot().surface
    corners = face.points[face.triangles[first.triangle]]
    np.testing.assert_allclose(np.asarray(first.barycentric) @ corners, first.point, atol=1e-9)
    # One thickness per vertex of the skin the bone is built on: the face with the landmarks as vertices.
    assert s.virtual is not None and len(s.virtual.thickness_mm) == s.virtual.skin.n_points
    np.testing.assert_array_equal(s.virtual.skin.points[: face.n_points], face.points)
    ctl.undo()
    assert len(s.placed_landmarks()) == 2 and s.virtual is None and s.can_redo()
    assert s.history_labels()[-2].startswith("> place")
    ctl.redo()
    assert len(s.placed_landmarks()) == 3 and s.virtual is not None
    ctl.undo(), ctl.undo(), ctl.undo()
    assert not s.placed_landmarks() and not s.dirty and not s.can_undo()


def test_move_delete_depth_and_their_undo(ctl):
    s = ctl.state
    place_three(ctl)
    ctl.select(0)
    before = s.landmarks[0]
    ctl.place(hit_at(ctl, 5, 35))
    assert s.history[-1][0].startswith("move") and s.landmarks[0].point != before.point
    ctl.undo()
    assert s.landmarks[0] == before
    ctl.select(1)
    ctl.set_depth(9.5)
    assert s.landmarks[1].depth_mm == 9.5 and s.landmarks[1].source == "user"
    thick = np.asarray(s.virtual.thickness_mm)
    assert thick.max() == pytest.approx(9.5, abs=1e-6)
    ctl.undo()
    assert s.landmarks[1].depth_mm != 9.5
    ctl.redo()
    assert s.landmarks[1].depth_mm == 9.5
    ctl.select(2)
    ctl.delete_selected()
    assert not s.landmarks[2].placed and s.virtual is None
    ctl.undo()
    assert s.landmarks[2].placed


def test_move_landmark_is_one_undo_step_and_keeps_the_selection(ctl):
    """The end of a drag: the landmark moves, snapped to the face, in one step."""
    s = ctl.state
    place_three(ctl)
    ctl.select(1)
    before = s.landmarks[1]
    steps = len(s.history)
    ctl.move_landmark(1, hit_at(ctl, -25, -5))
    moved = s.landmarks[1]
    assert len(s.history) == steps + 1 and s.history[-1][0] == f"move {before.name}"
    assert s.selected == 1 and moved.point != before.point and moved.depth_mm == before.depth_mm
    face = s.face_slot().surface
    assert min(moved.barycentric) >= 0 and sum(moved.barycentric) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(np.asarray(moved.barycentric) @ face.points[face.triangles[moved.triangle]],
                               moved.point, atol=1e-12)
    ctl.undo()
    assert s.landmarks[1] == before


def test_bad_depth_is_refused_and_work_kept(ctl):
    place_three(ctl)
    ctl.select(0)
    before = ctl.state.document
    for bad in (float("nan"), -1.0):
        ctl.set_depth(bad)
    assert ctl.state.document is before
    assert len(ctl.view.errors) == 2 and "depth" in ctl.view.errors[0][1]


def test_mode_settings_table_and_frame_undo(ctl):
    s = ctl.state
    ctl.set_mode("two_surfaces")
    ctl.set_setting("layers", UniformCount(7))
    ctl.set_table("rhine1983")
    assert s.document.settings.table == "rhine1983"
    assert any(lm.source == "rhine1983" for lm in s.landmarks)
    ctl.frame_by_pca()
    assert s.document.frame.how == "pca"
    rot = np.asarray(s.document.frame.rotation)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-9)
    ctl.frame_from_pick([0.0, 0.0, 10.0], [0.0, 0.0, -1.0])
    assert s.document.frame.how == "pick"
    np.testing.assert_allclose(s.document.frame.rotation[2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(s.document.frame.origin, [0, 0, 10])
    ctl.reset_frame()
    labels = [label for label, _ in s.history]
    assert labels == ["open", "mode: two_surfaces", "layers = layers 7", "table: rhine1983", "frame: PCA",
                      "frame: nose tip + view", "frame: identity"]
    for _ in range(6):
        ctl.undo()
    assert s.document == s.history[0][1] and s.document.mode == "landmarks"
    for _ in range(6):
        ctl.redo()
    assert s.document.frame.how == "identity" and s.document.settings.two_surfaces.layers == UniformCount(7)
    assert s.document.settings.tissue.layers == TissueSettings().layers  # the other mode's settings are its own


def new_controller(tmp_path, name="autosave.json"):
    return Controller(AppState(autosave_path=tmp_path / name), MesherBackend(), NullView(), threaded=False)


def test_autosave_is_a_session_written_on_edit_and_restored(ctl, tmp_path):
    place_three(ctl)
    ctl.select(1)
    ctl.set_depth(8.0)
    data = json.loads((tmp_path / "autosave.json").read_text())
    # The autosave is an ordinary session file: mesher reads it.
    assert data["format"] == "pentamesh-session" and data["mode"] == "tissue"
    session = load_session(tmp_path / "autosave.json")
    assert [lm.name for lm in session.landmarks] == [lm.name for lm in ctl.state.placed_landmarks()]
    # A new run (as after a crash) finds it and restores it, as unsaved work.
    ctl2 = new_controller(tmp_path)
    pending = ctl2.pending_autosave()
    assert pending is not None and len(pending["landmarks"]) == 3
    # Restored from what was read at start-up, even if the file has changed since.
    (tmp_path / "autosave.json").write_text("{}")
    assert ctl2.restore_autosave(pending), ctl2.view.errors
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".pentamesh-restore")] == []
    state2 = ctl2.state
    assert state2.document == ctl.state.document
    assert state2.dirty and state2.title() == "pentamesh *" and state2.virtual is not None
    assert state2.landmarks[1].depth_mm == 8.0
    assert state2.history_labels() == ["> restored from autosave"]
    # Undoing every landmark leaves nothing a crash could lose: the autosave goes.
    ctl.undo(), ctl.undo(), ctl.undo(), ctl.undo()
    assert not (tmp_path / "autosave.json").exists()


def test_autosave_makes_its_folder_and_says_where(tmp_path):
    """A new machine has no ~/.local/state/pentamesh: the first edit makes it,
    and the status line says where unsaved work goes."""
    path = tmp_path / "state" / "pentamesh" / "autosave.json"
    ctl = Controller(AppState(autosave_path=path), MesherBackend(), NullView(), threaded=False)
    ctl.open_demo()
    ctl.place(hit_at(ctl, 0, 30))
    assert path.is_file() and len(load_session(path, check_inputs=False).landmarks) == 1
    assert ctl.state.status == f"unsaved work is autosaved to {path}"
    ctl.state.status = "other news"
    ctl.place(hit_at(ctl, -30, -10))  # said once a run
    assert ctl.state.status == "other news"


def test_autosave_that_cannot_be_written_says_so(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    ctl = Controller(AppState(autosave_path=blocker / "autosave.json"), MesherBackend(), NullView(), threaded=False)
    ctl.open_demo()
    ctl.place(hit_at(ctl, 0, 30))
    assert ctl.state.status.startswith("autosave failed: ") and str(blocker) in ctl.state.status
    assert not ctl.view.errors and len(ctl.state.placed_landmarks()) == 1  # the edit is kept


def test_corrupt_autosave_is_ignored(tmp_path):
    (tmp_path / "autosave.json").write_text("{not json")
    assert new_controller(tmp_path).pending_autosave() is None


@pytest.mark.parametrize("mode", ["landmarks", "two_surfaces"])
def test_session_save_open_round_trip(ctl, tmp_path, mode):
    s = ctl.state
    place_three(ctl)
    ctl.select(4)
    ctl.set_depth(3.25)  # an unplaced landmark's depth, kept in the app block
    ctl.frame_by_pca()
    ctl.set_mode(mode)
    ctl.set_setting("grid_mm", 4.0)
    path = tmp_path / "work" / "job.json"
    path.parent.mkdir()
    assert ctl.save_session(path), ctl.view.errors
    assert not s.dirty and s.title() == "pentamesh - job.json"
    assert not (tmp_path / "autosave.json").exists()
    data = json.loads(path.read_text())
    assert data["mode"] == {"landmarks": "tissue", "two_surfaces": "two-surfaces"}[mode]
    assert data["settings"]["grid_mm"] == 4.0
    # Input paths are relative to the session's folder and name the demo's files.
    assert [Path(i["path"]).name for i in data["inputs"]] == (["face.stl"] if mode == "landmarks" else ["face.stl", "cup.stl"])

    ctl2 = new_controller(tmp_path, "other.json")
    assert ctl2.open_session(path), ctl2.view.errors
    s2 = ctl2.state
    assert s2.document == s.document  # mode, landmarks bit for bit, settings, frame
    assert set(s2.surfaces) == {"surface1", "surface2"}  # the cup comes back in landmark mode too
    assert not s2.dirty and s2.title() == "pentamesh - job.json" and s2.history_labels() == ["> open"]
    assert s2.selected == 3  # the first unplaced landmark
    np.testing.assert_array_equal(s2.face_slot().surface.points, s.face_slot().surface.points)
    # An edit after opening marks the title; undo brings back the saved state.
    ctl2.set_depth(6.0)
    assert s2.title() == "pentamesh - job.json *"
    ctl2.undo()
    assert not s2.dirty


def test_tissue_session_from_the_app_rebuilds_the_apps_mesh(ctl, tmp_path):
    """The session the app saves is one ``mesher.session.run_session`` meshes the same."""
    place_three(ctl)
    assert ctl.save_session(tmp_path / "s.json")
    ctl.generate()
    rebuilt = run_session(load_session(tmp_path / "s.json"))
    np.testing.assert_array_equal(rebuilt.mesh.points, ctl.state.mesh_result.mesh.points)
    np.testing.assert_array_equal(rebuilt.mesh.wedges, ctl.state.mesh_result.mesh.wedges)


def test_session_errors_keep_the_work(ctl, tmp_path):
    # Surface + landmarks mode with nothing placed: mesher.session refuses; the app says so.
    assert not ctl.save_session(tmp_path / "empty.json")
    assert "landmarks" in ctl.view.errors[-1][1] and not (tmp_path / "empty.json").exists()
    place_three(ctl)
    before = ctl.state.document
    for bad, text in [("{", "not valid JSON"), ('{"format": "other"}', "not a pentamesh session")]:
        (tmp_path / "bad.json").write_text(bad)
        assert not ctl.open_session(tmp_path / "bad.json")
        assert text in ctl.view.errors[-1][1]
    assert not ctl.open_session(tmp_path / "missing.json")
    assert ctl.state.document is before and ctl.state.title() == "pentamesh *"


def test_session_written_by_mesher_opens_with_the_template(tmp_path):
    """A session from ``mesher.session`` (no app block) opens: its landmarks placed,
    the rest of the template unplaced, depths and settings from the file."""
    from mesher.landmarks import LandmarkSet, landmark_on_surface
    from mesher.session import save_session, tissue_session
    from mesher.tissue import tissue_settings

    face_path = Path(MesherBackend().demo_surfaces()["surface1"].source)
    face = MesherBackend().read_surface(face_path)
    lms = LandmarkSet(tuple(landmark_on_surface(face, name, t, (0.2, 0.3, 0.5), d, code=code)
                            for name, code, t, d in [("Glabella", "g", 900, 4.5), ("Nasion", "n", 1200, 6.0),
                                                     ("Extra", "x", 2000, 7.0)]))
    save_session(tissue_session(face_path, lms, tissue_settings(spacing_mm=1.5, grid_mm=2.5)), tmp_path / "cli.json")
    ctl = new_controller(tmp_path)
    assert ctl.open_session(tmp_path / "cli.json"), ctl.view.errors
    s = ctl.state
    assert s.document.mode == "landmarks" and set(s.surfaces) == {"surface1"}
    assert s.document.settings.tissue.layers == UniformSpacing(1.5) and s.document.settings.tissue.grid_mm == 2.5
    placed = {lm.name: lm for lm in s.placed_landmarks()}
    assert set(placed) == {"Glabella", "Nasion", "Extra"} and placed["Nasion"].depth_mm == 6.0
    assert len(s.landmarks) > 3 and s.landmarks[-1].name == "Extra"  # template first, then the file's own
    assert s.virtual is not None


def test_edits_after_generate_mark_the_mesh_stale(ctl):
    s = ctl.state
    place_three(ctl)
    ctl.generate()
    assert s.mesh_result is not None and not s.mesh_stale
    ctl.select(0)
    ctl.set_depth(9.0)
    assert s.mesh_stale and s.to_json()["mesh_stale"]
    ctl.undo()
    assert not s.mesh_stale  # back to the inputs the mesh was made from
    ctl.undo()
    assert s.mesh_stale


def test_two_surface_mode_meshes_face_to_cup(ctl):
    s = ctl.state
    ctl.set_mode("two_surfaces")
    assert s.virtual is None
    ctl.generate()
    mesh = s.mesh_result.mesh
    assert set(mesh.face_sets) == {"surface1", "surface2", "lateral"}, ctl.view.errors
    # The cells lie between the face (below) and the cup (above) in z.
    face, cup = s.surfaces["surface1"].surface, s.surfaces["surface2"].surface
    assert mesh.points[:, 2].min() >= face.points[:, 2].min() - 1e-6
    assert mesh.points[:, 2].max() <= cup.points[:, 2].max() + 1e-6
    assert s.quality_report["cells"] == mesh.n_cells


def test_generate_export_with_chosen_sets(ctl, tmp_path):
    place_three(ctl)
    ctl.generate()
    s = ctl.state
    assert s.job is None and s.mesh_result is not None, ctl.view.errors
    mesh = s.mesh_result.mesh
    assert mesh.n_cells > 0 and set(mesh.face_sets) >= {"bone", "skin", "lateral"}
    assert set(s.quality_metrics) >= {"skewness", "aspect_ratio"}
    assert all(len(v) == mesh.n_cells for v in s.quality_metrics.values())
    ctl.set_colour_by("skewness")
    worst = ctl.worst_cells()
    assert worst[0]["value"] == pytest.approx(s.quality_metrics["skewness"].max())
    assert s.quality_metrics["skewness"][worst[0]["cell"]] == worst[0]["value"]
    ctl.set_colour_by("scaled_jacobian")  # worse is low
    assert ctl.worst_cells()[0]["value"] == pytest.approx(s.quality_metrics["scaled_jacobian"].min())
    ctl.set_colour_by("layer")
    assert ctl.worst_metric() == "skewness"
    table = quality_table(s.quality_report, "landmarks").splitlines()
    row = next(line for line in table if line.startswith("skewness"))
    # min, mean, max of the report, the limit, cells beyond it, the paper's face-model figure.
    assert row.split()[1:] == [f"{s.quality_report['metrics']['skewness'][k]:.4g}" for k in ("min", "mean", "max")] + \
        [">0.95", "0", "0.855"]
    assert any(line.startswith("checkMesh:") for line in table)
    # The panel's text: no line wider than the table (longer ones wrapped, the table's rows whole).
    from app.view.panels import report_text
    from app.view.report import REPORT_WIDTH_CHARS

    shown = report_text(s).splitlines()
    assert max(map(len, shown)) <= REPORT_WIDTH_CHARS and row in shown
    rows = table[:1 + len(s.quality_report["metrics"])]
    assert max(map(len, rows)) == REPORT_WIDTH_CHARS  # the rows set the width
    out = tmp_path / "tissue.inp"
    assert ctl.export(out, "abaqus", ["skin", "bone"])
    text = out.read_text()
    assert "skin" in text and "bone" in text and "lateral" not in text.lower()
    # A failing export shows a message and keeps the mesh and the landmarks.
    assert not ctl.export(tmp_path / "missing" / "x.inp", "abaqus", ["skin"])
    assert ctl.view.errors and s.mesh_result is not None and len(s.placed_landmarks()) == 3


def test_generate_errors_keep_the_work(ctl):
    ctl.set_mode("two_surfaces")
    ctl.set_setting("grid_mm", 0.5)
    ctl.state.surfaces["surface2"] = dataclasses.replace(
        ctl.state.surfaces["surface2"],
        surface=ctl.state.surfaces["surface2"].surface.transformed(ctl.state.surfaces["surface2"].surface.points + [500, 0, 0]))
    before = ctl.state.document
    ctl.generate()
    assert ctl.state.job is None and ctl.state.mesh_result is None
    assert ctl.view.errors and ctl.view.errors[-1][0] == "Generate mesh failed"
    assert ctl.state.document is before


def test_worker_error_reaches_the_main_loop_later(ctl):
    """A failing threaded run: the error, posted to run later on the main loop,
    still shows and ends the job (the exception outlives its except block)."""
    posted = []
    ctl.view.post = posted.append
    ctl.threaded = True
    place_three(ctl)

    def failing(document, surfaces, progress=None, cancel=None):
        raise ParameterError("grid 0 mm; expected a positive size")

    ctl.backend.generate = failing
    ctl.generate()
    ctl.wait(60)
    for fn in posted:
        fn()
    assert not ctl.busy and ctl.state.mesh_result is None
    assert ctl.view.errors[-1] == ("Generate mesh failed", "grid 0 mm; expected a positive size")


def test_cancel_stops_the_worker(ctl):
    """A threaded run cancelled at its first progress report ends with no mesh."""
    posted = []
    ctl.view.post = posted.append  # run posted functions by hand, as the main loop would
    ctl.threaded = True
    place_three(ctl)
    started = threading.Event()
    real = ctl.backend.generate

    def slow_generate(document, surfaces, progress=None, cancel=None):
        started.set()
        ctl.cancel()
        progress(0.1, "footprint")  # the worker's progress hook raises once cancelled
        return real(document, surfaces, progress=progress, cancel=cancel)

    ctl.backend.generate = slow_generate
    ctl.generate()
    assert ctl.busy
    ctl.wait(60)
    assert started.is_set()
    for fn in posted:
        fn()
    assert not ctl.busy and ctl.state.mesh_result is None and ctl.state.status == "mesh cancelled"


def test_import_export_landmarks_round_trip(ctl, tmp_path):
    place_three(ctl)
    path = tmp_path / "lm.csv"
    assert ctl.export_landmarks(path)
    names = [lm.name for lm in ctl.state.placed_landmarks()]
    ctl.undo(), ctl.undo(), ctl.undo()
    assert ctl.import_landmarks(path)
    assert [lm.name for lm in ctl.state.placed_landmarks()] == names
    assert ctl.state.history[-1][0].startswith("import lm.csv")
    ctl.undo()
    assert not ctl.state.placed_landmarks()


def test_depths_that_cannot_be_tissue_are_refused_and_unusual_ones_flagged(ctl):
    """500 mm (a slip for 5.00) is refused with a message and the work kept; a depth far
    beyond the table's spread is taken with a warning in the status line."""
    s = ctl.state
    place_three(ctl)
    ctl.select(1)
    lm = s.selected_landmark()
    before = s.document
    ctl.set_depth(500.0)
    assert s.document is before and ctl.view.errors and "at most 60 mm" in ctl.view.errors[-1][1]
    mean, sd = ctl.backend.table_depth(s.document.settings.table, lm.code)
    assert sd, "the test needs a landmark the table gives an SD for"
    ctl.set_depth(mean + 5 * sd)
    assert s.selected_landmark().depth_mm == pytest.approx(mean + 5 * sd)
    assert s.status.startswith("warning:") and "SD above" in s.status


def test_mesher_refuses_a_depth_that_cannot_be_tissue():
    from mesher.demo import demo_face
    from mesher.landmarks import landmark_on_surface

    with pytest.raises(ParameterError, match="at most 60 mm"):
        landmark_on_surface(demo_face(), "Glabella", 10, (0.2, 0.3, 0.5), 500.0)


def test_open_surface_goes_where_the_mode_says(ctl, tmp_path):
    """From the demo (face and cup loaded), a scan opened in surface + landmarks mode replaces the
    face, not the cup; in two-surface mode it fills the second slot; a chosen role wins."""
    from mesher.demo import demo_face
    from mesher.surface_io import write_surface

    path = tmp_path / "scan.stl"
    write_surface(demo_face(), path)
    s = ctl.state
    assert s.document.mode == "landmarks" and s.default_open_role() == "surface1"
    cup = s.surfaces["surface2"].surface
    assert ctl.open_surface(path)
    assert s.surfaces["surface1"].surface.source == str(path.resolve()) and s.surfaces["surface2"].surface is cup
    ctl.set_mode("two_surfaces")
    assert s.default_open_role() == "surface2"
    assert ctl.open_surface(path, role="surface1")
    assert s.surfaces["surface2"].surface is cup


def test_a_surface_of_no_heads_size_says_so_in_the_status_line(ctl, tmp_path):
    """A scan in other units (9 x 8 x 5 units read as mm) is opened and its size warning shown."""
    from mesher.demo import demo_face
    from mesher.surface_io import write_surface

    face = demo_face()
    small = face.transformed(face.points / 20.0)
    write_surface(small, tmp_path / "scan.stl")
    assert ctl.open_surface(tmp_path / "scan.stl")
    assert ctl.state.status.startswith("warning:") and "expected for a head; read in cm" in ctl.state.status


def test_layers_act_in_landmarks_mode_and_the_session_keeps_them(ctl, tmp_path):
    """The layers field makes the tissue mesh's layers (5 -> 3 layers: 3/5 of
    the wedges, on the same base grid), the mesh goes stale on the change, and
    the session records the count, not a spacing."""
    place_three(ctl)
    counts = {}
    for n in (5, 3):
        ctl.set_setting("layers", UniformCount(n))
        if counts:
            assert ctl.state.mesh_stale
        ctl.generate()
        assert not ctl.state.mesh_stale
        counts[n] = ctl.state.mesh_result.mesh.n_cells
    assert counts[3] * 5 == counts[5] * 3
    path = tmp_path / "layers.json"
    assert ctl.save_session(path), ctl.view.errors
    session = load_session(path)
    assert session_settings(session.mode, session.settings).layers == UniformCount(3)


def test_surface_units_field_rereads_the_face_and_keeps_the_landmarks(tmp_path):
    """A face written in 5 cm units opens with the size warning and a suggested
    factor; re-read in 50 mm/unit, the landmarks stay on their triangles (their
    points scale), the session records the units, and bad units keep the work."""
    from mesher.surface_io import read_surface, write_surface

    face = read_surface(REPO / "assets" / "demo" / "face.stl")
    path = tmp_path / "face_5cm.stl"
    write_surface(face.transformed(face.points / 50.0), path)
    ctl = new_controller(tmp_path)
    ctl.open_demo()
    assert ctl.open_surface(path, role="surface1")
    slot = ctl.state.surfaces["surface1"]
    assert slot.surface.cleanup.suggested_units is not None
    assert ctl.state.status.startswith("warning: ") and "expected for a head" in ctl.state.status
    picker = SurfacePicker(slot.surface.points, slot.surface.triangles)
    hit = picker.cast(np.array([[0.0, 0.0, 100.0]]), np.array([[0, 0, -1.0]]))[0]
    ctl.place(hit)
    before = ctl.state.placed_landmarks()[0]

    assert ctl.set_surface_units("surface1", "50")
    surface = ctl.state.surfaces["surface1"].surface
    assert surface.units == "50" and surface.cleanup.suggested_units is None
    np.testing.assert_allclose(surface.points, face.points, atol=1e-9)
    after = ctl.state.placed_landmarks()[0]
    assert after.triangle == before.triangle and after.barycentric == before.barycentric
    np.testing.assert_allclose(after.point, np.asarray(before.point) * 50.0, atol=1e-9)
    assert ctl.state.status == f"face_5cm read in 50 mm/unit: {surface.size_mm:.0f} mm across"
    session = tmp_path / "scaled.json"
    assert ctl.save_session(session), ctl.view.errors
    assert json.loads(session.read_text())["inputs"][0]["units"] == "50"

    assert not ctl.set_surface_units("surface1", "fifty")
    assert "unknown units 'fifty'" in ctl.view.errors[-1][1]
    assert ctl.state.surfaces["surface1"].surface is surface and ctl.state.placed_landmarks()[0] == after


def test_cfd_mode_meshes_three_zones_saves_a_cfd_session_and_exports_what_checkmesh_takes(ctl, tmp_path):
    """The three-zone CFD mode on the demo (face as head, cup as respirator):
    its own settings (the CFD stack's defaults), zones coloured by default, a
    ``cfd`` session that ``pentamesh run`` rebuilds to the same Fluent bytes,
    and the export passes checkMesh with the three cell zones."""
    from judges import checkmesh

    from mesher.export import write_mesh
    from mesher.settings import CfdSettings

    ctl.set_mode("cfd")
    s = ctl.state
    assert s.document.settings.for_mode("cfd") == CfdSettings()
    ctl.set_setting("gap_layers", 3)
    assert s.document.settings.cfd.gap_layers == 3 and s.document.settings.two_surfaces == MeshSettings()
    ctl.generate()
    assert not ctl.view.errors, ctl.view.errors
    mesh = s.mesh_result.mesh
    assert mesh.zone_names == ("deadspace", "medium", "outside") and set(np.unique(mesh.cell_zone)) == {0, 1, 2}
    assert s.colour_by == "zone"
    assert "left out (mm^2)" in " ".join(mesh_report_lines(s.mesh_result.report))

    session = tmp_path / "cfd.json"
    assert ctl.save_session(session), ctl.view.errors
    data = json.loads(session.read_text())
    assert data["mode"] == "cfd" and [i["role"] for i in data["inputs"]] == ["head", "respirator"]
    assert data["settings"]["gap_layers"] == 3
    assert ctl.export(tmp_path / "gui.msh", "fluent", list(mesh.face_sets))
    write_mesh(run_session(load_session(session)).mesh, tmp_path / "run.msh", "fluent")
    assert (tmp_path / "gui.msh").read_bytes() == (tmp_path / "run.msh").read_bytes()
    judged = checkmesh(tmp_path / "gui.msh", "fluent3DMeshToFoam", tmp_path / "case")
    assert judged.ok, judged.text[-3000:]
    assert judged.cell_zones == ["deadspace", "medium", "outside"]

    ctl2 = new_controller(tmp_path, "other.json")
    assert ctl2.open_session(session), ctl2.view.errors
    assert ctl2.state.document.mode == "cfd" and ctl2.state.document.settings.cfd.gap_layers == 3


def test_a_pasted_path_opens_what_it_names(ctl, tmp_path):
    """The File section's path field: a session, a landmark file or a surface
    by what the file is; a missing file says so and keeps the work."""
    from mesher.surface_io import read_surface, write_surface

    place_three(ctl)
    assert ctl.save_session(tmp_path / "job.json")
    assert ctl.export_landmarks(tmp_path / "marks.csv")
    face = read_surface(REPO / "assets" / "demo" / "face.stl")
    write_surface(face, tmp_path / "scan.obj")

    other = new_controller(tmp_path, "other.json")
    other.open_demo()
    assert other.open_path(f"  '{tmp_path / 'job.json'}' ")
    assert other.state.session_path == tmp_path / "job.json" and len(other.state.placed_landmarks()) == 3
    assert other.open_path(str(tmp_path / "scan.obj"), role="surface1")
    assert other.state.surfaces["surface1"].surface.name == "scan" and not other.state.placed_landmarks()
    assert other.open_path(str(tmp_path / "marks.csv"))
    assert len(other.state.placed_landmarks()) == 3
    before = other.state.document
    assert not other.open_path(str(tmp_path / "missing.stl"))
    assert "missing.stl: no such file" in other.view.errors[-1][1] and other.state.document is before


def test_smoothing_method_is_a_setting_of_the_mode_and_undone(ctl):
    s = ctl.state
    assert s.document.settings.tissue.smoothing.method == "quality"
    ctl.set_smoothing_method("taubin")
    assert s.document.settings.tissue.smoothing.method == "taubin"
    assert s.document.settings.tissue.smoothing.iterations == TissueSettings().smoothing.iterations
    ctl.set_smoothing_method("none of these")
    assert "smoothing method 'none of these'" in ctl.view.errors[-1][1]
    ctl.undo()
    assert s.document.settings.tissue.smoothing.method == "quality"


def test_press_the_respirator_in_the_app(tmp_path):
    """The contact action on the NIOSH face with its landmarks and the placed
    mask (coarse tissue: 6 mm, 2 layers): ccx runs, the pressure on the skin
    is kept for the view with the files in the folder, and an edit hides the
    map as out of date."""
    from judges import _require
    from mesher.landmark_io import write_landmarks
    from test_tissue import niosh_face, niosh_landmarks

    from conftest import shared_data_path

    _require("ccx")
    data = shared_data_path()
    write_landmarks(niosh_landmarks(niosh_face()), tmp_path / "marks.csv")
    ctl = new_controller(tmp_path)
    ctl.open_demo()
    assert ctl.open_surface(data / "headforms" / "niosh_medium_20k_face.stl", role="surface1")
    assert ctl.open_surface(data / "respirators" / "invert_m_on_niosh_medium.stl", role="surface2")
    assert ctl.import_landmarks(tmp_path / "marks.csv")
    ctl.set_setting("grid_mm", 6.0)
    ctl.set_setting("layers", UniformCount(2))
    ctl.contact(2.0, tmp_path / "contact")
    s = ctl.state
    assert not ctl.view.errors, ctl.view.errors
    assert s.contact_shown and s.job is None
    assert (tmp_path / "contact" / "pressure.vtu").is_file() and (tmp_path / "contact" / "summary.json").is_file()
    assert s.contact.pressure_kpa.max() > 0 and len(s.contact.skin_points) == len(s.contact.pressure_kpa)
    assert s.status.startswith("contact: peak ") and str(tmp_path / "contact") in s.status
    ctl.set_depth(9.0)
    assert not s.contact_shown  # out of date after an edit
    ctl.undo()
    assert s.contact_shown


def test_new_document_and_close_a_surface(ctl):
    s = ctl.state
    place_three(ctl)
    ctl.set_mode("two_surfaces")
    assert ctl.close_surface("surface2")
    assert set(s.surfaces) == {"surface1"} and len(s.placed_landmarks()) == 3 and s.status == "closed surface2"
    assert not ctl.close_surface("surface2")
    ctl.set_mode("landmarks")
    assert ctl.close_surface("surface1")
    assert s.surfaces == {} and not s.placed_landmarks() and s.virtual is None
    ctl.generate()
    assert "no surface1" in ctl.view.errors[-1][1]
    ctl.open_demo()
    place_three(ctl)
    ctl.new_document()
    assert s.surfaces == {} and s.landmarks and not s.placed_landmarks()
    assert not s.dirty and s.session_path is None and s.history_labels() == ["> open"]
    assert s.document.mode == "landmarks"


def _region_size(ctl) -> int:
    return int(ctl.state.virtual.region.triangles.sum())


def test_painted_region_strokes_undo_reset_session_and_a_new_face(ctl, tmp_path):
    """A brush stroke at the region's top edge grows it (one undo step), one
    inside shrinks it, Reset region returns to the margin's region; the saved
    session keeps the painted triangles and rebuilds the app's mesh; a stroke
    that would leave an island is refused and the work kept; another face drops them."""
    s = ctl.state
    place_three(ctl)
    before, margin_region = _region_size(ctl), s.virtual.region.triangles.copy()
    skin = s.virtual.skin
    edge_points = skin.points[np.unique(skin.triangles[margin_region])]
    top = edge_points[np.argmax(edge_points[:, 1])]
    added = ctl.brush_triangles(top, 6.0, erase=False)
    assert len(added) > 5
    assert ctl.paint_stroke(added)
    grown = _region_size(ctl)
    assert grown > before and s.history_labels()[-1] == f"> paint region ({len(added)} triangles)"
    assert s.document.settings.tissue.region_added == tuple(sorted(added.tolist()))
    ctl.undo()
    assert _region_size(ctl) == before and not s.document.settings.tissue.region_added
    ctl.redo()
    assert _region_size(ctl) == grown
    # Erasing in the middle of the three landmarks (not at them: the brush leaves those).
    erased = ctl.brush_triangles(hit_at(ctl, 0.0, -7.0).point, 5.0, erase=True)
    assert len(erased) > 5 and not set(erased) & {lm.triangle for lm in s.placed_landmarks()}
    assert ctl.paint_stroke(erased, erase=True)
    assert _region_size(ctl) < grown
    assert ctl.save_session(tmp_path / "painted.pentamesh"), ctl.view.errors
    ctl.generate()
    rebuilt = run_session(load_session(tmp_path / "painted.pentamesh"))
    np.testing.assert_array_equal(rebuilt.mesh.wedges, s.mesh_result.mesh.wedges)
    # An island far from the landmarks is refused; the document is kept.
    document = s.document
    far = ctl.brush_triangles(skin.points[np.argmin(skin.points[:, 1])], 3.0, erase=False)
    assert not ctl.paint_stroke(far) and s.document is document
    assert "without a landmark" in ctl.view.errors[-1][1]
    ctl.reset_region()
    assert _region_size(ctl) == before and s.history_labels()[-1] == "> reset region"
    ctl.undo()
    assert s.document.settings.tissue.region_removed
    # The session opens with its painted region.
    ctl.new_document()
    assert not s.document.settings.tissue.region_added
    assert ctl.open_path(str(tmp_path / "painted.pentamesh"))  # a session by its suffix
    assert s.document.settings.tissue.region_removed == tuple(sorted(erased.tolist()))
    # Another face: the painted triangles named the old one's.
    assert ctl.open_surface(REPO / "assets" / "demo" / "face.stl", role="surface1")
    assert not s.document.settings.tissue.region_added and not s.document.settings.tissue.region_removed
