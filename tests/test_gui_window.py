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

    def __init__(self, display, tmp_path, args=()):
        self.state_path = tmp_path / "state.json"
        # PYTHONPATH: run this checkout's app, whatever `pip install -e` points at.
        self.env = {**os.environ, "DISPLAY": display, "PENTAMESH_TEST_STATE": str(self.state_path),
                    "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]),
                    "PENTAMESH_AUTOSAVE": str(tmp_path / "autosave.json"), "PENTAMESH_NO_RESTORE": "1"}
        self.log = open(tmp_path / "app.log", "w")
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
        x, y, w, h = self.state()["widgets"][name]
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
