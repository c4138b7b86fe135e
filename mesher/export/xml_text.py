"""XML attribute values for the writers that build XML as text (VTU, FEBio).

``xml.sax.saxutils.quoteattr`` does the same, but importing it pulls in
urllib and ssl (about 50 ms, a twentieth of a whole problem-1 run).
"""

from __future__ import annotations

_ENTITIES = (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ('"', "&quot;"),
             ("\n", "&#10;"), ("\r", "&#13;"), ("\t", "&#9;"))


def quoted(value: str) -> str:
    """``value`` escaped and in double quotes, ready to follow ``name=``."""
    for char, entity in _ENTITIES:
        value = value.replace(char, entity)
    return f'"{value}"'
