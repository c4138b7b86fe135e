"""The quality report: summary figures, worst cells, histograms and a PNG.

:func:`quality_report` turns :class:`~mesher.quality.CellQuality` into a
JSON-ready dict (plain floats, ints, lists and strings; non-finite values become
``None`` and are counted), with the paper's published figures beside ours.
:func:`format_quality_summary` prints it as a short table for the command line;
:func:`write_histogram_png` draws the histograms (matplotlib, Agg, imported
only there).
"""

from __future__ import annotations

import math

import numpy as np

from .atomic import atomic_output
from .quality import METRIC_INFO, METRICS, CellQuality, cell_quality
from .volume import VolumeMesh

#: What the paper reports from Fluent (max skewness, max squish, max aspect ratio).
PAPER_FIGURES = {
    "two_surface_cfd": {
        "description": "three-zone CFD mesh, headform to respirator (378,400 wedges)",
        "cells": 378400,
        "skewness": 0.945,
        "squish": 0.975,
        "aspect_ratio": 342.0,
    },
    "face_model": {
        "description": "facial soft-tissue model (29,164 wedges)",
        "cells": 29164,
        "skewness": 0.855,
        "squish": 0.803,
        "aspect_ratio": 38.0,
    },
}

#: Cells listed per metric as the worst.
WORST_CELLS = 10

#: Histogram bins per metric.
HISTOGRAM_BINS = 20


def _number(value):
    """A JSON-safe float: ``None`` for NaN and infinities."""
    value = float(value)
    return value if math.isfinite(value) else None


def _bin_edges(info, finite: np.ndarray) -> np.ndarray:
    """Histogram edges: the metric's fixed range, log-spaced for ratios, else the data's."""
    if info.bounds is not None:
        low, high = info.bounds
        if len(finite):
            low, high = min(low, float(finite.min())), max(high, float(finite.max()))
        return np.linspace(low, high, HISTOGRAM_BINS + 1)
    if len(finite) == 0:
        return np.linspace(0.0, 1.0, HISTOGRAM_BINS + 1)
    low, high = float(finite.min()), float(finite.max())
    if info.name in ("aspect_ratio", "edge_ratio") and low >= 1.0:
        return np.geomspace(1.0, max(high, 1.0 + 1e-9), HISTOGRAM_BINS + 1)
    if high <= low:
        pad = max(abs(low) * 1e-6, 1e-12)
        low, high = low - pad, high + pad
    return np.linspace(low, high, HISTOGRAM_BINS + 1)


def _beyond(info, values: np.ndarray) -> int:
    """Cells beyond the metric's usual limit (non-finite values count as beyond)."""
    if info.limit is None:
        return 0
    with np.errstate(invalid="ignore"):
        bad = values > info.limit if info.worse == "high" else values <= info.limit
    return int(np.count_nonzero(bad | ~np.isfinite(values)))


def _worst(info, values: np.ndarray, centroid: np.ndarray, count: int) -> list[dict]:
    """The ``count`` worst cells, worst first, with their values and centroids."""
    key = np.where(np.isnan(values), np.inf, values) if info.worse == "high" else np.where(
        np.isnan(values), -np.inf, values)
    count = min(count, len(values))
    if count == 0:
        return []
    if info.worse == "high":
        pick = np.argpartition(-key, count - 1)[:count]
        pick = pick[np.argsort(-key[pick], kind="stable")]
    else:
        pick = np.argpartition(key, count - 1)[:count]
        pick = pick[np.argsort(key[pick], kind="stable")]
    return [
        {"cell": int(c), "value": _number(values[c]), "centroid_mm": [round(float(v), 6) for v in centroid[c]]}
        for c in pick
    ]


def metric_summary(info, values: np.ndarray, centroid: np.ndarray, worst: int = WORST_CELLS) -> dict:
    """Min / mean / max, limit count, worst cells and histogram of one metric."""
    finite = values[np.isfinite(values)]
    edges = _bin_edges(info, finite)
    counts, _ = np.histogram(np.clip(finite, edges[0], edges[-1]), bins=edges)
    return {
        "label": info.label,
        "source": info.source,
        "worse": info.worse,
        "min": _number(finite.min()) if len(finite) else None,
        "mean": _number(finite.mean()) if len(finite) else None,
        "max": _number(finite.max()) if len(finite) else None,
        "non_finite": int(len(values) - len(finite)),
        "limit": info.limit,
        "beyond_limit": _beyond(info, values),
        "worst_cells": _worst(info, values, centroid, worst),
        "histogram": {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]},
    }


def quality_report(mesh, quality: CellQuality | None = None, topology=None, worst: int = WORST_CELLS,
                   checkpoint=None) -> dict:
    """The quality section of a report, JSON-ready.

    Parameters
    ----------
    mesh : VolumeMesh
    quality : CellQuality, optional
        Computed here when not given.
    topology : FaceTopology, optional
        Passed to :func:`~mesher.quality.cell_quality` when it runs here.
    worst : int
        Worst cells listed per metric.

    Returns
    -------
    dict
        ``cells``, ``nodes``, ``metrics`` (per metric: label, source, min,
        mean, max, limit, beyond_limit, worst_cells with ids and centroids in
        mm, histogram edges and counts), ``limits`` (counts beyond the usual
        limits, keyed by a readable condition), ``nonpositive_volume``,
        ``paper`` (the published figures) and ``comparison`` (ours beside
        the paper's, per metric the paper gives), ``openfoam`` (the figures
        checkMesh prints, computed the same way; for a VolumeMesh), ``notes``.
    """
    openfoam = None
    if isinstance(mesh, VolumeMesh):
        from .foam_checks import foam_summary

        topology = topology or mesh.topology
        quality = quality or (mesh.quality if topology is mesh.topology else cell_quality(mesh, topology=topology))
        openfoam = foam_summary(mesh.points, mesh.wedges, topology, checkpoint=checkpoint)
    elif quality is None:
        quality = cell_quality(mesh, topology=topology)
    metrics = {
        info.name: metric_summary(info, getattr(quality, info.name), quality.centroid, worst)
        for info in METRICS
    }
    nonpositive = int(np.count_nonzero(quality.nonpositive))
    limits = {
        f"{info.name} {'>' if info.worse == 'high' else '<='} {info.limit:g}": metrics[info.name]["beyond_limit"]
        for info in METRICS if info.limit is not None and info.name != "volume"
    }
    limits["non-positive volume"] = nonpositive
    comparison = {
        name: {
            "ours_max": metrics[name]["max"],
            **{case: figures[name] for case, figures in PAPER_FIGURES.items()},
        }
        for name in ("skewness", "squish", "aspect_ratio")
    }
    notes = []
    if nonpositive and nonpositive == quality.n_cells:
        notes.append(
            "every wedge is inverted: the file may use the other wedge node order "
            "(VTK before 9.7 and meshio write VTU wedges as (0, 2, 1, 3, 5, 4))"
        )
    return {
        "cells": int(quality.n_cells),
        "nodes": int(mesh.n_points) if isinstance(mesh, VolumeMesh) else None,
        "metrics": metrics,
        "limits": limits,
        "nonpositive_volume": nonpositive,
        "paper": PAPER_FIGURES,
        "comparison": comparison,
        "openfoam": openfoam,
        "notes": notes,
    }


def _histograms(report_or_quality) -> dict:
    """``{metric: summary}`` from a report, a CellQuality or a VolumeMesh."""
    if isinstance(report_or_quality, dict):
        return report_or_quality["metrics"]
    if isinstance(report_or_quality, VolumeMesh):
        report_or_quality = cell_quality(report_or_quality)
    quality = report_or_quality
    return {
        info.name: metric_summary(info, getattr(quality, info.name), quality.centroid, worst=0)
        for info in METRICS
    }


def write_histogram_png(report_or_quality, path, title: str | None = None) -> None:
    """Draw one histogram per metric into a PNG, written atomically.

    Parameters
    ----------
    report_or_quality : dict or CellQuality or VolumeMesh
        A :func:`quality_report` dict (its histogram data is drawn as is), or
        metrics to summarise first.
    path : str or Path
    title : str, optional
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    metrics = _histograms(report_or_quality)
    figure = Figure(figsize=(14, 7), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.subplots(2, 4).ravel()
    paper_style = {"two_surface_cfd": ("tab:red", "paper CFD max"), "face_model": ("tab:green", "paper face max")}
    for ax, info in zip(axes, METRICS):
        summary = metrics[info.name]
        edges = np.asarray(summary["histogram"]["edges"])
        counts = np.asarray(summary["histogram"]["counts"])
        ax.stairs(counts, edges, fill=True, color="tab:blue", alpha=0.7)
        if info.name in ("aspect_ratio", "edge_ratio") and edges[0] > 0 and edges[-1] / edges[0] > 20:
            ax.set_xscale("log")
        ax.set_yscale("log" if counts.max(initial=0) > 100 else "linear")
        if info.limit is not None and edges[0] <= info.limit <= edges[-1]:
            ax.axvline(info.limit, color="black", linestyle="--", linewidth=1, label=f"limit {info.limit:g}")
        for case, figures in PAPER_FIGURES.items():
            value = figures.get(info.name)
            if value is not None and edges[0] <= value <= edges[-1]:
                colour, label = paper_style[case]
                ax.axvline(value, color=colour, linewidth=1, label=label)
        low, high = summary["min"], summary["max"]
        ax.set_title(f"{info.label}\nmin {_short(low)}  max {_short(high)}", fontsize=9)
        ax.tick_params(labelsize=7)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    axes[-1].axis("off")
    if isinstance(report_or_quality, dict):
        axes[-1].text(0.0, 0.9, f"{report_or_quality['cells']:,} wedges\n"
                      f"{report_or_quality['nonpositive_volume']:,} non-positive volumes",
                      fontsize=10, va="top")
    figure.suptitle(title or "pentamesh cell quality", fontsize=12)
    figure.tight_layout()
    with atomic_output(path) as tmp:
        figure.savefig(tmp, format="png")


def _short(value) -> str:
    if value is None:
        return "n/a"
    return f"{value:.4g}"


def format_quality_summary(report: dict) -> str:
    """A short text table of a :func:`quality_report` for the terminal."""
    lines = [f"quality of {report['cells']:,} wedges ({report['nonpositive_volume']:,} with non-positive volume)"]
    header = f"{'metric':<22}{'min':>11}{'mean':>11}{'max':>11}  {'limit':<9}{'beyond':>8}{'paper CFD':>11}{'paper face':>11}"
    lines += [header, "-" * len(header)]
    for name, summary in report["metrics"].items():
        info = METRIC_INFO[name]
        limit = "" if info.limit is None else f"{'>' if info.worse == 'high' else '<='} {info.limit:g}"
        paper = [PAPER_FIGURES[case].get(name) for case in ("two_surface_cfd", "face_model")]
        lines.append(
            f"{summary['label']:<22}{_short(summary['min']):>11}{_short(summary['mean']):>11}"
            f"{_short(summary['max']):>11}  {limit:<9}{summary['beyond_limit']:>8}"
            + "".join(f"{'' if p is None else _short(p):>11}" for p in paper)
        )
    for note in report.get("notes", []):
        lines.append(f"note: {note}")
    return "\n".join(lines)
