"""The main window: 3D view on the left, side panel on the right.

:meth:`MainWindow.sync` is the one function that pushes the state into the
scene (:class:`~app.view.scene.SceneDrawing`, which redraws a geometry only
when what it shows has changed) and the widgets (:meth:`Panel.sync`). The
window's mouse and keys are :mod:`app.view.interaction`, its dialogs
:mod:`app.view.dialogs`, its test hook :mod:`app.view.state_file`.
"""

from __future__ import annotations

import os
import textwrap

import numpy as np
import open3d.visualization.gui as gui
import open3d.visualization.rendering as rendering

from .. import DEFAULT_SIZE
from ..picking import camera_position, project_points
from . import geometry as geo
from .dialogs import Dialogs
from .interaction import PointerInput
from .panels import Panel
from .scene import UNLIT, SceneDrawing, material
from .state_file import StateFileHook

#: The side panel (em): its report table (app.view.report.REPORT_WIDTH_CHARS monospace
#: characters) fits beside the scroll bar.
PANEL_WIDTH_EM = 26
#: Point size of the quality table's monospace font.
MONO_POINTS = 15
#: Message boxes wrap their lines at this many characters (Open3D does not wrap).
MESSAGE_WIDTH_CHARS = 80


class MainWindow(PointerInput, Dialogs, StateFileHook):
    """The view. Owns the gui widgets; the controller owns the state.

    Parameters
    ----------
    controller : app.controller.Controller
        Its ``view`` is set to this window.
    width, height : int
        Window size in pixels.
    """

    def __init__(self, controller, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]):
        self.app = gui.Application.instance
        self.controller = controller
        controller.view = self
        # Fonts must exist before the window: a smaller monospace one for tables.
        self.mono_font = self.app.add_font(gui.FontDescription(gui.FontDescription.MONOSPACE, point_size=MONO_POINTS))
        self.window = self.app.create_window("pentamesh", width, height)
        self.em = self.window.theme.font_size
        self.scene = gui.SceneWidget()
        self.scene.scene = rendering.Open3DScene(self.window.renderer)
        self.scene.scene.set_background([0.12, 0.13, 0.15, 1.0])
        self.scene.scene.set_lighting(rendering.Open3DScene.LightingProfile.NO_SHADOWS, (0.3, -0.5, -0.8))
        if os.environ.get("PENTAMESH_POST_PROCESSING", "0") != "1":
            # Without Filament's tone mapping the scene shows the colour maps'
            # true colours (those of the legend); it also drops the
            # anti-aliasing and ambient-occlusion passes from software frames.
            self.scene.scene.view.set_post_processing(False)
            # Filament's default 4x MSAA doubled llvmpipe's time a frame.
            self.scene.scene.view.set_sample_count(1)
        self.scene.set_on_mouse(self._on_mouse)
        self.panel = Panel(self.em, self, controller)
        self.drawing = SceneDrawing(self.scene, self.panel.thickness_legend, self.panel.mesh_legend)
        self.window.add_child(self.scene)
        self.window.add_child(self.panel.root)
        self.window.set_on_layout(self._on_layout)
        self.window.set_on_key(self._on_key)
        self.window.set_on_tick_event(self._on_tick)
        self.window.set_on_close(self._on_close)
        #: The surfaces the camera was last fitted to (a new or re-read one refits it).
        self._camera_for = None
        #: The camera (centre, eye, up) before "Show worst cells" moved it; None when not shown.
        self._before_worst = None
        self._close_confirmed = False
        self._init_pointer()
        self._init_state_file()

    # --- plumbing used by the controller -------------------------------------
    def post(self, fn) -> None:
        self.app.post_to_main_thread(self.window, fn)

    def show_error(self, title: str, message: str) -> None:
        # Open3D's message box does not wrap: a long line ran off the window.
        wrapped = "\n".join(textwrap.fill(line, MESSAGE_WIDTH_CHARS) if line else "" for line in message.split("\n"))
        self.window.show_message_box(title, wrapped)

    def _on_layout(self, ctx) -> None:
        r = self.window.content_rect
        width = int(PANEL_WIDTH_EM * self.em)
        self.scene.frame = gui.Rect(r.x, r.y, r.width - width, r.height)
        self.panel.root.frame = gui.Rect(r.get_right() - width, r.y, width, r.height)

    def _on_tick(self) -> bool:
        """Each main-loop tick: the landmark labels follow the camera (those on
        the far side are hidden), then the test hook."""
        view, projection = self._camera_matrices()
        frame = self.scene.frame
        self.drawing.update_label_facing(camera_position(view),
                                         lambda points: project_points(points, frame.width, frame.height, view, projection))
        return StateFileHook._on_tick(self)

    def _on_close(self) -> bool:
        """Close at once when nothing is unsaved; otherwise ask first (and stay open)."""
        if not self.controller.state.dirty:
            self.controller.clear_autosave()
            return True
        if self._close_confirmed:
            return True  # "Close without saving" cleared the autosave; a save did too
        if not self.dialog_name:
            # Shown from the close callback itself, the dialog is not drawn
            # until the next event: show it from the main loop.
            self.post(lambda: self.ask_close(self._close_now))
        return False

    def _close_now(self) -> None:
        self._close_confirmed = True
        self.window.close()

    # --- the one sync ----------------------------------------------------------------
    def sync(self, state) -> None:
        """Push ``state`` into the window title, the scene and every widget."""
        self.window.title = state.title()
        self.drawing.sync(state)
        self.panel.sync(state, frame_pick=self.frame_pick,
                        worst_available=self.controller.worst_metric() is not None,
                        worst_shown=self._before_worst is not None)
        self.window.set_needs_layout()
        surfaces = tuple((role, id(slot.surface)) for role, slot in sorted(state.surfaces.items()))
        if surfaces and surfaces != self._camera_for:
            self.reset_camera()
            self._camera_for = surfaces
        self.scene.force_redraw()

    # --- camera ------------------------------------------------------------------------
    def reset_camera(self) -> None:
        """Look at the face from the front (+z of the frame toward the viewer)."""
        bounds = self.scene.scene.bounding_box
        if bounds.is_empty():
            return
        frame = self.controller.state.document.frame
        centre = bounds.get_center()
        z, y = np.asarray(frame.rotation[2]), np.asarray(frame.rotation[1])
        distance = 1.1 * np.linalg.norm(bounds.get_extent())
        self.scene.setup_camera(45.0, bounds, centre)
        self.scene.look_at(centre, centre + distance * z, y)

    def reset_view(self) -> None:
        """The Reset view button: the front view, the worst cells' marks taken away."""
        self._before_worst = None
        self.drawing.put("worst", None, None)
        self.reset_camera()
        self.sync(self.controller.state)

    def jump_to_worst(self) -> None:
        """Point the camera at the quality report's worst cells (of the colour
        metric, else skewness) and mark them; pressed again ("Back to the
        view"), put the camera back where it was and take the marks away."""
        state = self.controller.state
        if self._before_worst is not None:
            centre, eye, up = self._before_worst
            self._before_worst = None
            self.scene.look_at(centre, eye, up)
            self.scene.center_of_rotation = centre
            self.drawing.put("worst", None, None)
            state.status = "back to the view before the worst cells"
            self.sync(state)
            return
        worst = self.controller.worst_cells()
        if not worst:
            return
        view = self._camera_matrices()[0]
        self._before_worst = (np.asarray(self.scene.center_of_rotation, dtype=np.float64).copy(),
                              camera_position(view), view[1, :3].copy())
        centres = np.array([w["centroid_mm"] for w in worst], float)
        target = centres[0]
        spread = float(np.linalg.norm(np.ptp(centres, axis=0))) + 15.0
        z, y = np.asarray(state.document.frame.rotation[2]), np.asarray(state.document.frame.rotation[1])
        self.scene.look_at(target, target + 3.0 * spread * z, y)
        self.scene.center_of_rotation = target
        self.drawing.put("worst", geo.markers(centres, 1.2, np.tile([1.0, 0.1, 0.6], (len(centres), 1))),
                         material(UNLIT))
        metric = self.controller.worst_metric()
        state.status = (f"worst {len(worst)} cells by {metric} (pink): cell {worst[0]['cell']} "
                        f"= {worst[0]['value']:.3g}")
        self.sync(state)
