"""The main window's dialogs: open and save files, export the mesh (format,
file name, face sets), offer to restore an earlier run's autosave and ask
before closing with unsaved changes. Each hands what the user chose to the
controller."""

from __future__ import annotations

from pathlib import Path

import open3d.visualization.gui as gui

from mesher.session import SESSION_SUFFIX


class Dialogs:
    """Dialogs of :class:`~app.view.window.MainWindow`.

    Uses the window's ``window`` (the gui.Window), ``em``, ``controller``,
    ``show_error`` and ``sync``.
    """

    #: The open dialog's name ("" when none) and its buttons by label, for the test hook.
    dialog_name: str = ""
    dialog_buttons: dict = {}
    #: The last export's file name and format index (the next export starts from them).
    last_export: tuple | None = None

    def _show(self, dlg, name: str, buttons: dict | None = None) -> None:
        self.dialog_name, self.dialog_buttons = name, dict(buttons or {})
        self.window.show_dialog(dlg)

    def _close(self) -> None:
        self.dialog_name, self.dialog_buttons = "", {}
        self.window.close_dialog()

    def _message_dialog(self, name: str, title: str, text: str, choices) -> None:
        """A dialog with ``text`` and a row of buttons; ``choices`` are
        (label, function) pairs, each button closes the dialog and calls its function."""
        em = self.em
        dlg = gui.Dialog(title)
        box = gui.Vert(0.5 * em, gui.Margins(em, em, em, em))
        box.add_child(gui.Label(text))
        row = gui.Horiz(0.4 * em)
        row.add_stretch()
        buttons = {}
        for label, fn in choices:
            button = gui.Button(label)

            def clicked(fn=fn):
                self._close()
                fn()

            button.set_on_clicked(clicked)
            buttons[label] = button
            row.add_child(button)
        box.add_child(row)
        dlg.add_child(box)
        self._show(dlg, name, buttons)

    def _file_dialog(self, mode, title, filters, on_done, path=None):
        dlg = gui.FileDialog(mode, title, self.window.theme)
        for ext, text in filters:
            dlg.add_filter(ext, text)
        if path:
            dlg.set_path(str(path))
        dlg.set_on_cancel(self._close)

        def done(chosen):
            self._close()
            on_done(chosen)

        dlg.set_on_done(done)
        self._show(dlg, title)

    def dialog_open_surface(self) -> None:
        # No drag and drop: Open3D 0.20's Python gui.Window does not expose the
        # C++ Window::OnDragDropped (only O3DVisualizer, a window of its own,
        # handles drops), so files are opened here or on the command line.
        self._file_dialog(gui.FileDialog.OPEN, "Open surface",
                          [(".stl .obj .ply .off .vtk .vtu", "Surfaces"), ("", "All files")],
                          lambda p: self.controller.open_surface(p, role=self.chosen_open_role()))

    def chosen_open_role(self) -> str:
        """The role the File section's "as" box names (surface1 or surface2)."""
        from .panels import OPEN_ROLES

        return list(OPEN_ROLES)[max(0, self.panel.open_role.selected_index)]

    def dialog_open_session(self) -> None:
        self._file_dialog(gui.FileDialog.OPEN, "Open session",
                          [(SESSION_SUFFIX, f"Sessions ({SESSION_SUFFIX})"), ("", "All files (older .json sessions)")],
                          self.controller.open_session)

    def dialog_save_session(self, then=None) -> None:
        """Choose a file and save the session; ``then()`` runs after a save that worked."""
        def save(path):
            if self.controller.save_session(path) and then is not None:
                then()

        self._file_dialog(gui.FileDialog.SAVE, "Save session", [(SESSION_SUFFIX, f"Sessions ({SESSION_SUFFIX})")], save,
                          self.controller.state.session_path)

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
        last_name, last_format = self.last_export or (str(default), 0)
        name_edit.text_value = last_name
        combo.selected_index = last_format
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
            self._close()
            self.last_export = (name_edit.text_value, combo.selected_index)
            fmt = formats[combo.selected_index][0] if formats else None
            self.controller.export(name_edit.text_value, fmt, [n for n, cb in checks.items() if cb.checked])

        ok.set_on_clicked(do_export)
        cancel.set_on_clicked(self._close)
        row.add_stretch()
        row.add_child(ok)
        row.add_child(cancel)
        box.add_child(row)
        dlg.add_child(box)
        self._show(dlg, "Export mesh", {"Export": ok, "Cancel": cancel})

    def ask_restore(self, data: dict) -> None:
        """Offer to bring back the autosave of an earlier run."""
        placed = sum(1 for lm in data.get("landmarks", []) if lm.get("triangle", -1) >= 0)

        def restore():
            self.controller.restore_autosave(data)

        self._message_dialog("Restore", "Restore",
                             f"An earlier run left unsaved work ({placed} landmarks placed).\nRestore it?",
                             [("Restore", restore), ("Discard", self.controller.clear_autosave)])

    def ask_close(self, close) -> None:
        """Closing with unsaved changes: save them first, close without them, or stay.

        Parameters
        ----------
        close : callable
            Closes the window for good (the caller's; called after a save that
            worked, or on "Close without saving").
        """
        self._ask_unsaved("closing", "Close without saving", close, clear_autosave=True)

    def ask_new_document(self) -> None:
        """A new empty document, asking first when the changes are not saved."""
        if not self.controller.state.dirty:
            self.controller.new_document()
            return
        self._ask_unsaved("starting a new document", "Discard them", self.controller.new_document)

    def _ask_unsaved(self, before: str, discard_label: str, action, clear_autosave: bool = False) -> None:
        """Unsaved changes before ``action``: Save... (then ``action``), ``discard_label``
        (``action`` without saving), or Cancel."""
        state = self.controller.state

        def discard():
            if clear_autosave:
                self.controller.clear_autosave()
            action()

        where = state.session_path.name if state.session_path else "a session file"
        placed = len(state.placed_landmarks())
        self._message_dialog("Unsaved changes", "Unsaved changes",
                             f"The changes are not saved ({placed} landmark{'' if placed == 1 else 's'} placed).\n"
                             f"Save them to {where} before {before}?",
                             [("Save...", lambda: self.dialog_save_session(then=action)),
                              (discard_label, discard), ("Cancel", lambda: None)])
