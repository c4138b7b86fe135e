"""The main window: 3D view on the left, side panel on the right.

:meth:`MainWindow.sync` is the one function that pushes the state into the
scene and the widgets; it redraws a geometry only when the object it shows has
changed (documents and results are immutable, so identity tells).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import open3d.visualization.gui as gui
import open3d.visualization.rendering as rendering

from .. import DEFAULT_SIZE
from ..picking import SurfacePicker, nearest_on_screen, project_points, view_direction
from ..state import MODES, write_json_atomic
from . import geometry as geo
from .legend import colour_map, value_range
from .panels import COLOUR_BASE, TABLES, Panel
from .report import mesh_report_lines, quality_table

#: Skin a little darker than life, so that white landmark names read on it.
SURFACE_COLOURS = {"surface1": (0.62, 0.45, 0.36), "surface2": (0.35, 0.45, 0.7)}
#: The skin shows as its edges while what lies under it (the virtual surface, the
#: mesh) is shown, in its colour darkened by this factor, so that the colours
#: under it still read.
SKIN_WIRE_SHADE = 0.6
PANEL_WIDTH_EM = 25
#: Point size of the quality table's monospace font.
MONO_POINTS = 15
#: The test hook writes the state at most this often (s).
TEST_STATE_INTERVAL_S = 0.2
#: Shown (and the mesh dimmed) when the mesh no longer matches the inputs.
STALE_TEXT = "Mesh is out of date (inputs changed): Generate again"
#: How much of its colour a stale mesh keeps (the rest is grey).
STALE_COLOUR_KEEP = 0.3
#: A press and release closer than this (px) is a click, not a rotation.
CLICK_SLOP_PX = 4
#: A press this close (px) to a placed landmark in pick mode drags it.
DRAG_RADIUS_PX = 10
#: Opaque meshes: lighting baked into the colours (geometry.shade).
UNLIT = "defaultUnlit"


def _material(shader=UNLIT, colour=(1.0, 1.0, 1.0, 1.0), line_width=None):
    m = rendering.MaterialRecord()
    m.shader = shader
    m.base_color = colour
    if line_width is not None:
        m.line_width = line_width
    return m


class MainWindow:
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
        self.window.add_child(self.scene)
        self.window.add_child(self.panel.root)
        self.window.set_on_layout(self._on_layout)
        self.window.set_on_key(self._on_key)
        self.window.set_on_tick_event(self._on_tick)
        self.window.set_on_close(self._on_close)
        self._shown: dict = {}
        self._labels: list = []
        self._pickers: dict = {}
        self._camera_set = False
        self._press = None
        self._drag = None  # (landmark index, last Hit or None) while dragging
        self._ctrl = self._shift = False
        self.frame_pick = False
        self.ticks = 0
        self.started = time.monotonic()
        self.first_frame_s: float | None = None
        self._test_state = os.environ.get("PENTAMESH_TEST_STATE")
        self._test_written = 0.0
        self._dialog_open = False

    # --- plumbing used by the controller -------------------------------------
    def post(self, fn) -> None:
        self.app.post_to_main_thread(self.window, fn)

    def show_error(self, title: str, message: str) -> None:
        self.window.show_message_box(title, message)

    def _on_layout(self, ctx) -> None:
        r = self.window.content_rect
        width = int(PANEL_WIDTH_EM * self.em)
        self.scene.frame = gui.Rect(r.x, r.y, r.width - width, r.height)
        self.panel.root.frame = gui.Rect(r.get_right() - width, r.y, width, r.height)

    def _on_close(self) -> bool:
        # A clean exit with unsaved work keeps the autosave for the next start.
        if not self.controller.state.dirty:
            self.controller.clear_autosave()
        return True

    # --- the one sync ----------------------------------------------------------------
    def sync(self, state) -> None:
        """Push ``state`` into the window title, the scene and every widget."""
        self.window.title = state.title()
        self._sync_surfaces(state)
        self._sync_landmarks(state)
        self._sync_frame(state)
        self._sync_virtual(state)
        self._sync_mesh(state)
        self._sync_widgets(state)
        if not self._camera_set and state.surfaces:
            self.reset_camera()
        self.scene.force_redraw()

    def _changed(self, key: str, token) -> bool:
        """True (and remember ``token``) when what ``key`` shows has changed."""
        old = self._shown.get(key, object())
        same = len(old) == len(token) and all(a is b or (type(a) in (bool, float, int, str) and a == b)
                                               for a, b in zip(old, token)) if isinstance(old, tuple) else False
        self._shown[key] = token
        return not same

    def _put(self, name: str, geometry, material) -> None:
        scene = self.scene.scene
        if scene.has_geometry(name):
            scene.remove_geometry(name)
        if geometry is not None:
            scene.add_geometry(name, geometry, material)

    def _sync_surfaces(self, state) -> None:
        meshed = state.mesh_result is not None and state.show_mesh
        over = state.document.mode == "landmarks" and state.show_virtual and state.virtual is not None
        for role in ("surface1", "surface2"):
            slot = state.surfaces.get(role)
            shown = slot is not None and slot.visible and (role == "surface1" or state.document.mode == "two_surfaces")
            opacity = slot.opacity if slot is not None else 1.0
            # A surface over what lies under it shows as its edges: a see-through
            # (blended, lit) surface took llvmpipe as long as the rest of the frame.
            wire = role == "surface1" and over or meshed
            token = (slot and slot.surface, shown, opacity, wire)
            if not self._changed(role, token):
                continue
            if not shown:
                self._put(role, None, None)
                continue
            s = slot.surface
            colour = SURFACE_COLOURS[role]
            if wire:
                wire_colour = SKIN_WIRE_SHADE * np.asarray(colour)
                self._put(role, geo.line_set(s.points, geo.triangle_edges(s.triangles), wire_colour),
                          _material("unlitLine", line_width=1))
            elif opacity < 1.0:
                self._put(role, geo.triangle_mesh(s.points, s.triangles, colour),
                          _material("defaultLitTransparency", (1.0, 1.0, 1.0, opacity)))
            else:
                self._put(role, geo.shaded_mesh(s.points, s.triangles, colour), _material(UNLIT))

    def _sync_landmarks(self, state) -> None:
        # Landmarks sit on the face: hidden with it.
        face = state.face_slot()
        shown = state.document.mode == "landmarks" and face is not None and face.visible
        lms = state.landmarks if shown else ()
        token = (lms, state.selected)
        if not self._changed("landmarks", token):
            return
        for label in self._labels:
            self.scene.remove_3d_label(label)
        self._labels = []
        placed = [(i, lm) for i, lm in enumerate(lms) if lm.placed]
        if not placed:
            self._put("landmarks", None, None)
            return
        slot = state.face_slot()
        radius = 0.012 * slot.surface.size_mm if slot else 2.0
        centres = np.array([lm.point for _, lm in placed])
        colours = np.array([(1.0, 0.85, 0.1) if i == state.selected else (0.9, 0.15, 0.2) for i, _ in placed])
        self._put("landmarks", geo.markers(centres, radius, colours), _material(UNLIT))
        for i, lm in placed:
            label = self.scene.add_3d_label(np.asarray(lm.point) + radius * 1.5, lm.name)
            label.color = gui.Color(1.0, 0.85, 0.0) if i == state.selected else gui.Color(1.0, 1.0, 1.0)
            self._labels.append(label)

    def _sync_frame(self, state) -> None:
        frame = state.document.frame
        if not self._changed("frame", (frame, bool(state.surfaces), state.show_frame)):
            return
        slot = state.face_slot()
        if slot is None or not state.show_frame:
            self._put("frame", None, None)
            return
        length = 0.25 * slot.surface.size_mm
        self._put("frame", geo.frame_axes(frame.origin, frame.rotation, length), _material("unlitLine", line_width=3))

    def _sync_virtual(self, state) -> None:
        # The mesh's bone side is the virtual surface: once meshed, show the mesh.
        meshed = state.mesh_result is not None and state.show_mesh
        v = state.virtual if state.show_virtual and not meshed and state.document.mode == "landmarks" else None
        if not self._changed("virtual", (v,)):
            return
        legend = self.panel.thickness_legend
        if v is None:
            self._put("virtual", None, None)
            legend.hide()
            return
        thickness = np.asarray(v.thickness_mm, float)
        lo, hi = float(np.nanmin(thickness)), float(np.nanmax(thickness))
        surf = v.surface
        self._put("virtual", geo.shaded_mesh(surf.points, surf.triangles, colour_map(thickness, lo, hi)),
                  _material(UNLIT))
        legend.show("virtual surface: thickness", lo, hi, " mm")

    def _sync_mesh(self, state) -> None:
        result = state.mesh_result if state.show_mesh else None
        stale = state.mesh_stale
        token = (result, state.cut_fraction, state.colour_by, stale)
        if not self._changed("mesh", token):
            return
        legend = self.panel.mesh_legend
        self._put("worst", None, None)
        if result is None:
            self._put("mesh", None, None)
            self._put("mesh_edges", None, None)
            legend.hide()
            return
        mesh = result.mesh
        keep = self._cut_mask(state, mesh)
        tris, cells, edges, edge_cells = geo.boundary_faces(mesh.wedges, keep)
        values, title, unit = self._cell_values(state, mesh)
        lo, hi = value_range(values)
        if state.colour_by == "zone" or state.colour_by == "layer":
            lo, hi = float(values.min()), float(values.max()) or 1.0
        cell_colours = colour_map(values, lo, hi)
        if stale:
            cell_colours = STALE_COLOUR_KEEP * cell_colours + (1.0 - STALE_COLOUR_KEEP) * 0.45
        self._put("mesh", geo.flat_triangle_mesh(mesh.points, tris, cell_colours[cells]), _material(UNLIT))
        self._put("mesh_edges", geo.line_set(mesh.points, edges, geo.edge_colours(cell_colours[edge_cells])),
                  _material("unlitLine", line_width=1))
        legend.show(title + (" (out of date)" if stale else ""), lo, hi, unit)

    def _cut_mask(self, state, mesh):
        """Cells on the kept side of the cut plane (x of the frame, lateral)."""
        if state.cut_fraction >= 1.0:
            return None
        x_axis = np.asarray(state.document.frame.rotation[0])
        centroids = mesh.points[mesh.wedges].mean(axis=1) @ x_axis
        lo, hi = centroids.min(), centroids.max()
        return centroids <= lo + state.cut_fraction * (hi - lo)

    def _cell_values(self, state, mesh):
        if state.colour_by == "zone":
            return mesh.cell_zone.astype(float), "zone", ""
        metric = state.quality_metrics.get(state.colour_by)
        if metric is not None:
            return np.asarray(metric, float), state.colour_by, ""
        return mesh.cell_layer.astype(float), "layer", ""

    def _sync_settings(self, doc) -> None:
        """The settings rows of the document's mode, with its values; the other mode's rows hidden."""
        from mesher.levels import UniformSpacing

        from .panels import LAYER_RULES

        settings = doc.settings.for_mode(doc.mode)
        for name, (item, row, widgets) in self.panel.settings.items():
            row.visible = doc.mode in item.modes
            if not row.visible:
                continue
            value = getattr(settings, name)
            if item.kind == "choice":
                widgets[0].selected_index = item.choices.index(value)
            elif item.kind == "layers":
                spacing = isinstance(value, UniformSpacing)
                widgets[0].selected_index = LAYER_RULES.index("spacing (mm)") if spacing else 0
                widgets[1].set_value(value.spacing_mm if spacing else float(getattr(value, "n", 5)))
            elif item.kind == "smoothing":
                widgets[0].int_value = value.iterations
            else:
                widgets[0].set_value(float(value))

    def _sync_widgets(self, state) -> None:
        p = self.panel
        doc = state.document
        for role, (info, visible, opacity) in p.surface_rows.items():
            slot = state.surfaces.get(role)
            if slot is None:
                info.text = f"{role}: none"
                continue
            s = slot.surface
            info.text = (f"{role}: {s.name}  {s.n_points} verts, {s.n_triangles} tris, "
                         f"{s.units}, {s.size_mm:.0f} mm")
            visible.checked = slot.visible
        f = doc.frame
        p.frame_info.text = (f"frame: {f.how}, z = ({f.rotation[2][0]:.2f}, {f.rotation[2][1]:.2f}, "
                             f"{f.rotation[2][2]:.2f})" + ("  - click the nose tip" if self.frame_pick else ""))
        p.mode.selected_index = MODES.index(doc.mode)
        if doc.settings.table in TABLES:
            p.table.selected_index = TABLES.index(doc.settings.table)
        items = [f"{'[x]' if lm.placed else '[ ]'} {lm.name}  {lm.depth_mm:.1f} mm  ({lm.source})"
                 for lm in doc.landmarks]
        if self._changed("landmark_items", tuple(items)):
            p.landmarks.set_items(items)
        if doc.landmarks:
            p.landmarks.selected_index = state.selected
        lm = state.selected_landmark()
        if lm is not None:
            p.depth.set_value(lm.depth_mm)
        placed = len(state.placed_landmarks())
        text = state.virtual_message
        if state.virtual is not None:
            t = np.asarray(state.virtual.thickness_mm, float)
            text = f"virtual surface from {placed} landmarks: {np.nanmin(t):.1f} to {np.nanmax(t):.1f} mm"
            warnings = list(getattr(state.virtual, "warnings", ()) or ())
            if warnings:
                # One line of it; the whole text is in the tooltip.
                text += "\n" + str(warnings[0])[:70] + ("..." if len(str(warnings[0])) > 70 else "")
                p.virtual_info.tooltip = "\n".join(map(str, warnings))
        p.virtual_info.text = text
        p.undo.enabled, p.redo.enabled = state.can_undo(), state.can_redo()
        history = state.history_labels()
        if self._changed("history", tuple(history)):
            p.history.set_items(history)
            p.history.selected_index = state.position
        self._sync_settings(doc)
        busy = state.job is not None
        p.generate.enabled = not busy
        p.cancel.enabled = busy and not state.job.cancel_requested
        p.progress.value = state.job.fraction if busy else (1.0 if state.mesh_result is not None else 0.0)
        p.status.text = (f"{state.job.stage} {100 * state.job.fraction:.0f}%" if busy else state.status)
        names = list(COLOUR_BASE) + sorted(state.quality_metrics)
        if names != p.colour_items:
            p.colour.clear_items()
            for n in names:
                p.colour.add_item(n)
            p.colour_items = names
        if state.colour_by in p.colour_items:
            p.colour.selected_index = p.colour_items.index(state.colour_by)
        p.cut.double_value = state.cut_fraction
        p.show_frame.checked = state.show_frame
        p.worst.enabled = self.controller.worst_metric() is not None and not busy
        p.stale.text = STALE_TEXT if state.mesh_stale else ""
        p.stale.visible = state.mesh_stale
        p.report.text = _report_text(state)
        self.window.set_needs_layout()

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
        self._camera_set = True

    def jump_to_worst(self) -> None:
        """Point the camera at the quality report's worst cells (of the colour
        metric, else skewness) and mark them."""
        state = self.controller.state
        worst = self.controller.worst_cells()
        if not worst:
            return
        centres = np.array([w["centroid_mm"] for w in worst], float)
        target = centres[0]
        spread = float(np.linalg.norm(np.ptp(centres, axis=0))) + 15.0
        z, y = np.asarray(state.document.frame.rotation[2]), np.asarray(state.document.frame.rotation[1])
        self.scene.look_at(target, target + 3.0 * spread * z, y)
        self.scene.center_of_rotation = target
        self._put("worst", geo.markers(centres, 1.2, np.tile([1.0, 0.1, 0.6], (len(centres), 1))),
                  _material(UNLIT))
        metric = self.controller.worst_metric()
        state.status = (f"worst {len(worst)} cells by {metric} (pink): cell {worst[0]['cell']} "
                        f"= {worst[0]['value']:.3g}")
        self.sync(state)

    # --- picking ------------------------------------------------------------------------
    def set_pick_mode(self, on: bool) -> None:
        self.controller.state.pick_mode = "landmark" if on else "off"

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
            view = np.asarray(self.scene.scene.camera.get_view_matrix())
            self.controller.frame_from_pick(hit.point, view_direction(view))
        elif self.controller.state.document.mode == "landmarks":
            self.controller.place(hit)

    def _camera_matrices(self):
        cam = self.scene.scene.camera
        return np.asarray(cam.get_view_matrix()), np.asarray(cam.get_projection_matrix())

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

    def _on_mouse(self, event):
        left = event.is_button_down(gui.MouseButton.LEFT)
        consumed = gui.Widget.EventCallbackResult.CONSUMED
        state = self.controller.state
        if event.type == gui.MouseEvent.Type.BUTTON_DOWN and left:
            if event.is_modifier_down(gui.KeyModifier.CTRL):
                self._click(event.x, event.y)
                return consumed
            picking = self.frame_pick or state.pick_mode == "landmark"
            under = self._landmark_under(event.x, event.y) if picking and not self.frame_pick else None
            if under is not None:
                # Drag the landmark instead of turning the camera.
                self._drag = (under, None)
                self.controller.select(under)
                return consumed
            self._press = (event.x, event.y) if picking else None
        elif event.type == gui.MouseEvent.Type.DRAG and self._drag is not None:
            hit = self.pick_at(event.x, event.y)
            if hit is not None:
                self._drag = (self._drag[0], hit)
                face = state.face_slot().surface
                self._put("drag", geo.markers(hit.point[None], 0.012 * face.size_mm, np.array([[0.2, 0.9, 1.0]])),
                          _material(UNLIT))
                self.scene.force_redraw()
            return consumed
        elif event.type == gui.MouseEvent.Type.BUTTON_UP and self._drag is not None:
            index, hit = self._drag
            self._drag = None
            self._put("drag", None, None)
            if hit is not None:
                self.controller.move_landmark(index, hit)  # one undo step per drag
            return consumed
        elif event.type == gui.MouseEvent.Type.BUTTON_UP and self._press is not None:
            x0, y0 = self._press
            self._press = None
            if abs(event.x - x0) <= CLICK_SLOP_PX and abs(event.y - y0) <= CLICK_SLOP_PX:
                self._click(event.x, event.y)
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

    # --- dialogs ------------------------------------------------------------------------------
    def _file_dialog(self, mode, title, filters, on_done, path=None):
        dlg = gui.FileDialog(mode, title, self.window.theme)
        for ext, text in filters:
            dlg.add_filter(ext, text)
        if path:
            dlg.set_path(str(path))
        dlg.set_on_cancel(self.window.close_dialog)

        def done(chosen):
            self.window.close_dialog()
            on_done(chosen)

        dlg.set_on_done(done)
        self.window.show_dialog(dlg)

    def dialog_open_surface(self) -> None:
        # No drag and drop: Open3D 0.20's Python gui.Window does not expose the
        # C++ Window::OnDragDropped (only O3DVisualizer, a window of its own,
        # handles drops), so files are opened here or on the command line.
        self._file_dialog(gui.FileDialog.OPEN, "Open surface",
                          [(".stl .obj .ply .off .vtk .vtu", "Surfaces"), ("", "All files")],
                          lambda p: self.controller.open_surface(p))

    def dialog_open_session(self) -> None:
        self._file_dialog(gui.FileDialog.OPEN, "Open session", [(".json", "Sessions")],
                          self.controller.open_session)

    def dialog_save_session(self) -> None:
        self._file_dialog(gui.FileDialog.SAVE, "Save session", [(".json", "Sessions")],
                          self.controller.save_session, self.controller.state.session_path)

    def dialog_import_landmarks(self) -> None:
        self._file_dialog(gui.FileDialog.OPEN, "Import landmarks",
                          [(".csv .json .fcsv .pp", "Landmark files"), ("", "All files")],
                          self.controller.import_landmarks)

    def dialog_export_landmarks(self) -> None:
        self._file_dialog(gui.FileDialog.SAVE, "Export landmarks",
                          [(".csv", "CSV"), (".json", "JSON"), (".mrk.json", "3D Slicer"), (".pp", "MeshLab")],
                          self.controller.export_landmarks)

    def dialog_export(self) -> None:
        """Format, file name and face sets, then the controller writes the mesh."""
        state = self.controller.state
        if state.mesh_result is None:
            self.show_error("Export", "No mesh yet: press Generate mesh first.")
            return
        em = self.em
        formats = self.controller.backend.export_formats()
        dlg = gui.Dialog("Export mesh")
        box = gui.Vert(0.4 * em, gui.Margins(em, em, em, em))
        box.add_child(gui.Label("Export mesh"))
        combo = gui.Combobox()
        for name, description, _ in formats:
            combo.add_item(name)
        box.add_child(gui.Horiz(0.3 * em))
        box.add_child(combo)
        name_edit = gui.TextEdit()
        default = Path.cwd() / ("mesh" + (formats[0][2][0] if formats else ".msh"))
        name_edit.text_value = str(default)
        box.add_child(gui.Label("file name"))
        box.add_child(name_edit)

        def on_format(text, i):
            stem = Path(name_edit.text_value).with_suffix("")
            if stem.suffix == ".mrk":
                stem = stem.with_suffix("")
            name_edit.text_value = str(stem) + formats[i][2][0]

        combo.set_on_selection_changed(on_format)
        box.add_child(gui.Label("sets to include"))
        checks = {}
        for set_name in state.mesh_result.mesh.face_sets:
            cb = gui.Checkbox(set_name)
            cb.checked = True
            checks[set_name] = cb
            box.add_child(cb)
        row = gui.Horiz(0.4 * em)
        ok, cancel = gui.Button("Export"), gui.Button("Cancel")

        def do_export():
            self.window.close_dialog()
            fmt = formats[combo.selected_index][0] if formats else None
            self.controller.export(name_edit.text_value, fmt, [n for n, cb in checks.items() if cb.checked])

        ok.set_on_clicked(do_export)
        cancel.set_on_clicked(self.window.close_dialog)
        row.add_stretch()
        row.add_child(ok)
        row.add_child(cancel)
        box.add_child(row)
        dlg.add_child(box)
        self.window.show_dialog(dlg)

    def ask_restore(self, data: dict) -> None:
        """Offer to bring back the autosave of an earlier run."""
        em = self.em
        placed = sum(1 for lm in data.get("landmarks", []) if lm.get("triangle", -1) >= 0)
        dlg = gui.Dialog("Restore")
        box = gui.Vert(0.5 * em, gui.Margins(em, em, em, em))
        box.add_child(gui.Label(f"An earlier run left unsaved work ({placed} landmarks placed).\nRestore it?"))
        row = gui.Horiz(0.4 * em)
        yes, no = gui.Button("Restore"), gui.Button("Discard")

        def restore():
            self.window.close_dialog()
            self.controller.restore_autosave(data)
            self._camera_set = False
            self.sync(self.controller.state)

        def discard():
            self.window.close_dialog()
            self.controller.clear_autosave()

        yes.set_on_clicked(restore)
        no.set_on_clicked(discard)
        row.add_stretch()
        row.add_child(yes)
        row.add_child(no)
        box.add_child(row)
        dlg.add_child(box)
        self.window.show_dialog(dlg)

    # --- tick: first frame and the test hook -----------------------------------------------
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
                 "undo": p.undo, "redo": p.redo, "landmarks": p.landmarks, "delete": p.delete, "cut": p.cut}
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
            "status": state.status,
            "last_error": state.last_error,
            "first_frame_s": self.first_frame_s,
            "ticks": self.ticks,
            "widgets": self.widget_rects(),
            "landmark_pixels": {str(k): v for k, v in self.landmark_pixels().items()},
            "pid": os.getpid(),
        }
        try:
            write_json_atomic(path, data)
        except OSError:
            pass


def _report_text(state) -> str:
    """The mesh's counts and the quality report's table for the panel."""
    if state.mesh_result is None:
        return ""
    mesh = state.mesh_result.mesh
    head = "\n".join([f"{mesh.n_cells} wedges, {mesh.n_points} nodes, face sets: {', '.join(mesh.face_sets)}",
                      *mesh_report_lines(state.mesh_result.report)])
    if not state.quality_report:
        return head
    return head + "\n" + quality_table(state.quality_report, state.document.mode)
