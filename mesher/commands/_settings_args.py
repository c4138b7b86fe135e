"""Command-line flags made from the settings types' fields (:mod:`mesher.settings`).

A field declared with a ``flag`` becomes one option whose help ends with the
field's true default, and whose value, when given, replaces the field; a flag
left out keeps the default (or the preset's value). Settings made of several
values (layer rules, smoothing, the frame) have their own flags in the
commands, with their defaults also taken from the settings type.

The parser reads the fields' flags, help texts and described defaults from
:mod:`mesher.commands._catalogue`, plain data made from the settings types
(``python -m mesher.commands._make_catalogue``; ``tests/test_startup.py``
checks that it is what the types say), so that ``pentamesh COMMAND --help``
does not import the settings types and numpy with them.
"""

from __future__ import annotations

import argparse


def positive_float(text: str) -> float:
    """A positive, finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a positive number")
    return value


def positive_int(text: str) -> int:
    """A whole number of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number of at least 1")
    return value


_PARSERS = {"positive_float": positive_float, "positive_int": positive_int, None: None}


def settings_field(cls, name: str):
    """The ``dataclasses.Field`` ``name`` of a settings type (KeyError naming the type if absent)."""
    import dataclasses

    for f in dataclasses.fields(cls):
        if f.name == name:
            return f
    raise KeyError(f"{cls.__name__} has no setting {name!r}")


def describe(value, unit: str = "") -> str:
    """A default as the help text shows it: ``1 mm``, ``off``, ``5 layers``."""
    from ..levels import Graded, UniformCount, UniformSpacing

    if value is None:
        return "off"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, UniformCount):
        return f"{value.n} layers"
    if isinstance(value, UniformSpacing):
        return f"layers at most {value.spacing_mm:g} mm"
    if isinstance(value, Graded):
        return f"{value.n} layers graded from {value.first_mm:g} mm by {value.growth:g}"
    if isinstance(value, float):
        return f"{value:g}" + (f" {unit}" if unit else "")
    return f"{value}" + (f" {unit}" if unit else "")


def default_of(cls, name: str) -> str:
    """The default of a field, described for help texts."""
    return describe(getattr(cls(), name), settings_field(cls, name).metadata.get("unit", ""))


def add_settings_arguments(group, settings: str, names, help_overrides: dict | None = None) -> None:
    """Add the flag of each named field of a settings type to an argparse parser or group.

    Parameters
    ----------
    group : argparse parser or argument group
    settings : str
        The name of a settings type of :mod:`mesher.settings` (``"MeshSettings"``);
        its fields' flags, help texts and defaults are read from
        :mod:`mesher.commands._catalogue`.
    names : sequence of str
        Field names; each must have a ``flag``.
    help_overrides : dict, optional
        ``{name: help}`` where a command says more than the field's help.
    """
    from ._catalogue import SETTINGS

    flags = SETTINGS[settings]["flags"]
    for name in names:
        if name not in flags:
            raise KeyError(f"{settings}.{name} has no command-line flag")
        meta = flags[name]
        text = (help_overrides or {}).get(name, meta["help"])
        kwargs = {"dest": name, "default": None, "help": f"{text} (default {meta['default']})"}
        if meta["choices"]:
            kwargs["choices"] = meta["choices"]
        else:
            kwargs["type"] = _PARSERS[meta["parse"]]
            kwargs["metavar"] = meta["metavar"]
        group.add_argument(meta["flag"], **kwargs)


def shown_default(settings: str, key: str) -> str:
    """The default of a composite setting as its command's help shows it.

    Parameters
    ----------
    settings : str
        The name of a settings type (``"CfdSettings"``).
    key : str
        A field, or a field's attribute (``"layers"``, ``"smoothing.lam"``,
        ``"outside_layers.first_mm"``); see ``SHOWN`` in
        :mod:`mesher.commands._make_catalogue`.
    """
    from ._catalogue import SETTINGS

    return SETTINGS[settings]["shown"][key]


def changes_from_args(cls, args, names) -> dict:
    """``{field: value}`` of the named fields whose flags were given."""
    return {name: getattr(args, name) for name in names if getattr(args, name, None) is not None}
