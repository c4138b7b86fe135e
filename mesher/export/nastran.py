"""Nastran ``.nas`` / ``.bdf``: a complete input deck of GRID*, CPENTA, PSOLID, MAT1 and SET1.

The file reads as it is in pyNastran (``read_bdf``) and other BDF readers::

    $ pentamesh layered wedge mesh (mm): 60 GRID, 48 CPENTA, 2 zones ...
    SOL 101
    CEND
    TITLE = pentamesh layered wedge mesh (mm)
    ECHO = NONE
    BEGIN BULK
    $ zone 0 "inner": 24 CPENTA
    PSOLID         1       1
    $ zone 1 "outer": 24 CPENTA
    PSOLID         2       1
    $ placeholder material: replace E, NU, RHO (E in MPa, RHO in t/mm^3 for mm models)
    MAT1           1 1.0E+00         4.5E-01 1.0E-09
    GRID*                  1                 0.000000000E+00 0.000000000E+00
    *        0.000000000E+00
    ...
    CPENTA         1       1       1       6      26       2       7      27
    ...
    $ face set "surface1" (wall): its 12 nodes (GRID ids) of 12 faces
    SET1           1       1       6      11      16      21      26      31
    +             36      41      46      51      56
    ...
    ENDDATA

Numbering: GRID ``i + 1`` is node ``i``; CPENTA ``i + 1`` is wedge ``i`` (same
order as the mesh); PSOLID ``z + 1`` is zone ``z`` (the comment before it names
the zone); MAT1 ``1`` is the one placeholder material every PSOLID uses; SET1
``s + 1`` holds the nodes of the ``s``-th face set of ``mesh.face_sets`` (empty
sets are left out). CPENTA's nodes are Gmsh's wedge order, which is Nastran's:
G1 G2 G3 one triangle, G4 G5 G6 the other with G4 on G1's edge.

Executive and case control are the minimum a reader needs: ``SOL 101``,
``CEND``, ``TITLE`` and ``ECHO = NONE`` (no echo of a large bulk section in the
``.f06``). The mesh carries no loads or constraints, so there is no
``SUBCASE``, ``SPC`` or ``LOAD``; add them, and the real material, before
solving.

Face sets are node sets: Nastran has no card that names a list of element
faces for every solution sequence, and ``SET1`` of GRID ids is what BDF readers
keep (pyNastran: ``model.sets[sid].ids``, with the ``$`` comment that names the
set in ``model.sets[sid].comment``). Build ``SPC1`` or ``PLOAD4`` from them.

Using the mesh as an include file
---------------------------------
The bulk data between ``BEGIN BULK`` and ``ENDDATA`` stands alone::

    sed '1,/^BEGIN BULK/d; /^ENDDATA/,$d' mesh.nas > mesh_bulk.bdf

and the master deck's bulk data section takes it with ``INCLUDE
'mesh_bulk.bdf'``. Replace (or delete and redefine) MAT1 1, and offset the ids
of other includes: this file uses GRID and CPENTA ``1 ..``, PSOLID ``1 ..
n_zones``, MAT1 ``1`` and SET1 ``1 .. n_face_sets``.

Coordinates
-----------
``GRID*`` (large field) holds each coordinate in 16 characters, formatted
``%16.9E``: 10 significant digits (relative change at most 5e-10, far below
any mesh size), so the file reads back to exactly :func:`nastran_points`. A
16-character field cannot hold every float64, so no Nastran writer round-trips
coordinates bit for bit. (meshio's writer formats 11 decimals and fails on
long negative numbers; its ``fixed-small`` loses up to 0.03 mm.) Values below
1e-99 mm in magnitude are written as 0 (a three-digit exponent would not fit);
1e99 mm or more is refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..volume import VolumeMesh
from . import register_format
from .gmsh41 import _rows

#: Significant digits of a coordinate in a 16-character GRID* field.
NASTRAN_DIGITS = 10

#: Largest id an 8-character small field holds (CPENTA, SET1).
MAX_SMALL_FIELD_ID = 99_999_999

#: Coordinates (mm) smaller than this in magnitude are written as 0.
NASTRAN_TINY_MM = 1e-99

#: Coordinates (mm) this large or larger do not fit with two exponent digits.
NASTRAN_HUGE_MM = 1e99

#: The placeholder MAT1 (mm, N, t, s: E in MPa, RHO in t/mm^3): replace it.
PLACEHOLDER_MAT1 = {"E": 1.0, "NU": 0.45, "RHO": 1.0e-9}

#: Rows formatted and written at a time (bounds the memory of the text).
_CHUNK_ROWS = 100_000

#: printf format of one coordinate in a large field.
_REAL16 = f"%16.{NASTRAN_DIGITS - 1}E"

#: One GRID* (id, blank CP, x, y; continuation z) and one CPENTA (eid, pid, six nodes).
_GRID_ROW = f"GRID*   %16d{'':16}{_REAL16}{_REAL16}\n*       {_REAL16}\n"
_CPENTA_ROW = "CPENTA  " + "%8d" * 8 + "\n"


def _grid_coordinates(points: np.ndarray) -> np.ndarray:
    """(n, 3) float64: ``points`` with values below :data:`NASTRAN_TINY_MM` set to 0.

    Raises
    ------
    ExportError
        A coordinate is :data:`NASTRAN_HUGE_MM` or larger in magnitude.
    """
    points = np.asarray(points, dtype=np.float64)
    magnitude = np.abs(points)
    if points.size and magnitude.max() >= NASTRAN_HUGE_MM:
        raise ExportError(
            f"Nastran: a coordinate of {points.ravel()[magnitude.argmax()]:.3g} mm does not fit a "
            f"16-character GRID* field; expected magnitudes below {NASTRAN_HUGE_MM:g} mm"
        )
    return np.where(magnitude < NASTRAN_TINY_MM, 0.0, points)


def nastran_points(points: np.ndarray) -> np.ndarray:
    """The coordinates a reader gets back from the Nastran file.

    Parameters
    ----------
    points : (n, 3) float64
        Node coordinates (mm).

    Returns
    -------
    (n, 3) float64
        Each value rounded to :data:`NASTRAN_DIGITS` significant digits (the
        float nearest to the decimal written), 0 below :data:`NASTRAN_TINY_MM`.
    """
    flat = _grid_coordinates(points).ravel().tolist()
    # The very fields the file holds, 16 characters each, parsed back.
    fields = np.frombuffer(((_REAL16 * len(flat)) % tuple(flat)).encode("ascii"), dtype="S16")
    return fields.astype(np.float64).reshape(np.shape(points))


def _write_table(out, row_format: str, table: np.ndarray) -> None:
    """Write ``row_format`` applied to every row of ``table``, a chunk at a time."""
    for start in range(0, len(table), _CHUNK_ROWS):
        out.write(_rows(row_format, table[start:start + _CHUNK_ROWS]))


def _check_ids(mesh: VolumeMesh) -> None:
    """Refuse meshes whose node or element ids overflow the 8-character fields."""
    for what, count in (("nodes", mesh.n_points), ("wedges", mesh.n_cells)):
        if count > MAX_SMALL_FIELD_ID:
            raise ExportError(
                f"Nastran: the mesh has {count} {what}; CPENTA and SET1 small fields hold ids up to "
                f"{MAX_SMALL_FIELD_ID}"
            )


def _control_text(mesh: VolumeMesh) -> str:
    """Header comment, executive control, case control and ``BEGIN BULK``."""
    title = "pentamesh layered wedge mesh (mm)"
    return (
        f"$ {title}: {mesh.n_points} GRID, {mesh.n_cells} CPENTA, {len(mesh.zone_names)} zones "
        f"(PSOLID 1 .. {len(mesh.zone_names)}), {len(mesh.face_sets)} face sets (SET1 of nodes)\n"
        "SOL 101\n"
        "CEND\n"
        f"TITLE = {title}\n"
        "ECHO = NONE\n"
        "BEGIN BULK\n"
    )


def _property_text(mesh: VolumeMesh) -> str:
    """One PSOLID per zone (PID = zone + 1, all on MID 1) and the placeholder MAT1."""
    counts = np.bincount(mesh.cell_zone, minlength=len(mesh.zone_names))
    lines = []
    for zone, name in enumerate(mesh.zone_names):
        lines.append(f'$ zone {zone} "{name}": {counts[zone]} CPENTA\n')
        lines.append(f"PSOLID  {zone + 1:8d}{1:8d}\n")
    mat = PLACEHOLDER_MAT1
    lines.append("$ placeholder material: replace E, NU, RHO (E in MPa, RHO in t/mm^3 for mm models)\n")
    lines.append(f"MAT1    {1:8d}{mat['E']:8.1E}{'':8}{mat['NU']:8.1E}{mat['RHO']:8.1E}\n")
    return "".join(lines)


def _set1_text(sid: int, ids: np.ndarray) -> str:
    """A SET1 card of ``ids`` (p,) int, 7 on its first line and 8 on each ``+`` continuation."""
    ids = np.asarray(ids, dtype=np.int64)
    head, rest = ids[:7].tolist(), ids[7:]
    full = len(rest) // 8 * 8
    tail = rest[full:].tolist()
    text = (f"SET1    {sid:8d}" + "%8d" * len(head)) % tuple(head) + "\n"
    text += _rows("+       " + "%8d" * 8 + "\n", rest[:full].reshape(-1, 8))
    if tail:
        text += ("+       " + "%8d" * len(tail)) % tuple(tail) + "\n"
    return text


def _set_text(mesh: VolumeMesh) -> str:
    """One SET1 of GRID ids per non-empty face set, a comment naming it before."""
    parts = []
    for index, (name, rows) in enumerate(mesh.face_sets.items()):
        kind = mesh.face_set_kinds.get(name, "")
        label = f'face set "{name}"' + (f" ({kind})" if kind else "")
        if len(rows) == 0:
            parts.append(f"$ {label} is empty: no SET1 {index + 1}\n")
            continue
        nodes = mesh.node_set(name) + 1
        parts.append(f"$ {label}: its {len(nodes)} nodes (GRID ids) of {len(rows)} faces\n")
        parts.append(_set1_text(index + 1, nodes))
    return "".join(parts)


def write_nastran(mesh: VolumeMesh, path: Path) -> None:
    """Write ``mesh`` as a Nastran input deck (see the module docstring).

    Parameters
    ----------
    mesh : VolumeMesh
    path : Path

    Raises
    ------
    ExportError
        Ids beyond :data:`MAX_SMALL_FIELD_ID`, or coordinates of
        :data:`NASTRAN_HUGE_MM` or more.
    """
    _check_ids(mesh)
    coordinates = _grid_coordinates(mesh.points)
    grid = np.column_stack([np.arange(1, mesh.n_points + 1, dtype=np.float64), coordinates])
    cpenta = np.column_stack([
        np.arange(1, mesh.n_cells + 1), np.asarray(mesh.cell_zone, dtype=np.int64) + 1, mesh.wedges + 1,
    ])
    # Names reach the file only in comments; UTF-8 keeps it independent of the locale.
    with open(path, "w", encoding="utf-8") as out:
        out.write(_control_text(mesh))
        out.write(_property_text(mesh))
        _write_table(out, _GRID_ROW, grid)
        _write_table(out, _CPENTA_ROW, cpenta)
        out.write(_set_text(mesh))
        out.write("ENDDATA\n")


register_format("nastran", (".nas", ".bdf"), write_nastran,
                "Nastran input deck: GRID*, CPENTA, PSOLID per zone, placeholder MAT1, SET1 node sets")
