"""Landmark handlers: select, place, move, delete, set a depth, choose a depth
table, import and export landmark files. Each change is one undo step."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from mesher.errors import MesherError
from mesher.tolerances import MAX_TISSUE_DEPTH_MM, TABLE_WARN_SD

from .base import HandlerBase


class LandmarkHandlers(HandlerBase):
    """The landmarks of the face (``surface1``) in surface + landmarks mode."""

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
        if depth > MAX_TISSUE_DEPTH_MM:
            self._error("Depth", ValueError(f"{lm.name}: depth {depth:g} mm; facial soft tissue is at most "
                                            f"{MAX_TISSUE_DEPTH_MM:g} mm deep (a slip, e.g. 500 for 5.00?)"))
            return
        if depth == lm.depth_mm:
            return
        self._replace_landmark(self.state.selected, f"depth {lm.name} = {depth:g} mm",
                               depth_mm=depth, source="user")
        note = beyond_table_note(lm, depth, self.state.document.settings.table, self.backend)
        if note:
            self.state.status = note
            self.view.sync(self.state)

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

    def import_landmarks(self, path) -> bool:
        """Read a landmark file: its landmarks replace those of the same name,
        the others are added after the template's."""
        slot = self.state.face_slot()
        if slot is None:
            self._error("Import landmarks", ValueError("no face surface loaded"))
            return False
        ok, read = self._attempt("Import landmarks",
                                 lambda: self.backend.read_landmarks(path, slot.surface, self.state.document),
                                 (MesherError, OSError))
        if not ok:
            return False
        by_name = {lm.name: lm for lm in read}
        merged = [by_name.pop(lm.name, lm) for lm in self.state.landmarks]
        merged += [lm for lm in read if lm.name in by_name]
        self._edit(f"import {Path(path).name} ({len(read)} landmarks)", landmarks=tuple(merged))
        return True

    def export_landmarks(self, path) -> bool:
        slot = self.state.face_slot()

        def write():
            if slot is None or not self.state.placed_landmarks():
                raise ValueError("no landmarks placed; nothing to export")
            self.backend.write_landmarks(path, slot.surface, self.state.document)

        if not self._attempt("Export landmarks", write, (MesherError, ValueError, OSError))[0]:
            return False
        self.state.status = f"wrote {Path(path).name}"
        self.view.sync(self.state)
        return True


def beyond_table_note(landmark, depth_mm: float, table: str, backend) -> str | None:
    """A warning when a typed depth lies more than TABLE_WARN_SD standard deviations above the table's mean."""
    try:
        mean, sd = backend.table_depth(table, landmark.code)
    except (MesherError, ImportError, OSError):
        return None
    if mean is None or not sd or depth_mm <= mean + TABLE_WARN_SD * sd:
        return None
    return (f"warning: {landmark.name} {depth_mm:g} mm is more than {TABLE_WARN_SD:g} SD above {table} "
            f"({mean:g} +- {sd:g} mm); check it")
