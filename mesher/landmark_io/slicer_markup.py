"""3D Slicer's conventions shared by its two markup formats, ``.mrk.json`` and ``.fcsv``.

- Coordinate systems: LPS (the surface's) or RAS (x and y negated); older
  files give the numbers 0 (RAS) and 1 (LPS).
- Unlabelled points are named as Slicer's default label format ``%N-%d``
  would: the list's name (or the file name without its ending) and the
  point's 1-based place in the list, with a warning.
- pentamesh keeps depth, SD, code, side and source in a point's description
  as ``key=value`` words, values percent-encoded.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from urllib.parse import quote, unquote

import numpy as np

from ..errors import InputFileError
from .records import LANDMARK_FORMATS, LandmarkFileWarning

#: Factors that negate x and y: RAS <-> LPS.
FLIP_XY = np.array([-1.0, -1.0, 1.0])


def slicer_system(value, path: Path, what: str) -> np.ndarray:
    """Factors that take positions in Slicer coordinate system ``value`` to LPS, the surface's.

    Returns
    -------
    (3,) float64
        :data:`FLIP_XY` for RAS, ones for LPS.

    Raises
    ------
    InputFileError
        Neither LPS nor RAS (nor 0 or 1); ``what`` names the field in the message.
    """
    # Slicer reads the numbers of older files (0 = RAS, 1 = LPS) as well as the names.
    system = {"LPS": "LPS", "RAS": "RAS", "0": "RAS", "1": "LPS"}.get(str(value).strip().upper())
    if system is None:
        raise InputFileError(f"{path}: {what} {value!r}; expected LPS, RAS, 0 (RAS) or 1 (LPS)")
    return FLIP_XY if system == "RAS" else np.ones(3)


def description_fields(text) -> dict:
    """The pentamesh ``key=value`` words of a point's description (other words are ignored)."""
    fields = {}
    for word in str(text or "").split():
        if "=" in word:
            key, value = word.split("=", 1)
            if key in ("depth_mm", "sd_mm", "code", "side", "source"):
                fields[key] = unquote(value)
    return fields


def description(item) -> str:
    """The ``key=value`` words pentamesh writes into a point's description for landmark ``item``."""
    words = [f"depth_mm={item.depth_mm!r}", f"code={quote(item.code)}"]
    if item.sd_mm is not None:
        words.append(f"sd_mm={item.sd_mm!r}")
    if item.side:
        words.append(f"side={item.side}")
    words.append(f"source={quote(item.source)}")
    return " ".join(words)


def file_stem(path: Path) -> str:
    """The file name without its landmark ending (``marks.mrk.json`` -> ``marks``); ``F`` if empty."""
    name = path.name
    for ending in sorted(LANDMARK_FORMATS.values(), key=len, reverse=True):
        if name.lower().endswith(ending):
            return name[: -len(ending)] or "F"
    return path.stem or "F"


def _listing(names, most: int = 4) -> str:
    names = list(names)
    return ", ".join(names) if len(names) <= most else f"{names[0]}, {names[1]}, ..., {names[-1]}"


def warn_unlabelled(path: Path, list_name: str, names: list) -> None:
    """Warn that points of list ``list_name`` had no label and were given ``names``.

    Called by a reader that :func:`mesher.landmark_io.read_landmark_records`
    called, so the warning points at the caller of that.
    """
    if names:
        warnings.warn(
            f"{path}: {len(names)} control point(s) of point list {list_name!r} have no label; named "
            f"{_listing(names)} after the list and their place in it",
            LandmarkFileWarning, stacklevel=4,
        )
