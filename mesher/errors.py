"""The error hierarchy of pentamesh: bad input on one side, bugs on the other.

Every public entry point raises a subclass of :class:`MesherError` for bad
input. The command line turns them into one line on stderr and exit status 2;
the GUI shows them in a message box. Messages name the file (where there is
one), what was found and what was expected.

A check of pentamesh's own results that fails (a wedge of non-positive volume
out of valid input, a solver that did not converge) is a bug, not bad input:
it raises :class:`InternalError`, which is deliberately *not* a
:class:`MesherError`, so that no handler of bad input catches it. The command
line reports it, and any other unexpected exception, as an internal error
with exit status 1; the GUI says it is a bug and keeps the user's work.
"""


class MesherError(ValueError):
    """Base class of all errors pentamesh reports to its users."""


class InputFileError(MesherError):
    """A file is missing, unreadable, of an unknown format or malformed."""


class SurfaceError(MesherError):
    """A surface is empty, has NaN coordinates, bad indices or no area."""


class ParameterError(MesherError):
    """A setting is out of range (sizes, counts, ratios, memory estimates)."""


class NoVolumeError(MesherError):
    """The surfaces do not overlap in projection, or bound no volume."""


class ExportError(MesherError):
    """A mesh cannot be written: invalid cells, unknown format, unwritable path."""


class InternalError(RuntimeError):
    """A bug in pentamesh: one of its checks of its own results failed.

    The message says what was found and what was expected (``"12 wedges with
    non-positive volume; expected none from surfaces that passed the input
    checks"``); the command line adds ``internal error:`` and the request to
    report it, so the message itself should not.
    """
