"""Timing, progress and cancellation between the stages of a mesher."""

from __future__ import annotations

import time
from typing import Callable

from .errors import MesherError


class Cancelled(MesherError):
    """The user cancelled meshing; nothing was produced."""


class StageClock:
    """Records seconds per stage, reports progress and honours Cancel.

    Parameters
    ----------
    progress : callable, optional
        ``progress(fraction, stage)``, called after each stage.
    cancel : callable, optional
        Checked after each stage; when it returns True, :class:`Cancelled` is raised.
    """

    def __init__(self, progress: Callable[[float, str], None] | None = None,
                 cancel: Callable[[], bool] | None = None):
        self.seconds: dict[str, float] = {}
        self._progress = progress
        self._cancel = cancel
        self._clock = time.perf_counter()

    def __call__(self, name: str, fraction: float) -> None:
        now = time.perf_counter()
        self.seconds[name] = round(now - self._clock, 6)
        self._clock = now
        if self._progress is not None:
            self._progress(fraction, name)
        if self._cancel is not None and self._cancel():
            raise Cancelled("meshing was cancelled")

    def checkpoint(self) -> None:
        """Raise :class:`Cancelled` if Cancel was pressed (for long stages, between their steps)."""
        if self._cancel is not None and self._cancel():
            raise Cancelled("meshing was cancelled")
