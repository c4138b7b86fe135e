"""The real window under Xvfb, driven with xdotool like a user.

Starts its own Xvfb (CI installs xvfb, mesa-vulkan-drivers, xdotool and
imagemagick; a missing tool skips the test with its reason, or fails it in CI), starts
``python -m app`` on the demo, places three landmarks by clicking, types a
depth, presses Generate, undoes, and checks the app's state through its test
hook (``PENTAMESH_TEST_STATE``) and a screenshot. Every wait is bounded.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from app.headless import start_xvfb, stop_xvfb
from judges import unavailable

pytestmark = pytest.mark.gui

REPO = Path(__file__).resolve().parents[1]
TOOLS = ("Xvfb", "xdotool", "import")


def _wait(predicate, timeout, what, proc=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the app exited with status {proc.returncode} while waiting for {what}")
        time.sleep(0.1)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture(scope="module")
def display():
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        unavailable(f"GUI test needs {', '.join(missing)} (apt: xvfb xdotool imagemagick mesa-vulkan-drivers)")
    xvfb, name = start_xvfb(1600, 1000, first=140)
    try:
        yield name
    finally:
        stop_xvfb(xvfb)


class App:
    """The app as a subprocess, its window id and its state file."""

    def __init__(self, display, tmp_path, args=(), autosave=None, restore=False):
        self.state_path = tmp_path / "state.json"
        # PYTHONPATH: run this checkout's app, whatever `pip install -e` points at.
        self.env = {**os.environ, "DISPLAY": display, "PENTAMESH_TEST_STATE": str(self.state_path),
                    "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]),
                    "PENTAMESH_AUTOSAVE": str(autosave or tmp_path / "autosave.json")}
        if not restore:
            self.env["PENTAMESH_NO_RESTORE"] = "1"
        self.state_path.unlink(missing_ok=True)  # a second run in the folder starts from no state
        self.log = open(tmp_path / "app.log", "a")
        self.proc = subprocess.Popen([sys.executable, "-m", "app", "--size", "1400x900", *args], cwd=tmp_path,
                                     env=self.env, stdout=self.log, stderr=subprocess.STDOUT)
        _wait(self._state_ready, 60, "the window's first state", self.proc)
        out = _wait(lambda: self.xdo("search", "--name", "^pentamesh"), 20, "the window to map", self.proc)
        self.window = out.split()[0]
        # Real (XTEST) key events go to the focused window; there is no window manager.
        self.xdo("windowfocus", "--sync", self.window)

    def _state_ready(self):
        state = self.state()
        return state if state and state.get("ticks", 0) > 2 else None

    def state(self):
        try:
            return json.loads(self.state_path.read_text())
        except (OSError, ValueError):
            return None

    def xdo(self, *args) -> str:
        done = subprocess.run(["xdotool", *args], env=self.env, capture_output=True, text=True, timeout=20)
        return done.stdout.strip()

    # Press and release in separate frames: ImGui widgets miss a click whose
    # press and release arrive within one frame.
    def click(self, x, y):
        self.xdo("mousemove", "--window", self.window, str(int(x)), str(int(y)))
        time.sleep(0.15)
        self.xdo("mousedown", "1")
        time.sleep(0.1)
        self.xdo("mouseup", "1")

    def drag(self, x0, y0, x1, y1, steps=8):
        """Press at (x0, y0), move in steps (each in its own frame), release at (x1, y1)."""
        self.xdo("mousemove", "--window", self.window, str(int(x0)), str(int(y0)))
        time.sleep(0.3)
        self.xdo("mousedown", "1")
        time.sleep(0.3)
        for t in np.linspace(0, 1, steps + 1)[1:]:
            self.xdo("mousemove", "--window", self.window, str(int(x0 + t * (x1 - x0))), str(int(y0 + t * (y1 - y0))))
            time.sleep(0.15)
        time.sleep(0.3)
        self.xdo("mouseup", "1")

    def click_widget(self, name, dy=None):
        x, y, w, h = self.state()["widgets"][name]
        self.click(x + w / 2, y + (h / 2 if dy is None else dy))

    def click_until(self, x, y, predicate, what, tries=4):
        """Click, and click again if nothing happened: a click that arrives during
        a slow frame (the first frame of a new material under llvmpipe) is lost."""
        for _ in range(tries):
            self.click(x, y)
            end = time.monotonic() + 4
            while time.monotonic() < end:
                state = self.state()
                if state and predicate(state):
                    return state
                time.sleep(0.1)
        pytest.fail(f"no {what} after {tries} clicks")

    def widget_point(self, name, dy=None):
        """The middle of a widget (``dy`` px below its top), once it is laid out."""
        laid_out = lambda s: s["widgets"].get(name, [0, 0, 0, 0])[2] > 0  # noqa: E731
        x, y, w, h = self.until(laid_out, f"the widget {name!r} on screen", timeout=10)["widgets"][name]
        return x + w / 2, y + (h / 2 if dy is None else dy)

    def key(self, *keys):
        for key in keys:
            self.xdo("keydown", key)
            time.sleep(0.1)
            self.xdo("keyup", key)
            time.sleep(0.05)

    def key_until(self, keys, predicate, what, tries=4):
        """Press keys, and again only if the history did not move: like clicks,
        keys that arrive during a slow frame are lost, but a retry must never
        undo twice."""
        for _ in range(tries):
            before = self.state()["history"]
            self.key(*keys)
            end = time.monotonic() + 5
            while time.monotonic() < end:
                state = self.state()
                if state and predicate(state):
                    return state
                if state and state["history"] != before:
                    break
                time.sleep(0.1)
            else:
                continue
            break
        return self.until(predicate, what, timeout=10)

    def until(self, predicate, what, timeout=30):
        return _wait(lambda: (lambda s: s if s and predicate(s) else None)(self.state()), timeout, what, self.proc)

    def screenshot(self, path):
        subprocess.run(["import", "-window", self.window, str(path)], env=self.env, check=True, timeout=30)

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        self.log.close()


def _placed(state):
    return [lm for lm in state["landmarks"] if lm["triangle"] >= 0]


def test_place_landmarks_depth_generate_undo(display, tmp_path):
    """The whole scenario, tried twice: driving a window with synthetic input
    under a software renderer loses an event now and then (about one run in
    ten in the full suite); a real defect fails both tries."""
    failures = []
    for attempt in range(2):
        folder = tmp_path / f"try{attempt}"
        folder.mkdir()
        try:
            _landmarks_depth_generate_undo(display, folder)
            return
        except (AssertionError, pytest.fail.Exception) as exc:
            failures.append(f"try {attempt + 1}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
    pytest.fail("; ".join(failures))


def _landmarks_depth_generate_undo(display, tmp_path):
    app = App(display, tmp_path)
    try:
        start = app.state()
        assert start["title"] == "pentamesh"
        assert start["mode"] == "landmarks" and len(start["landmarks"]) >= 3
        assert not _placed(start)

        # Three clicks on the face near the middle of the 3D view.
        x, y, w, h = start["widgets"]["scene"]
        cx, cy = x + w / 2, y + h / 2
        for i, (dx, dy) in enumerate([(0, -0.12), (-0.05, 0.0), (0.05, 0.08)]):
            app.click_until(cx + dx * w, cy + dy * h, lambda s: len(_placed(s)) == i + 1, f"landmark {i + 1}")
        state = app.until(lambda s: s["virtual"], "the virtual surface")
        assert state["title"] == "pentamesh *"
        assert [h.strip() for h in state["history"]][-1].startswith("> place")

        # Select the first landmark in the list, type its depth.
        app.click_until(*app.widget_point("landmarks", dy=10), lambda s: s["selected"] == 0, "selection")
        for attempt in range(3):
            app.click_widget("depth")
            time.sleep(0.3)
            app.key("ctrl+a")
            app.xdo("type", "--delay", "80", "7.25")
            time.sleep(0.3)
            app.key("Return")
            end = time.monotonic() + 4
            while time.monotonic() < end and app.state()["landmarks"][0]["depth_mm"] != 7.25:
                time.sleep(0.1)
            state = app.state()
            if state["landmarks"][0]["depth_mm"] == 7.25:
                break
            app.screenshot(tmp_path / f"depth_attempt{attempt}.png")
        else:
            pytest.fail(f"typed depth not taken: {state['landmarks'][0]}")
        assert state["landmarks"][0]["source"] == "user"

        # Generate runs in the worker; the window keeps ticking meanwhile.
        app.click_until(*app.widget_point("generate"), lambda s: s["busy"] or s["mesh_cells"] > 0, "Generate")
        state = app.until(lambda s: not s["busy"] and (s["mesh_cells"] > 0 or s["last_error"]), "the mesh", 180)
        assert state["last_error"] == "" and state["mesh_cells"] > 0

        # Undo the depth, then the third landmark.
        app.key_until(["ctrl+z"], lambda s: s["landmarks"][0]["depth_mm"] != 7.25, "undo of the depth")
        state = app.key_until(["ctrl+z"], lambda s: len(_placed(s)) == 2, "undo of the third landmark")
        assert len(_placed(state)) == 2
        # The mesh stays on screen but is marked out of date.
        assert state["mesh_cells"] > 0 and state["mesh_stale"]

        # Drag the first landmark 40 px to the right: one "move" step in the
        # history (it replaces the two undone steps, which were redo-able).
        before = state["landmarks"][0]
        done = [h.strip() for h in state["history"]].index(next(h.strip() for h in state["history"] if h.startswith(">")))
        x0, y0 = state["landmark_pixels"]["0"]
        moved = lambda s: s["history"][-1].strip() == f"> move {before['name']}"  # noqa: E731
        for _ in range(3):  # a press that lands in a slow llvmpipe frame can be lost: drag again
            app.drag(x0, y0, x0 + 40, y0)
            end = time.monotonic() + 5
            while time.monotonic() < end and not moved(app.state()):
                time.sleep(0.1)
            if moved(app.state()):
                break
        state = app.until(moved, "the drag's history step")
        assert len(state["history"]) == done + 2
        after = state["landmarks"][0]
        assert after["triangle"] >= 0 and after["point"][0] > before["point"][0] + 5
        assert state["landmark_pixels"]["0"][0] == pytest.approx(x0 + 40, abs=3)
        time.sleep(1.0)
        shot = tmp_path / "window.png"
        app.screenshot(shot)
    finally:
        app.close()

    import matplotlib.image as mpimg

    image = mpimg.imread(shot)[..., :3]
    sx, sy, sw, sh = state["widgets"]["scene"]
    view = image[sy:sy + sh, sx:sx + sw]
    background = np.median(view.reshape(-1, 3), axis=0)
    drawn = np.abs(view - background).sum(axis=2) > 0.1
    # The face covers a good part of the view; a blank or black view fails.
    assert drawn.mean() > 0.05, f"only {100 * drawn.mean():.1f}% of the 3D view differs from the background"
    assert view.std() > 0.03


def test_open_a_session_from_the_command_line(display, tmp_path):
    """``python -m app SESSION.json`` opens the session: landmarks, depths, mode, title."""
    from app.backend import MesherBackend
    from app.controller import Controller, NullView
    from app.picking import SurfacePicker
    from app.state import AppState

    ctl = Controller(AppState(), MesherBackend(), NullView(), threaded=False)
    ctl.open_demo()
    face = ctl.state.face_slot().surface
    picker = SurfacePicker(face.points, face.triangles)
    for x, y in [(0, 50), (0, 12), (0, -27), (30, 20)]:
        ctl.place(picker.cast(np.array([[x, y, 500.0]]), np.array([[0, 0, -1.0]]))[0])
    ctl.select(1)
    ctl.set_depth(4.75)
    session = tmp_path / "job.json"
    assert ctl.save_session(session), ctl.view.errors
    expected = {lm.name: lm for lm in ctl.state.placed_landmarks()}

    app = App(display, tmp_path, args=[str(session)])
    try:
        state = app.until(lambda s: s["virtual"], "the session's virtual surface")
    finally:
        app.close()
    assert state["title"] == "pentamesh - job.json" and not state["dirty"]
    assert state["session"] == str(session) and state["mode"] == "landmarks"
    assert state["last_error"] == ""
    placed = {lm["name"]: lm for lm in _placed(state)}
    assert set(placed) == set(expected)
    for name, lm in expected.items():
        assert placed[name]["triangle"] == lm.triangle and placed[name]["depth_mm"] == lm.depth_mm
        np.testing.assert_array_equal(placed[name]["point"], lm.point)
    assert placed[ctl.state.landmarks[1].name]["source"] == "user"


def _request_close(display: str, window: str) -> None:
    """Ask the window to close as a window manager's close button does: a
    WM_DELETE_WINDOW client message (xdotool's windowclose destroys the window
    instead, and Xvfb runs no window manager)."""
    import ctypes
    import ctypes.util

    class ClientMessage(ctypes.Structure):
        _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                    ("display", ctypes.c_void_p), ("window", ctypes.c_ulong), ("message_type", ctypes.c_ulong),
                    ("format", ctypes.c_int), ("data", ctypes.c_long * 5)]

    class Event(ctypes.Union):
        _fields_ = [("client", ClientMessage), ("pad", ctypes.c_long * 24)]

    xlib = ctypes.CDLL(ctypes.util.find_library("X11"))
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XInternAtom.restype = ctypes.c_ulong
    xlib.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    xlib.XSendEvent.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_long, ctypes.c_void_p]
    xlib.XFlush.argtypes = xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    connection = xlib.XOpenDisplay(display.encode())
    assert connection, f"cannot open {display}"
    try:
        event = Event()
        event.client.type = 33  # ClientMessage
        event.client.window = int(window)
        event.client.message_type = xlib.XInternAtom(connection, b"WM_PROTOCOLS", 0)
        event.client.format = 32
        event.client.data[0] = xlib.XInternAtom(connection, b"WM_DELETE_WINDOW", 0)
        event.client.data[1] = 0  # CurrentTime
        xlib.XSendEvent(connection, int(window), 0, 0, ctypes.byref(event))
        xlib.XFlush(connection)
    finally:
        xlib.XCloseDisplay(connection)


def test_crash_then_restore_then_close_asks(display, tmp_path):
    """kill -9 after an edit, start again: the restore offer brings the
    landmark back as unsaved work; closing then asks, Cancel keeps the window,
    "Close without saving" ends the run and clears the autosave."""
    autosave = tmp_path / "new" / "state" / "autosave.json"  # a folder no run has made
    first = App(display, tmp_path, autosave=autosave)
    try:
        x, y, w, h = first.state()["widgets"]["scene"]
        state = first.click_until(x + w / 2, y + 0.38 * h, lambda s: len(_placed(s)) == 1, "a landmark")
        _wait(autosave.is_file, 10, "the autosave", first.proc)
        placed = _placed(state)[0]
    finally:
        first.proc.kill()  # SIGKILL: no close handler runs
        first.proc.wait(10)
        first.log.close()
    assert autosave.is_file()

    second = App(display, tmp_path, autosave=autosave, restore=True)
    try:
        state = second.until(lambda s: s["dialog"] == "Restore", "the restore offer")
        assert not _placed(state)
        state = second.click_until(*second.widget_point("dialog:Restore"), lambda s: len(_placed(s)) == 1,
                                   "the restored landmark")
        restored = _placed(state)[0]
        assert restored["name"] == placed["name"] and restored["point"] == placed["point"]
        assert state["dirty"] and state["title"] == "pentamesh *" and state["dialog"] == ""

        _request_close(display, second.window)
        state = second.until(lambda s: s["dialog"] == "Unsaved changes", "the unsaved-changes question")
        second.click_until(*second.widget_point("dialog:Cancel"), lambda s: s["dialog"] == "", "Cancel")
        assert second.proc.poll() is None and autosave.is_file()

        _request_close(display, second.window)
        second.until(lambda s: s["dialog"] == "Unsaved changes", "the question again")
        second.click(*second.widget_point("dialog:Close without saving"))
        second.proc.wait(20)
        assert second.proc.returncode == 0
        assert not autosave.exists()
    finally:
        second.close()


def test_a_file_that_cannot_be_opened_leaves_the_demo_not_an_empty_window(display, tmp_path):
    app = App(display, tmp_path, args=[str(tmp_path / "missing.stl")])
    try:
        state = app.until(lambda s: s["surfaces"], "the demo's surfaces")
    finally:
        app.close()
    assert "missing.stl" in state["last_error"]
    assert state["status"] == f"demo case: {tmp_path / 'missing.stl'} could not be opened"
    assert {Path(s["source"]).name for s in state["surfaces"].values()} == {"face.stl", "cup.stl"}


def test_the_wheel_zooms_about_the_point_under_the_cursor(display, tmp_path):
    """A landmark off the centre of the view stays under the cursor while the
    wheel moves the camera (Open3D's own zoom keeps the scene's centre instead)."""
    app = App(display, tmp_path)
    try:
        x, y, w, h = app.state()["widgets"]["scene"]
        app.click_until(x + 0.62 * w, y + 0.35 * h, lambda s: len(_placed(s)) == 1, "a landmark off the centre")
        state = app.until(lambda s: "0" in s["landmark_pixels"], "its pixel")
        px, py = state["landmark_pixels"]["0"]
        eye = np.array(state["camera_eye"])
        for button, closer in (("5", True), ("4", False)):
            app.xdo("mousemove", "--window", app.window, str(int(px)), str(int(py)))
            time.sleep(0.3)
            for _ in range(3):
                app.xdo("click", button)
                time.sleep(0.2)
            moved = app.until(lambda s: np.linalg.norm(np.array(s["camera_eye"]) - eye) > 1.0, "the camera to move")
            target = np.array(_placed(moved)[0]["point"])
            distance = np.linalg.norm(np.array(moved["camera_eye"]) - target)
            assert (distance < np.linalg.norm(eye - target)) == closer
            np.testing.assert_allclose(moved["landmark_pixels"]["0"], [px, py], atol=3)
            eye = np.array(moved["camera_eye"])
    finally:
        app.close()


def test_dragging_turns_the_view_a_quarter_degree_a_pixel(display, tmp_path):
    """The left button turns the view about its centre at TURN_DEG_PER_PX (Open3D's
    own turn was too quick to aim with); a click without a move still places."""
    from app.view.interaction import TURN_DEG_PER_PX

    app = App(display, tmp_path)
    try:
        x, y, w, h = app.state()["widgets"]["scene"]
        start = app.state()
        eye, centre = np.array(start["camera_eye"]), np.array(start["camera_centre"])
        app.drag(x + 0.2 * w, y + 0.8 * h, x + 0.2 * w + 120, y + 0.8 * h)
        turned = app.until(lambda s: np.linalg.norm(np.array(s["camera_eye"]) - eye) > 1.0, "the view to turn")
        before, after = eye - centre, np.array(turned["camera_eye"]) - centre
        angle = np.degrees(np.arccos(np.clip(before @ after / np.linalg.norm(before) / np.linalg.norm(after), -1, 1)))
        assert angle == pytest.approx(120 * TURN_DEG_PER_PX, abs=3.0)
        assert np.linalg.norm(after) == pytest.approx(np.linalg.norm(before), rel=1e-3)  # an orbit: same distance
    finally:
        app.close()


def test_paint_the_tissue_region_with_the_brush_and_undo(display, tmp_path):
    """Paint region on, a drag from inside the landmarks' region outward: the
    stroke is one history step and the region grows; Ctrl+Z returns it."""
    from app.backend import MesherBackend
    from app.controller import Controller, NullView
    from app.picking import SurfacePicker
    from app.state import AppState

    ctl = Controller(AppState(), MesherBackend(), NullView(), threaded=False)
    ctl.open_demo()
    face = ctl.state.face_slot().surface
    picker = SurfacePicker(face.points, face.triangles)
    for x, y in [(0, 15), (-12, -5), (12, -5)]:
        ctl.place(picker.cast(np.array([[x, y, 500.0]]), np.array([[0, 0, -1.0]]))[0])
    session = tmp_path / "three.pentamesh"
    assert ctl.save_session(session), ctl.view.errors
    app = App(display, tmp_path, args=[str(session)])
    try:
        start = app.until(lambda s: s["region_triangles"] > 0, "the landmarks' region")
        before = start["region_triangles"]
        app.click_until(*app.widget_point("paint_region"), lambda s: s["brush"] == "add", "the brush on")
        x, y, w, h = start["widgets"]["scene"]
        cx, cy = x + w / 2, y + h / 2
        painted = lambda s: s["history"][-1].startswith("> paint region")  # noqa: E731
        for _ in range(3):  # a press lost in a slow llvmpipe frame: drag again
            app.drag(cx, cy, cx + 0.15 * w, cy)  # stays on the face (it spans about 0.44 w)
            end = time.monotonic() + 5
            while time.monotonic() < end and not painted(app.state()):
                time.sleep(0.1)
            if painted(app.state()):
                break
        state = app.until(lambda s: painted(s) and s["region_triangles"] > before, "the painted region")
        assert state["last_error"] == ""
        assert len(state["settings"]["tissue"]["region_added"]) > 10
        app.screenshot(tmp_path / "painted.png")
        state = app.key_until(["ctrl+z"], lambda s: s["region_triangles"] == before, "undo of the stroke")
        assert not state["settings"]["tissue"].get("region_added")
    finally:
        app.close()


def test_show_worst_cells_then_back_to_the_view(display, tmp_path):
    """Generate, "Show worst cells" moves the camera to them, pressed again ("Back to the view") it
    returns the camera to where it was."""
    from app.backend import MesherBackend
    from app.controller import Controller, NullView
    from app.state import AppState

    ctl = Controller(AppState(), MesherBackend(), NullView(), threaded=False)
    ctl.open_demo()
    ctl.set_mode("two_surfaces")  # the demo's face and cup; its panel keeps the mesh section in view
    session = tmp_path / "cup.pentamesh"
    assert ctl.save_session(session), ctl.view.errors
    app = App(display, tmp_path, args=[str(session)])
    try:
        app.until(lambda s: s["mode"] == "two_surfaces", "the two-surface session")
        app.click_until(*app.widget_point("generate"), lambda s: s["mesh_cells"] > 0, "the mesh")
        start = app.state()
        eye = np.array(start["camera_eye"])
        moved = app.click_until(*app.widget_point("worst"),
                                lambda s: np.linalg.norm(np.array(s["camera_eye"]) - eye) > 1.0, "the camera at the worst cells")
        assert moved["last_error"] == ""
        back = app.click_until(*app.widget_point("worst"),
                               lambda s: np.linalg.norm(np.array(s["camera_eye"]) - eye) < 1e-3, "the camera back")
        np.testing.assert_allclose(back["camera_eye"], eye, atol=1e-3)
        np.testing.assert_allclose(back["camera_centre"], start["camera_centre"], atol=1e-3)
    finally:
        app.close()
