"""3D Slicer markups fiducial CSV (``.fcsv``, Slicer 3 and 4).

Comment lines ``# Markups fiducial file version = 4.11``, ``#
CoordinateSystem = LPS`` (or ``RAS``, or the numbers of older files: 0 =
RAS, 1 = LPS; no such line: RAS, as Slicer 3 and 4 wrote) and ``# columns
= id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID``, then
one row per point (fields with commas in double quotes). The columns line
names the columns when present; without it a versioned file has the
columns above and an unversioned (Slicer 3) file ``label,x,y,z,sel,vis``.
Labels, unlabelled points (named after the file, e.g. ``marks-3``),
coordinate systems and the ``desc`` words are treated as in
``.mrk.json`` (:mod:`mesher.landmark_io.slicer_markup`); the file has no
units, so coordinates are in ``units``.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..errors import InputFileError
from .records import number, point, record
from .slicer_markup import description, description_fields, file_stem, slicer_system, warn_unlabelled

#: Columns of a versioned ``.fcsv`` file without a ``# columns`` line (Slicer 4 and later),
#: and of an unversioned one (Slicer 3).
FCSV_COLUMNS = ("id", "x", "y", "z", "ow", "ox", "oy", "oz", "vis", "sel", "lock", "label", "desc",
                "associatedNodeID")
FCSV_SLICER3_COLUMNS = ("label", "x", "y", "z", "sel", "vis")

#: The version in the ``.fcsv`` files pentamesh writes. Slicer reads it only to tell versioned files
#: (Slicer 4 and later) from Slicer 3 ones; the coordinate system is written as a word, as Slicer 5 does.
FCSV_VERSION = "4.11"


def read_fcsv(text: str, path: Path) -> list[dict]:
    """Records of a fiducial CSV file, coordinates in file units (LPS).

    Raises
    ------
    InputFileError
        No x, y and z columns, an unknown coordinate system, or a short row.

    Warns
    -----
    LandmarkFileWarning
        Points without a label.
    """
    header, rows = {}, []
    for line_number, line in enumerate(text.splitlines(), 1):
        if line.startswith("#"):
            key, equals, value = line[1:].partition("=")
            if equals:
                header[key.strip()] = value.strip()
        elif line.strip():
            rows.append((line_number, line))
    if "columns" in header:
        columns = [c.strip() for c in header["columns"].split(",")]
    elif "Markups fiducial file version" in header:
        columns = list(FCSV_COLUMNS)
    else:
        columns = list(FCSV_SLICER3_COLUMNS)
    if not {"x", "y", "z"} <= set(columns):
        raise InputFileError(f"{path}: columns = {','.join(columns)}; expected {','.join(FCSV_COLUMNS)} "
                             "(a Slicer markups fiducial file)")
    flip = slicer_system(header.get("CoordinateSystem", "RAS"), path, "CoordinateSystem =")
    where = {name: i for i, name in reversed(list(enumerate(columns)))}
    stem = file_stem(path)
    out, unlabelled = [], []
    for index, (line_number, line) in enumerate(rows, 1):
        fields = next(csv.reader([line]))
        if len(fields) <= max(where[c] for c in "xyz"):
            raise InputFileError(f"{path}: line {line_number} has {len(fields)} field(s); expected "
                                 f"{','.join(columns)}")
        fields += [""] * (len(columns) - len(fields))
        label = fields[where["label"]].strip() if "label" in where else ""
        if not label:
            label = f"{stem}-{index}"
            unlabelled.append(label)
        position = point([fields[where[c]] for c in "xyz"], path, f"{label} (line {line_number})") * flip
        desc = description_fields(fields[where["desc"]]) if "desc" in where else {}
        out.append(record(path, label, position, desc.get("depth_mm"), desc.get("sd_mm"), desc.get("code"),
                          desc.get("side"), desc.get("source"), side_known="depth_mm" in desc))
    warn_unlabelled(path, stem, unlabelled)
    return out


def fcsv_text(landmarks, scale: float) -> str:
    """A fiducial CSV file of ``landmarks`` (a LandmarkSet), LPS, coordinates divided by ``scale`` (mm per unit)."""
    out = io.StringIO()
    out.write(f"# Markups fiducial file version = {FCSV_VERSION}\n# CoordinateSystem = LPS\n"
              f"# columns = {','.join(FCSV_COLUMNS)}\n")
    # Slicer quotes a label or description holding a comma or a double quote, as csv does.
    writer = csv.writer(out, lineterminator="\n")
    for i, item in enumerate(landmarks):
        x, y, z = item.position / scale
        writer.writerow([str(i + 1), number(x), number(y), number(z), 0, 0, 0, 1, 1, 1, 0, item.name,
                         description(item), ""])
    return out.getvalue()
