"""The ``pentamesh`` command line.

Each subcommand is one module in :mod:`mesher.commands` defining ``NAME``,
``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``. Errors of the
:class:`~mesher.errors.MesherError` family become one line on stderr and exit
status 2; nothing is written on failure.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line (not the usage block) on bad arguments."""

    def error(self, message):
        self.exit(2, f"pentamesh: error: {message}\n")


def _commands():
    from . import commands

    found = []
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if not info.name.startswith("_"):
            found.append(importlib.import_module(f"{commands.__name__}.{info.name}"))
    return sorted(found, key=lambda m: getattr(m, "ORDER", 50))


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(
        prog="pentamesh",
        description="Layered wedge (pentahedral) volume meshes between unclosed surfaces.",
    )
    parser.add_argument("--version", action="version", version=f"pentamesh {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in _commands():
        command = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input)."""
    from .errors import MesherError
    from .resources import prefer_small_pages

    prefer_small_pages()  # before the commands import numpy
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except MesherError as exc:
        print(f"pentamesh: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("pentamesh: error: out of memory; use a coarser grid or fewer layers", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader of our output went away (e.g. `| head`); not an error of ours.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("pentamesh: interrupted; nothing was written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
