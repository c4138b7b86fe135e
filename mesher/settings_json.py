"""The dict form of settings: every field's value as JSON and back (reports, session files).

Layer rules become ``{"rule": "UniformCount", "n": 5}``, smoothing its fields,
the frame ``"input"``, ``"pca"``, ``{"origin", "rotation"}`` or ``{"axis"}``,
tuples and arrays lists. :meth:`mesher.settings.MeshSettings.as_dict` and
``from_dict`` apply these to every field.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .errors import ParameterError
from .frame import Frame
from .levels import LAYER_RULES
from .smooth import Smoothing


def to_json(name: str, value):
    if isinstance(value, tuple(LAYER_RULES.values())):
        return {"rule": type(value).__name__, **dataclasses.asdict(value)}
    if isinstance(value, Smoothing):
        return dataclasses.asdict(value)
    if name == "frame":
        return frame_to_json(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return [v.tolist() if isinstance(v, np.ndarray) else v for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def from_json(name: str, value, where: str):
    if name in ("layers", "outside_layers"):
        if not isinstance(value, dict):
            raise ParameterError(f"{where}: {name} {value!r}; expected an object with a \"rule\"")
        layer = dict(value)
        rule = layer.pop("rule", None)
        if rule not in LAYER_RULES:
            raise ParameterError(f"{where}: layer rule {rule!r}; expected UniformCount, UniformSpacing or Graded")
        return LAYER_RULES[rule](**layer)
    if name == "smoothing":
        if not isinstance(value, dict):
            raise ParameterError(f"{where}: smoothing {value!r}; expected an object")
        return Smoothing(**value)
    if name == "frame":
        return frame_from_json(value, where)
    if name in ("surface_names", "zone_names"):
        if not isinstance(value, (list, tuple)) or not all(isinstance(n, str) for n in value):
            raise ParameterError(f"{where}: {name} {value!r}; expected a list of names")
        return tuple(value)
    if name == "bounds_xy" and value is not None:
        bounds = _vector(value, (2, 2), "bounds_xy", where)
        if not (bounds[1] > bounds[0]).all():
            raise ParameterError(f"{where}: bounds_xy {value!r}; expected [[xmin, ymin], [xmax, ymax]] with min < max")
        return bounds.tolist()
    if name == "size_xy" and value is not None:
        return tuple(_vector(value, (2,), "size_xy", where).tolist())
    return value


def frame_to_json(frame):
    """A frame setting ("input", "pca", Frame or axis) in its JSON form."""
    if isinstance(frame, Frame):
        return frame.as_dict()
    if isinstance(frame, str):
        return frame
    return {"axis": np.asarray(frame, dtype=float).tolist()}


def _vector(value, shape, what, where) -> np.ndarray:
    """A finite float array of ``shape`` from JSON, or a ParameterError naming it."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape or not np.isfinite(array).all():
        raise ParameterError(f"{where}: {what} {value!r}; expected {' x '.join(map(str, shape))} finite numbers")
    return array


def frame_from_json(value, where="session"):
    """The inverse of :func:`frame_to_json`."""
    if isinstance(value, str):
        return value
    if isinstance(value, dict) and {"origin", "rotation"} <= set(value):
        return Frame(_vector(value["origin"], (3,), "frame origin", where),
                     _vector(value["rotation"], (3, 3), "frame rotation", where))
    if isinstance(value, dict) and "axis" in value:
        axis = _vector(value["axis"], (3,), "frame axis", where)
        if not np.linalg.norm(axis) > 1e-12:
            raise ParameterError(f"{where}: frame axis {axis.tolist()} has no direction; expected a non-zero vector")
        return axis
    raise ParameterError(f"{where}: frame {value!r}; expected 'input', 'pca', {{origin, rotation}} or {{axis}}")
