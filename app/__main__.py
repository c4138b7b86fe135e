"""``pentamesh-gui [SESSION.pentamesh | SESSION.json | SURFACE ...]``: open the desktop application.

With no arguments the built-in demo case opens. Environment:
``PENTAMESH_AUTOSAVE`` (autosave file), ``PENTAMESH_TEST_STATE`` (tests: the
app writes its state as JSON there several times a second),
``PENTAMESH_NO_RESTORE=1`` (do not offer to restore an autosave).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from mesher.commands._common import add_units_arguments, units_from_args

from . import DEFAULT_SIZE, MODES


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pentamesh-gui", description=__doc__.splitlines()[0])
    parser.add_argument("inputs", nargs="*", help="a session (.pentamesh, or an older .json) or one or two surface files")
    add_units_arguments(parser, "the surface files")
    parser.add_argument("--mode", choices=MODES, help="start in this mode")
    parser.add_argument("--size", default="{}x{}".format(*DEFAULT_SIZE), help="window size in pixels, WIDTHxHEIGHT")
    return parser


def _unreachable_x_display() -> str | None:
    """``DISPLAY`` when no X server answers on it, else None (also off X11, or without libX11 to ask).

    Open3D's window library only logs a failed connection and then spins the
    main loop forever, so the application asks Xlib first.
    """
    display = os.environ.get("DISPLAY")
    if not sys.platform.startswith("linux") or not display or os.environ.get("WAYLAND_DISPLAY"):
        return None
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("X11")
    if name is None:
        return None
    try:
        xlib = ctypes.CDLL(name)
    except OSError:
        return None
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    connection = xlib.XOpenDisplay(display.encode())
    if not connection:
        return display
    xlib.XCloseDisplay(connection)
    return None


def main(argv=None) -> int:
    started = time.monotonic()
    from mesher.resources import prefer_small_pages

    prefer_small_pages()  # before open3d and the mesher import numpy
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        parser.error(f"--size {args.size!r}: expected WIDTHxHEIGHT, e.g. 1280x800")
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("pentamesh-gui: error: no display (DISPLAY is not set); run it on a desktop, "
              "or headless under `xvfb-run -a .venv/bin/pentamesh-gui`", file=sys.stderr)
        return 2
    unreachable = _unreachable_x_display()
    if unreachable:
        print(f"pentamesh-gui: error: cannot open the X display {unreachable!r} (no X server answers there); "
              "check DISPLAY, or run headless under `xvfb-run -a .venv/bin/pentamesh-gui`", file=sys.stderr)
        return 1

    import open3d.visualization.gui as gui

    from .backend import MesherBackend
    from .controller import Controller
    from .state import AppState, default_autosave_path
    from .view.window import MainWindow

    app = gui.Application.instance
    app.initialize()
    # No autosave while starting: loading the inputs must not replace the
    # autosave an earlier run left before the user chose to restore it.
    autosave = default_autosave_path()
    state = AppState()
    controller = Controller(state, MesherBackend())
    pending = None if os.environ.get("PENTAMESH_NO_RESTORE") == "1" else controller.pending_autosave(autosave)
    window = MainWindow(controller, width, height)
    window.started = started
    from mesher.session import SESSION_SUFFIX

    sessions = [p for p in args.inputs if p.lower().endswith((".json", SESSION_SUFFIX))]
    if sessions:
        controller.open_session(sessions[0])
    elif args.inputs:
        for i, path in enumerate(args.inputs[:2]):
            controller.open_surface(path, role=f"surface{i + 1}", units=units_from_args(args))
        if len(args.inputs) >= 2 and not args.mode:
            controller.set_mode("two_surfaces")
        state.reset_history(state.document)
    else:
        controller.open_demo()
    if not state.surfaces:
        # What was asked for could not be opened (the message box says why):
        # the demo, rather than an empty window.
        controller.open_demo()
        state.status = f"demo case: {', '.join(args.inputs)} could not be opened"
    if args.mode and args.mode != state.document.mode:
        # A start-up choice, not an edit: the history starts in that mode.
        controller.set_mode(args.mode)
        state.reset_history(state.document, saved=state.saved_document is not None)
    state.autosave_path = autosave
    window.sync(state)
    if pending is not None:
        window.ask_restore(pending)
    app.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())

