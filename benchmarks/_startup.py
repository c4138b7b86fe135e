"""The start-up every benchmark child does before its clock runs on the work.

It is what ``pentamesh`` has done before it reads a file: numpy's huge-page
advice turned off (:func:`mesher.resources.prefer_small_pages`, before numpy
loads), the libraries imported, and the output format checked, which loads
the writers. Everything after it counts as work.
"""

from __future__ import annotations


def command_line_startup(output_name: str) -> float:
    """Do the command line's start-up for an output file name; return its seconds."""
    import time

    from mesher.resources import prefer_small_pages

    prefer_small_pages()
    start = time.perf_counter()
    import meshio  # noqa: F401  (imported lazily by the surface reader)

    import mesher.quality  # noqa: F401  (imported lazily by the VTU export)
    from mesher.export import format_for

    format_for(output_name)
    return time.perf_counter() - start
