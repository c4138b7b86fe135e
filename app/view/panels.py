"""The side panel: widgets and layout only; every callback goes to the
controller, and :meth:`Panel.sync` fills the widgets from the state."""

from __future__ import annotations

import numpy as np
import open3d.visualization.gui as gui

from mesher.levels import UniformCount, UniformSpacing
from mesher.smooth import SMOOTHING_METHODS
from mesher.surface import units_label

from ..state import MODE_LABELS, MODES, setting_fields
from .legend import Legend
from .report import fit_width, mesh_report_lines, quality_table

TABLES = ("ttable2023", "rhine1983")
COLOUR_BASE = ("layer", "zone")
#: The scroll bar's width (em), kept clear of the panel's text.
SCROLLBAR_EM = 0.9
#: Shown (and the mesh dimmed) when the mesh no longer matches the inputs.
STALE_TEXT = "Mesh is out of date (inputs changed): Generate again"


def _button(text, on_click):
    b = gui.Button(text)
    b.horizontal_padding_em = 0.4
    b.vertical_padding_em = 0.1
    b.set_on_clicked(on_click)
    return b


def _suggested_units(state) -> tuple:
    """(role, units) of the first surface whose size is no head's, with the
    units that would make it one; (None, None) when there is none."""
    for role, slot in state.surfaces.items():
        suggestion = getattr(getattr(slot.surface, "cleanup", None), "suggested_units", None)
        if suggestion:
            return role, suggestion
    return None, None


def _row(*widgets, spacing=4):
    row = gui.Horiz(spacing)
    for w in widgets:
        row.add_child(w)
    return row


#: Items of the layer-rule box: the rule and the number its field edits.
LAYER_RULES = ("layers", "spacing (mm)")


def _setting_row(item, c):
    """A row for one settings field; every change goes to ``c.set_setting``.

    Returns
    -------
    row : gui.Horiz
    widgets : tuple
        The editing widgets (a NumberEdit, a Combobox, or for layers the rule
        box and its number).
    """
    if item.kind == "choice":
        box = gui.Combobox()
        for choice in item.choices:
            box.add_item(choice)
        box.set_on_selection_changed(lambda text, i, name=item.name: c.set_setting(name, text))
        return _row(gui.Label(item.label), box), (box,)
    if item.kind == "layers":
        rule = gui.Combobox()
        for text in LAYER_RULES:
            rule.add_item(text)
        value = gui.NumberEdit(gui.NumberEdit.DOUBLE)
        value.set_limits(0.05, 200.0)

        def layer_rule(index, number):
            return UniformCount(max(1, int(round(number)))) if index == 0 else UniformSpacing(float(number))

        rule.set_on_selection_changed(lambda text, i: c.set_setting("layers", UniformCount(5) if i == 0 else UniformSpacing(1.0)))
        value.set_on_value_changed(lambda v: c.set_setting("layers", layer_rule(rule.selected_index, v)))
        return _row(rule, value), (rule, value)
    number = gui.NumberEdit(gui.NumberEdit.INT if item.kind in ("smoothing", "integer") else gui.NumberEdit.DOUBLE)
    if item.kind == "smoothing":
        number.set_limits(0, 1000)
        number.set_on_value_changed(lambda v: c.set_smoothing_iterations(int(v)))
    elif item.kind == "integer":
        number.set_limits(1, 200)
        number.set_on_value_changed(lambda v, name=item.name: c.set_setting(name, int(v)))
    else:
        number.set_limits(0.01, 100.0)
        number.set_on_value_changed(lambda v, name=item.name: c.set_setting(name, float(v)))
    if item.kind == "smoothing":
        method = gui.Combobox()
        for name in SMOOTHING_METHODS:
            method.add_item(name)
        method.set_on_selection_changed(lambda text, i: c.set_smoothing_method(text))
        method.tooltip = "quality: no cell more skewed than before smoothing; taubin: the paper's pass"
        return _row(gui.Label("smoothing"), number, method), (number, method)
    return _row(gui.Label(item.label), number), (number,)


#: The roles a surface can be opened into, and how the File section names them.
OPEN_ROLES = {"surface1": "face / head / surface 1", "surface2": "respirator / surface 2"}

#: What the surfaces are in each mode without landmarks (the Mode section says it).
MODE_NOTES = {
    "two_surfaces": "surface 1 below, surface 2 above along z;\nthe volume between them is meshed",
    "cfd": "surface 1 the head, surface 2 the respirator:\ndeadspace, medium and outside air zones",
}


class Panel:
    """All widgets of the side panel, built once, one section at a time;
    :meth:`sync` (called by :meth:`MainWindow.sync`) fills them.

    Parameters
    ----------
    em : float
        Font size (pixels) of the window's theme.
    window : MainWindow
        Gives the dialogs (open, save, export).
    controller : app.controller.Controller
    """

    def __init__(self, em: float, window, controller):
        self.em = em
        m = 0.4 * em
        # Room on the right for the scroll bar: text wrapped to the panel ran under it.
        self.root = gui.ScrollableVert(0.25 * em, gui.Margins(m, m, m + SCROLLBAR_EM * em, m))
        #: The collapsable sections by title's first word ("File", "Surfaces", ...).
        self.sections: dict = {}
        self._items: dict = {}  # the list views' items as last set
        for build in (self._file_section, self._surfaces_section, self._landmarks_section,
                      self._history_section, self._mesh_section):
            self._add_section(build(window, controller))

    def _keep(self, name: str, widget):
        """``widget``, kept as ``self.<name>`` (the test hook finds it there)."""
        setattr(self, name, widget)
        return widget

    def _section(self, title: str):
        m = 0.4 * self.em
        return gui.CollapsableVert(title, 0.2 * self.em, gui.Margins(m, 0, 0, 0))

    def _file_section(self, w, c):
        """New document; open a surface (into the role chosen beside it) or close it; open or save a
        session; export the mesh; paste a path to open."""
        box = self._section("File")
        self.open_role = gui.Combobox()
        for label in OPEN_ROLES.values():
            self.open_role.add_item(label)
        box.add_child(_row(_button("New", w.ask_new_document), _button("Open surface...", w.dialog_open_surface),
                           gui.Label("as"), self.open_role))
        box.add_child(_row(_button("Close surface", lambda: c.close_surface(w.chosen_open_role())),
                           _button("Open session...", w.dialog_open_session),
                           _button("Save session...", w.dialog_save_session)))
        # The file dialogs have no field to paste a path into: this row does.
        self.path = gui.TextEdit()
        self.path.placeholder_text = "or paste a path to open"
        self.path.tooltip = "a surface (into the role chosen above), a session or a landmark file; Enter opens it"
        self.path.set_on_value_changed(lambda text: self._open_typed(c, w, text))
        box.add_child(_row(self._keep("export", _button("Export mesh...", w.dialog_export)), self.path))
        # One click for a scan in other units (the Surfaces section has a units field per surface).
        self.fix_units = _button("", lambda: self._use_suggested_units(c))
        self.fix_units.visible = False
        box.add_child(self.fix_units)
        return box

    def _surfaces_section(self, w, c):
        """Each surface's name, counts, visibility and opacity; the frame and how to set it."""
        box = self._section("Surfaces and frame")
        # Closed at start so that Generate stays in view on a 900-pixel window.
        box.set_is_open(False)
        self.surface_rows = {}
        #: Per role: the units field.
        self.units_rows = {}
        for role in ("surface1", "surface2"):
            info = gui.Label(f"{role}: none")
            visible = gui.Checkbox("visible")
            visible.checked = True
            visible.set_on_checked(lambda on, r=role: c.set_surface_view(r, visible=on))
            opacity = gui.Slider(gui.Slider.DOUBLE)
            opacity.set_limits(0.1, 1.0)
            opacity.double_value = 1.0
            opacity.set_on_value_changed(lambda v, r=role: c.set_surface_view(r, opacity=v))
            units = gui.TextEdit()
            units.tooltip = "mm, cm, m, or the millimetres per unit of the file (25.4 for inches); Enter re-reads it"
            units.set_on_value_changed(lambda text, r=role: c.set_surface_units(r, text))
            box.add_child(info)
            box.add_child(_row(visible, gui.Label("units"), units))
            box.add_child(_row(gui.Label("opacity"), opacity))
            self.surface_rows[role] = (info, visible, opacity)
            self.units_rows[role] = units
        self.frame_info = gui.Label("frame: identity")
        box.add_child(self.frame_info)
        self.show_frame = gui.Checkbox("show the frame's axes (x red, y green, z blue)")
        self.show_frame.checked = True
        self.show_frame.set_on_checked(lambda on: c.set_show("frame", on))
        box.add_child(self.show_frame)
        self.pick_frame = _button("Pick nose tip", w.start_frame_pick)
        box.add_child(_row(gui.Label("frame:"), _button("PCA", c.frame_by_pca), self.pick_frame,
                           _button("Reset", c.reset_frame)))
        return box

    def _landmarks_section(self, w, c):
        """The mode; in surface + landmarks mode also the depth table, the
        landmark list, its depth, landmark files and the virtual surface's
        thickness (hidden in the other modes, which use no landmarks)."""
        box = self._section("Mode and landmarks")
        self.mode = gui.Combobox()
        for mode in MODES:
            self.mode.add_item(MODE_LABELS[mode])
        self.mode.set_on_selection_changed(lambda text, i: c.set_mode(MODES[i]))
        box.add_child(_row(gui.Label("mode"), self.mode))
        self.table = gui.Combobox()
        for name in TABLES:
            self.table.add_item(name)
        self.table.set_on_selection_changed(lambda text, i: c.set_table(text))
        self.landmarks = gui.ListView()
        self.landmarks.set_max_visible_items(9)
        self.landmarks.set_on_selection_changed(lambda text, double, lv=self.landmarks: c.select(lv.selected_index))
        self.pick_mode = gui.Checkbox("pick mode: a click places the selected landmark")
        self.pick_mode.checked = True
        self.pick_mode.set_on_checked(w.set_pick_mode)
        self.depth = gui.NumberEdit(gui.NumberEdit.DOUBLE)
        self.depth.set_limits(0.0, 100.0)
        self.depth.decimal_precision = 2
        self.depth.set_on_value_changed(c.set_depth)
        self.delete = _button("Delete", c.delete_selected)
        self.virtual_info = gui.Label("")
        # The tissue region's brush: a click or drag on the face paints triangles into (or out of) it.
        self.paint_region = gui.Checkbox("paint region")
        self.paint_region.tooltip = "a click or drag on the face adds the skin under the brush to the tissue region"
        self.paint_region.set_on_checked(lambda on: w.set_brush("add" if on else "off"))
        self.erase_region = gui.Checkbox("erase")
        self.erase_region.tooltip = "the brush takes skin out of the tissue region"
        self.erase_region.set_on_checked(lambda on: w.set_brush("erase" if on else "off"))
        self.brush_radius = gui.NumberEdit(gui.NumberEdit.DOUBLE)
        self.brush_radius.set_limits(0.5, 100.0)
        self.brush_radius.decimal_precision = 1
        self.brush_radius.tooltip = "brush radius (mm)"
        self.brush_radius.set_on_value_changed(w.set_brush_radius)
        self.reset_region = _button("Reset region", c.reset_region)
        self.reset_region.tooltip = "back to the landmarks' hull and the region margin"
        self.thickness_legend = Legend(self.em)
        #: The widgets of surface + landmarks mode only.
        self.landmark_widgets = (
            _row(gui.Label("depth table"), self.table), self.landmarks, self.pick_mode,
            _row(gui.Label("depth (mm)"), self.depth, self.delete),
            _row(_button("Import landmarks...", w.dialog_import_landmarks),
                 _button("Export landmarks...", w.dialog_export_landmarks)),
            _row(self.paint_region, self.erase_region, self.brush_radius, gui.Label("mm"), self.reset_region),
            self.virtual_info)
        for widget in self.landmark_widgets:
            box.add_child(widget)
        # Shown and hidden with the virtual surface (scene.SceneDrawing), in no other mode.
        box.add_child(self.thickness_legend.widget)
        self.mode_note = gui.Label("")
        box.add_child(self.mode_note)
        return box

    def _history_section(self, w, c):
        """Undo, redo and the list of steps."""
        box = self._section("History, newest first (Ctrl+Z / Ctrl+Y)")
        self.undo = _button("Undo", c.undo)
        self.redo = _button("Redo", c.redo)
        box.add_child(_row(self.undo, self.redo))
        self.history = gui.ListView()
        self.history.set_max_visible_items(3)  # newest first: the last edits; Generate stays in view
        box.add_child(self.history)
        return box

    def _mesh_section(self, w, c):
        """Generate and Cancel, the settings of every mode (the others' hidden),
        progress, status, the cut, the colour, the legend and the report."""
        box = self._section("Mesh")
        # Generate first: it stays in view however many settings rows follow.
        self.generate = _button("Generate mesh", c.generate)
        self.cancel = _button("Cancel", c.cancel)
        box.add_child(_row(self.generate, self.cancel))
        self.settings = {}
        for item in setting_fields():
            row, widgets = _setting_row(item, c)
            self.settings[item.name] = (item, row, widgets)
            box.add_child(row)
        # Problem 2's application: press surface 2 (a placed respirator) onto the tissue layer.
        self.press = gui.NumberEdit(gui.NumberEdit.DOUBLE)
        self.press.set_limits(0.1, 20.0)
        self.press.set_value(2.0)
        self.press_button = _button("Press respirator", lambda: self._press(c))
        self.press_button.tooltip = ("CalculiX: surface 2 as a rigid respirator pressed into the tissue layer; "
                                     "the pressure on the skin is shown, the files go to FACE_contact/ "
                                     "beside the session file")
        self.contact_row = _row(self.press_button, gui.Label("by (mm)"), self.press)
        box.add_child(self.contact_row)
        self.progress = gui.ProgressBar()
        box.add_child(self.progress)
        self.status = gui.Label("")
        box.add_child(self.status)
        self.stale = gui.Label("")
        self.stale.text_color = gui.Color(1.0, 0.6, 0.2)
        self.stale.visible = False
        box.add_child(self.stale)
        self.cut = gui.Slider(gui.Slider.DOUBLE)
        self.cut.set_limits(0.0, 1.0)
        self.cut.double_value = 1.0
        self.cut.set_on_value_changed(c.set_cut)
        box.add_child(_row(gui.Label("cut"), self.cut))
        self.colour = gui.Combobox()
        for name in COLOUR_BASE:
            self.colour.add_item(name)
        self.colour_items = list(COLOUR_BASE)
        self.colour.set_on_selection_changed(lambda text, i: c.set_colour_by(text))
        self.worst = _button("Show worst cells", w.jump_to_worst)
        box.add_child(_row(gui.Label("colour by"), self.colour))
        box.add_child(_row(self.worst, _button("Reset view", w.reset_view)))
        self.mesh_legend = Legend(self.em)
        box.add_child(self.mesh_legend.widget)
        self.report = gui.Label("")
        self.report.font_id = w.mono_font
        box.add_child(self.report)
        return box

    def _add_section(self, box) -> None:
        self.sections[box.get_text().split()[0]] = box
        self.root.add_child(box)

    # --- filling the widgets from the state ---------------------------------------
    def sync(self, state, frame_pick: bool = False, worst_available: bool = False, worst_shown: bool = False) -> None:
        """Push ``state`` into every widget.

        Parameters
        ----------
        state : AppState
        frame_pick : bool
            The next click places the frame (the frame line says so).
        worst_available : bool
            The report has a metric for "Show worst cells".
        worst_shown : bool
            The camera is at the worst cells (the button takes it back).
        """
        self._sync_surfaces(state, frame_pick)
        self._sync_open_role(state)
        self._sync_landmarks(state)
        self._sync_history(state)
        self._sync_settings(state.document)
        self._sync_mesh(state, worst_available, worst_shown)

    def _sync_open_role(self, state) -> None:
        """On a change of mode, the role a surface opens into: the face in surface + landmarks
        mode, else the first empty slot (surface 2 when both are full). The user's choice stays otherwise."""
        mode = state.document.mode
        if getattr(self, "_open_role_mode", None) == mode:
            return
        self._open_role_mode = mode
        self.open_role.selected_index = list(OPEN_ROLES).index(state.default_open_role())

    def _set_items(self, key: str, view, items: list) -> bool:
        """Give the list ``view`` its ``items`` when they changed (True then)."""
        if self._items.get(key) == items:
            return False
        self._items[key] = items
        view.set_items(items)
        return True

    def _press(self, c) -> None:
        """Run the contact model; its files go to ``FACE_contact`` beside the session
        file, or in the current folder while the work has no session file."""
        from pathlib import Path

        face = c.state.face_slot()
        name = face.surface.name if face is not None else "face"
        session = c.state.session_path
        folder = Path(session).parent if session is not None else Path.cwd()
        c.contact(self.press.double_value, folder / f"{name}_contact")

    def _open_typed(self, c, w, text: str) -> None:
        """Open the path field's file; the field empties once it is open (so
        that leaving the field does not open it again)."""
        if text.strip() and c.open_path(text, role=w.chosen_open_role()):
            self.path.text_value = ""

    def _use_suggested_units(self, c) -> None:
        role, suggestion = _suggested_units(c.state)
        if suggestion:
            c.set_surface_units(role, suggestion)

    def _sync_surfaces(self, state, frame_pick: bool) -> None:
        for role, (info, visible, opacity) in self.surface_rows.items():
            units = self.units_rows[role]
            slot = state.surfaces.get(role)
            if slot is None:
                info.text = f"{role}: none"
                units.text_value = ""
                continue
            s = slot.surface
            info.text = f"{role}: {s.name}  {s.n_points} verts, {s.n_triangles} tris, {s.size_mm:.0f} mm across"
            units.text_value = str(s.units)
            visible.checked = slot.visible
        role, suggestion = _suggested_units(state)
        self.fix_units.visible = bool(suggestion)
        if suggestion:
            name = state.surfaces[role].surface.name
            self.fix_units.text = f"{name}: size of no head; read it in {units_label(suggestion)}"
        f = state.document.frame
        self.frame_info.text = (f"frame: {f.how}, z = ({f.rotation[2][0]:.2f}, {f.rotation[2][1]:.2f}, "
                                f"{f.rotation[2][2]:.2f})" + ("  - click the nose tip" if frame_pick else ""))
        self.show_frame.checked = state.show_frame

    def _sync_landmarks(self, state) -> None:
        doc = state.document
        self.mode.selected_index = MODES.index(doc.mode)
        for widget in self.landmark_widgets:
            widget.visible = doc.mode == "landmarks"
        self.mode_note.text = MODE_NOTES.get(doc.mode, "")
        self.mode_note.visible = bool(self.mode_note.text)
        if doc.settings.table in TABLES:
            self.table.selected_index = TABLES.index(doc.settings.table)
        items = [f"{'[x]' if lm.placed else '[ ]'} {lm.name}  {lm.depth_mm:.1f} mm  ({lm.source})"
                 for lm in doc.landmarks]
        self._set_items("landmarks", self.landmarks, items)
        if doc.landmarks:
            self.landmarks.selected_index = state.selected
        lm = state.selected_landmark()
        if lm is not None:
            self.depth.set_value(lm.depth_mm)
        self.paint_region.checked = state.brush == "add"
        self.erase_region.checked = state.brush == "erase"
        self.brush_radius.set_value(state.brush_radius_mm)
        tissue = doc.settings.tissue
        self.reset_region.enabled = bool(tissue.region_added or tissue.region_removed)
        placed = len(state.placed_landmarks())
        text = state.virtual_message
        if state.virtual is not None:
            report = state.virtual.report or {}
            t = np.asarray(state.virtual.thickness_mm, float)
            low, high = report.get("min_thickness_mm", np.nanmin(t)), report.get("max_thickness_mm", np.nanmax(t))
            where = " in the landmarks' region" if "region" in report else ""
            text = f"virtual surface from {placed} landmarks: {low:.1f} to {high:.1f} mm{where}"
            warnings = list(getattr(state.virtual, "warnings", ()) or ())
            if warnings:
                # One line of it; the whole text is in the tooltip.
                text += "\n" + str(warnings[0])[:70] + ("..." if len(str(warnings[0])) > 70 else "")
                self.virtual_info.tooltip = "\n".join(map(str, warnings))
        self.virtual_info.text = text

    def _sync_history(self, state) -> None:
        self.undo.enabled, self.redo.enabled = state.can_undo(), state.can_redo()
        # Newest first: the list shows its first rows, so the last edit stays in view.
        labels = state.history_labels()[::-1]
        if self._set_items("history", self.history, labels):
            self.history.selected_index = len(labels) - 1 - state.position

    def _sync_settings(self, doc) -> None:
        """The settings rows of the document's mode, with its values; the other mode's rows hidden."""
        settings = doc.settings.for_mode(doc.mode)
        for name, (item, row, widgets) in self.settings.items():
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
                widgets[1].selected_index = SMOOTHING_METHODS.index(value.method)
            else:
                widgets[0].set_value(float(value))

    def _sync_mesh(self, state, worst_available: bool, worst_shown: bool = False) -> None:
        busy = state.job is not None
        self.generate.enabled = not busy
        self.contact_row.visible = state.document.mode == "landmarks"
        self.press_button.enabled = not busy and "surface2" in state.surfaces and len(state.placed_landmarks()) >= 3
        self.cancel.enabled = busy and not state.job.cancel_requested
        self.progress.value = state.job.fraction if busy else (1.0 if state.mesh_result is not None else 0.0)
        self.status.text = (f"{state.job.stage} {100 * state.job.fraction:.0f}%" if busy else state.status)
        names = list(COLOUR_BASE) + sorted(state.quality_metrics)
        if names != self.colour_items:
            self.colour.clear_items()
            for n in names:
                self.colour.add_item(n)
            self.colour_items = names
        if state.colour_by in self.colour_items:
            self.colour.selected_index = self.colour_items.index(state.colour_by)
        self.cut.double_value = state.cut_fraction
        self.worst.enabled = (worst_available or worst_shown) and not busy
        self.worst.text = "Back to the view" if worst_shown else "Show worst cells"
        self.stale.text = STALE_TEXT if state.mesh_stale else ""
        self.stale.visible = state.mesh_stale
        self.report.text = report_text(state)
        warnings = list(state.mesh_result.report.warnings) if state.mesh_result is not None else []
        self.report.tooltip = "\n".join(map(str, warnings))


def report_text(state) -> str:
    """The mesh's counts and the quality report's table for the panel."""
    if state.mesh_result is None:
        return ""
    mesh = state.mesh_result.mesh
    head = "\n".join([f"{mesh.n_cells} wedges, {mesh.n_points} nodes, face sets: {', '.join(mesh.face_sets)}",
                      *mesh_report_lines(state.mesh_result.report)])
    if not state.quality_report:
        return fit_width(head)
    return fit_width(head + "\n" + quality_table(state.quality_report, state.document.mode))
