"""Session files: everything needed to rebuild a mesh, as versioned JSON.

A session holds the input files (path, SHA-256, units, role), the frame, the
landmarks (triangle and barycentric coordinates, so positions are rebuilt bit
for bit), the depth table's name, every mesh setting and the pentamesh
version. :func:`run_session` rebuilds the same mesh bit for bit; a moved or
changed input file is an error that says which file and what changed.

File layout (version 1)::

    {"format": "pentamesh-session", "version": 1, "pentamesh_version": "0.1.0",
     "mode": "tissue" | "two-surfaces" | "cfd",
     "inputs": [{"path": "face.stl", "sha256": "...", "units": "mm", "role": "face"}],
     "frame": "input" | "pca" | {"origin": [...], "rotation": [[...]]} | {"axis": [...]},
     "landmarks": [...] | null, "table": "ttable2023" | null,
     "settings": {"grid_mm": ..., "layers": {"rule": "UniformSpacing", ...}, ...},
     "output": {"path": "mesh.inp", "format": null} | null}

``settings`` is the dict form of the mode's settings type
(:data:`mesher.settings.SETTINGS_TYPES`: MeshSettings, TissueSettings,
CfdSettings) without its frame, which the session keeps beside it. Sessions
written before TissueSettings held ``"tissue": {"method", "offset"}`` inside
the settings; they are read as the same fields.

Paths are stored relative to the session file's folder (so a folder moved as
a whole still works) and held absolute in memory.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path


from . import __version__
from .atomic import atomic_output
from .errors import InputFileError, ParameterError
from .landmarks import LandmarkSet
from .settings import SETTINGS_TYPES

#: The session file version this module writes; it reads only this one.
SESSION_VERSION = 1

#: The application's session files end in this (JSON inside; any name opens, by
#: content). One extension, not ".pentamesh.json": Open3D's file dialog filters
#: by the last extension only, so a ".json" filter listed every JSON file.
SESSION_SUFFIX = ".pentamesh"

MODES = tuple(SETTINGS_TYPES)

#: Input roles of each mode, in order (a CFD session may add an exterior).
ROLES = {"two-surfaces": ("surface1", "surface2"), "tissue": ("face",), "cfd": ("head", "respirator")}


def session_settings(mode: str, data: dict, frame="input", where: str = "session"):
    """The settings of a session: its mode's settings type from the stored dict and frame.

    Raises
    ------
    ParameterError
        Unknown keys or values the settings type refuses.
    """
    if not isinstance(data, dict):
        raise ParameterError(f"{where}: settings are {type(data).__name__}; expected an object")
    data = dict(data)
    legacy = data.pop("tissue", None)  # sessions from before TissueSettings
    if isinstance(legacy, dict) and mode == "tissue":
        data = {**{k: v for k, v in legacy.items() if k in ("method", "offset")}, **data}
    return SETTINGS_TYPES[mode].from_dict({**data, "frame": frame}, where)


def settings_data(settings) -> tuple[dict, object]:
    """The session form of settings: ``(dict without the frame, frame in JSON form)``."""
    data = settings.as_dict()
    return {k: v for k, v in data.items() if k != "frame"}, data["frame"]


def file_sha256(path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class Session:
    """A reproducible meshing job.

    Attributes
    ----------
    mode : {"two-surfaces", "tissue"}
    inputs : tuple of dict
        ``{"path": absolute str, "sha256": str, "units": str, "role": str}``.
    settings : dict
        The settings' dict form without the frame (:func:`settings_data`).
    frame : str or dict
        As :attr:`mesher.settings.MeshSettings.frame`, in JSON form.
    landmarks : LandmarkSet or None
        Tissue mode only.
    table : str or None
        Name or path of the depth table the defaults came from (for the record;
        the depths themselves are in ``landmarks``).
    output : dict or None
        ``{"path": absolute str, "format": str or None}`` for ``pentamesh run``.
    version : int
    pentamesh_version : str
        The version that wrote the session.
    """

    mode: str
    inputs: tuple
    settings: dict
    frame: object = "input"
    landmarks: LandmarkSet | None = None
    table: str | None = None
    output: dict | None = None
    version: int = SESSION_VERSION
    pentamesh_version: str = __version__

    def __post_init__(self):
        if self.mode not in MODES:
            raise ParameterError(f"session mode {self.mode!r}; expected one of {', '.join(MODES)}")
        object.__setattr__(self, "inputs", tuple(dict(item) for item in self.inputs))
        roles = tuple(item.get("role") for item in self.inputs)
        expected = ROLES[self.mode]
        if self.mode == "cfd" and roles == expected + ("exterior",):
            expected = roles
        if roles != expected:
            raise ParameterError(f"session inputs have roles {roles}; a {self.mode} session needs {ROLES[self.mode]}")
        if self.mode == "tissue" and (self.landmarks is None or len(self.landmarks) == 0):
            raise ParameterError("a tissue session needs landmarks")

    def input(self, role: str) -> dict:
        return next(item for item in self.inputs if item["role"] == role)


def make_input(path, role: str, units: str = "mm") -> dict:
    """An input entry with the file's SHA-256 (the file must exist)."""
    path = Path(path).resolve()
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    return {"path": str(path), "sha256": file_sha256(path), "units": units, "role": role}


# --------------------------------------------------------------------------- save / load

def _relative(path: str, folder: Path) -> str:
    try:
        return os.path.relpath(path, folder)
    except ValueError:  # another drive on Windows
        return str(path)


def session_to_dict(session: Session, folder: Path | None = None) -> dict:
    """The JSON form; paths relative to ``folder`` when given."""
    inputs = []
    for item in session.inputs:
        item = dict(item)
        if folder is not None:
            item["path"] = _relative(item["path"], folder)
        inputs.append(item)
    output = None
    if session.output is not None:
        output = dict(session.output)
        if folder is not None:
            output["path"] = _relative(output["path"], folder)
    return {
        "format": "pentamesh-session",
        "version": session.version,
        "pentamesh_version": session.pentamesh_version,
        "mode": session.mode,
        "inputs": inputs,
        "frame": session.frame,
        "landmarks": None if session.landmarks is None else session.landmarks.as_list(),
        "table": session.table,
        "settings": session.settings,
        "output": output,
    }


def save_session(session: Session, path, app: dict | None = None) -> None:
    """Write a session file atomically (temporary file, then rename).

    Parameters
    ----------
    app : dict, optional
        JSON-ready block stored under ``"app"`` for the GUI's own state;
        :func:`load_session` ignores it.
    """
    path = Path(path)
    folder = path.resolve().parent
    data = session_to_dict(session, folder)
    if app is not None:
        data["app"] = app
    text = json.dumps(data, indent=1) + "\n"
    with atomic_output(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


_TYPES = {"format": str, "version": int, "pentamesh_version": str, "mode": str, "inputs": list,
          "frame": (str, dict), "landmarks": (list, type(None)), "table": (str, type(None)),
          "settings": dict, "output": (dict, type(None))}


def load_session(path, check_inputs: bool = True) -> Session:
    """Read and check a session file.

    Parameters
    ----------
    path : str or Path
    check_inputs : bool
        Check that every input file exists and has the recorded SHA-256.

    Raises
    ------
    InputFileError
        Missing or invalid JSON, missing keys, wrong types, unknown version,
        a moved (missing) or changed input file.
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise InputFileError(f"{where}: no such session file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{where}: cannot be read ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != "pentamesh-session":
        raise InputFileError(f"{where}: not a pentamesh session (no \"format\": \"pentamesh-session\")")
    if data.get("version") != SESSION_VERSION:
        raise InputFileError(
            f"{where}: session version {data.get('version')!r}; this pentamesh ({__version__}) reads version "
            f"{SESSION_VERSION}"
        )
    missing = [key for key in _TYPES if key not in data]
    if missing:
        raise InputFileError(f"{where}: missing key(s) {', '.join(missing)}")
    for key, kind in _TYPES.items():
        if not isinstance(data[key], kind) or (kind is int and isinstance(data[key], bool)):
            raise InputFileError(f"{where}: {key} is {type(data[key]).__name__}; expected {_type_name(kind)}")
    folder = path.resolve().parent
    inputs = []
    for i, item in enumerate(data["inputs"]):
        if not isinstance(item, dict):
            raise InputFileError(f"{where}: input {i} is {type(item).__name__}; expected an object")
        for key in ("path", "sha256", "units", "role"):
            if not isinstance(item.get(key), str):
                raise InputFileError(f"{where}: input {i} has no {key} (string)")
        item = dict(item, path=str((folder / item["path"]).resolve()))
        inputs.append(item)
    output = data["output"]
    if output is not None:
        if not isinstance(output.get("path"), str):
            raise InputFileError(f"{where}: output has no path (string)")
        output = dict(output, path=str((folder / output["path"]).resolve()))
    if check_inputs:
        for item in inputs:
            check_input(item, where)
    landmarks = None
    try:
        # Refuse bad settings when the session is opened, not when it is run.
        if data["mode"] not in MODES:
            raise ParameterError(f"session mode {data['mode']!r}; expected one of {', '.join(MODES)}")
        session_settings(data["mode"], data["settings"], data["frame"], where)
        if data["landmarks"] is not None:
            face = _read_input(inputs[0]) if (check_inputs and data["mode"] == "tissue" and inputs) else None
            landmarks = LandmarkSet.from_list(data["landmarks"], face, where)
        return Session(mode=data["mode"], inputs=tuple(inputs), settings=data["settings"], frame=data["frame"],
                       landmarks=landmarks, table=data["table"], output=output, version=data["version"],
                       pentamesh_version=data["pentamesh_version"])
    except ParameterError as exc:
        raise InputFileError(f"{where}: {exc}") from None


def _type_name(kind) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {str: "a string", int: "an integer", list: "a list", dict: "an object", type(None): "null"}
    return " or ".join(names[k] for k in kinds)


def check_input(item: dict, where: str = "session") -> None:
    """Raise unless the input file exists and has its recorded SHA-256."""
    file = Path(item["path"])
    if not file.is_file():
        raise InputFileError(
            f"{where}: input {item['role']} {file} is missing (moved or deleted?); put it back or edit the session"
        )
    digest = file_sha256(file)
    if digest != item["sha256"]:
        raise InputFileError(
            f"{where}: input {item['role']} {file} has changed since the session was saved "
            f"(SHA-256 {digest[:12]}..., recorded {item['sha256'][:12]}...); the mesh would differ"
        )


def _read_input(item: dict):
    from .surface_io import read_surface

    return read_surface(item["path"], units=item["units"])


# --------------------------------------------------------------------------- run

def run_session(session: Session, progress=None, cancel=None):
    """Rebuild a session's mesh (bit for bit the same as when it was saved).

    Returns
    -------
    MeshResult, TissueResult or StackResult
        Each has ``.mesh`` and ``.report``.
    """
    for item in session.inputs:
        check_input(item)
    surfaces = [_read_input(item) for item in session.inputs]
    settings = session_settings(session.mode, session.settings, session.frame)
    if session.mode == "two-surfaces":
        from .pipeline import mesh_two_surfaces

        return mesh_two_surfaces(surfaces[0], surfaces[1], settings, progress=progress, cancel=cancel)
    if session.mode == "cfd":
        from .stack import mesh_cfd

        exterior = surfaces[2] if len(surfaces) > 2 else None
        return mesh_cfd(surfaces[0], surfaces[1], settings, exterior=exterior, progress=progress, cancel=cancel)
    from .tissue import mesh_tissue

    face = surfaces[0]
    landmarks = LandmarkSet.from_list(session.landmarks.as_list(), face, "session")
    return mesh_tissue(face, landmarks, settings, progress=progress, cancel=cancel)


def _output(output, output_format):
    return None if output is None else {"path": str(Path(output).resolve()), "format": output_format}


def tissue_session(face_path, landmarks: LandmarkSet, settings, units: str = "mm", table: str | None = None,
                   output=None, output_format=None) -> Session:
    """A tissue-mode session for a face file, landmarks on it and TissueSettings."""
    data, frame = settings_data(settings)
    return Session(mode="tissue", inputs=(make_input(face_path, "face", units),), settings=data, frame=frame,
                   landmarks=landmarks, table=table, output=_output(output, output_format))


def two_surface_session(path1, path2, settings, units=("mm", "mm"), output=None, output_format=None) -> Session:
    """A two-surfaces session for two surface files and MeshSettings."""
    data, frame = settings_data(settings)
    return Session(
        mode="two-surfaces",
        inputs=(make_input(path1, "surface1", units[0]), make_input(path2, "surface2", units[1])),
        settings=data, frame=frame, output=_output(output, output_format),
    )


def cfd_session(head_path, respirator_path, settings, units: str = "mm", exterior_path=None, output=None,
                output_format=None) -> Session:
    """A CFD session for a head, a respirator (and an exterior surface) and CfdSettings."""
    inputs = [make_input(head_path, "head", units), make_input(respirator_path, "respirator", units)]
    if exterior_path is not None:
        inputs.append(make_input(exterior_path, "exterior", units))
    data, frame = settings_data(settings)
    return Session(mode="cfd", inputs=tuple(inputs), settings=data, frame=frame, output=_output(output, output_format))
