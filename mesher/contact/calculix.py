"""The CalculiX deck of the contact model, the ``ccx`` run, and what is read back.

The deck (mm, N, MPa):

* the tissue mesh as :mod:`mesher.export.abaqus` writes it (C3D6, the node sets
  and element surfaces ``bone``, ``skin``, ``lateral``), neo-Hookean
  (``*HYPERELASTIC, NEO HOOKE``);
* the respirator's seal as one layer of C3D6 wedges behind the seal surface
  (:func:`mesher.contact.rigid.rigid_layer`), made a ``*RIGID BODY`` with a
  reference node (translations) and a rotation node (held: the respirator does
  not turn);
* ``*CONTACT PAIR``, surface to surface or node to surface: the skin faces
  (or their nodes) are the slave, the seal's faces (S1 of its wedges) the
  master; linear penalty (``PRESSURE-OVERCLOSURE=LINEAR``), frictionless;
* the bone nodes held, the reference node held in x and y and moved along -z
  by the press depth (``*BOUNDARY``) or, under a force, pressed by a few
  hundredths of a millimetre first (so the contact has stiffness) and then
  loaded with ``*CLOAD`` in a second step;
* ``*STEP, NLGEOM`` with automatic increments; the reference node's reaction
  (``RF``) to the ``.dat`` file, displacements and contact stresses
  (``CSTR``: the contact pressure ``CPRESS``) to the ``.frd`` file.

A second, tiny deck (:func:`force_deck_text`) gives the force each skin node
takes at the converged displacements, from which the pressure map is made
(:mod:`mesher.contact.pressure`).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputFileError, ParameterError

#: First press (mm) of a force-driven run, before the force takes over: the
#: respirator starts touching the skin, and a rigid body that only touches has
#: no stiffness along z.
FORCE_PRESET_MM = 0.05

#: Increment control of the step: initial and smallest fraction of the step, largest fraction.
INITIAL_INCREMENT, MIN_INCREMENT, MAX_INCREMENT = 0.05, 1e-6, 0.1

#: The contact formulations offered, as ccx names them. Measured here (ccx 2.20)
#: on the NIOSH face with the placed mask (grid 6, 2 layers): surface to
#: surface converges at 2 and 3 mm presses; node to surface does not (too many
#: cutbacks in the first increment). Both converge on a slab under a spherical
#: cap. The pressure map comes from the skin's nodal forces either way
#: (:mod:`mesher.contact.pressure`).
CONTACT_TYPES = {"surface": "SURFACE TO SURFACE", "node": "NODE TO SURFACE"}

#: Most increments ccx may take in a step.
MAX_INCREMENTS = 500


@dataclass(frozen=True)
class DeckIds:
    """Node and element numbers of the deck's parts (1-based, as in the deck)."""

    n_tissue_nodes: int
    n_tissue_elements: int
    n_rigid_nodes: int
    ref_node: int
    rot_node: int


def _id_lines(ids, per_line: int = 16) -> str:
    ids = np.asarray(ids, dtype=np.int64)
    return "".join(", ".join(map(str, ids[i:i + per_line].tolist())) + "\n" for i in range(0, len(ids), per_line))


def deck_text(tissue_text: str, rigid_nodes: np.ndarray, rigid_wedges: np.ndarray, ref_point: np.ndarray,
              n_tissue_nodes: int, n_tissue_elements: int, material, penalty_mpa_per_mm: float,
              press_mm: float | None = None, force_n: float | None = None,
              contact_type: str = "surface") -> tuple[str, DeckIds]:
    """The whole CalculiX input.

    Parameters
    ----------
    tissue_text : str
        The tissue mesh as written by :func:`mesher.export.abaqus.write_abaqus`.
    rigid_nodes : (r, 3) float64
    rigid_wedges : (w, 6) int64
        0-based into ``rigid_nodes``; face S1 is the contact surface.
    ref_point : (3,) float64
        Where the reference node stands (mm).
    n_tissue_nodes, n_tissue_elements : int
    material : NeoHookean
    penalty_mpa_per_mm : float
        Slope of the pressure-overclosure line (MPa/mm).
    press_mm, force_n : float
        Exactly one: the press along -z (mm) or the total force along -z (N).
    contact_type : {"surface", "node"}
        ``SURFACE TO SURFACE`` or ``NODE TO SURFACE`` (see :data:`CONTACT_TYPES`).

    Returns
    -------
    text : str
    ids : DeckIds
    """
    if (press_mm is None) == (force_n is None):
        raise ParameterError("give a press depth (mm) or a force (N), not both")
    first = n_tissue_nodes + 1
    ref, rot = first + len(rigid_nodes), first + len(rigid_nodes) + 1
    ids = DeckIds(n_tissue_nodes, n_tissue_elements, len(rigid_nodes), ref, rot)
    node_ids = np.arange(first, first + len(rigid_nodes))
    elem_ids = np.arange(n_tissue_elements + 1, n_tissue_elements + 1 + len(rigid_wedges))
    out = [tissue_text.rstrip("\n") + "\n",
           "** ---- the respirator's seal: one rigid layer of wedges; face S1 faces the skin\n",
           "*NODE, NSET=SEAL_N\n"]
    out.append("".join(f"{i}, {x:.12g}, {y:.12g}, {z:.12g}\n" for i, (x, y, z) in zip(node_ids.tolist(), rigid_nodes.tolist())))
    out.append(f"*NODE, NSET=REF\n{ref}, {ref_point[0]:.12g}, {ref_point[1]:.12g}, {ref_point[2]:.12g}\n")
    out.append(f"*NODE, NSET=ROT\n{rot}, {ref_point[0]:.12g}, {ref_point[1]:.12g}, {ref_point[2]:.12g}\n")
    out.append("*ELEMENT, TYPE=C3D6, ELSET=SEAL\n")
    rows = np.column_stack([elem_ids, rigid_wedges + first])
    out.append("".join(", ".join(map(str, r)) + "\n" for r in rows.tolist()))
    out.append("*SURFACE, NAME=SEAL_SURF, TYPE=ELEMENT\nSEAL, S1\n")
    out.append("** ---- materials\n")
    out.append(_tissue_material(material))
    # The seal's own stiffness does not matter: the rigid body ties its nodes.
    out.append("*MATERIAL, NAME=SEAL_MAT\n*ELASTIC\n1000, 0.3\n*SOLID SECTION, ELSET=SEAL, MATERIAL=SEAL_MAT\n")
    out.append(f"*RIGID BODY, ELSET=SEAL, REF NODE={ref}, ROT NODE={rot}\n")
    out.append("** ---- contact: skin (slave) against the seal (master), linear penalty, frictionless\n")
    out.append(f"*SURFACE INTERACTION, NAME=SKIN_SEAL\n*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR\n"
               f"{penalty_mpa_per_mm:.9g}\n")
    out.append(f"*CONTACT PAIR, INTERACTION=SKIN_SEAL, TYPE={CONTACT_TYPES[contact_type]}\nskin_SURF, SEAL_SURF\n")
    out.append(f"*BOUNDARY\nbone, 1, 3\n{rot}, 1, 3\n{ref}, 1, 2\n")
    outputs = ("*NODE PRINT, NSET=bone, TOTALS=ONLY\nRF\n*NODE PRINT, NSET=REF\nRF\nU\n*NODE FILE\nU\n*CONTACT FILE\nCSTR\n*END STEP\n")
    step = f"*STEP, NLGEOM, INC={MAX_INCREMENTS}\n*STATIC\n{INITIAL_INCREMENT}, 1.0, {MIN_INCREMENT}, {MAX_INCREMENT}\n"
    if press_mm is not None:
        out.append(step + f"*BOUNDARY\n{ref}, 3, 3, {-press_mm:.9g}\n" + outputs)
    else:
        out.append(step + f"*BOUNDARY\n{ref}, 3, 3, {-FORCE_PRESET_MM:.9g}\n*END STEP\n")
        out.append(step + f"*BOUNDARY, OP=NEW\nbone, 1, 3\n{rot}, 1, 3\n{ref}, 1, 2\n"
                          f"*CLOAD\n{ref}, 3, {-force_n:.9g}\n" + outputs)
    return "".join(out), ids


def _tissue_material(material) -> str:
    """The tissue's ``*MATERIAL`` and ``*SOLID SECTION`` cards (neo-Hookean, every element)."""
    return (f"*MATERIAL, NAME=TISSUE\n*HYPERELASTIC, NEO HOOKE\n{material.c10_mpa:.9g}, {material.d1_per_mpa:.9g}\n"
            "*SOLID SECTION, ELSET=EALL, MATERIAL=TISSUE\n")


def force_deck_text(tissue_text: str, material, displacement_mm: np.ndarray) -> str:
    """A CalculiX input that gives the tissue's internal force at every skin node for given displacements.

    Every node of the tissue is moved to its displacement (``*BOUNDARY`` on
    all three degrees of freedom, one increment, NLGEOM), so nothing is
    solved: the reaction each skin node needs (``RF`` of the ``skin`` node set,
    to the ``.frd`` file as ``FORC``) is the tissue's internal force there, the
    force the respirator exerts on it at the contact solution. A hyperelastic
    material does not depend on the path, so one increment gives the same forces.

    Parameters
    ----------
    tissue_text : str
        The tissue mesh as written by :func:`mesher.export.abaqus.write_abaqus`.
    material : NeoHookean
    displacement_mm : (n, 3) float64
        Displacement of each tissue node (1-based node ``i + 1``).
    """
    u = np.asarray(displacement_mm, dtype=np.float64).reshape(-1, 3)
    ids = np.arange(1, len(u) + 1)
    lines = "".join(f"{i}, {k}, {k}, {value:.12g}\n" for i, row in zip(ids.tolist(), u.tolist())
                    for k, value in enumerate(row, start=1))
    return (tissue_text.rstrip("\n") + "\n" + _tissue_material(material)
            + "*STEP, NLGEOM, INC=10\n*STATIC\n1.0, 1.0\n*BOUNDARY\n" + lines
            + "*NODE FILE, NSET=skin\nRF\n*END STEP\n")


# --------------------------------------------------------------------------- running ccx

@dataclass(frozen=True)
class CcxRun:
    """One ``ccx`` run.

    Attributes
    ----------
    ok : bool
        Exit status 0, ``Job finished`` and no ``*ERROR``.
    seconds : float
        Wall-clock time of ccx.
    log : str
        ccx's standard output and error.
    increments : list of dict
        One row per converged increment, from the ``.sta`` file: ``step``,
        ``increment``, ``attempts``, ``iterations``, ``time`` (the step's
        fraction done).
    """

    ok: bool
    seconds: float
    log: str
    increments: list = field(default_factory=list)

    @property
    def converged(self) -> bool:
        """Finished, and the last increment reached the end of the last step."""
        return self.ok and bool(self.increments) and abs(self.increments[-1]["time"] - 1.0) < 1e-6


def ccx_program() -> str | None:
    """The ``ccx`` executable on the PATH (``PENTAMESH_CCX`` overrides), or None."""
    return os.environ.get("PENTAMESH_CCX") or shutil.which("ccx")


def run_ccx(deck: Path, timeout_s: float = 3600.0) -> CcxRun:
    """Run ``ccx`` on ``deck`` (``job.inp`` -> ``job``) in the deck's folder, one thread.

    Raises
    ------
    InputFileError
        ccx is not installed.
    """
    program = ccx_program()
    if program is None:
        raise InputFileError("ccx (CalculiX) is not installed; install calculix-ccx, or write the deck only with --no-run")
    deck = Path(deck)
    env = dict(os.environ, OMP_NUM_THREADS="1", CCX_NPROC_STIFFNESS="1", CCX_NPROC_EQUATION_SOLVER="1")
    start = time.perf_counter()
    try:
        done = subprocess.run([program, "-i", deck.stem], cwd=deck.parent, env=env, capture_output=True, text=True,
                              timeout=timeout_s)
        log, status = done.stdout + done.stderr, done.returncode
    except subprocess.TimeoutExpired as exc:
        log, status = f"{exc.stdout or ''}\nccx did not finish in {timeout_s:g} s", -1
    seconds = time.perf_counter() - start
    deck.with_name(deck.stem + ".log").write_text(f"{program} -i {deck.stem} -> exit {status}\n" + log)
    lowered = log.lower()
    ok = status == 0 and "job finished" in lowered and "*error" not in lowered
    sta = deck.with_suffix(".sta")
    increments = parse_sta(sta.read_text(errors="replace")) if sta.exists() else []
    return CcxRun(ok, seconds, log, increments)


def parse_sta(text: str) -> list:
    """The converged increments of a ``.sta`` file (see :class:`CcxRun`).

    An attempt that did not converge (its attempt number followed by ``U``)
    is left out; the converged row's attempt number counts the cutbacks
    before it (attempt 3: two cutbacks).
    """
    rows = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 7 and parts[0].isdigit() and parts[1].isdigit() and parts[2].isdigit():
            rows.append({"step": int(parts[0]), "increment": int(parts[1]), "attempts": int(parts[2]),
                         "iterations": int(parts[3]), "time": float(parts[5])})
    return rows


def parse_dat_node(text: str, what: str, node: int) -> np.ndarray:
    """(k, 4) float64: time and the three values of ``node`` in each block of a ``.dat`` file.

    Parameters
    ----------
    text : str
    what : {"forces (fx,fy,fz)", "displacements (vx,vy,vz)"}
        The block heading before ``for set``.
    node : int
    """
    rows = []
    pattern = re.escape(what) + r" for set \S+ and time\s+([-+0-9.Ee]+)\s*\n((?:\s*\n)?(?:\s*\d+(?:\s+[-+0-9.Ee]+){3}\s*\n)+)"
    for match in re.finditer(pattern, text):
        for line in match.group(2).splitlines():
            parts = line.split()
            if len(parts) == 4 and int(parts[0]) == node:
                rows.append([float(match.group(1))] + [float(v) for v in parts[1:]])
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def parse_frd_block(text: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The last nodal result block ``name`` (``DISP``, ``CONTACT``, ``FORC``) of an ASCII ``.frd`` file.

    Returns
    -------
    node_ids : (k,) int64
    values : (k, c) float64
        The block's components in their order (``CONTACT``: COPEN, CSLIP1,
        CSLIP2, CPRESS, CSHEAR1, CSHEAR2).
    """
    start = -1
    for match in re.finditer(rf"^ -4  {re.escape(name)}\b.*$", text, flags=re.M):
        start = match.end()
    if start < 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0))
    ids, rows = [], []
    for line in text[start:].splitlines():
        if line.startswith(" -3"):
            break
        if line.startswith(" -1"):
            ids.append(int(line[3:13]))
            body = line[13:]
            rows.append([float(body[i:i + 12]) for i in range(0, len(body.rstrip()), 12)])
    if not rows:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0))
    width = min(len(r) for r in rows)
    return np.array(ids, dtype=np.int64), np.array([r[:width] for r in rows], dtype=np.float64)
