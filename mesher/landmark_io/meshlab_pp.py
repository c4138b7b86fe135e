"""MeshLab picked points (``.pp``).

XML ``<PickedPoints>`` with ``<point x= y= z= name= active=/>``; points with
``active="0"`` are skipped. pentamesh adds the attributes ``depth_mm``,
``sd_mm``, ``code`` and ``side``, which MeshLab ignores. The file has no
units, so coordinates are in ``units``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import InputFileError
from .records import number, record


def read_pp(text: str, path: Path) -> list[dict]:
    """Records of the active points of a picked points file, coordinates in file units.

    Raises
    ------
    InputFileError
        Not XML, another root element, or a point without x, y or z.
    """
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
        out.append(record(path, a.get("name"), (a["x"], a["y"], a["z"]), a.get("depth_mm"), a.get("sd_mm"),
                          a.get("code"), a.get("side"), a.get("source"), side_known="depth_mm" in a))
    return out


def pp_text(landmarks, scale: float) -> str:
    """A picked points file of ``landmarks`` (a LandmarkSet), coordinates divided by ``scale`` (mm per unit)."""
    root = ET.Element("PickedPoints")
    document = ET.SubElement(root, "DocumentData")
    ET.SubElement(document, "DataFileName", name="")
    ET.SubElement(document, "templateName", name="")
    for item in landmarks:
        x, y, z = item.position / scale
        attrs = {"x": number(x), "y": number(y), "z": number(z), "name": item.name, "active": "1",
                 "depth_mm": number(item.depth_mm), "code": item.code, "source": item.source}
        if item.sd_mm is not None:
            attrs["sd_mm"] = number(item.sd_mm)
        if item.side:
            attrs["side"] = item.side
        ET.SubElement(root, "point", attrs)
    ET.indent(root)
    return "<!DOCTYPE PickedPoints>\n" + ET.tostring(root, encoding="unicode") + "\n"
