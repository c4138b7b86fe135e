"""3D Slicer Markups JSON (``.mrk.json``).

Point lists (``"type": "Fiducial"``) with ``controlPoints``; ``label`` is
the name. A control point without a label is named as Slicer's default
label format ``%N-%d`` would: the list's ``name`` (or the file name
without ``.mrk.json``, or ``F``) and its 1-based place in the list, e.g.
``midsag-3``, with a warning. Lines, curves, angles, planes and ROIs are
skipped with a warning (an error when the file holds nothing else);
control points whose ``positionStatus`` is not ``"defined"`` are skipped.
Slicer writes models and markups in LPS by default, so LPS positions are
taken as they are (the coordinates of the surface file) and RAS positions
have x and y negated. Coordinates are in the file's ``coordinateUnits``
(``"mm"``, the schema's default, or ``"um"``), not in ``units``: Slicer
markups declare their units. pentamesh keeps depth, SD, code and side in
the point's ``description`` as ``key=value`` words (e.g. ``depth_mm=5.5
sd_mm=1 code=g``, values percent-encoded); a description without them is
ignored. Files are always written in mm (Slicer knows no coordinate unit
larger than mm).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

from ..errors import InputFileError
from .records import LandmarkFileWarning, parse_json, point, record
from .slicer_markup import description, description_fields, file_stem, slicer_system, warn_unlabelled

SLICER_SCHEMA = ("https://raw.githubusercontent.com/Slicer/Slicer/main/Modules/Loadable/Markups/"
                 "Resources/Schema/markups-schema-v1.0.3.json#")

#: Slicer markups ``coordinateUnits`` (the schema allows these two) in mm.
SLICER_UNITS_TO_MM = {"mm": 1.0, "um": 1e-3}


def _slicer_units(value, path: Path) -> tuple[str, float]:
    """Name and mm per unit of a markup's ``coordinateUnits`` (a UCUM code or a [code, scheme, meaning] triple)."""
    code = value[0] if isinstance(value, list) and len(value) == 3 else value
    if not isinstance(code, str) or code.strip() not in SLICER_UNITS_TO_MM:
        raise InputFileError(f"{path}: coordinateUnits {value!r}; expected \"mm\" or \"um\" "
                             "(the units Slicer markups allow)")
    return code.strip(), SLICER_UNITS_TO_MM[code.strip()]


def read_slicer(text: str, path: Path) -> list[dict]:
    """Records of the point lists of a Markups JSON file, positions in mm (LPS).

    Raises
    ------
    InputFileError
        No markups, markups of other types only, or malformed control points.

    Warns
    -----
    LandmarkFileWarning
        Markups other than point lists skipped; control points without a label.
    """
    data = parse_json(text, path)
    markups = data.get("markups") if isinstance(data, dict) else None
    if not isinstance(markups, list) or not markups:
        raise InputFileError(f"{path}: no \"markups\" list; expected a 3D Slicer Markups JSON file")
    for markup in markups:
        if not isinstance(markup, dict):
            raise InputFileError(f"{path}: a markup is {type(markup).__name__}; expected an object")
    lists = [m for m in markups if m.get("type", "Fiducial") == "Fiducial"]
    others = sorted({str(m.get("type")) for m in markups if m.get("type", "Fiducial") != "Fiducial"})
    if not lists:
        raise InputFileError(f"{path}: holds markups of type {', '.join(others)}; "
                             "only point lists (Fiducial) are read")
    if others:
        warnings.warn(f"{path}: skipped markups of type {', '.join(others)}; only point lists (Fiducial) are read",
                      LandmarkFileWarning, stacklevel=3)
    out = []
    for markup in lists:
        system = markup.get("coordinateSystem", "LPS")
        # Slicer keeps its default (LPS) for an empty coordinateSystem.
        flip = slicer_system("LPS" if system == "" else system, path, "coordinateSystem")
        units, to_mm = _slicer_units(markup.get("coordinateUnits", "mm"), path)
        list_name = markup.get("name")
        list_name = list_name.strip() if isinstance(list_name, str) and list_name.strip() else file_stem(path)
        points = markup.get("controlPoints", [])
        if not isinstance(points, list):
            raise InputFileError(f"{path}: controlPoints is {type(points).__name__}; expected a list")
        unlabelled = []
        for index, control in enumerate(points, 1):
            if not isinstance(control, dict):
                raise InputFileError(f"{path}: control point {index} of {list_name!r} is "
                                     f"{type(control).__name__}; expected an object")
            if control.get("positionStatus", "defined") != "defined":
                continue
            label = control.get("label")
            if label is None or (isinstance(label, str) and not label.strip()):
                label = f"{list_name}-{index}"
                unlabelled.append(label)
            if "position" not in control:
                raise InputFileError(f"{path}: control point {label!r} has no position")
            fields = description_fields(control.get("description"))
            position = point(control["position"], path, label) * flip * to_mm
            out.append(record(path, label, position, fields.get("depth_mm"), fields.get("sd_mm"),
                              fields.get("code"), fields.get("side"), fields.get("source"),
                              side_known="depth_mm" in fields, point_mm=True, declared_units=units))
        warn_unlabelled(path, list_name, unlabelled)
    return out


def slicer_text(landmarks, scale: float) -> str:
    """A Markups JSON point list of ``landmarks`` (a LandmarkSet), in mm and LPS whatever ``scale``."""
    # Always mm, whatever the requested units: the only other unit Slicer knows is um.
    points = [
        {"id": str(i + 1), "label": item.name, "description": description(item),
         "position": [float(v) for v in item.position], "positionStatus": "defined",
         "selected": True, "locked": False, "visibility": True}
        for i, item in enumerate(landmarks)
    ]
    data = {"@schema": SLICER_SCHEMA,
            "markups": [{"type": "Fiducial", "coordinateSystem": "LPS", "coordinateUnits": "mm",
                         "controlPoints": points}]}
    return json.dumps(data, indent=1) + "\n"
