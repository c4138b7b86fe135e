"""Mesh handlers: generate the mesh in a worker thread (progress and result
come back through ``view.post``; Cancel stops it), show it (colour, cut,
worst cells) and export it."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from mesher.errors import MesherError

from ..state import Job
from .base import HandlerBase

#: Progress updates from the worker are posted at most this often (s), so a
#: fast pipeline cannot flood the main thread with redraws.
PROGRESS_INTERVAL_S = 0.1


class Cancelled(Exception):
    """Raised inside the worker when the user pressed Cancel."""


class MeshHandlers(HandlerBase):
    """The mesh of the current document: its worker, its view, its export.

    Attributes
    ----------
    threaded : bool
        Run :meth:`generate` in a worker thread (the GUI) or inline (tests).
    """

    threaded: bool

    def _init_worker(self) -> None:
        """No worker yet; called once by the controller's ``__init__``."""
        self._worker: threading.Thread | None = None
        self._cancel = threading.Event()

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
        self._job_document = document

        def compute(progress):
            result = self.backend.generate(document, surfaces, progress=progress, cancel=self._cancel.is_set)
            if self._cancel.is_set():
                raise Cancelled()
            return (result, *self.backend.quality(result.mesh, cancel=self._cancel.is_set))

        self._run_in_worker("generate", compute, lambda out, exc: self._on_done(*(out or (None, None, None)), exc))

    def contact(self, press_mm: float, folder) -> None:
        """Press surface 2 (a respirator placed on the face) onto the tissue layer by
        ``press_mm`` with CalculiX, off the main thread; the files go to ``folder``
        and the pressure on the skin is shown. Cancel discards the result (ccx
        runs to its end)."""
        state = self.state
        if self.busy:
            return
        if state.document.mode != "landmarks" or "surface2" not in state.surfaces or len(state.placed_landmarks()) < 3:
            self._error("Contact", ValueError("contact needs surface + landmarks mode, 3 or more landmarks placed on "
                                              "the face and a respirator opened as surface 2"))
            return
        document = state.document
        surfaces = {role: slot.surface for role, slot in state.surfaces.items()}

        def compute(progress):
            progress(0.05, "contact: tissue, seal and CalculiX")
            return self.backend.contact(document, surfaces, float(press_mm), folder)

        self._run_in_worker("contact", compute, lambda study, exc: self._on_contact(study, document, exc))

    def _on_contact(self, study, document, exc) -> None:
        state = self.state
        if self._job_ended("Contact", exc):
            return
        if study is None:
            state.status = "contact cancelled"
        else:
            state.contact, state.contact_document = study, document
            r = study.report.get("result") or {}
            state.status = (f"contact: peak {r.get('peak_pressure_kpa', 0):.3g} kPa, area {r.get('contact_area_mm2', 0):.0f} "
                            f"mm^2, force {r.get('press_force_n', 0):.3g} N; files in {study.folder}")
        self.view.sync(state)

    def _run_in_worker(self, name: str, compute, done) -> None:
        """``compute(progress)`` off the main thread (inline without ``threaded``),
        then ``done(result, error)`` on it: ``result`` None after Cancel,
        ``error`` the exception it raised, if any."""
        state = self.state
        state.job = Job(name)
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
                result = compute(progress)
                if self._cancel.is_set():
                    raise Cancelled()
            except Cancelled:
                self.view.post(lambda: done(None, None))
                return
            except Exception as exc:  # shown to the user; the worker must never die silently
                if type(exc).__name__ == "Cancelled" or self._cancel.is_set():
                    self.view.post(lambda: done(None, None))
                else:
                    # Bound now: Python unbinds ``exc`` when the except block ends,
                    # before the main loop runs the posted function.
                    self.view.post(lambda error=exc: done(None, error))
                return
            self.view.post(lambda: done(result, None))

        if self.threaded:
            self._worker = threading.Thread(target=work, name=f"pentamesh-{name}", daemon=True)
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

    def _job_ended(self, what: str, exc) -> bool:
        """The job is over; True when it failed (said to the user: the document
        is untouched, and what is on screen stays)."""
        self.state.job = None
        if exc is None:
            return False
        if isinstance(exc, MesherError):
            self._error(f"{what} failed", exc)
        else:
            self._bug(what, exc)
        return True

    def _on_done(self, result, metrics, report, exc) -> None:
        if self._job_ended("Generate mesh", exc):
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
            if self._job_document.mode == "cfd" and self.state.colour_by == "layer":
                self.state.colour_by = "zone"  # a CFD mesh is read by its zones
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

    # --- export ------------------------------------------------------------------------
    def export(self, path, fmt: str | None, sets) -> bool:
        if self.state.mesh_result is None:
            self._error("Export", ValueError("no mesh yet; press Generate mesh first"))
            return False
        if not self._attempt("Export", lambda: self.backend.export(self.state.mesh_result.mesh, path, fmt, sets))[0]:
            return False
        self.state.status = f"exported {Path(path).name}"
        self.view.sync(self.state)
        return True
