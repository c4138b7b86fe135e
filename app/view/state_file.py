"""The test hook: with ``PENTAMESH_TEST_STATE`` set, the window writes its
state as JSON there several times a second, so that a test driving the real
window (tests/test_gui_window.py) reads what it shows and where its widgets are."""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..picking import camera_position
from ..state import write_json_atomic

#: The test hook writes the state at most this often (s).
TEST_STATE_INTERVAL_S = 0.2


class StateFileHook:
    """The tick handler of :class:`~app.view.window.MainWindow` and its state file.

    Uses the window's ``controller``, ``window``, ``scene``, ``panel``,
    ``dialog_name``, ``dialog_buttons``, ``landmark_pixels`` and ``_camera_matrices``;
    :meth:`_init_state_file` sets up its own attributes.
    """

    def _init_state_file(self) -> None:
        self.ticks = 0
        self.started = time.monotonic()
        self.first_frame_s: float | None = None
        self._test_state = os.environ.get("PENTAMESH_TEST_STATE")
        self._test_written = 0.0

    def _on_tick(self) -> bool:
        self.ticks += 1
        if self.first_frame_s is None and self.ticks >= 2:
            self.first_frame_s = time.monotonic() - self.started
        if self._test_state:
            now = time.monotonic()
            if now - self._test_written >= TEST_STATE_INTERVAL_S:
                self._test_written = now
                self.write_test_state(Path(self._test_state))
        return False

    def widget_rects(self) -> dict:
        """Window-pixel rectangles of the widgets a test clicks."""
        p = self.panel
        named = {"scene": self.scene, "generate": p.generate, "cancel": p.cancel, "depth": p.depth,
                 "undo": p.undo, "redo": p.redo, "landmarks": p.landmarks, "delete": p.delete, "cut": p.cut,
                 "path": p.path, "export": p.export, "fix_units": p.fix_units, "paint_region": p.paint_region,
                 "erase_region": p.erase_region, "brush_radius": p.brush_radius, "reset_region": p.reset_region,
                 "worst": p.worst, "press": p.press_button}
        named.update({f"dialog:{label}": button for label, button in self.dialog_buttons.items()})
        return {k: [w.frame.x, w.frame.y, w.frame.width, w.frame.height] for k, w in named.items()}

    def write_test_state(self, path: Path) -> None:
        """The state as JSON for tests (PENTAMESH_TEST_STATE)."""
        state = self.controller.state
        mesh = state.mesh_result.mesh if state.mesh_result is not None else None
        data = {
            **state.to_json(),
            "title": self.window.title,
            "selected": state.selected,
            "history": state.history_labels(),
            "dirty": state.dirty,
            "busy": state.job is not None,
            "mesh_cells": mesh.n_cells if mesh is not None else 0,
            "virtual": state.virtual is not None,
            "region_triangles": int(state.virtual.region.triangles.sum())
            if state.virtual is not None and state.virtual.region is not None else 0,
            "brush": state.brush,
            "status": state.status,
            "last_error": state.last_error,
            "dialog": self.dialog_name,
            "first_frame_s": self.first_frame_s,
            "ticks": self.ticks,
            "widgets": self.widget_rects(),
            "landmark_pixels": {str(k): v for k, v in self.landmark_pixels().items()},
            "pid": os.getpid(),
            "camera_eye": camera_position(self._camera_matrices()[0]).tolist(),
            "camera_centre": [float(v) for v in self.scene.center_of_rotation],
        }
        try:
            write_json_atomic(path, data)
        except OSError:
            pass
