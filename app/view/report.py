"""The quality report as a compact fixed-width table for the side panel.

Plain text from :func:`mesher.quality_report.quality_report` output (no GUI
import, so the tests read it); the panel shows it in a monospace font.
"""

from __future__ import annotations

import textwrap

#: Short metric names that fit the panel's first column.
SHORT_NAMES = {
    "skewness": "skewness",
    "aspect_ratio": "aspect",
    "squish": "squish",
    "orthogonal_quality": "orth.qual",
    "scaled_jacobian": "scaled J",
    "edge_ratio": "edge ratio",
    "volume": "vol mm^3",
}

#: Characters of the table's rows; the panel (app.view.window.PANEL_WIDTH_EM) fits them
#: in its monospace font beside the scroll bar, and longer lines are wrapped to it.
REPORT_WIDTH_CHARS = 51

#: The paper's mesh the app's mode compares with.
PAPER_CASE = {"landmarks": "face_model", "two_surfaces": "two_surface_cfd", "cfd": "two_surface_cfd"}


def _num(value) -> str:
    """At most 6 characters: 4 significant digits, n/a for None."""
    if value is None:
        return "n/a"
    value = float(value)
    if value != 0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
        return f"{value:.0e}"
    text = f"{value:.4g}"
    return text if len(text) <= 6 else f"{value:.3g}"


def mesh_report_lines(report, width: int = 180) -> list[str]:
    """What the mesher's report says beyond the counts: areas left out by reason, and warnings.

    Parameters
    ----------
    report : mesher.report.MeshReport
    width : int
        Longest line (the panel's label wraps it: about three of its lines);
        longer warnings are cut with "..." (the report's tooltip has them whole).
    """
    lines = []
    left = report.left_out_mm2()
    if left:
        lines.append("left out (mm^2): " + ", ".join(f"{reason} {area:.0f}" for reason, area in left.items()))
    for warning in report.warnings:
        text = f"warning: {warning}"
        lines.append(text if len(text) <= width else text[:width - 3] + "...")
    return lines


def fit_width(text: str, width: int = REPORT_WIDTH_CHARS) -> str:
    """``text`` with every line longer than ``width`` wrapped at spaces (the rest indented),
    so that no line of the panel's fixed-width report runs under its scroll bar."""
    return "\n".join(textwrap.fill(line, width, subsequent_indent="  ") if len(line) > width else line
                     for line in text.split("\n"))


def quality_table(report: dict, mode: str = "landmarks") -> str:
    """The report's metrics as rows: min, mean, max, limit, cells beyond it,
    and the paper's maximum for the mode's case; then the checkMesh figures.

    Parameters
    ----------
    report : dict
        :func:`mesher.quality_report.quality_report` output.
    mode : {"landmarks", "two_surfaces"}
        Picks the paper's case: the face model or the two-surface CFD mesh.
    """
    case = PAPER_CASE.get(mode, "face_model")
    paper = (report.get("paper") or {}).get(case, {})
    header = f"{'metric':<10}{'min':>7}{'mean':>7}{'max':>7} {'limit':<7}{'beyond':>6}{'paper':>6}"
    lines = [header]
    for name, m in report["metrics"].items():
        worse = m.get("worse", "high")
        limit = "" if m.get("limit") is None else f"{'>' if worse == 'high' else '<='}{m['limit']:g}"
        figure = paper.get(name)
        lines.append(
            f"{SHORT_NAMES.get(name, name[:10]):<10}{_num(m['min']):>7}{_num(m['mean']):>7}{_num(m['max']):>7} "
            f"{limit:<7}{m.get('beyond_limit', 0):>6}{'' if figure is None else _num(figure):>6}"
        )
    if paper:
        what = "face model" if case == "face_model" else "CFD mesh"
        lines.append(f"paper: max of its {what} ({paper.get('cells', 0):,} wedges)")
    foam = report.get("openfoam")
    if foam:
        lines.append(f"checkMesh: skew {_num(foam['max_skewness'])}, non-orth "
                     f"{foam['max_non_orthogonality_deg']:.1f} deg, aspect {_num(foam['max_aspect_ratio'])}")
    for note in report.get("notes") or ():
        lines.append(f"note: {note}")
    return "\n".join(lines)
