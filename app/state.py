"""The application's state: what the user edits, the undo history, the results.

No GUI import here. The *document* (:class:`Document`) is everything an edit
can change and undo can restore: mode, landmarks, settings, frame. It is a
frozen value; every edit makes a new one, and the history is the list of
documents with the label of the edit that made each. Results (virtual surface,
mesh, quality) are derived from the document and are not undone; they are
recomputed.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mesher.errors import MesherError
from mesher.settings import CfdSettings, MeshSettings, TissueSettings

from . import MODES  # re-exported: the modes, in the mode box's order

MODE_LABELS = {"two_surfaces": "Two surfaces", "landmarks": "Surface + landmarks",
               "cfd": "CFD: deadspace, medium, outside"}


@dataclass(frozen=True)
class LandmarkEntry:
    """One landmark of the template, placed or not.

    Attributes
    ----------
    name, code : str
        Name shown to the user and the code depth tables use.
    depth_mm : float
        Soft-tissue depth (mm).
    sd_mm : float or None
        Standard deviation of the depth in the table (mm).
    source : str
        Where the depth came from: a table name, ``"user"`` or ``"import"``.
    side : {"L", "R", None}
        Side of a bilateral landmark.
    triangle : int
        Triangle of the face surface it lies on; -1 if not placed.
    barycentric : (3,) tuple of float
        Weights of that triangle's vertices.
    point : (3,) tuple of float
        Position (mm).
    """

    name: str
    code: str = ""
    depth_mm: float = 5.0
    sd_mm: float | None = None
    source: str = "table"
    side: str | None = None
    triangle: int = -1
    barycentric: tuple = (0.0, 0.0, 0.0)
    point: tuple = (0.0, 0.0, 0.0)

    @property
    def placed(self) -> bool:
        return self.triangle >= 0


#: The settings type of each mode (mesher's own, with its defaults).
MODE_SETTINGS = {"two_surfaces": MeshSettings, "landmarks": TissueSettings, "cfd": CfdSettings}
#: The :class:`Settings` field holding each mode's settings.
MODE_FIELDS = {"two_surfaces": "two_surfaces", "landmarks": "tissue", "cfd": "cfd"}


@dataclass(frozen=True)
class SettingField:
    """A field of the panel's mesh settings, taken from the mesher settings types.

    Attributes
    ----------
    name : str
        The field of MeshSettings / TissueSettings.
    label : str
        The GUI label of its metadata (with the unit).
    kind : {"number", "integer", "choice", "layers", "smoothing"}
    choices : tuple of str
    modes : tuple of str
        The modes whose settings type has the field as a GUI field.
    """

    name: str
    label: str
    kind: str
    choices: tuple = ()
    modes: tuple = ()


def setting_fields() -> tuple:
    """The panel's settings fields: every field with a GUI label in the modes' settings types, in field order."""
    found: dict = {}
    for mode, kind in MODE_SETTINGS.items():
        for f in dataclasses.fields(kind):
            meta = f.metadata
            if not meta.get("gui"):
                continue
            if f.name in found:
                found[f.name] = dataclasses.replace(found[f.name], modes=found[f.name].modes + (mode,))
                continue
            label = meta["gui"] + (f" ({meta['unit']})" if meta.get("unit") else "")
            widget = {"layers": "layers", "smoothing": "smoothing"}.get(
                f.name, "choice" if meta.get("choices") else "integer" if meta.get("parse") == "positive_int" else "number")
            found[f.name] = SettingField(f.name, label, widget, tuple(meta.get("choices") or ()), (mode,))
    return tuple(found.values())


@dataclass(frozen=True)
class Settings:
    """What the user sets: the mesh settings of each mode (mesher's own types) and the app's choices.

    The mesh settings are the very objects the command line builds
    (:mod:`mesher.settings`), with the same defaults; their frame is not
    used (the document's :class:`Frame` is).

    Attributes
    ----------
    two_surfaces : MeshSettings
        Problem 1.
    tissue : TissueSettings
        Problem 2 (surface + landmarks mode).
    cfd : CfdSettings
        The three-zone CFD stack (surface 1 the head, surface 2 the respirator).
    table : str
        Depth table the defaults come from.
    template : str
        Landmark scheme.
    """

    two_surfaces: MeshSettings = field(default_factory=MeshSettings)
    tissue: TissueSettings = field(default_factory=TissueSettings)
    cfd: CfdSettings = field(default_factory=CfdSettings)
    table: str = "ttable2023"
    template: str = "degreef2006"

    def for_mode(self, mode: str):
        """The mesh settings of a mode (a key of :data:`MODES`)."""
        return getattr(self, MODE_FIELDS[mode])

    def with_mode(self, mode: str, mesh_settings) -> "Settings":
        """These settings with a mode's mesh settings replaced."""
        return dataclasses.replace(self, **{MODE_FIELDS[mode]: mesh_settings})

    def as_dict(self) -> dict:
        """JSON form (the session's app block, the window's test hook)."""
        return {**{key: getattr(self, key).as_dict() for key in MODE_FIELDS.values()},
                "table": self.table, "template": self.template}

    @classmethod
    def from_dict(cls, data: dict) -> "Settings":
        """The inverse of :meth:`as_dict`; what is missing or malformed takes the defaults."""
        data = data if isinstance(data, dict) else {}
        out = {}
        for mode, key in MODE_FIELDS.items():
            kind = MODE_SETTINGS[mode]
            try:
                out[key] = kind.from_dict(data[key])
            except (KeyError, MesherError):
                pass
        out.update({k: data[k] for k in ("table", "template") if isinstance(data.get(k), str)})
        return cls(**out)


@dataclass(frozen=True)
class Frame:
    """The projection frame as plain tuples (``mesher.frame.Frame`` holds arrays,
    which would make documents uncomparable).

    Attributes
    ----------
    origin : (3,) tuple of float
        mm.
    rotation : (3, 3) tuple of tuple of float
        Unit x, y and z axes as rows; z is the projection direction.
    how : str
        How it was set ("identity", "pca", "pick").
    """

    origin: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    how: str = "identity"

    @staticmethod
    def from_arrays(origin, rotation, how: str) -> "Frame":
        return Frame(tuple(map(float, origin)), tuple(tuple(map(float, row)) for row in np.asarray(rotation)), how)

    def is_identity(self) -> bool:
        return self.how == "identity"


@dataclass(frozen=True)
class Document:
    """Everything an edit changes and undo restores."""

    mode: str = "landmarks"
    landmarks: tuple = ()
    settings: Settings = field(default_factory=Settings)
    frame: Frame = field(default_factory=Frame)


@dataclass
class SurfaceSlot:
    """A loaded surface and how it is shown (view settings are not undone).

    Attributes
    ----------
    surface : mesher.surface.Surface
    role : str
        "surface1" (the face landmarks go on) or "surface2".
    visible : bool
    opacity : float
        0 to 1.
    """

    surface: object
    role: str
    visible: bool = True
    opacity: float = 1.0


@dataclass
class Job:
    """A running background computation."""

    name: str
    fraction: float = 0.0
    stage: str = ""
    cancel_requested: bool = False


#: The tissue-region brush's default radius (mm).
BRUSH_RADIUS_MM = 8.0


class AppState:
    """The document with its history, the loaded surfaces and the results.

    Parameters
    ----------
    document : Document, optional
        The starting document (the bottom of the history).
    autosave_path : str or Path, optional
        Where the controller writes the autosave (a session file).
    """

    def __init__(self, document: Document | None = None, autosave_path=None):
        start = document or Document()
        self.history: list[tuple[str, Document]] = [("start", start)]
        self.position = 0
        self.saved_document: Document | None = start
        self.session_path: Path | None = None
        self.autosave_path = Path(autosave_path) if autosave_path else None
        #: Whether the status line has said where the autosave goes (once a run).
        self.autosave_announced = False
        self.surfaces: dict[str, SurfaceSlot] = {}
        self.selected = 0
        self.pick_mode = "landmark"  # "landmark", "frame" or "off"
        #: The tissue-region brush: "off", "add" or "erase"; its radius (mm). View settings, not undone.
        self.brush = "off"
        self.brush_radius_mm = BRUSH_RADIUS_MM
        self.colour_by = "layer"
        self.cut_fraction = 1.0
        self.show_mesh = True
        self.show_virtual = True
        self.show_frame = True
        self.job: Job | None = None
        self.virtual = None  # mesher.virtual.VirtualSurface or None
        self.virtual_message = ""
        self.mesh_result = None  # object with .mesh and .report
        self.mesh_document: Document | None = None  # the document the mesh was made from
        self.quality_metrics: dict = {}  # metric name -> (k,) float64 per cell
        self.quality_report: dict | None = None
        #: The last contact run (mesher.contact.study.ContactStudy) and the document it was made from.
        self.contact = None
        self.contact_document: Document | None = None
        self.status = ""
        self.last_error = ""

    # --- document and history -------------------------------------------
    @property
    def document(self) -> Document:
        return self.history[self.position][1]

    @property
    def dirty(self) -> bool:
        """True when the document differs from the one last saved or opened."""
        return self.document is not self.saved_document

    def title(self) -> str:
        """Window title: "pentamesh", the session name, and * when unsaved."""
        name = f" - {self.session_path.name}" if self.session_path else ""
        return f"pentamesh{name}{' *' if self.dirty else ''}"

    def apply(self, label: str, document: Document) -> None:
        """Make ``document`` current as the edit ``label``; redo is lost."""
        if document == self.document:
            return
        del self.history[self.position + 1:]
        self.history.append((label, document))
        self.position += 1

    def edit(self, label: str, **changes) -> None:
        """Shorthand: :meth:`apply` a copy of the document with ``changes``."""
        self.apply(label, dataclasses.replace(self.document, **changes))

    def can_undo(self) -> bool:
        return self.position > 0

    def can_redo(self) -> bool:
        return self.position < len(self.history) - 1

    def undo(self) -> str | None:
        """Step back; returns the label of the edit undone, or None."""
        if not self.can_undo():
            return None
        label = self.history[self.position][0]
        self.position -= 1
        return label

    def redo(self) -> str | None:
        """Step forward; returns the label of the edit redone, or None."""
        if not self.can_redo():
            return None
        self.position += 1
        return self.history[self.position][0]

    def history_labels(self) -> list[str]:
        """The visible history: one line per edit, the current one marked."""
        return [("> " if i == self.position else "  ") + label for i, (label, _) in enumerate(self.history)]

    def reset_history(self, document: Document, saved: bool = True) -> None:
        """Start a new history (after opening a session)."""
        self.history = [("open", document)]
        self.position = 0
        self.saved_document = document if saved else None

    def mark_saved(self, path=None) -> None:
        self.saved_document = self.document
        if path is not None:
            self.session_path = Path(path)

    @property
    def mesh_stale(self) -> bool:
        """True when the shown mesh was made from another document (after an
        edit, undo or redo): it no longer matches the inputs."""
        return self.mesh_result is not None and self.mesh_document != self.document

    def drop_results(self) -> None:
        """Forget the mesh, its quality and the contact run (their inputs changed)."""
        self.mesh_result = self.mesh_document = None
        self.quality_metrics, self.quality_report = {}, None
        self.contact = self.contact_document = None

    @property
    def contact_shown(self) -> bool:
        """A contact pressure map is shown (instead of the mesh): one made from
        this document (an edit hides it, as it would be out of date)."""
        return (self.contact is not None and self.contact.pressure_kpa is not None
                and self.contact_document == self.document)

    # --- landmarks ----------------------------------------------------------
    @property
    def landmarks(self) -> tuple:
        return self.document.landmarks

    def selected_landmark(self) -> LandmarkEntry | None:
        lms = self.landmarks
        return lms[self.selected] if 0 <= self.selected < len(lms) else None

    def placed_landmarks(self) -> list[LandmarkEntry]:
        return [lm for lm in self.landmarks if lm.placed]

    def default_open_role(self) -> str:
        """Where a surface opens by default: the face in surface + landmarks mode, else the
        first empty slot (surface 2 when both are full)."""
        if self.document.mode == "landmarks" or "surface1" not in self.surfaces:
            return "surface1"
        return "surface2"

    def face_slot(self) -> SurfaceSlot | None:
        """The surface landmarks are placed on: surface 1 (the face)."""
        return self.surfaces.get("surface1")

    # --- test hook ----------------------------------------------------------------
    def to_json(self) -> dict:
        """The document and the surface files as plain JSON (the window's test hook).

        Sessions and the autosave are ``mesher.session`` files; see
        :meth:`app.backend.MesherBackend.save_session`.
        """
        doc = self.document
        return {
            "mode": doc.mode,
            "settings": doc.settings.as_dict(),
            "frame": dataclasses.asdict(doc.frame),
            "landmarks": [dataclasses.asdict(lm) for lm in doc.landmarks],
            "surfaces": {
                role: {"source": getattr(slot.surface, "source", None), "units": getattr(slot.surface, "units", "mm"),
                       "name": getattr(slot.surface, "name", role), "visible": slot.visible}
                for role, slot in self.surfaces.items()
            },
            "session": str(self.session_path) if self.session_path else None,
            "mesh_stale": self.mesh_stale,
        }


def default_autosave_path() -> Path:
    """``$PENTAMESH_AUTOSAVE``, else ``$XDG_STATE_HOME/pentamesh/autosave.json``."""
    if os.environ.get("PENTAMESH_AUTOSAVE"):
        return Path(os.environ["PENTAMESH_AUTOSAVE"])
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "pentamesh" / "autosave.json"


def display_path(path) -> str:
    """``path`` as the user reads it: the home folder as ``~``."""
    path, home = Path(path), Path.home()
    try:
        return str(Path("~") / path.relative_to(home))
    except ValueError:
        return str(path)


def write_json_atomic(path: Path, data: dict) -> None:
    """Write JSON through mesher's atomic output (a crash leaves the old file)."""
    from mesher.atomic import atomic_output

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(data, indent=1))
