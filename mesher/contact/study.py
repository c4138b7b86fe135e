"""One contact run, as the command line and the application make it: the
model, the CalculiX deck (and FEBio file), ccx, and the result files in one
folder (``contact.inp``, ``ccx/``, ``pressure.vtu``, ``pressure.png``,
``summary.json``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_output
from .outputs import write_pressure_png, write_pressure_vtu, write_summary
from .run import ContactModel, build_contact_model, solve_contact, summary

__all__ = ["ContactStudy", "run_contact"]


@dataclass(frozen=True)
class ContactStudy:
    """What a contact run wrote and found.

    Attributes
    ----------
    folder : Path
        Where its files are.
    model : ContactModel
    report : dict
        ``summary.json``'s content (pressures in kPa, areas in mm^2, forces in N).
    skin_points : (k, 3) float64, optional
        The skin nodes (mm); None when ccx was not run.
    skin_triangles : (t, 3) int64, optional
        The skin's faces, indexing ``skin_points``.
    pressure_kpa : (k,) float64, optional
        Contact pressure at each skin node (kPa).
    """

    folder: Path
    model: ContactModel
    report: dict
    skin_points: np.ndarray | None = None
    skin_triangles: np.ndarray | None = None
    pressure_kpa: np.ndarray | None = None


def run_contact(face, landmarks, respirator, tissue_settings, settings, folder, inputs: dict | None = None,
                febio: bool = False, solve: bool = True) -> ContactStudy:
    """Build the model, write the deck, run ccx and write the results in ``folder``.

    Parameters
    ----------
    face, respirator : Surface
    landmarks : LandmarkSet
    tissue_settings : TissueSettings
    settings : ContactSettings
    folder : str or Path
        Made if missing (its parent must exist).
    inputs : dict, optional
        Recorded under ``"inputs"`` in the summary (the files' paths).
    febio : bool
        Also write ``contact.feb``.
    solve : bool
        Run ccx (False: the deck only).

    Raises
    ------
    MesherError
        Bad inputs, a seal that never meets the skin, ccx missing or failing.
    """
    folder = Path(folder)
    model = build_contact_model(face, landmarks, respirator, tissue_settings, settings)
    folder.mkdir(exist_ok=True)
    with atomic_output(folder / "contact.inp") as tmp:
        Path(tmp).write_text(model.deck)
    if febio:
        from .febio import febio_contact_text

        with atomic_output(folder / "contact.feb") as tmp:
            Path(tmp).write_text(febio_contact_text(model), encoding="latin-1")
    solution = solve_contact(model, folder / "ccx") if solve else None
    report = dict(summary(model, solution), inputs=dict(inputs or {}))
    study = ContactStudy(folder, model, report)
    if solution is not None:
        nodes = solution.skin_nodes
        triangles = np.searchsorted(nodes, model.skin_triangles())  # renumbered into the skin nodes (sorted)
        points = model.mesh.points[nodes]
        pressure = solution.pressure_mpa * 1e3
        write_pressure_vtu(folder / "pressure.vtu", points, triangles, pressure, solution.displacement_mm,
                           {"force_N": solution.force_n, "ccx_cpress_kPa": solution.ccx_cpress_mpa * 1e3})
        r = report["result"]
        title = (f"contact pressure, press {r['press_depth_mm']:.2f} mm, {r['press_force_n']:.3g} N: "
                 f"peak {r['peak_pressure_kpa']:.3g} kPa, area {r['contact_area_mm2']:.0f} mm²")
        write_pressure_png(folder / "pressure.png", points, triangles, pressure, model.seal.points,
                           model.seal.triangles, title)
        study = ContactStudy(folder, model, report, points, triangles, pressure)
    write_summary(folder / "summary.json", report)
    return study
