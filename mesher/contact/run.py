"""Face + landmarks + respirator -> the contact pressure on the face, end to end.

:func:`build_contact_model` meshes the tissue (:func:`mesher.tissue.mesh_tissue`),
cuts the respirator's seal (:func:`mesher.contact.rigid.seal_surface`) and
writes the CalculiX deck; :func:`solve_contact` runs ``ccx`` on it and reads
the pressure on the skin and the respirator's reaction back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InternalError
from .calculix import DeckIds, deck_text, force_deck_text, parse_dat_node, parse_frd_block, run_ccx
from .pressure import pressure_from_forces
from .rigid import SealSurface, rigid_layer, seal_surface

#: How far a force-driven press is expected to go at most, for the crop (mm).
FORCE_REACH_MM = 5.0

#: The deck's and ccx's job name.
JOB = "contact"

#: The job that gives the skin's nodal forces at the contact solution.
FORCE_JOB = "skin_forces"


@dataclass(frozen=True)
class ContactModel:
    """The contact model, ready for ``ccx``.

    Attributes
    ----------
    tissue : TissueResult
        The tissue mesh and its report.
    tissue_deck : str
        The tissue part of the deck (mesh, sets and surfaces), as
        :func:`mesher.export.abaqus.write_abaqus` writes it.
    seal : SealSurface
    rigid_nodes : (r, 3) float64
    rigid_wedges : (w, 6) int64
    settings : ContactSettings
    deck : str
        The CalculiX input.
    ids : DeckIds
    ref_point : (3,) float64
        The reference node's position (the seal's centroid, mm).
    seconds : dict
    """

    tissue: object
    tissue_deck: str
    seal: SealSurface
    rigid_nodes: np.ndarray
    rigid_wedges: np.ndarray
    settings: object
    deck: str
    ids: DeckIds
    ref_point: np.ndarray
    seconds: dict = field(default_factory=dict)

    @property
    def mesh(self):
        return self.tissue.mesh

    def skin_triangles(self) -> np.ndarray:
        """(m, 3) int64: the skin faces (0-based tissue nodes), normals out of the tissue."""
        return self.mesh.face_nodes("skin")[0]


@dataclass(frozen=True)
class ContactSolution:
    """What ccx gave: pressure on the skin and the respirator's reaction.

    Attributes
    ----------
    run : CcxRun
    skin_nodes : (s,) int64
        Tissue nodes (0-based) of the skin.
    pressure_mpa : (s,) float64
        Contact pressure at each skin node: its normal force per area
        (:func:`mesher.contact.pressure.pressure_from_forces`).
    ccx_cpress_mpa : (s,) float64
        ccx's own nodal ``CPRESS`` (the penalty law at the node's penetration;
        it does not integrate to the force with face-to-face contact).
    force_n : (s, 3) float64
        The force the respirator exerts on each skin node (N).
    displacement_mm : (s, 3) float64
    reaction_n : (3,) float64
        Force the support exerts on the respirator at the end (N).
    press_done_mm : float
        How far the respirator moved along -z.
    totals : PressureTotals
        Integrated over the deformed skin.
    force_run : CcxRun
        The run that gave the nodal forces.
    force_curve : (k, 2) float64
        Press depth (mm) and reaction along +z (N) at each converged increment of the last step.
    """

    run: object
    skin_nodes: np.ndarray
    pressure_mpa: np.ndarray
    ccx_cpress_mpa: np.ndarray
    force_n: np.ndarray
    displacement_mm: np.ndarray
    reaction_n: np.ndarray
    press_done_mm: float
    totals: object
    force_curve: np.ndarray
    force_run: object = None


def build_contact_model(face, landmarks, respirator, tissue_settings, settings) -> ContactModel:
    """Mesh the tissue, cut the seal and write the deck (nothing is run, nothing written).

    Parameters
    ----------
    face : Surface
        Skin (mm), +z anterior.
    landmarks : LandmarkSet
    respirator : Surface
        The respirator as placed on the face (mm), in the face's frame.
    tissue_settings : TissueSettings
    settings : ContactSettings
    """
    import tempfile

    from ..export.abaqus import write_abaqus
    from ..tissue import mesh_tissue

    from ..surface import surface_from_arrays

    start = time.perf_counter()
    reach = settings.press_mm if settings.press_mm is not None else FORCE_REACH_MM
    refine_near = None
    if tissue_settings.refine_mm is not None:
        # Fine cells where the seal will press: its first cut, against the face itself.
        first = seal_surface(respirator.points, respirator.triangles, face.points, face.triangles, reach,
                             settings.crop_mm, settings.max_overlap_mm)
        refine_near = surface_from_arrays(first.points, first.triangles, name="seal")
    tissue = mesh_tissue(face, landmarks, tissue_settings, refine_near=refine_near)
    mesh = tissue.mesh
    seconds = {"tissue": time.perf_counter() - start}
    start = time.perf_counter()
    skin = mesh.face_nodes("skin")[0]
    seal = seal_surface(respirator.points, respirator.triangles, mesh.points, skin, reach, settings.crop_mm,
                        settings.max_overlap_mm)
    nodes, wedges = rigid_layer(seal.points, seal.triangles, settings.seal_thickness_mm)
    ref_point = seal.points.mean(axis=0)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "tissue.inp"
        write_abaqus(mesh, path)
        tissue_text = path.read_text()
    deck, ids = deck_text(tissue_text, nodes, wedges, ref_point, mesh.n_points, mesh.n_cells, settings.material(),
                          settings.penalty(), press_mm=settings.press_mm, force_n=settings.force_n,
                          contact_type=settings.contact_type)
    seconds["seal_and_deck"] = time.perf_counter() - start
    return ContactModel(tissue, tissue_text, seal, nodes, wedges, settings, deck, ids, ref_point, seconds)


def solve_contact(model: ContactModel, workdir) -> ContactSolution:
    """Run ``ccx`` on the model in ``workdir`` and read the results.

    Raises
    ------
    InputFileError
        ccx is not installed.
    InternalError
        ccx failed or did not converge (the message quotes its last lines).
    """
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    deck = workdir / f"{JOB}.inp"
    deck.write_text(model.deck)
    run = run_ccx(deck)
    if not run.converged:
        tail = " | ".join(line.strip() for line in run.log.strip().splitlines()[-4:])
        done = run.increments[-1]["time"] if run.increments else 0.0
        raise InternalError(f"ccx did not converge ({done:.0%} of the last step done, {run.seconds:.0f} s; "
                            f"see {workdir}): {tail}")
    frd = (workdir / f"{JOB}.frd").read_text(errors="replace")
    dat = (workdir / f"{JOB}.dat").read_text(errors="replace")
    mesh = model.mesh
    skin_tris = model.skin_triangles()
    skin_nodes = np.unique(skin_tris)
    disp = np.zeros((mesh.n_points, 3))
    ids, values = parse_frd_block(frd, "DISP")
    tissue = (ids >= 1) & (ids <= mesh.n_points)
    disp[ids[tissue] - 1] = values[tissue, :3]
    cpress = np.zeros(mesh.n_points)
    ids, values = parse_frd_block(frd, "CONTACT")
    if len(ids):
        on_tissue = (ids >= 1) & (ids <= mesh.n_points)
        cpress[ids[on_tissue] - 1] = values[on_tissue, 3]
    forces, force_run = _skin_forces(model, disp, workdir)
    reaction = parse_dat_node(dat, "forces (fx,fy,fz)", model.ids.ref_node)
    u_ref = parse_dat_node(dat, "displacements (vx,vy,vz)", model.ids.ref_node)
    if len(reaction) == 0 or len(u_ref) == 0:
        raise InternalError(f"ccx wrote no reaction or displacement for the respirator's reference node "
                            f"{model.ids.ref_node} in {workdir / (JOB + '.dat')}")
    n = min(len(reaction), len(u_ref))
    curve = np.column_stack([-u_ref[:n, 3], reaction[:n, 3] * -1.0])
    pressure, totals = pressure_from_forces(mesh.points + disp, skin_tris, forces)
    return ContactSolution(run, skin_nodes, pressure[skin_nodes], cpress[skin_nodes], forces[skin_nodes],
                           disp[skin_nodes], reaction[-1, 1:], float(-u_ref[-1, 3]), totals, curve, force_run)


def _skin_forces(model: ContactModel, displacement: np.ndarray, workdir: Path):
    """(n, 3) float64: the force the respirator exerts on each tissue node (N; 0 off the skin), and the run.

    The tissue's internal force at the converged displacements
    (:func:`mesher.contact.calculix.force_deck_text`), run by ccx in ``workdir``.

    Raises
    ------
    InternalError
        ccx failed or wrote no forces.
    """
    deck = workdir / f"{FORCE_JOB}.inp"
    deck.write_text(force_deck_text(model.tissue_deck, model.settings.material(), displacement))
    run = run_ccx(deck)
    frd = deck.with_suffix(".frd")
    ids, values = parse_frd_block(frd.read_text(errors="replace"), "FORC") if (run.ok and frd.exists()) else ([], None)
    if not len(ids):
        tail = " | ".join(line.strip() for line in run.log.strip().splitlines()[-4:])
        raise InternalError(f"ccx gave no nodal forces for the skin at the contact solution (see {deck}): {tail}")
    forces = np.zeros((model.mesh.n_points, 3))
    on_tissue = (ids >= 1) & (ids <= model.mesh.n_points)
    forces[ids[on_tissue] - 1] = values[on_tissue, :3]
    return forces, run


def summary(model: ContactModel, solution: ContactSolution | None) -> dict:
    """The JSON summary of a contact run (pressures in kPa, areas in mm^2, forces in N)."""
    s = model.settings
    material = s.material()
    out = {
        "load": {"press_mm": s.press_mm, "force_n": s.force_n},
        "material": {"model": "neo-Hookean", "youngs_kpa": s.youngs_kpa, "poisson": s.poisson,
                     "c10_mpa": material.c10_mpa, "d1_per_mpa": material.d1_per_mpa,
                     "source": _material_source(s)},
        "contact": {"penalty_mpa_per_mm": s.penalty(), "friction": 0.0, "type": f"{s.contact_type} to surface, linear penalty"},
        "tissue": {"nodes": model.mesh.n_points, "wedges": model.mesh.n_cells,
                   "skin_faces": int(len(model.skin_triangles()))},
        "seal": {**model.seal.report, "rigid_wedges": int(len(model.rigid_wedges)),
                       "reference_node": model.ids.ref_node, "reference_point_mm": model.ref_point.tolist()},
        "seconds": {k: round(v, 3) for k, v in model.seconds.items()},
    }
    if solution is None:
        return out
    t = solution.totals
    run = solution.run
    out["result"] = {
        "press_depth_mm": solution.press_done_mm,
        "peak_pressure_kpa": t.peak_mpa * 1e3,
        "mean_pressure_kpa": t.mean_mpa * 1e3,
        "contact_area_mm2": t.area_mm2,
        "contact_nodes": t.n_contact_nodes,
        "press_force_n": float(-solution.reaction_n[2]),
        "reaction_force_n": solution.reaction_n.tolist(),
        "contact_force_from_pressure_n": t.force_n.tolist(),
        "force_balance_error": force_balance_error(solution),
        "pressure_integral_n": t.pressure_integral_n,
        "pressure_from": "nodal forces of the tissue at the contact solution, per node area",
        "tangential_force_fraction": t.tangential_fraction,
        "ccx_cpress_peak_kpa": float(solution.ccx_cpress_mpa.max(initial=0.0) * 1e3),
    }
    out["ccx"] = {"seconds": round(run.seconds, 3), "converged": run.converged,
                  "increments": len(run.increments), "iterations": int(sum(i["iterations"] for i in run.increments)),
                  "cutbacks": int(sum(i["attempts"] - 1 for i in run.increments)),
                  "steps": sorted({i["step"] for i in run.increments}),
                  "force_run_seconds": round(solution.force_run.seconds, 3) if solution.force_run else None}
    return out


def force_balance_error(solution: ContactSolution) -> float:
    """|RF_z - F_z| / |RF_z|: the respirator's reaction against the pressure integrated over the skin, along z."""
    rf = solution.reaction_n[2]
    return float(abs(rf - solution.totals.force_n[2]) / abs(rf)) if rf != 0 else float("inf")


def _material_source(settings) -> str:
    from .material import TISSUE_POISSON, TISSUE_SOURCE, TISSUE_YOUNGS_MPA

    if settings.youngs_kpa == TISSUE_YOUNGS_MPA * 1e3 and settings.poisson == TISSUE_POISSON:
        return TISSUE_SOURCE
    return "given on the command line"
