"""Handlers: each changes the state, calls ``mesher`` (through the backend),
then calls the view's one ``sync(state)``.

The view is any object with ``sync(state)``, ``show_error(title, message)``,
``post(fn)`` (run ``fn`` on the main thread) and optionally ``ask_restore(fn)``.
:class:`NullView` does all of that without a window, for tests and scripts.
Long work runs in a worker thread started by :meth:`Controller.generate`; its
progress and result come back through ``view.post``.

Errors: a :class:`~mesher.errors.MesherError` is bad input and its message
box says what to change. A :class:`~mesher.errors.InternalError` (and any
unexpected exception of the meshing worker) is a bug: its message box says so
and asks for a report. Neither changes the document, so the work is kept.
"""

from __future__ import annotations

import dataclasses
import json
import os
import threading
import time
from pathlib import Path

import numpy as np

from mesher.errors import InternalError, MesherError

from .state import MODES, AppState, Frame, Job, SurfaceSlot, write_json_atomic

#: Progress updates from the worker are posted at most this often (s), so a
#: fast pipeline cannot flood the main thread with redraws.
PROGRESS_INTERVAL_S = 0.1

#: Added to the message of an internal error: it is a bug, and the work is safe.
BUG_NOTE = ("This is a bug in pentamesh, not a problem with your input. Your surfaces, landmarks "
            "and settings are kept. Please report it with the session and its input files.")


class NullView:
    """A view without a window: runs posted functions at once, records errors."""

    def __init__(self):
        self.errors: list[tuple[str, str]] = []
        self.syncs = 0

    def sync(self, state) -> None:
        self.syncs += 1

    def show_error(self, title: str, message: str) -> None:
        self.errors.append((title, message))

    def post(self, fn) -> None:
        fn()


class Cancelled(Exception):
    """Raised inside the worker when the user pressed Cancel."""


class Controller:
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
        self._worker: threading.Thread | None = None
        self._cancel = threading.Event()

    # --- plumbing -------------------------------------------------------------
    def _after_edit(self) -> None:
        """Recompute what depends on the document, autosave, redraw."""
        self.refresh_virtual()
        self.autosave()
        self.view.sync(self.state)

    def _edit(self, label: str, **changes) -> None:
        before = self.state.document
        self.state.edit(label, **changes)
        if self.state.document is not before:
            self._after_edit()

    def _error(self, title: str, exc: Exception) -> None:
        """Show bad input (or a refused action): the title and the error's message."""
        self._show_error(title, str(exc))

    def _bug(self, title: str, exc: BaseException) -> None:
        """Show an internal error as a bug, with :data:`BUG_NOTE`; the state is left as it was."""
        what = str(exc) if isinstance(exc, InternalError) else f"{type(exc).__name__}: {exc}"
        self._show_error(f"{title}: internal error", f"{what}\n\n{BUG_NOTE}")

    def _show_error(self, title: str, message: str) -> None:
        self.state.last_error = f"{title}: {message}"
        self.view.show_error(title, message)
        self.view.sync(self.state)

    def sync(self) -> None:
        self.view.sync(self.state)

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

    def open_surface(self, path, role: str | None = None, units: str = "mm") -> bool:
        """Read a surface file into ``role`` (the first free slot by default)."""
        try:
            surface = self.backend.read_surface(path, units)
        except MesherError as exc:
            self._error("Cannot open surface", exc)
            return False
        except InternalError as exc:
            self._bug("Open surface", exc)
            return False
        role = role or ("surface1" if "surface1" not in self.state.surfaces else "surface2")
        self.state.surfaces[role] = SurfaceSlot(surface, role)
        if role == "surface1":
            # Landmarks sit on triangles of the old face: they no longer apply.
            cleared = tuple(dataclasses.replace(lm, triangle=-1) for lm in self.state.landmarks)
            if not self.state.landmarks:
                cleared = self._template_or_empty()
            self.state.reset_history(dataclasses.replace(self.state.document, landmarks=cleared), saved=False)
        self.state.mesh_result = self.state.mesh_document = None
        self._after_edit()
        return True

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
        """Taubin iterations of the current mode's smoothing (0: off)."""
        current = self.state.document.settings.for_mode(self.state.document.mode).smoothing
        try:
            smoothing = dataclasses.replace(current, iterations=int(iterations))
        except MesherError as exc:
            self._error("Setting refused", exc)
            return
        self.set_setting("smoothing", smoothing)

    def set_table(self, table: str) -> None:
        """Choose a depth table; landmarks whose depth came from a table take its depths."""
        try:
            updated = []
            for lm in self.state.landmarks:
                if lm.source in ("user", "import"):
                    updated.append(lm)
                    continue
                depth, sd = self.backend.table_depth(table, lm.code)
                updated.append(lm if depth is None else dataclasses.replace(lm, depth_mm=depth, sd_mm=sd, source=table))
        except (MesherError, ImportError, OSError) as exc:
            self._error("Cannot load depth table", exc)
            return
        settings = dataclasses.replace(self.state.document.settings, table=table)
        self._edit(f"table: {table}", settings=settings, landmarks=tuple(updated))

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

    # --- landmarks ----------------------------------------------------------------
    def select(self, index: int) -> None:
        if 0 <= index < len(self.state.landmarks):
            self.state.selected = index
            self.view.sync(self.state)

    def _replace_landmark(self, index: int, label: str, **changes) -> None:
        lms = list(self.state.landmarks)
        lms[index] = dataclasses.replace(lms[index], **changes)
        self._edit(label, landmarks=tuple(lms))

    def place(self, hit) -> None:
        """Place (or move) the selected landmark at a pick :class:`~app.picking.Hit`.

        Selection then moves on to the next unplaced landmark, so clicking
        around the face places the template in order.
        """
        i = self.state.selected
        if self.state.selected_landmark() is None:
            return
        self.move_landmark(i, hit)
        unplaced = [j for j, other in enumerate(self.state.landmarks) if not other.placed]
        later = [j for j in unplaced if j > i] or unplaced
        if later:
            self.state.selected = later[0]
            self.view.sync(self.state)

    def move_landmark(self, index: int, hit) -> None:
        """Put landmark ``index`` at ``hit`` (a click, or the end of a drag): one
        undo step, snapped to the face as ``mesher.landmarks`` stores it."""
        lm = self.state.landmarks[index]
        verb = "move" if lm.placed else "place"
        triangle, bary, point = self.backend.on_surface(self.state.face_slot().surface, hit.triangle, hit.barycentric)
        self._replace_landmark(index, f"{verb} {lm.name}", triangle=triangle, barycentric=bary, point=point)

    def delete_selected(self) -> None:
        lm = self.state.selected_landmark()
        if lm is not None and lm.placed:
            self._replace_landmark(self.state.selected, f"delete {lm.name}", triangle=-1,
                                   barycentric=(0.0, 0.0, 0.0), point=(0.0, 0.0, 0.0))

    def set_depth(self, depth_mm: float) -> None:
        """Depth of the selected landmark (mm); NaN and negative values are refused."""
        lm = self.state.selected_landmark()
        if lm is None:
            return
        depth = float(depth_mm)
        if not np.isfinite(depth) or depth < 0:
            self._error("Depth", ValueError(f"depth {depth_mm!r} mm; expected a number >= 0"))
            return
        if depth == lm.depth_mm:
            return
        self._replace_landmark(self.state.selected, f"depth {lm.name} = {depth:g} mm",
                               depth_mm=depth, source="user")

    def import_landmarks(self, path) -> bool:
        """Read a landmark file: its landmarks replace those of the same name,
        the others are added after the template's."""
        slot = self.state.face_slot()
        if slot is None:
            self._error("Import landmarks", ValueError("no face surface loaded"))
            return False
        try:
            read = self.backend.read_landmarks(path, slot.surface, self.state.document)
        except (MesherError, OSError) as exc:
            self._error("Import landmarks failed", exc)
            return False
        except InternalError as exc:
            self._bug("Import landmarks", exc)
            return False
        by_name = {lm.name: lm for lm in read}
        merged = [by_name.pop(lm.name, lm) for lm in self.state.landmarks]
        merged += [lm for lm in read if lm.name in by_name]
        self._edit(f"import {Path(path).name} ({len(read)} landmarks)", landmarks=tuple(merged))
        return True

    def export_landmarks(self, path) -> bool:
        slot = self.state.face_slot()
        try:
            if slot is None or not self.state.placed_landmarks():
                raise ValueError("no landmarks placed; nothing to export")
            self.backend.write_landmarks(path, slot.surface, self.state.document)
        except (MesherError, ValueError, OSError) as exc:
            self._error("Export landmarks failed", exc)
            return False
        except InternalError as exc:
            self._bug("Export landmarks", exc)
            return False
        self.state.status = f"wrote {Path(path).name}"
        self.view.sync(self.state)
        return True

    def undo(self) -> None:
        if self.state.undo() is not None:
            self._after_edit()

    def redo(self) -> None:
        if self.state.redo() is not None:
            self._after_edit()

    def refresh_virtual(self) -> None:
        """Rebuild the virtual surface from the placed landmarks (fast, main thread)."""
        state = self.state
        state.virtual, state.virtual_message = None, ""
        slot = state.face_slot()
        if state.document.mode != "landmarks" or slot is None:
            return
        if len(state.placed_landmarks()) < 3:
            state.virtual_message = f"{len(state.placed_landmarks())} landmarks placed; 3 or more make a virtual surface"
            return
        try:
            state.virtual = self.backend.virtual_surface(slot.surface, state.document)
        except (MesherError, ImportError) as exc:
            state.virtual_message = str(exc)
        except InternalError as exc:
            # Recomputed on every edit: a line in the panel, not a message box each time.
            state.virtual_message = f"internal error (a bug; please report it): {exc}"

    # --- meshing (worker thread) -------------------------------------------------
    @property
    def busy(self) -> bool:
        return self.state.job is not None

    def generate(self) -> None:
        """Mesh the current document off the main thread; Cancel stops it."""
        if self.busy:
            return
        state = self.state
        needed = ("surface1",) if state.document.mode == "landmarks" else ("surface1", "surface2")
        missing = [r for r in needed if r not in state.surfaces]
        if missing:
            self._error("Generate mesh", ValueError(f"no {' and '.join(missing)} loaded; open a surface first"))
            return
        document = state.document
        surfaces = {role: slot.surface for role, slot in state.surfaces.items()}
        state.job = Job("generate")
        self._job_document = document
        self._cancel.clear()
        self.view.sync(state)
        last = [0.0]

        def progress(fraction: float, stage: str) -> None:
            if self._cancel.is_set():
                raise Cancelled()
            now = time.monotonic()
            if now - last[0] >= PROGRESS_INTERVAL_S:
                last[0] = now
                self.view.post(lambda: self._on_progress(fraction, stage))

        def work() -> None:
            try:
                result = self.backend.generate(document, surfaces, progress=progress, cancel=self._cancel.is_set)
                if self._cancel.is_set():
                    raise Cancelled()
                metrics, report = self.backend.quality(result.mesh)
            except Cancelled:
                self.view.post(lambda: self._on_done(None, None, None, None))
                return
            except Exception as exc:  # shown to the user; the worker must never die silently
                if type(exc).__name__ == "Cancelled" or self._cancel.is_set():
                    self.view.post(lambda: self._on_done(None, None, None, None))
                else:
                    # Bound now: Python unbinds ``exc`` when the except block ends,
                    # before the main loop runs the posted function.
                    self.view.post(lambda error=exc: self._on_done(None, None, None, error))
                return
            self.view.post(lambda: self._on_done(result, metrics, report, None))

        if self.threaded:
            self._worker = threading.Thread(target=work, name="pentamesh-generate", daemon=True)
            self._worker.start()
        else:
            work()

    def cancel(self) -> None:
        if self.state.job is not None:
            self.state.job.cancel_requested = True
            self._cancel.set()
            self.view.sync(self.state)

    def wait(self, timeout: float | None = None) -> None:
        """Block until the worker ends (scripts and tests)."""
        if self._worker is not None:
            self._worker.join(timeout)

    def _on_progress(self, fraction: float, stage: str) -> None:
        if self.state.job is not None:
            self.state.job.fraction, self.state.job.stage = float(fraction), str(stage)
            self.view.sync(self.state)

    def _on_done(self, result, metrics, report, exc) -> None:
        self.state.job = None
        if exc is not None:
            # The document is untouched and the last mesh (if any) stays on screen.
            if isinstance(exc, MesherError):
                self._error("Generate mesh failed", exc)
            else:
                self._bug("Generate mesh", exc)
            return
        if result is None:
            self.state.status = "mesh cancelled"
        else:
            self.state.mesh_result = result
            self.state.mesh_document = self._job_document
            self.state.quality_metrics = metrics or {}
            self.state.quality_report = report
            self.state.cut_fraction = 1.0
            if self.state.colour_by not in ("layer", "zone", *self.state.quality_metrics):
                self.state.colour_by = "layer"
            self.state.status = f"mesh: {result.mesh.n_cells} wedges, {result.mesh.n_points} nodes"
        self.view.sync(self.state)

    # --- mesh view -------------------------------------------------------------------
    def set_colour_by(self, name: str) -> None:
        self.state.colour_by = name
        self.view.sync(self.state)

    def set_cut(self, fraction: float) -> None:
        self.state.cut_fraction = float(np.clip(fraction, 0.0, 1.0))
        self.view.sync(self.state)

    def worst_metric(self) -> str | None:
        """The metric "Show worst cells" uses: the colour metric, else skewness."""
        report = self.state.quality_report or {}
        metrics = report.get("metrics") or {}
        if self.state.colour_by in metrics:
            return self.state.colour_by
        return "skewness" if "skewness" in metrics else None

    def worst_cells(self) -> list[dict]:
        """The quality report's worst cells of :meth:`worst_metric`, worst first:
        ``[{"cell", "value", "centroid_mm"}, ...]``."""
        metric = self.worst_metric()
        if metric is None or self.state.mesh_result is None:
            return []
        return list(self.state.quality_report["metrics"][metric]["worst_cells"])

    # --- export and sessions -------------------------------------------------------
    def export(self, path, fmt: str | None, sets) -> bool:
        if self.state.mesh_result is None:
            self._error("Export", ValueError("no mesh yet; press Generate mesh first"))
            return False
        try:
            self.backend.export(self.state.mesh_result.mesh, path, fmt, sets)
        except MesherError as exc:
            self._error("Export failed", exc)
            return False
        except InternalError as exc:
            self._bug("Export", exc)
            return False
        self.state.status = f"exported {Path(path).name}"
        self.view.sync(self.state)
        return True

    def save_session(self, path) -> bool:
        """Write the session file (``mesher.session`` format); the title loses its *."""
        try:
            surfaces = {role: slot.surface for role, slot in self.state.surfaces.items()}
            self.backend.save_session(path, self.state.document, surfaces)
        except (MesherError, OSError) as exc:
            self._error("Save session failed", exc)
            return False
        except InternalError as exc:
            self._bug("Save session", exc)
            return False
        self.state.mark_saved(path)
        self.clear_autosave()
        self.state.status = f"saved {Path(path).name}"
        self.view.sync(self.state)
        return True

    def _load(self, path, title: str):
        try:
            return self.backend.load_session(path)
        except (MesherError, OSError) as exc:
            self._error(title, exc)
            return None
        except InternalError as exc:
            self._bug(title.removesuffix(" failed"), exc)
            return None

    def _show_loaded(self, document, surfaces) -> None:
        state = self.state
        state.surfaces = {role: SurfaceSlot(s, role) for role, s in surfaces.items()}
        state.mesh_result, state.mesh_document = None, None
        state.quality_metrics, state.quality_report = {}, None
        unplaced = [i for i, lm in enumerate(document.landmarks) if not lm.placed]
        state.selected = unplaced[0] if unplaced else 0
        self.refresh_virtual()

    def open_session(self, path) -> bool:
        """Open a session file: its surfaces, landmarks, settings and mode; a new history."""
        loaded = self._load(path, "Open session failed")
        if loaded is None:
            return False
        document, surfaces, _ = loaded
        self.state.reset_history(document)
        self.state.mark_saved(path)
        self._show_loaded(document, surfaces)
        self.state.status = f"opened {Path(path).name}"
        self.view.sync(self.state)
        return True

    # --- autosave ----------------------------------------------------------------------
    def autosave(self) -> None:
        """Write the document to the autosave file, as a session (a crash loses no
        landmarks). A document a session cannot hold (no landmark placed in
        surface + landmarks mode) has nothing to lose: the old autosave goes."""
        state = self.state
        path = state.autosave_path
        if path is None:
            return
        if not state.dirty:  # back at the saved document: nothing to lose
            self.clear_autosave()
            return
        extra = {"autosave_of": str(state.session_path) if state.session_path else None}
        surfaces = {role: slot.surface for role, slot in state.surfaces.items()}
        try:
            self.backend.save_session(path, state.document, surfaces, extra=extra)
        except MesherError:
            self.clear_autosave()
        except OSError as exc:
            state.status = f"autosave failed: {exc}"
        except InternalError as exc:
            state.status = f"autosave failed: internal error (a bug; please report it): {exc}"

    def clear_autosave(self) -> None:
        if self.state.autosave_path is not None:
            self.state.autosave_path.unlink(missing_ok=True)

    def pending_autosave(self, path=None) -> dict | None:
        """The autosave an earlier run left (a session file's JSON, with the
        file's folder under ``"_folder"``), or None. ``path`` defaults to the
        state's autosave path."""
        path = Path(path) if path is not None else self.state.autosave_path
        if path is None or not path.is_file():
            return None
        try:
            from mesher.session import load_session

            load_session(path, check_inputs=False)
            data = json.loads(path.read_text(encoding="utf-8"))
        except (MesherError, OSError, ValueError):
            return None
        return {**data, "_folder": str(path.resolve().parent)}

    def restore_autosave(self, data: dict) -> bool:
        """Bring back an autosaved document (from :meth:`pending_autosave`) as
        unsaved work (the title shows *).

        Restored from ``data``, not from the file, which this run's own
        autosave may have replaced since start-up.
        """
        folder = Path(data.get("_folder") or ".")
        copy = folder / f".pentamesh-restore-{os.getpid()}.json"
        try:
            # mesher.session reads files; input paths are relative to the autosave's folder.
            write_json_atomic(copy, {k: v for k, v in data.items() if k != "_folder"})
            loaded = self._load(copy, "Restore failed")
        except OSError as exc:
            self._error("Restore failed", exc)
            return False
        finally:
            copy.unlink(missing_ok=True)
        if loaded is None:
            return False
        document, surfaces, app = loaded
        self.state.reset_history(document, saved=False)
        self.state.history[0] = ("restored from autosave", document)
        self.state.session_path = Path(app["autosave_of"]) if app.get("autosave_of") else None
        self._show_loaded(document, surfaces)
        self.state.status = "restored unsaved work"
        self.autosave()
        self.view.sync(self.state)
        return True


def _label(value) -> str:
    """A settings value as the history shows it."""
    if hasattr(value, "describe"):
        return ", ".join(f"{k} {v}" for k, v in value.describe().items() if k != "rule" and v is not None)
    if hasattr(value, "iterations"):
        return f"{value.iterations} iterations"
    return f"{value}"
