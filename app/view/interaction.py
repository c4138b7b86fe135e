"""Mouse and keys of the main window: picking on the face, dragging a
landmark, painting the tissue region with the brush, placing the frame at the
nose tip, the undo and save shortcuts.

The pick itself is math (:mod:`app.picking`): a ray from the camera's view
and projection matrices, cast against the face.
"""

from __future__ import annotations

import numpy as np
import open3d.visualization.gui as gui

from ..picking import SurfacePicker, camera_position, nearest_on_screen, project_points, view_direction
from . import geometry as geo
from .scene import UNLIT, material

#: A press and release closer than this (px) is a click, not a rotation.
CLICK_SLOP_PX = 4
#: A press this close (px) to a placed landmark in pick mode drags it.
DRAG_RADIUS_PX = 10
#: One wheel notch brings the camera this fraction of the way to the point under the cursor.
ZOOM_STEP = 0.15
#: Turning the view: degrees per pixel dragged (Open3D's own turn was too quick to aim).
TURN_DEG_PER_PX = 0.25
#: A brush stroke's outline while it is painted: adding, erasing.
STROKE_COLOURS = {"add": (0.2, 1.0, 0.4), "erase": (1.0, 0.25, 0.25)}


class PointerInput:
    """Mouse and key handlers of :class:`~app.view.window.MainWindow`.

    Uses the window's ``controller``, ``scene`` (the gui.SceneWidget),
    ``drawing`` (:class:`~app.view.scene.SceneDrawing`), ``sync`` and
    ``dialog_save_session``; :meth:`_init_pointer` sets up its own attributes.
    """

    def _init_pointer(self) -> None:
        self._pickers: dict = {}
        self._press = None
        self._drag = None  # (landmark index, last Hit or None) while dragging
        self._turn = None  # last pointer pixel while the left button turns the view
        self._stroke = None  # the face triangles of the brush stroke being painted (a set)
        self._ctrl = self._shift = False
        self.frame_pick = False

    def set_pick_mode(self, on: bool) -> None:
        self.controller.state.pick_mode = "landmark" if on else "off"

    def set_brush(self, mode: str) -> None:
        """The tissue-region brush: "add", "erase" or "off" (a press on the face then paints)."""
        self.controller.state.brush = mode
        self.sync(self.controller.state)

    def set_brush_radius(self, radius_mm: float) -> None:
        if np.isfinite(radius_mm) and radius_mm > 0:
            self.controller.state.brush_radius_mm = float(radius_mm)

    def _paint_at(self, x: float, y: float) -> bool:
        """Add the triangles under the brush at window pixel (x, y) to the stroke and
        draw the stroke's outline; False when the brush is off the face."""
        hit = self.pick_at(x, y)
        if hit is None:
            return False
        state = self.controller.state
        erase = state.brush == "erase"
        self._stroke.update(self.controller.brush_triangles(hit.point, state.brush_radius_mm, erase).tolist())
        face = state.face_slot().surface
        tris = face.triangles[np.fromiter(self._stroke, dtype=np.int64)] if self._stroke else np.zeros((0, 3), int)
        self.drawing.put("stroke", geo.line_set(face.points, geo.outline_edges(tris), STROKE_COLOURS[state.brush])
                         if len(tris) else None, material("unlitLine", line_width=3))
        self.scene.force_redraw()
        return True

    def _end_stroke(self) -> None:
        """The stroke as one edit (one undo step)."""
        stroke, self._stroke = self._stroke, None
        self.drawing.put("stroke", None, None)
        if stroke:
            self.controller.paint_stroke(sorted(stroke), erase=self.controller.state.brush == "erase")
        else:
            self.scene.force_redraw()

    def start_frame_pick(self) -> None:
        self.frame_pick = True
        self.sync(self.controller.state)

    def _picker(self):
        slot = self.controller.state.face_slot()
        if slot is None:
            return None
        key = id(slot.surface)
        if key not in self._pickers:
            self._pickers = {key: SurfacePicker(slot.surface.points, slot.surface.triangles)}
        return self._pickers[key]

    def pick_at(self, x: float, y: float):
        """Ray-cast the face at window pixel (x, y); returns a Hit or None."""
        picker = self._picker()
        frame = self.scene.frame
        if picker is None:
            return None
        return picker.pick(x - frame.x, y - frame.y, frame.width, frame.height, *self._camera_matrices())

    def _click(self, x: float, y: float) -> None:
        hit = self.pick_at(x, y)
        if hit is None:
            return
        if self.frame_pick:
            self.frame_pick = False
            view = self._camera_matrices()[0]
            self.controller.frame_from_pick(hit.point, view_direction(view))
        elif self.controller.state.document.mode == "landmarks":
            self.controller.place(hit)

    def _camera_matrices(self):
        cam = self.scene.scene.camera
        return np.asarray(cam.get_view_matrix(), dtype=np.float64), np.asarray(cam.get_projection_matrix(), dtype=np.float64)

    def landmark_pixels(self) -> dict:
        """{landmark index: [x, y] window pixel} of the placed landmarks shown."""
        state = self.controller.state
        face = state.face_slot()
        if state.document.mode != "landmarks" or face is None or not face.visible:
            return {}
        placed = [(i, lm.point) for i, lm in enumerate(state.landmarks) if lm.placed]
        if not placed:
            return {}
        frame = self.scene.frame
        px = project_points(np.array([p for _, p in placed]), frame.width, frame.height, *self._camera_matrices())
        return {i: [float(x + frame.x), float(y + frame.y)] for (i, _), (x, y) in zip(placed, px)}

    def _landmark_under(self, x, y):
        pixels = self.landmark_pixels()
        if not pixels:
            return None
        keys = list(pixels)
        j = nearest_on_screen(np.array([pixels[k] for k in keys]), x, y, DRAG_RADIUS_PX)
        return None if j is None else keys[j]

    def zoom_at(self, x: float, y: float, notches: float) -> bool:
        """Zoom about the face point under window pixel (x, y): it stays under
        the cursor while the camera moves ``notches`` wheel steps towards it
        (away when negative). False (nothing done) when no face is under the cursor."""
        hit = self.pick_at(x, y)
        if hit is None:
            return False
        view = self._camera_matrices()[0]
        eye, up = camera_position(view), view[1, :3]
        centre = np.asarray(self.scene.center_of_rotation, dtype=np.float64)
        target = np.asarray(hit.point, dtype=np.float64)
        keep = (1.0 - ZOOM_STEP) ** notches  # how much of the distance to the target is left
        new_eye = target + keep * (eye - target)
        new_centre = target + keep * (centre - target)
        self.scene.look_at(new_centre, new_eye, up)
        self.scene.center_of_rotation = new_centre
        self.scene.force_redraw()
        return True

    def turn_view(self, dx: float, dy: float) -> None:
        """Orbit the camera about the centre of rotation: ``dx`` pixels dragged to
        the right turn the scene right, ``dy`` down turn it down."""
        view = self._camera_matrices()[0]
        right, up, eye = view[0, :3], view[1, :3], camera_position(view)
        centre = np.asarray(self.scene.center_of_rotation, dtype=np.float64)
        turn = _rotation(up, -np.radians(dx * TURN_DEG_PER_PX)) @ _rotation(right, -np.radians(dy * TURN_DEG_PER_PX))
        self.scene.look_at(centre, centre + turn @ (eye - centre), turn @ up)
        self.scene.center_of_rotation = centre
        self.scene.force_redraw()

    def _on_mouse(self, event):
        left = event.is_button_down(gui.MouseButton.LEFT)
        consumed = gui.Widget.EventCallbackResult.CONSUMED
        state = self.controller.state
        if event.type == gui.MouseEvent.Type.WHEEL:
            # Zoom about the point under the cursor, not the scene's centre; off
            # the face, the widget's own zoom.
            return consumed if self.zoom_at(event.x, event.y, -float(event.wheel_dy)) else \
                gui.Widget.EventCallbackResult.IGNORED
        if event.type == gui.MouseEvent.Type.BUTTON_DOWN and left:
            if event.is_modifier_down(gui.KeyModifier.CTRL):
                self._click(event.x, event.y)
                return consumed
            if state.brush != "off" and state.document.mode == "landmarks" and not self.frame_pick:
                self._stroke = set()
                if self._paint_at(event.x, event.y):
                    return consumed
                self._stroke = None  # off the face: the press turns the view
            picking = self.frame_pick or state.pick_mode == "landmark"
            under = self._landmark_under(event.x, event.y) if picking and not self.frame_pick else None
            if under is not None:
                # Drag the landmark instead of turning the camera.
                self._drag = (under, None)
                self.controller.select(under)
                return consumed
            self._press = (event.x, event.y) if picking else None
            self._turn = (event.x, event.y)  # the view is turned here, not by the widget
            return consumed
        elif event.type == gui.MouseEvent.Type.DRAG and self._stroke is not None:
            self._paint_at(event.x, event.y)
            return consumed
        elif event.type == gui.MouseEvent.Type.BUTTON_UP and self._stroke is not None:
            self._end_stroke()
            return consumed
        elif event.type == gui.MouseEvent.Type.DRAG and self._turn is not None and self._drag is None:
            self.turn_view(event.x - self._turn[0], event.y - self._turn[1])
            self._turn = (event.x, event.y)
            return consumed
        elif event.type == gui.MouseEvent.Type.DRAG and self._drag is not None:
            hit = self.pick_at(event.x, event.y)
            if hit is not None:
                self._drag = (self._drag[0], hit)
                face = state.face_slot().surface
                marker = geo.markers(hit.point[None], 0.012 * face.size_mm, np.array([[0.2, 0.9, 1.0]]))
                self.drawing.put("drag", marker, material(UNLIT))
                self.scene.force_redraw()
            return consumed
        elif event.type == gui.MouseEvent.Type.BUTTON_UP and self._drag is not None:
            index, hit = self._drag
            self._drag = None
            self.drawing.put("drag", None, None)
            if hit is not None:
                self.controller.move_landmark(index, hit)  # one undo step per drag
            return consumed
        elif event.type == gui.MouseEvent.Type.BUTTON_UP and (self._press is not None or self._turn is not None):
            self._turn = None
            if self._press is not None:
                x0, y0 = self._press
                self._press = None
                if abs(event.x - x0) <= CLICK_SLOP_PX and abs(event.y - y0) <= CLICK_SLOP_PX:
                    self._click(event.x, event.y)
            return consumed
        return gui.Widget.EventCallbackResult.IGNORED

    def _on_key(self, event):
        down = event.type == gui.KeyEvent.Type.DOWN
        if event.key in (gui.KeyName.LEFT_CONTROL, gui.KeyName.RIGHT_CONTROL):
            self._ctrl = down
        elif event.key in (gui.KeyName.LEFT_SHIFT, gui.KeyName.RIGHT_SHIFT):
            self._shift = down
        elif down and self._ctrl and event.key == gui.KeyName.Z:
            (self.controller.redo if self._shift else self.controller.undo)()
            return True
        elif down and self._ctrl and event.key == gui.KeyName.Y:
            self.controller.redo()
            return True
        elif down and self._ctrl and event.key == gui.KeyName.S:
            self.dialog_save_session()
            return True
        return False


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) float64: the rotation by ``angle`` (radians) about the unit ``axis`` (Rodrigues)."""
    x, y, z = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)
