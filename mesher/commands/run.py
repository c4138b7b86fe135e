"""``pentamesh run SESSION.json [-o OUT]``: rebuild the mesh of a session file, bit for bit.

Every input file must be where the session says and have the recorded SHA-256;
otherwise the command stops with a message naming the file.
"""

from __future__ import annotations

NAME = "run"
HELP = "rebuild the mesh of a saved session (same inputs, same settings, same mesh)"
ORDER = 30


def add_arguments(parser) -> None:
    parser.add_argument("session", metavar="SESSION.json", help="a session saved by pentamesh or its GUI")
    parser.add_argument("-o", "--output", metavar="OUT", help="mesh file (default: the session's output)")
    parser.add_argument("--format", help="output format name (default: the session's, or the extension's)")
    parser.add_argument("--force", action="store_true", help="write even if some wedges have non-positive volume")


def run(args) -> int:
    from ..errors import ParameterError
    from ..export import format_for, write_mesh
    from ..session import load_session, run_session
    from ._common import format_notice

    session = load_session(args.session)
    output = args.output or (session.output or {}).get("path")
    if not output:
        raise ParameterError(f"{args.session}: the session names no output file; give one with -o")
    fmt = args.format or (None if args.output else (session.output or {}).get("format"))
    format_for(output, fmt)
    result = run_session(session)
    written = write_mesh(result.mesh, output, fmt=fmt, force=args.force)
    print(f"wrote {output}: {result.mesh.n_points} nodes, {result.mesh.n_cells} wedges ({session.mode} session)")
    notice = format_notice(written, fmt)
    if notice:
        print(notice)
    return 0
