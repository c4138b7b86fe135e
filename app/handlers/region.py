"""Tissue-region handlers: paint triangles into or out of the landmarks' region
with a brush (each stroke one undo step) and reset it to the margin's region.

The painted triangles are the tissue settings' ``region_added`` and
``region_removed`` (indices into the face as read), so undo, sessions,
``pentamesh run`` and a face read again in other units all keep them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mesher.errors import MesherError

from ..state import Document
from .base import HandlerBase


def without_paint(document: Document) -> Document:
    """``document`` with no painted region (its triangles named another face)."""
    tissue = document.settings.tissue
    if not tissue.region_added and not tissue.region_removed:
        return document
    settings = dataclasses.replace(document.settings, tissue=tissue.replace(region_added=(), region_removed=()))
    return dataclasses.replace(document, settings=settings)


class RegionHandlers(HandlerBase):
    """The painted tissue region of surface + landmarks mode."""

    def brush_triangles(self, point, radius_mm: float, erase: bool) -> np.ndarray:
        """(k,) int64: the face triangles a brush of ``radius_mm`` at ``point`` (mm) paints
        (:func:`mesher.tissue_region.brush_triangles`)."""
        slot = self.state.face_slot()
        if slot is None:
            return np.zeros(0, dtype=np.int64)
        landmark_triangles = [lm.triangle for lm in self.state.placed_landmarks()]
        return self.backend.brush_triangles(slot.surface, point, radius_mm, landmark_triangles, erase)

    def paint_stroke(self, triangles, erase: bool = False) -> bool:
        """Add (or, with ``erase``, remove) face triangles to the region: one undo step.

        A stroke that would leave a region the layer cannot lie under (a piece
        without a landmark, skin facing away) is refused with its reason and
        the document is kept.
        """
        triangles = np.unique(np.asarray(triangles, dtype=np.int64))
        doc = self.state.document
        slot = self.state.face_slot()
        if slot is None or not len(triangles) or doc.mode != "landmarks":
            return False
        tissue = doc.settings.tissue
        if tissue.tissue_region != "landmarks":
            self._show_error("Paint region", "the tissue region is the whole face; choose Tissue region "
                                             "'landmarks' to paint it")
            return False
        added, removed = set(tissue.region_added), set(tissue.region_removed)
        stroke = set(triangles.tolist())
        if erase:
            added, removed = added - stroke, removed | stroke
        else:
            added, removed = added | stroke, removed - stroke
        changed = tissue.replace(region_added=tuple(sorted(added)), region_removed=tuple(sorted(removed)))
        if changed == tissue:
            return False
        document = dataclasses.replace(doc, settings=dataclasses.replace(doc.settings, tissue=changed))
        if len(self.state.placed_landmarks()) >= 3:
            ok, _ = self._attempt("Paint region", lambda: self.backend.check_region(slot.surface, document),
                                  (MesherError,), failed="Region refused")
            if not ok:
                return False
        verb = "erase" if erase else "paint"
        self._edit(f"{verb} region ({len(triangles)} triangles)", settings=document.settings)
        return True

    def reset_region(self) -> None:
        """Back to the margin's region (the painted triangles dropped): one undo step."""
        document = without_paint(self.state.document)
        self._edit("reset region", settings=document.settings)
