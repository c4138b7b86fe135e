"""Landmark tables in CSV (``.csv``).

Header ``name,x,y,z,depth_mm``; optional columns ``sd_mm``, ``code``,
``side`` and ``source``; an empty ``depth_mm`` (or no such column) takes the
depth from the table. Lines starting with ``#`` are comments. The file has no
units, so coordinates are in ``units``.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..errors import InputFileError
from .records import number, record


def read_csv(text: str, path: Path) -> list[dict]:
    """Records of a CSV landmark table, coordinates in file units.

    Raises
    ------
    InputFileError
        A header without ``name``, ``x``, ``y`` and ``z``, or a bad row.
    """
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
        record(path, row["name"], (row["x"], row["y"], row["z"]), row.get("depth_mm"), row.get("sd_mm"),
               row.get("code"), row.get("side"), row.get("source"), side_known="side" in fields)
        for row in rows
    ]


def csv_text(landmarks, scale: float) -> str:
    """A CSV table of ``landmarks`` (a LandmarkSet), coordinates divided by ``scale`` (mm per unit)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["name", "x", "y", "z", "depth_mm", "sd_mm", "code", "side", "source"])
    for item in landmarks:
        x, y, z = item.position / scale
        writer.writerow([item.name, number(x), number(y), number(z), number(item.depth_mm), number(item.sd_mm),
                         item.code, item.side or "", item.source])
    return out.getvalue()
