"""Fluent ``.msh`` (ASCII, face-based): nodes, faces with their cells, cell and face zones.

meshio's Fluent writer cannot be used: it writes cells with bodies and no faces
section, which Fluent refuses (DESIGN.md). This writer follows the mesh file
format of the Fluent / TGrid documentation ("Appendix: Mesh File Format"):

============================  ================================================
section                       content
============================  ================================================
``(0 "...")``                 comment
``(2 3)``                     three dimensions
``(10 (0 1 n 0 3))``          node count, then ``(10 (id 1 n 1 3)( x y z ... ))``
``(12 (0 1 k 0))``            cell count, then ``(12 (id first last 1 6))`` per
                              cell zone (type 1 active, element type 6 wedge)
``(13 (0 1 f 0))``            face count, then ``(13 (id first last bc 0)( ... ))``
                              per face zone, element type 0 (mixed): each line
                              is ``3`` or ``4``, the nodes, then ``c0 c1``
``(45 (id type name)())``     zone names and types
============================  ================================================

All indices are hexadecimal and 1-based; the zone ids inside ``(45 ...)`` are
decimal (Fluent's own inconsistency, which ``fluent3DMeshToFoam`` also expects).
Faces are numbered consecutively zone by zone; cells zone by zone (cells are
renumbered so that each zone is one contiguous range).

Face orientation: the right-hand normal of a face's node list points into cell
``c0`` (the "right" cell) and out of ``c1``; a boundary face has ``c1 = 0``, so
its nodes are listed clockwise seen from outside. OpenFOAM's
``fluent3DMeshToFoam`` reads the same convention (it reads ``c0`` as the
neighbour and ``c1`` as the owner, and flips boundary faces), and ``checkMesh``
on its output is the judge in the tests.

Zones
-----
- one cell zone per entry of ``mesh.zone_names`` (type ``fluid``);
- ``interior-<zone>``: interior faces of each zone not in any face set (type
  ``interior``, bc 2); a face between two zones that is in no interface set goes
  to the interior zone of its owner's zone;
- each face set: boundary sets typed by ``mesh.face_set_kinds`` (``"wall"`` ->
  ``wall``, bc 3; ``"patch"`` -> ``pressure-outlet``, bc 5, the usual open
  boundary that admits flow both ways and maps to an OpenFOAM ``patch``; the user
  retypes inlets in the solver); sets of interior faces (``"interface"``) ->
  ``interior``, bc 2, named after the set, so flow through them can be reported;
- boundary faces in no set go to a wall zone ``unassigned-boundary``.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ExportError, InternalError
from ..indexing import index_dtype
from ..volume import VolumeMesh, faces_to_nodes
from . import register_format
from .ascii_tables import CHUNK_ROWS, decimal_lines, hex_lines, hex_width, write_in_order

#: Fluent boundary-condition codes (face zone "bc-type") and names.
BC_INTERIOR = (2, "interior")
BC_WALL = (3, "wall")
BC_PRESSURE_OUTLET = (5, "pressure-outlet")

#: Face-set kind -> Fluent boundary type, for sets on the boundary.
BOUNDARY_TYPES = {"wall": BC_WALL, "patch": BC_PRESSURE_OUTLET}


def fluent_name(name: str) -> str:
    """A zone name Fluent and OpenFOAM both accept (no blanks, brackets or quotes)."""
    cleaned = re.sub(r"[^A-Za-z0-9_.\-]", "_", name)
    return cleaned or "zone"


def _face_keys(nodes: np.ndarray) -> np.ndarray:
    keys = np.ascontiguousarray(np.sort(nodes, axis=1))
    return keys.view([("", keys.dtype)] * keys.shape[1]).ravel()


def _locate_faces(face_keys: np.ndarray, wanted_nodes: np.ndarray) -> np.ndarray:
    """Index of each wanted face in ``face_keys`` (-1 where absent).

    ``face_keys`` (:func:`_face_keys`) come in the topology's face order, which
    is not sorted for the topologies builders know (column order, a Fluent
    file's order): they are sorted here for the search.
    """
    if len(wanted_nodes) == 0 or len(face_keys) == 0:
        return np.full(len(wanted_nodes), -1, dtype=np.int64)
    order = np.argsort(face_keys, kind="stable")
    sorted_keys = face_keys[order]
    keys = _face_keys(wanted_nodes)
    at = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return np.where(sorted_keys[at] == keys, order[at], -1)


def _assign_face_sets(mesh: VolumeMesh, topo, n_tri: int) -> tuple[np.ndarray, list[str]]:
    """Face-set number of every unique face (-1: in no set).

    Faces are numbered triangles first, then quads, as in ``topo``. A set row
    ``(cell, local_face)`` matches a face either as its owner (the usual case,
    found through a dense ``cell * 5 + local_face`` table) or as its neighbour
    (interfaces given from the other side, found by node keys).
    """
    n_faces = topo.n_faces
    names = list(mesh.face_sets)
    # The narrowest types: this table and the face numbers are the writer's largest arrays.
    set_of_face = np.full(n_faces, -1, dtype=np.int16 if len(names) < 2 ** 15 else np.int64)
    face_type = index_dtype(n_faces, 0)
    owner_code = np.full(5 * mesh.n_cells, -1, dtype=face_type)
    for owner, local_face, first in ((topo.tri_owner, topo.tri_owner_face, 0),
                                     (topo.quad_owner, topo.quad_owner_face, n_tri)):
        owner_code[owner.astype(np.int64) * 5 + local_face] = np.arange(first, first + len(owner), dtype=face_type)
    tri_keys = quad_keys = None
    for number, name in enumerate(names):
        rows = np.asarray(mesh.face_sets[name], dtype=np.int64).reshape(-1, 2)
        if len(rows) == 0:
            continue
        if rows[:, 0].min() < 0 or rows[:, 0].max() >= mesh.n_cells or rows[:, 1].min() < 0 or rows[:, 1].max() > 4:
            raise ExportError(f"face set {name!r} refers to cells or local faces outside the mesh")
        faces = owner_code[rows[:, 0] * 5 + rows[:, 1]]
        missing = np.flatnonzero(faces < 0)
        if len(missing):
            if tri_keys is None:
                tri_keys, quad_keys = _face_keys(topo.tri_nodes), _face_keys(topo.quad_nodes)
            tri_rows = missing[rows[missing, 1] <= 1]
            quad_rows = missing[rows[missing, 1] >= 2]
            tris, _ = faces_to_nodes(mesh.wedges, rows[tri_rows])
            _, quads = faces_to_nodes(mesh.wedges, rows[quad_rows])
            faces[tri_rows] = _locate_faces(tri_keys, tris)
            at = _locate_faces(quad_keys, quads)
            faces[quad_rows] = np.where(at >= 0, at + n_tri, -1)
            if (faces < 0).any():
                raise ExportError(f"face set {name!r}: some faces are not faces of the mesh")
        taken = set_of_face[faces]
        clash = taken[(taken >= 0) & (taken != number)]
        if len(clash):
            raise ExportError(
                f"face sets {names[clash[0]]!r} and {name!r} share {len(clash)} faces; "
                "a Fluent face belongs to one zone"
            )
        set_of_face[faces] = number
    return set_of_face, names


def write_fluent(mesh: VolumeMesh, path: Path) -> None:
    """Write a :class:`VolumeMesh` as an ASCII Fluent mesh (see the module docstring)."""
    if mesh.topology.overused:
        raise ExportError(f"{mesh.topology.overused} faces are shared by more than two wedges; "
                          "the mesh is not conforming")
    with open(path, "wb") as out:
        write_in_order(out, functools.partial(_pieces, mesh))


def _zones(mesh: VolumeMesh) -> tuple[list, list, list, "_FaceLines"]:
    """Cell and face zones, and the formatter of face lines: what the file needs after its nodes.

    Returns
    -------
    cell_sections, zone_entries : list
        As :func:`_cell_zones` gives them.
    groups : list
        As :func:`_face_zones` gives them.
    face_lines : _FaceLines

    Raises
    ------
    ExportError
        Face sets that share faces or mix boundary and interior faces, or zone
        names that collide once cleaned.
    """
    topo = mesh.topology
    cell_id, cell_sections, zone_entries = _cell_zones(mesh)
    owner = np.concatenate([topo.tri_owner, topo.quad_owner])
    neighbour = np.concatenate([topo.tri_neighbour, topo.quad_neighbour])
    boundary = neighbour < 0
    groups = _face_zones(mesh, topo, owner, boundary)
    used_names = [g[3] for g in groups] + [e[2] for e in zone_entries]
    if len(set(used_names)) != len(used_names):
        raise ExportError(f"zone names collide after cleaning for Fluent: {', '.join(used_names)}")
    face_lines = _FaceLines(owner, neighbour, boundary, cell_id, hex_width(max(mesh.n_points, mesh.n_cells)))
    return cell_sections, zone_entries, groups, face_lines


def _cell_zones(mesh: VolumeMesh) -> tuple[np.ndarray, list, list]:
    """Cell numbers and cell zones: one contiguous range of cells per zone.

    Returns
    -------
    cell_id : (k,) int
        Fluent's 1-based number of each cell.
    cell_sections : list of (zone id, first, last)
        One per zone with cells; zone ids from 2 (1 is the nodes).
    zone_entries : list of (zone id, type name, name)
        Their entries of section 45.
    """
    n_cells = mesh.n_cells
    cell_order = np.argsort(mesh.cell_zone, kind="stable")
    cell_id = np.empty(n_cells, dtype=index_dtype(0, n_cells + 1))
    cell_id[cell_order] = np.arange(1, n_cells + 1)
    del cell_order
    zone_counts = np.bincount(mesh.cell_zone, minlength=len(mesh.zone_names))
    zone_entries = []
    cell_sections = []
    next_id = 2
    first = 1
    for zone, count in enumerate(zone_counts):
        if count == 0:
            continue
        cell_sections.append((next_id, first, first + count - 1))
        zone_entries.append((next_id, "fluid", fluent_name(mesh.zone_names[zone])))
        first += count
        next_id += 1
    return cell_id, cell_sections, zone_entries


def _face_zones(mesh: VolumeMesh, topo, owner: np.ndarray, boundary: np.ndarray) -> list[tuple]:
    """The face zone of every face, as groups in file order (module docstring, Zones).

    Parameters
    ----------
    mesh : VolumeMesh
    topo : FaceTopology
        ``mesh.topology``; faces are numbered triangles first, then quads.
    owner : (f,) int
        Owner cell of every face.
    boundary : (f,) bool
        Faces with no neighbour.

    Returns
    -------
    list of (face indices, bc code, type name, zone name)
        Interior faces in no set per zone, then the face sets, then the
        boundary faces in no set.

    Raises
    ------
    ExportError
        A face set shares faces with another, or mixes boundary and interior faces.
    """
    set_of_face, set_names = _assign_face_sets(mesh, topo, len(topo.tri_nodes))
    groups = []
    free_interior = (~boundary) & (set_of_face < 0)
    zone_type = np.int8 if len(mesh.zone_names) < 128 else np.int64
    owner_zone = mesh.cell_zone.astype(zone_type)[owner]
    face_type = index_dtype(topo.n_faces, 0)

    def members_of(mask):
        return np.flatnonzero(mask).astype(face_type)

    for zone in range(len(mesh.zone_names)):
        members = members_of(free_interior & (owner_zone == zone))
        if len(members):
            groups.append((members, *BC_INTERIOR, f"interior-{fluent_name(mesh.zone_names[zone])}"))
    del owner_zone, free_interior
    for number, name in enumerate(set_names):
        members = members_of(set_of_face == number)
        if len(members) == 0:
            continue
        on_boundary = boundary[members]
        if on_boundary.all():
            kind = mesh.face_set_kinds.get(name, "wall")
            code, type_name = BOUNDARY_TYPES.get(kind, BC_WALL)
        elif not on_boundary.any():
            code, type_name = BC_INTERIOR
        else:
            raise ExportError(
                f"face set {name!r} mixes {int(on_boundary.sum())} boundary faces and "
                f"{int((~on_boundary).sum())} interior faces; a Fluent face zone is one or the other"
            )
        groups.append((members, code, type_name, fluent_name(name)))
    leftover = members_of(boundary & (set_of_face < 0))
    del set_of_face
    if len(leftover):
        groups.append((leftover, *BC_WALL, "unassigned-boundary"))
    return groups


@dataclass(frozen=True)
class _FaceLines:
    """Formats the lines of faces: ``c`` (3 or 4), the nodes, then cells ``c0 c1``, all hex.

    Fluent's right-hand normal points into c0. Our nodes run outward from the
    owner, i.e. toward the neighbour: interior faces keep their order with
    c0 = neighbour, c1 = owner; boundary faces are reversed, c0 = owner, c1 = 0.

    Attributes
    ----------
    owner, neighbour : (f,) int
        Cells of every face (neighbour -1 on the boundary).
    boundary : (f,) bool
    cell_id : (k,) int
        Fluent's number of each cell.
    id_width : int
        Hex digits of every number.
    """

    owner: np.ndarray
    neighbour: np.ndarray
    boundary: np.ndarray
    cell_id: np.ndarray
    id_width: int

    def __call__(self, faces: np.ndarray, nodes: np.ndarray, size: int, offset: int) -> memoryview:
        """The lines of some faces of one shape (``faces`` index ``nodes``; face ``faces + offset`` overall).

        The faces are all on the boundary or all interior, as the faces of a
        zone are (:func:`_face_zones`).
        """
        global_faces = faces.astype(np.int64) + offset
        flip = self.boundary.take(global_faces)
        on_boundary = bool(flip.any())
        if on_boundary and not flip.all():
            raise InternalError("a chunk of Fluent face lines mixes boundary and interior faces")
        own_id = self.cell_id.take(self.owner.take(global_faces))
        # A column-major table, filled column by column (contiguous columns for
        # hex_lines); np.take gathers rows over ten times faster than nodes[faces].
        table = np.empty((size + 2, len(faces)), dtype=np.uint32 if self.id_width <= 8 else np.uint64)
        corners = np.take(nodes, faces, axis=0)
        for k in range(size):
            np.add(corners[:, size - 1 - k if on_boundary else k], 1, out=table[k], casting="unsafe")
        del corners
        if on_boundary:
            table[size] = own_id
            table[size + 1] = 0
        else:
            table[size] = self.cell_id.take(self.neighbour.take(global_faces))
            table[size + 1] = own_id
        return hex_lines(table.T, self.id_width, prefix=b"%d " % size)


def _pieces(mesh: VolumeMesh, submit):
    """The file in order: bytes, or callables that format a chunk of it (for :func:`write_in_order`).

    The zones (:func:`_zones`) are found on the writer's threads while the
    nodes, which do not need them, are formatted.

    Parameters
    ----------
    mesh : VolumeMesh
    submit : callable
        The writer's ``submit`` (``concurrent.futures.Executor.submit``).
    """
    zones = submit(_zones, mesh)
    topo = mesh.topology
    n_tri = len(topo.tri_nodes)
    n_points = mesh.n_points
    yield b'(0 "pentamesh layered wedge mesh, units mm")\n(2 3)\n'
    yield f"(10 (0 1 {n_points:x} 0 3))\n".encode()
    yield f"(10 (1 1 {n_points:x} 1 3)(\n".encode()
    points = np.asarray(mesh.points)
    for start in range(0, n_points, CHUNK_ROWS):
        yield functools.partial(decimal_lines, points[start:start + CHUNK_ROWS])
    yield b"))\n"
    cell_sections, zone_entries, groups, face_lines = zones.result()
    # Face zones take the zone ids after the cell zones, in the order of ``groups``.
    next_id = 2 + len(cell_sections)
    yield f"(12 (0 1 {mesh.n_cells:x} 0))\n".encode()
    for zone_id, lo, hi in cell_sections:
        yield f"(12 ({zone_id:x} {lo:x} {hi:x} 1 6))\n".encode()
    yield f"(13 (0 1 {topo.n_faces:x} 0))\n".encode()
    face_first = 1
    for members, code, type_name, name in groups:
        zone_id = next_id
        next_id += 1
        tris = members[members < n_tri]
        quads = members[members >= n_tri] - n_tri
        count = len(members)
        yield f"(13 ({zone_id:x} {face_first:x} {face_first + count - 1:x} {code:x} 0)(\n".encode()
        face_first += count
        for faces, nodes, size, offset in ((tris, topo.tri_nodes, 3, 0), (quads, topo.quad_nodes, 4, n_tri)):
            for start in range(0, len(faces), CHUNK_ROWS):
                yield functools.partial(face_lines, faces[start:start + CHUNK_ROWS], nodes, size, offset)
        yield b"))\n"
        zone_entries.append((zone_id, type_name, name))
    for zone_id, type_name, name in zone_entries:
        yield f"(45 ({zone_id} {type_name} {name})())\n".encode()


register_format("fluent", (".msh",), write_fluent, "Fluent mesh, ASCII, face-based, with zones", default=False)
