"""The report of a mesh: one typed shape for every problem, one way to print it.

:class:`MeshReport` is what every mesher returns beside its mesh (problem 1,
the tissue layer, the CFD stack): counts, areas meshed and left out by
reason, volumes, the checks the repair judged, seconds per stage and
warnings, plus a ``details`` mapping for what only one problem has (the
column status counts of problem 1, the virtual surface of problem 2, the
exterior and steep-wall figures of the CFD stack). It reads like the JSON
dict it writes (``report["counts"]``), and :meth:`MeshReport.as_dict` gives
that dict. :func:`summary_lines` prints any report for the terminal; the GUI
shows :meth:`MeshReport.left_out_mm2` and the warnings.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from . import __version__
from .surface import Surface

#: Keys of ``areas_mm2`` that are not areas left out.
_NOT_LEFT_OUT = ("meshed", "segment_k")

#: Reasons not shown: columns outside either surface's projection.
_QUIET_REASONS = ("no_surface1", "no_surface2")


@dataclass(frozen=True)
class MeshReport(Mapping):
    """What was learned making a mesh (JSON-ready values throughout).

    Attributes
    ----------
    problem : {"two_surfaces", "tissue", "cfd"}
    inputs : tuple of dict
        :func:`surface_summary` of each input surface.
    settings : dict
        The settings' dict form.
    frame : dict
        The projection frame and whether it was turned.
    counts : dict
        Nodes, wedges, layers, columns, base triangles, face-set sizes, pieces, ...
    areas_mm2 : dict of str to float
        ``meshed``, ``segment_k`` and every reason an area was left out (mm^2).
    volume_mm3 : float
    zone_volume_mm3 : dict of str to float
    layer_height_mm : dict
        ``min`` and ``max``.
    openfoam_checks, fluent_checks : dict
        What the repair judged (:class:`mesher.repair.RepairResult` summaries).
    smoothing : dict
    seconds : dict of str to float
        Per stage.
    warnings : tuple of str
    details : dict
        Problem-specific sections, written at the top level of :meth:`as_dict`.
    """

    problem: str
    inputs: tuple
    settings: dict
    frame: dict
    counts: dict
    areas_mm2: dict
    volume_mm3: float
    zone_volume_mm3: dict
    layer_height_mm: dict
    openfoam_checks: dict
    fluent_checks: dict
    smoothing: dict
    seconds: dict
    warnings: tuple = ()
    details: dict = field(default_factory=dict)
    pentamesh_version: str = __version__

    def as_dict(self) -> dict:
        """The JSON form: every field, ``details`` merged at the top level."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "details"}
        out["inputs"] = list(self.inputs)
        out["warnings"] = list(self.warnings)
        clash = set(out) & set(self.details)
        if clash:
            raise ValueError(f"report details {sorted(clash)} clash with the report's fields")
        return {**out, **self.details}

    def left_out_mm2(self) -> dict:
        """``{reason: mm^2}`` of the areas left out (:func:`left_out`)."""
        return left_out(self.areas_mm2)

    # Mapping: the report reads like its dict form.
    def __getitem__(self, key):
        return self.as_dict()[key]

    def __iter__(self):
        return iter(self.as_dict())

    def __len__(self):
        return len(self.as_dict())


def left_out(areas_mm2: dict) -> dict:
    """``{reason: mm^2}`` of the areas a report's ``areas_mm2`` says were left out, largest first.

    Zeros are dropped, and so are the columns outside either surface's
    projection (``no_surface1``, ``no_surface2``): Segment K reaches past a
    surface there, nothing was lost. ``columns_`` prefixes are dropped.
    """
    left = {(k[len("columns_"):] if k.startswith("columns_") else k): float(v)
            for k, v in areas_mm2.items() if k not in _NOT_LEFT_OUT}
    return dict(sorted(((k, v) for k, v in left.items() if v > 0 and k not in _QUIET_REASONS), key=lambda kv: -kv[1]))


def surface_summary(surface: Surface) -> dict:
    """JSON-ready description of an input surface for reports."""
    return {
        "name": surface.name,
        "source": surface.source,
        "units": surface.units,
        "vertices": surface.n_points,
        "triangles": surface.n_triangles,
        "closed": surface.is_closed(),
        "cleanup": surface.cleanup.as_dict(),
    }


def stack_report(problem: str, surfaces, settings: dict, front, assembled, limits, left_out: dict, smoothing: dict,
                 seconds: dict, warnings, counts: dict | None = None, details: dict | None = None) -> MeshReport:
    """The report of a stack (:mod:`mesher.stack_core`), from what every problem shares.

    Parameters
    ----------
    problem : str
    surfaces : sequence of Surface
    settings : dict
    front : FrontEnd
    assembled : Assembled
    limits : RepairLimits
    left_out : dict of str to float
        Area left out by reason (mm^2), in the order to show.
    smoothing : dict
    seconds : dict
    warnings : sequence of str
    counts : dict, optional
        Problem-specific counts, after the shared ones.
    details : dict, optional
        Problem-specific sections.
    """
    mesh, footprint, built = assembled.mesh, front.footprint, assembled.built
    tri_area = footprint.triangle_areas()
    layer_heights = np.diff(built.layout.levels, axis=1)
    zone_volume = np.bincount(mesh.cell_zone, weights=assembled.volumes, minlength=len(mesh.zone_names))
    return MeshReport(
        problem=problem,
        inputs=tuple(surface_summary(s) for s in surfaces),
        settings=settings,
        frame={**front.frame.as_dict(), "turned": front.turned},
        counts={
            "nodes": mesh.n_points,
            "wedges": mesh.n_cells,
            "layers": int(built.layout.n_layers),
            "columns": int(len(built.layout.nodes)),
            "base_triangles": int(assembled.active.sum()),
            "segment_k_nodes": int(footprint.n_nodes),
            "face_sets": {name: int(len(rows)) for name, rows in mesh.face_sets.items()},
            "pieces": assembled.n_pieces,
            **(counts or {}),
        },
        areas_mm2={"meshed": float(tri_area[assembled.active].sum()), "segment_k": float(tri_area.sum()), **left_out},
        volume_mm3=float(assembled.volumes.sum()),
        zone_volume_mm3={name: float(v) for name, v in zip(mesh.zone_names, zone_volume)},
        layer_height_mm={"min": float(layer_heights.min()), "max": float(layer_heights.max())},
        openfoam_checks=assembled.repaired.foam_summary(),
        fluent_checks=assembled.repaired.fluent_summary(limits),
        smoothing=smoothing,
        seconds=dict(seconds),
        warnings=tuple(warnings),
        details=dict(details or {}),
    )


def _sealed_line(r: dict) -> str:
    """The sealed deadspace's line: its volume, pieces and capped openings."""
    region = r.get("region")
    caps = ", ".join(f"{name} {area:.0f} mm^2" for name, area in r.get("openings_mm2", {}).items())
    if region is None:
        text = f"sealed deadspace {r.get('zone_volume_mm3', {}).get('deadspace', 0.0) / 1000:.1f} cm^3"
    elif region["name"] == "sealed":
        pieces = r["counts"]["pieces"]
        text = f"sealed deadspace {region['sealed_mm3'] / 1000:.1f} cm^3 meshed" + (f" in {pieces} pieces" if pieces > 1 else "")
    else:
        text = (f"of which sealed: {region['sealed_in_mesh_mm3'] / 1000:.1f} cm^3; the sealed deadspace found is "
                f"{region['sealed_mm3'] / 1000:.1f} cm^3 (--region sealed meshes it)")
    return text + (f"; openings capped: {caps}" if caps else "")


def summary_lines(report, output: str | None = None, fmt: str | None = None) -> list[str]:
    """A few lines for the terminal: counts, zones, left-out areas, volume, quality, warnings.

    Parameters
    ----------
    report : MeshReport or dict
        A report or its dict form (e.g. with the export's ``quality`` added).
    output, fmt : str, optional
        The file written and its format.
    """
    r = report.as_dict() if isinstance(report, MeshReport) else dict(report)
    c, a = r["counts"], r["areas_mm2"]
    seconds = sum(r["seconds"].values())
    slots = f" {c['slot_layers']}" if "slot_layers" in c else ""
    lines = [
        f"{c['wedges']:,} wedges, {c['nodes']:,} nodes, {c['layers']} layers{slots} over "
        f"{a['meshed']:.0f} mm^2 in {seconds:.2f} s" + (f" -> {output} ({fmt})" if output else ""),
    ]
    if len(r.get("zone_volume_mm3", {})) > 1:
        zones = ", ".join(f"{k} {v:,}" for k, v in c.get("zone_cells", {}).items())
        lines.append(f"zones: {zones}" + (f"; respirator columns {c['respirator_columns']}" if "respirator_columns" in c else ""))
    if "openings_mm2" in r or "region" in r:
        lines.append(_sealed_line(r))
    limit = r.get("respirator_slope_limit")
    if limit and limit["columns_lowered"]:
        lines.append(f"respirator lowered by up to {limit['max_lowered_mm']:.2f} mm along z "
                     f"({limit['max_lowered_across_mm']:.2f} mm across the wall) in {limit['columns_lowered']:,} columns "
                     f"where it was steeper than slope {limit['max_wall_slope']:g}"
                     + (" (--keep-steep-walls: as found)" if r["problem"] == "cfd" else ""))
    left = left_out(a)
    if left:
        lines.append("left out (mm^2): " + ", ".join(f"{k} {v:.0f}" for k, v in left.items()))
    if r.get("pieces_left_out_mm3", 0.0) > 0:
        keep = r.get("settings", {}).get("keep_pieces")
        lines.append(f"pieces left out: {r['pieces_left_out_mm3']:.0f} mm^3 between the surfaces"
                     + (" (--keep-pieces all keeps every piece)" if keep == "largest" else
                        " (smaller than the smallest piece kept)"))
    if "thickness_mm" in r:
        t = r["thickness_mm"]
        lines.append(f"gap {t['min']:.3g} to {t['max']:.3g} mm; volume {r['volume_mm3']:.6g} mm^3")
    else:
        lines.append(f"volume {r['volume_mm3']:.6g} mm^3")
    if "quality" in r:
        q = r["quality"]
        parts = [f"max {key} {q['metrics'][key]['max']:.3g}" for key in ("skewness", "aspect_ratio", "squish")
                 if key in q.get("metrics", {})]
        if parts:
            lines.append("quality: " + ", ".join(parts))
    for warning in r.get("warnings", []):
        lines.append(f"warning: {warning}")
    return lines
