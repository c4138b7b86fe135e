"""Landmark files: CSV, pentamesh JSON, 3D Slicer markups (.mrk.json, .fcsv) and MeshLab .pp.

Every reader gives plain records (name, point, optional depth, SD, code and
side); :func:`read_landmarks` then snaps the points onto the surface, fills
missing depths from a depth table and builds a :class:`LandmarkSet`. Writers
go through :func:`mesher.atomic.atomic_output`. Things a reader fixed or left
out on its way (names it gave, markups it skipped) are reported as
:class:`LandmarkFileWarning`; the command line prints them.

Formats
-------
CSV (``.csv``)
    Header ``name,x,y,z,depth_mm``; optional columns ``sd_mm``, ``code``,
    ``side`` and ``source``; an empty ``depth_mm`` (or no such column) takes
    the depth from the table.
pentamesh JSON (``.json``)
    ``{"format": "pentamesh-landmarks", "version": 1, "units": "mm",
    "landmarks": [{name, code, triangle, barycentric, position, depth_mm,
    sd_mm, source, side}]}``; triangle and barycentric coordinates make the
    round trip exact on the same surface.
3D Slicer Markups JSON (``.mrk.json``)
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
    ignored.
3D Slicer markups fiducial CSV (``.fcsv``, Slicer 3 and 4)
    Comment lines ``# Markups fiducial file version = 4.11``, ``#
    CoordinateSystem = LPS`` (or ``RAS``, or the numbers of older files: 0 =
    RAS, 1 = LPS; no such line: RAS, as Slicer 3 and 4 wrote) and ``# columns
    = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID``, then
    one row per point (fields with commas in double quotes). The columns line
    names the columns when present; without it a versioned file has the
    columns above and an unversioned (Slicer 3) file ``label,x,y,z,sel,vis``.
    Labels, unlabelled points (named after the file, e.g. ``marks-3``),
    coordinate systems and the ``desc`` words are treated as in
    ``.mrk.json``; the file has no units, so coordinates are in ``units``.
MeshLab picked points (``.pp``)
    XML ``<PickedPoints>`` with ``<point x= y= z= name= active=/>``; points with
    ``active="0"`` are skipped. pentamesh adds the attributes ``depth_mm``,
    ``sd_mm``, ``code`` and ``side``, which MeshLab ignores.

Coordinates in CSV, ``.fcsv`` and ``.pp`` files are in ``units`` (the units
of the surface they were picked on; default mm); pentamesh JSON and
``.mrk.json`` files say their own units and are always written in mm (Slicer
knows no coordinate unit larger than mm). Depths are always mm.
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import quote, unquote

import numpy as np

from .atomic import atomic_output
from .depth_tables import DepthTable, Template, load_template, split_side
from .errors import InputFileError, MesherError, ParameterError, SurfaceError
from .landmarks import LandmarkSet, snap_landmarks, snap_to_surface
from .tolerances import LANDMARK_SNAP_MM
from .surface import UNIT_SCALE_TO_MM, Surface

#: Format names and their file endings (longest ending first when sniffing).
LANDMARK_FORMATS = {"slicer": ".mrk.json", "json": ".json", "fcsv": ".fcsv", "csv": ".csv", "meshlab": ".pp"}

#: The pentamesh JSON landmark file version this module writes and reads.
JSON_VERSION = 1

SLICER_SCHEMA = ("https://raw.githubusercontent.com/Slicer/Slicer/main/Modules/Loadable/Markups/"
                 "Resources/Schema/markups-schema-v1.0.3.json#")

#: Slicer markups ``coordinateUnits`` (the schema allows these two) in mm.
SLICER_UNITS_TO_MM = {"mm": 1.0, "um": 1e-3}

#: Columns of a versioned ``.fcsv`` file without a ``# columns`` line (Slicer 4 and later),
#: and of an unversioned one (Slicer 3).
FCSV_COLUMNS = ("id", "x", "y", "z", "ow", "ox", "oy", "oz", "vis", "sel", "lock", "label", "desc",
                "associatedNodeID")
FCSV_SLICER3_COLUMNS = ("label", "x", "y", "z", "sel", "vis")

#: The version in the ``.fcsv`` files pentamesh writes. Slicer reads it only to tell versioned files
#: (Slicer 4 and later) from Slicer 3 ones; the coordinate system is written as a word, as Slicer 5 does.
FCSV_VERSION = "4.11"

_FLIP_XY = np.array([-1.0, -1.0, 1.0])


class LandmarkFileWarning(UserWarning):
    """A landmark file was read, but something in it was named or skipped on the way."""


def landmark_format(path, fmt: str | None = None) -> str:
    """The landmark format named ``fmt``, or the one of the file's ending."""
    if fmt is not None:
        if fmt not in LANDMARK_FORMATS:
            raise InputFileError(f"unknown landmark format {fmt!r}; expected one of {', '.join(LANDMARK_FORMATS)}")
        return fmt
    name = str(path).lower()
    for key, ending in LANDMARK_FORMATS.items():
        if name.endswith(ending):
            return key
    raise InputFileError(
        f"{path}: unknown landmark file ending; expected one of "
        + ", ".join(LANDMARK_FORMATS.values())
    )


def _scale(units: str, where) -> float:
    if not isinstance(units, str) or units not in UNIT_SCALE_TO_MM:
        raise ParameterError(f"{where}: unknown units {units!r}; expected one of {', '.join(UNIT_SCALE_TO_MM)}")
    return UNIT_SCALE_TO_MM[units]


# --------------------------------------------------------------------------- reading

def read_landmark_records(path, fmt: str | None = None) -> list[dict]:
    """Plain records of a landmark file, coordinates as in the file.

    Parameters
    ----------
    path : str or Path
    fmt : {"csv", "json", "slicer", "fcsv", "meshlab"}, optional
        By default the file ending decides.

    Returns
    -------
    list of dict
        Keys ``name`` (str), ``point`` ((3,) float64: file units, or mm when
        ``point_mm`` is true, as for files that declare their units),
        ``depth_mm`` (float or None), ``sd_mm``, ``code``, ``side``, ``source``
        (or None), and for pentamesh JSON ``triangle`` and ``barycentric``.

    Raises
    ------
    InputFileError
        Missing, unreadable or malformed file; a file with no landmarks, or
        (Slicer) with markups of other types only.

    Warns
    -----
    LandmarkFileWarning
        Slicer control points without a label (named ``list-N``), markups
        other than point lists skipped.
    """
    path = Path(path)
    fmt = landmark_format(path, fmt)
    if not path.exists():
        raise InputFileError(f"{path}: no such file")
    if not path.is_file():
        raise InputFileError(f"{path}: is not a file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot be read ({exc})") from None
    if not text.strip():
        raise InputFileError(f"{path}: the file is empty; expected {fmt} landmarks")
    reader = {"csv": _read_csv, "json": _read_json, "slicer": _read_slicer, "fcsv": _read_fcsv,
              "meshlab": _read_pp}[fmt]
    try:
        records = reader(text, path)
    except csv.Error as exc:  # e.g. a field beyond the csv module's size limit
        raise InputFileError(f"{path}: not readable as comma-separated values ({exc}); expected {fmt} "
                             "landmarks") from None
    if not records:
        raise InputFileError(f"{path}: holds no landmarks")
    return records


def _optional_float(value, path, name, what):
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputFileError(f"{path}: landmark {name}: {what} = {value!r}; expected a number of mm") from None
    if math.isnan(number):
        raise InputFileError(f"{path}: landmark {name}: {what} is NaN; expected a number of mm")
    return number


def _point(values, path, name) -> np.ndarray:
    try:
        point = np.array([float(v) for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputFileError(f"{path}: landmark {name}: coordinates {values!r} are not numbers") from None
    if point.shape != (3,) or not np.isfinite(point).all():
        raise InputFileError(f"{path}: landmark {name}: coordinates {values!r}; expected three finite numbers")
    return point


def _record(path, name, point, depth=None, sd=None, code=None, side=None, source=None, side_known=False,
            **extra) -> dict:
    if name is not None and not isinstance(name, str):
        raise InputFileError(f"{path}: landmark name {name!r} is {type(name).__name__}; expected a string")
    name = (name or "").strip()
    if not name:
        raise InputFileError(f"{path}: a landmark has no name")
    for what, value in (("code", code), ("side", side), ("source", source)):
        if value is not None and not isinstance(value, str):
            raise InputFileError(f"{path}: landmark {name}: {what} {value!r} is {type(value).__name__}; "
                                 "expected a string")
    side = (side or None) if side not in ("", "None") else None
    return dict(name=name, point=_point(point, path, name), depth_mm=_optional_float(depth, path, name, "depth_mm"),
                sd_mm=_optional_float(sd, path, name, "sd_mm"), code=(code or None), side=side,
                source=(source or None), side_known=side_known, **extra)


def _read_csv(text: str, path: Path) -> list[dict]:
    rows = csv.DictReader(io.StringIO("\n".join(l for l in text.splitlines() if not l.startswith("#"))))
    fields = [f.strip() for f in (rows.fieldnames or [])]
    rows.fieldnames = fields
    need = ["name", "x", "y", "z"]
    if not set(need) <= set(fields):
        raise InputFileError(
            f"{path}: header {','.join(fields) or '(none)'}; expected name,x,y,z,depth_mm "
            "(depth_mm optional, more columns allowed)"
        )
    return [
        _record(path, row["name"], (row["x"], row["y"], row["z"]), row.get("depth_mm"), row.get("sd_mm"),
                row.get("code"), row.get("side"), row.get("source"), side_known="side" in fields)
        for row in rows
    ]


def _load_json(text: str, path: Path):
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None


def _read_json(text: str, path: Path) -> list[dict]:
    data = _load_json(text, path)
    if isinstance(data, dict) and "markups" in data:
        return _read_slicer(text, path)
    if not isinstance(data, dict) or data.get("format") != "pentamesh-landmarks":
        raise InputFileError(f"{path}: not a pentamesh landmark file (no \"format\": \"pentamesh-landmarks\")")
    if data.get("version") != JSON_VERSION:
        raise InputFileError(f"{path}: landmark file version {data.get('version')!r}; expected {JSON_VERSION}")
    items = data.get("landmarks")
    if not isinstance(items, list):
        raise InputFileError(f"{path}: \"landmarks\" is missing or not a list")
    scale = _scale(data.get("units", "mm"), path)
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, dict) or "position" not in item:
            raise InputFileError(f"{path}: landmark {i} has no position")
        extra = {}
        if "triangle" in item and "barycentric" in item:
            extra = {"triangle": item["triangle"], "barycentric": item["barycentric"]}
        point = _point(item["position"], path, item.get("name"))
        out.append(_record(path, item.get("name"), point * scale, item.get("depth_mm"), item.get("sd_mm"),
                           item.get("code"), item.get("side"), item.get("source"), side_known="side" in item,
                           **extra))
        out[-1]["point_mm"] = True
    return out


def _description_fields(text) -> dict:
    fields = {}
    for word in str(text or "").split():
        if "=" in word:
            key, value = word.split("=", 1)
            if key in ("depth_mm", "sd_mm", "code", "side", "source"):
                fields[key] = unquote(value)
    return fields


def _file_stem(path: Path) -> str:
    """The file name without its landmark ending (``marks.mrk.json`` -> ``marks``); ``F`` if empty."""
    name = path.name
    for ending in sorted(LANDMARK_FORMATS.values(), key=len, reverse=True):
        if name.lower().endswith(ending):
            return name[: -len(ending)] or "F"
    return path.stem or "F"


def _listing(names, most: int = 4) -> str:
    names = list(names)
    return ", ".join(names) if len(names) <= most else f"{names[0]}, {names[1]}, ..., {names[-1]}"


def _warn_unlabelled(path: Path, list_name: str, names: list) -> None:
    if names:
        warnings.warn(
            f"{path}: {len(names)} control point(s) of point list {list_name!r} have no label; named "
            f"{_listing(names)} after the list and their place in it",
            LandmarkFileWarning, stacklevel=4,
        )


def _slicer_system(value, path: Path, what: str) -> np.ndarray:
    """Factors that take positions in Slicer coordinate system ``value`` to LPS, the surface's."""
    # Slicer reads the numbers of older files (0 = RAS, 1 = LPS) as well as the names.
    system = {"LPS": "LPS", "RAS": "RAS", "0": "RAS", "1": "LPS"}.get(str(value).strip().upper())
    if system is None:
        raise InputFileError(f"{path}: {what} {value!r}; expected LPS, RAS, 0 (RAS) or 1 (LPS)")
    return _FLIP_XY if system == "RAS" else np.ones(3)


def _slicer_units(value, path: Path) -> tuple[str, float]:
    """Name and mm per unit of a markup's ``coordinateUnits`` (a UCUM code or a [code, scheme, meaning] triple)."""
    code = value[0] if isinstance(value, list) and len(value) == 3 else value
    if not isinstance(code, str) or code.strip() not in SLICER_UNITS_TO_MM:
        raise InputFileError(f"{path}: coordinateUnits {value!r}; expected \"mm\" or \"um\" "
                             "(the units Slicer markups allow)")
    return code.strip(), SLICER_UNITS_TO_MM[code.strip()]


def _read_slicer(text: str, path: Path) -> list[dict]:
    data = _load_json(text, path)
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
        flip = _slicer_system("LPS" if system == "" else system, path, "coordinateSystem")
        units, to_mm = _slicer_units(markup.get("coordinateUnits", "mm"), path)
        list_name = markup.get("name")
        list_name = list_name.strip() if isinstance(list_name, str) and list_name.strip() else _file_stem(path)
        points = markup.get("controlPoints", [])
        if not isinstance(points, list):
            raise InputFileError(f"{path}: controlPoints is {type(points).__name__}; expected a list")
        unlabelled = []
        for index, point in enumerate(points, 1):
            if not isinstance(point, dict):
                raise InputFileError(f"{path}: control point {index} of {list_name!r} is "
                                     f"{type(point).__name__}; expected an object")
            if point.get("positionStatus", "defined") != "defined":
                continue
            label = point.get("label")
            if label is None or (isinstance(label, str) and not label.strip()):
                label = f"{list_name}-{index}"
                unlabelled.append(label)
            if "position" not in point:
                raise InputFileError(f"{path}: control point {label!r} has no position")
            fields = _description_fields(point.get("description"))
            position = _point(point["position"], path, label) * flip * to_mm
            out.append(_record(path, label, position, fields.get("depth_mm"), fields.get("sd_mm"),
                               fields.get("code"), fields.get("side"), fields.get("source"),
                               side_known="depth_mm" in fields, point_mm=True, declared_units=units))
        _warn_unlabelled(path, list_name, unlabelled)
    return out


def _read_fcsv(text: str, path: Path) -> list[dict]:
    header, rows = {}, []
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith("#"):
            key, equals, value = line[1:].partition("=")
            if equals:
                header[key.strip()] = value.strip()
        elif line.strip():
            rows.append((number, line))
    if "columns" in header:
        columns = [c.strip() for c in header["columns"].split(",")]
    elif "Markups fiducial file version" in header:
        columns = list(FCSV_COLUMNS)
    else:
        columns = list(FCSV_SLICER3_COLUMNS)
    if not {"x", "y", "z"} <= set(columns):
        raise InputFileError(f"{path}: columns = {','.join(columns)}; expected {','.join(FCSV_COLUMNS)} "
                             "(a Slicer markups fiducial file)")
    flip = _slicer_system(header.get("CoordinateSystem", "RAS"), path, "CoordinateSystem =")
    where = {name: i for i, name in reversed(list(enumerate(columns)))}
    stem = _file_stem(path)
    out, unlabelled = [], []
    for index, (number, line) in enumerate(rows, 1):
        fields = next(csv.reader([line]))
        if len(fields) <= max(where[c] for c in "xyz"):
            raise InputFileError(f"{path}: line {number} has {len(fields)} field(s); expected "
                                 f"{','.join(columns)}")
        fields += [""] * (len(columns) - len(fields))
        label = fields[where["label"]].strip() if "label" in where else ""
        if not label:
            label = f"{stem}-{index}"
            unlabelled.append(label)
        point = _point([fields[where[c]] for c in "xyz"], path, f"{label} (line {number})") * flip
        desc = _description_fields(fields[where["desc"]]) if "desc" in where else {}
        out.append(_record(path, label, point, desc.get("depth_mm"), desc.get("sd_mm"), desc.get("code"),
                           desc.get("side"), desc.get("source"), side_known="depth_mm" in desc))
    _warn_unlabelled(path, stem, unlabelled)
    return out


def _read_pp(text: str, path: Path) -> list[dict]:
    # ElementTree reads an internal DOCTYPE (MeshLab's has no DTD) wherever it stands.
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputFileError(f"{path}: not valid MeshLab picked points XML ({exc}); expected "
                             "<PickedPoints> with <point x= y= z= name=/> elements") from None
    if root.tag != "PickedPoints":
        raise InputFileError(f"{path}: root element <{root.tag}>; expected <PickedPoints>")
    out = []
    for element in root.iter("point"):
        if element.get("active", "1") == "0":
            continue
        a = element.attrib
        if not {"x", "y", "z"} <= set(a):
            raise InputFileError(f"{path}: point {a.get('name')!r} lacks x, y or z")
        out.append(_record(path, a.get("name"), (a["x"], a["y"], a["z"]), a.get("depth_mm"), a.get("sd_mm"),
                           a.get("code"), a.get("side"), a.get("source"), side_known="depth_mm" in a))
    return out


def read_landmarks(path, surface: Surface, table: DepthTable | None = None, template: Template | None = None,
                   units: str = "mm", fmt: str | None = None,
                   max_distance_mm: float = LANDMARK_SNAP_MM) -> LandmarkSet:
    """Read a landmark file and place its landmarks on ``surface``.

    Parameters
    ----------
    path : str or Path
    surface : Surface
        The surface the landmarks were picked on (mm).
    table : DepthTable, optional
        Gives depths (and SD) to landmarks the file has no depth for.
    template : Template, optional
        Maps names to codes when the file has no code (default: degreef2006).
    units : {"mm", "cm", "m"}
        Units of the coordinates in CSV, ``.fcsv`` and ``.pp`` files
        (pentamesh JSON and Slicer ``.mrk.json`` files say their own).
    fmt : {"csv", "json", "slicer", "fcsv", "meshlab"}, optional
        By default the file ending decides.
    max_distance_mm : float
        A landmark farther from the surface is an error.

    Returns
    -------
    LandmarkSet
        In the file's order, each on its closest point of ``surface``.

    Raises
    ------
    InputFileError
        Unreadable or malformed file.
    SurfaceError
        Landmarks off the surface. The message names an LPS/RAS mix-up when
        negating x and y would put every landmark within ``max_distance_mm``,
        and (Slicer ``.mrk.json``) mislabelled units when reading the numbers
        in ``units`` would.
    ParameterError
        Duplicate names, NaN or negative depths, a depth neither in the file nor in the table.

    Warns
    -----
    LandmarkFileWarning
        As :func:`read_landmark_records`.
    """
    where = str(path)
    records = read_landmark_records(path, fmt)
    scale = _scale(units, where)
    template = template or load_template("degreef2006")
    names = [r["name"] for r in records]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ParameterError(f"{where}: duplicate landmark names: {', '.join(duplicates)}; expected each once")
    codes, sides, depths, sds, sources = [], [], [], [], []
    lacking = []
    for r in records:
        code, side = template.lookup(r["name"])
        code = r["code"] or code or split_side(r["name"])[0]
        codes.append(code)
        # A file that records sides (pentamesh's own) is believed; otherwise the name tells.
        sides.append(r["side"] if r["side_known"] else side)
        if r["depth_mm"] is not None:
            depths.append(r["depth_mm"])
            sds.append(r["sd_mm"])
            sources.append(r["source"] or "user")
        elif table is not None and code in table:
            mean, sd = table.depth(code)
            depths.append(mean)
            sds.append(sd)
            sources.append(table.name)
        else:
            lacking.append(f"{r['name']} (code {code})")
            depths.append(0.0)
            sds.append(None)
            sources.append("user")
    if lacking:
        hint = f"depth table {table.name} has no value for them" if table else "no depth table was given"
        raise ParameterError(
            f"{where}: no depth for {len(lacking)} landmark(s): {', '.join(lacking)}; {hint}. "
            "Add a depth_mm column or choose another table"
        )
    points = np.array([r["point"] if r.get("point_mm") else r["point"] * scale for r in records])
    exact = [r for r in records if "triangle" in r]
    if len(exact) == len(records) and _triangles_fit(records, surface, points):
        items = [dict(name=r["name"], code=c, triangle=r["triangle"], barycentric=r["barycentric"],
                      position=list(p), depth_mm=d, sd_mm=s, source=src, side=sd_)
                 for r, c, p, d, s, src, sd_ in zip(records, codes, points, depths, sds, sources, sides)]
        return LandmarkSet.from_list(items, surface, where)
    try:
        return snap_landmarks(surface, names, points, depths, codes=codes, sd=sds, sources=sources, sides=sides,
                              max_distance_mm=max_distance_mm, where=where)
    except SurfaceError as exc:
        hint = _off_surface_hint(records, surface, points, units, scale, max_distance_mm)
        if not hint:
            raise
        raise SurfaceError(f"{exc}. {hint}") from None


def _off_surface_hint(records, surface: Surface, points: np.ndarray, units: str, scale: float,
                      max_distance_mm: float) -> str:
    """Why landmarks may be off ``surface``, when a likely mix-up puts every one of them on it.

    Parameters
    ----------
    points : (p, 3) float64
        The landmarks as read (mm).
    """
    if not (np.abs(points) <= 1e9).all():
        return ""

    def fits(candidate) -> tuple[bool, float]:
        distance = snap_to_surface(surface, candidate)[3]
        return bool(distance.max() <= max_distance_mm), float(distance.max())

    ok, worst = fits(points * _FLIP_XY)
    if ok:
        return (f"With x and y negated all {len(points)} lie within {max_distance_mm:g} mm of the surface (at most "
                f"{worst:.3g} mm): the file is likely in RAS and the surface in LPS, or the reverse (an LPS/RAS "
                "mix-up; Slicer files say which in coordinateSystem)")
    declared = {r.get("declared_units") for r in records}
    if declared == {"mm"} and scale != 1.0:
        ok, worst = fits(points * scale)
        if ok:
            return (f"Read in {units} (the units given for the surface) all {len(points)} lie within "
                    f"{max_distance_mm:g} mm of the surface (at most {worst:.3g} mm): Slicer labels coordinates mm "
                    f"whatever the units of the surface file; give pentamesh the surface in mm, or save the "
                    f"point list as .fcsv (read in {units})")
    return ""


def _triangles_fit(records, surface: Surface, points: np.ndarray) -> bool:
    """True when stored triangle and barycentric coordinates give the stored points on ``surface``."""
    from .landmarks import point_from_barycentric

    try:
        tri = np.array([int(r["triangle"]) for r in records])
        bary = np.array([[float(v) for v in r["barycentric"]] for r in records])
    except (TypeError, ValueError, OverflowError):
        return False
    if bary.shape != (len(records), 3) or tri.min() < 0 or tri.max() >= surface.n_triangles:
        return False
    gap = np.linalg.norm(point_from_barycentric(surface, tri, bary) - points, axis=1)
    return bool(gap.max() <= 1e-6)


# --------------------------------------------------------------------------- writing

def write_landmarks(landmarks: LandmarkSet, path, units: str = "mm", fmt: str | None = None) -> str:
    """Write landmarks atomically; returns the format written.

    Parameters
    ----------
    landmarks : LandmarkSet
    path : str or Path
    units : {"mm", "cm", "m"}
        Units for the coordinates of CSV, ``.fcsv`` and ``.pp`` files, which
        do not record their units. pentamesh JSON and Slicer ``.mrk.json``
        files are always written in mm, whatever ``units`` says, and say so
        (``"units": "mm"``, ``"coordinateUnits": "mm"``): Slicer's markups
        schema allows only ``"mm"`` and ``"um"``, so a file in cm could not be
        labelled truthfully.
    fmt : {"csv", "json", "slicer", "fcsv", "meshlab"}, optional
        By default the file ending decides.

    Returns
    -------
    str
        The format written.

    Raises
    ------
    MesherError
        No landmarks; unknown format or units; the file cannot be written.
    """
    fmt = landmark_format(path, fmt)
    scale = _scale(units, path)
    if len(landmarks) == 0:
        raise MesherError(f"{path}: no landmarks to write")
    writer = {"csv": _csv_text, "json": _json_text, "slicer": _slicer_text, "fcsv": _fcsv_text,
              "meshlab": _pp_text}[fmt]
    text = writer(landmarks, scale)
    with atomic_output(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return fmt


def _num(value) -> str:
    return "" if value is None else repr(float(value))


def _csv_text(landmarks: LandmarkSet, scale: float) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["name", "x", "y", "z", "depth_mm", "sd_mm", "code", "side", "source"])
    for item in landmarks:
        x, y, z = item.position / scale
        writer.writerow([item.name, _num(x), _num(y), _num(z), _num(item.depth_mm), _num(item.sd_mm),
                         item.code, item.side or "", item.source])
    return out.getvalue()


def _json_text(landmarks: LandmarkSet, scale: float) -> str:
    data = {"format": "pentamesh-landmarks", "version": JSON_VERSION, "units": "mm",
            "landmarks": landmarks.as_list()}
    return json.dumps(data, indent=1) + "\n"


def _description(item) -> str:
    words = [f"depth_mm={item.depth_mm!r}", f"code={quote(item.code)}"]
    if item.sd_mm is not None:
        words.append(f"sd_mm={item.sd_mm!r}")
    if item.side:
        words.append(f"side={item.side}")
    words.append(f"source={quote(item.source)}")
    return " ".join(words)


def _slicer_text(landmarks: LandmarkSet, scale: float) -> str:
    # Always mm, whatever the requested units: the only other unit Slicer knows is um.
    points = [
        {"id": str(i + 1), "label": item.name, "description": _description(item),
         "position": [float(v) for v in item.position], "positionStatus": "defined",
         "selected": True, "locked": False, "visibility": True}
        for i, item in enumerate(landmarks)
    ]
    data = {"@schema": SLICER_SCHEMA,
            "markups": [{"type": "Fiducial", "coordinateSystem": "LPS", "coordinateUnits": "mm",
                         "controlPoints": points}]}
    return json.dumps(data, indent=1) + "\n"


def _fcsv_text(landmarks: LandmarkSet, scale: float) -> str:
    out = io.StringIO()
    out.write(f"# Markups fiducial file version = {FCSV_VERSION}\n# CoordinateSystem = LPS\n"
              f"# columns = {','.join(FCSV_COLUMNS)}\n")
    # Slicer quotes a label or description holding a comma or a double quote, as csv does.
    writer = csv.writer(out, lineterminator="\n")
    for i, item in enumerate(landmarks):
        x, y, z = item.position / scale
        writer.writerow([str(i + 1), _num(x), _num(y), _num(z), 0, 0, 0, 1, 1, 1, 0, item.name,
                         _description(item), ""])
    return out.getvalue()


def _pp_text(landmarks: LandmarkSet, scale: float) -> str:
    root = ET.Element("PickedPoints")
    document = ET.SubElement(root, "DocumentData")
    ET.SubElement(document, "DataFileName", name="")
    ET.SubElement(document, "templateName", name="")
    for item in landmarks:
        x, y, z = item.position / scale
        attrs = {"x": _num(x), "y": _num(y), "z": _num(z), "name": item.name, "active": "1",
                 "depth_mm": _num(item.depth_mm), "code": item.code, "source": item.source}
        if item.sd_mm is not None:
            attrs["sd_mm"] = _num(item.sd_mm)
        if item.side:
            attrs["side"] = item.side
        ET.SubElement(root, "point", attrs)
    ET.indent(root)
    return "<!DOCTYPE PickedPoints>\n" + ET.tostring(root, encoding="unicode") + "\n"
