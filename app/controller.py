"""Handlers: each changes the state, calls ``mesher`` (through the backend),
then calls the view's one ``sync(state)``.

The view is any object with ``sync(state)``, ``show_error(title, message)``,
``post(fn)`` (run ``fn`` on the main thread) and optionally ``ask_restore(fn)``.
:class:`NullView` does all of that without a window, for tests and scripts.
Long work runs in a worker thread started by :meth:`Controller.generate`; its
progress and result come back through ``view.post``.

:class:`Controller` is the union of the handler groups of :mod:`app.handlers`
(landmarks, the painted tissue region, sessions, the mesh) with those of the inputs, the mode, the
settings, the frame and the history, which are here.

Errors: a :class:`~mesher.errors.MesherError` is bad input and its message
box says what to change. A :class:`~mesher.errors.InternalError` (and any
unexpected exception of the meshing worker) is a bug: its message box says so
and asks for a report. Neither changes the document, so the work is kept.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from mesher.errors import MesherError
from mesher.session import SESSION_SUFFIX
from mesher.surface import units_label

#: Landmark files a typed path opens as such (a ``.json`` is one unless it is a session).
LANDMARK_SUFFIXES = (".csv", ".fcsv", ".pp")

from .handlers.base import BUG_NOTE, NullView
from .handlers.landmarks import LandmarkHandlers
from .handlers.mesh import MeshHandlers
from .handlers.region import RegionHandlers, without_paint
from .handlers.sessions import SessionHandlers
from .state import MODES, AppState, Frame, SurfaceSlot

__all__ = ["BUG_NOTE", "Controller", "NullView"]


class Controller(LandmarkHandlers, RegionHandlers, SessionHandlers, MeshHandlers):
    """The application's handlers.

    Parameters
    ----------
    state : AppState
    backend : MesherBackend or a stand-in with the same methods
    view : object, optional
        Defaults to :class:`NullView`.
    threaded : bool
        Run :meth:`generate` in a worker thread (the GUI) or inline (tests).
    """

    def __init__(self, state: AppState, backend, view=None, threaded: bool = True):
        self.state = state
        self.backend = backend
        self.view = view or NullView()
        self.threaded = threaded
        self._init_worker()

    # --- inputs -----------------------------------------------------------------
    def open_demo(self) -> None:
        """Load the built-in demo (face and cup) with the template's landmarks."""
        surfaces = self.backend.demo_surfaces()
        self.state.surfaces = {role: SurfaceSlot(s, role) for role, s in surfaces.items()}
        landmarks = self.backend.template_landmarks(self.state.document.settings.template,
                                                    self.state.document.settings.table)
        self.state.reset_history(dataclasses.replace(self.state.document, landmarks=landmarks))
        self.state.status = "demo case"
        self.refresh_virtual()
        self.view.sync(self.state)

    def new_document(self) -> None:
        """An empty document: no surfaces, the template's landmarks unplaced, the
        mode and settings kept; a new history, no session file."""
        state = self.state
        state.surfaces = {}
        state.session_path = None
        state.drop_results()
        state.reset_history(dataclasses.replace(without_paint(state.document), landmarks=self._template_or_empty()))
        state.status = "new document: open a surface"
        self.refresh_virtual()
        self.view.sync(state)

    def close_surface(self, role: str) -> bool:
        """Take the surface of ``role`` out of the document (landmarks on a closed
        face are unplaced and its painted region dropped: they named its
        triangles); a new history, as on opening."""
        state = self.state
        if role not in state.surfaces:
            return False
        del state.surfaces[role]
        state.drop_results()
        if role == "surface1":
            unplaced = tuple(dataclasses.replace(lm, triangle=-1) for lm in state.landmarks)
            state.reset_history(dataclasses.replace(without_paint(state.document), landmarks=unplaced), saved=False)
        state.status = f"closed {role}"
        self._after_edit()
        return True

    def open_surface(self, path, role: str | None = None, units: str = "mm") -> bool:
        """Read a surface file into ``role`` (default: :meth:`AppState.default_open_role`)."""
        ok, surface = self._attempt("Open surface", lambda: self.backend.read_surface(path, units),
                                    failed="Cannot open surface")
        if not ok:
            return False
        role = role or self.state.default_open_role()
        self.state.surfaces[role] = SurfaceSlot(surface, role)
        if role == "surface1":
            # Landmarks and the painted region name triangles of the old face: they no longer apply.
            cleared = tuple(dataclasses.replace(lm, triangle=-1) for lm in self.state.landmarks)
            if not self.state.landmarks:
                cleared = self._template_or_empty()
            self.state.reset_history(dataclasses.replace(without_paint(self.state.document), landmarks=cleared),
                                     saved=False)
        self.state.drop_results()
        warnings = getattr(getattr(surface, "cleanup", None), "warnings", ())
        if warnings:
            # E.g. a size no head has: the file is likely in other units (the status line says so).
            self.state.status = f"warning: {warnings[0]}"
        self._after_edit()
        return True

    def open_path(self, text: str, role: str | None = None) -> bool:
        """Open a typed or pasted path by what it names: a session (``.pentamesh``,
        or a ``.json`` holding a pentamesh session), a landmark file (``.csv``, ``.fcsv``,
        ``.pp``, ``.mrk.json`` or a pentamesh landmark ``.json``), else a surface
        into ``role`` (the File section's path field: the file dialogs have none)."""
        path = Path(str(text).strip().strip("'\"")).expanduser()
        if not str(path) or not path.is_file():
            self._show_error("Open failed", f"{path}: no such file; expected a surface, a session or a landmark file")
            return False
        name = path.name.lower()
        if name.endswith(".mrk.json") or path.suffix.lower() in LANDMARK_SUFFIXES:
            return self.import_landmarks(path)
        if path.suffix.lower() == SESSION_SUFFIX:
            return self.open_session(path)
        if path.suffix.lower() == ".json":
            return self.open_session(path) if _is_session(path) else self.import_landmarks(path)
        return self.open_surface(path, role=role)

    def set_surface_units(self, role: str, units: str) -> bool:
        """Read ``role``'s file again in other units: ``mm``, ``cm``, ``m`` or the
        millimetres per file unit (the Surfaces section's units field and its
        one-click fix for a size no head has).

        Landmarks on a re-read face keep their triangles and barycentric
        weights, so they stay where they were on the face, and the painted
        tissue region its triangles; a new history starts, as on opening a surface.
        """
        slot = self.state.surfaces.get(role)
        if slot is None:
            return False
        source = getattr(slot.surface, "source", None)
        if not source:
            self._show_error("Change units failed", f"{role} was not read from a file; it has no units to change")
            return False
        ok, surface = self._attempt("Change units", lambda: self.backend.read_surface(source, str(units).strip()),
                                    failed="Change units failed")
        if not ok:
            return False
        self.state.surfaces[role] = dataclasses.replace(slot, surface=surface)
        if role == "surface1":
            same = np.array_equal(surface.triangles, slot.surface.triangles)
            document = self.state.document if same else without_paint(self.state.document)
            self.state.reset_history(dataclasses.replace(document, landmarks=self._moved_with(surface, slot.surface)),
                                     saved=False)
        self.state.drop_results()
        warnings = surface.cleanup.warnings
        self.state.status = f"warning: {warnings[0]}" if warnings else (
            f"{surface.name} read in {units_label(surface.units)}: {surface.size_mm:.0f} mm across")
        self._after_edit()
        return True

    def _moved_with(self, surface, old) -> tuple:
        """The landmarks on ``surface``, re-read from the file of ``old``: the same
        triangles and weights when the triangles are the same, else unplaced."""
        same = np.array_equal(surface.triangles, old.triangles)
        moved = []
        for lm in self.state.landmarks:
            if lm.placed and same:
                corners = surface.points[surface.triangles[lm.triangle]]
                point = tuple(float(v) for v in np.asarray(lm.barycentric) @ corners)
                moved.append(dataclasses.replace(lm, point=point))
            else:
                moved.append(dataclasses.replace(lm, triangle=-1))
        return tuple(moved)

    def _template_or_empty(self) -> tuple:
        s = self.state.document.settings
        try:
            return self.backend.template_landmarks(s.template, s.table)
        except (MesherError, ImportError):
            return ()

    def set_surface_view(self, role: str, visible: bool | None = None, opacity: float | None = None) -> None:
        """Visibility and opacity (view settings, not undone)."""
        slot = self.state.surfaces[role]
        if visible is not None:
            slot.visible = bool(visible)
        if opacity is not None:
            slot.opacity = float(np.clip(opacity, 0.0, 1.0))
        self.view.sync(self.state)

    def set_show(self, what: str, on: bool) -> None:
        """Show or hide "frame", "virtual" or "mesh" (view settings, not undone)."""
        if what not in ("frame", "virtual", "mesh"):
            raise ValueError(f"show {what!r}; expected frame, virtual or mesh")
        setattr(self.state, f"show_{what}", bool(on))
        self.view.sync(self.state)

    # --- mode, settings, frame --------------------------------------------------
    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}; expected one of {MODES}")
        self._edit(f"mode: {mode}", mode=mode)

    def set_setting(self, name: str, value) -> None:
        """Change one field of the current mode's mesh settings (MeshSettings or TissueSettings)."""
        doc = self.state.document
        current = doc.settings.for_mode(doc.mode)
        if getattr(current, name) == value:
            return
        try:
            changed = current.replace(**{name: value})
        except MesherError as exc:
            self._error("Setting refused", exc)
            return
        self._edit(f"{name} = {_label(value)}", settings=doc.settings.with_mode(doc.mode, changed))

    def set_smoothing_iterations(self, iterations: int) -> None:
        """Smoothing iterations of the current mode (0: off)."""
        self._set_smoothing(iterations=int(iterations))

    def set_smoothing_method(self, method: str) -> None:
        """The current mode's smoothing method: "quality" (no cell more skewed) or the paper's "taubin"."""
        self._set_smoothing(method=str(method))

    def _set_smoothing(self, **change) -> None:
        current = self.state.document.settings.for_mode(self.state.document.mode).smoothing
        try:
            smoothing = dataclasses.replace(current, **change)
        except MesherError as exc:
            self._error("Setting refused", exc)
            return
        self.set_setting("smoothing", smoothing)

    def frame_by_pca(self) -> None:
        slot = self.state.face_slot()
        if slot is None:
            return
        points = [s.surface.points for s in self.state.surfaces.values()]
        self._edit("frame: PCA", frame=self.backend.pca_frame(np.vstack(points)))

    def frame_from_pick(self, point, view_dir) -> None:
        """Frame at a picked point (the nose tip), z toward the viewer."""
        frame = self.backend.frame_from_view(np.asarray(point, float), -np.asarray(view_dir, float))
        self._edit("frame: nose tip + view", frame=frame)

    def reset_frame(self) -> None:
        self._edit("frame: identity", frame=Frame())

    # --- history -------------------------------------------------------------------
    def undo(self) -> None:
        if self.state.undo() is not None:
            self._after_edit()

    def redo(self) -> None:
        if self.state.redo() is not None:
            self._after_edit()


def _label(value) -> str:
    """A settings value as the history shows it."""
    if hasattr(value, "describe"):
        return ", ".join(f"{k} {v}" for k, v in value.describe().items() if k != "rule" and v is not None)
    if hasattr(value, "iterations"):
        return f"{value.iterations} iterations"
    return f"{value}"


def _is_session(path: Path) -> bool:
    """Whether a ``.json`` file is a pentamesh session (else a landmark file)."""
    import json

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return True  # opening it as a session gives the message that names the problem
    return isinstance(data, dict) and data.get("format") == "pentamesh-session"
