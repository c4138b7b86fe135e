"""``pentamesh formats``: list the mesh formats ``--format`` accepts.

One row per registered format: its name, the file endings it is written for,
whether it is the one chosen for those endings when no ``--format`` is given,
and what it holds. The "default" column is worked out by the same lookup
``write_mesh`` uses (:func:`format_rows`), so it cannot drift from what the
other commands do. The command prints the rows recorded in
:mod:`mesher.commands._catalogue`, which ``tests/test_startup.py`` checks
against :func:`format_rows`, so that it loads neither numpy nor the writers.
"""

from __future__ import annotations

NAME = "formats"
HELP = "list the mesh output formats (name, extensions, default for the extension, description)"
ORDER = 45


def add_arguments(parser) -> None:
    """No options."""


def format_rows() -> list[tuple[str, str, str, str]]:
    """``(name, extensions, default, description)`` for every registered format, by name.

    ``default`` is ``"yes"`` when the format is picked for all its extensions
    without ``--format``, ``"no"`` when for none, else the extensions it is
    picked for.
    """
    from ..export import FORMATS, _load_all, format_for

    _load_all()
    rows = []
    for name in sorted(FORMATS):
        fmt = FORMATS[name]
        picked = [ext for ext in fmt.extensions if format_for(f"mesh{ext}") is fmt]
        default = "yes" if len(picked) == len(fmt.extensions) else ", ".join(picked) if picked else "no"
        rows.append((name, ", ".join(fmt.extensions), default, fmt.description))
    return rows


def run(args) -> int:
    from ._catalogue import FORMATS

    header = ("format", "extensions", "default", "description")
    rows = [header, *FORMATS]
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    for row in rows:
        print("  ".join(cell.ljust(width) for cell, width in zip(row[:3], widths)) + "  " + row[3])
    print("Without --format, the file's extension picks the format marked default.")
    return 0
