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
from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..indexing import index_dtype
from ..volume import VolumeMesh, faces_to_nodes
from . import register_format

#: Fluent boundary-condition codes (face zone "bc-type") and names.
BC_INTERIOR = (2, "interior")
BC_WALL = (3, "wall")
BC_PRESSURE_OUTLET = (5, "pressure-outlet")

#: Face-set kind -> Fluent boundary type, for sets on the boundary.
BOUNDARY_TYPES = {"wall": BC_WALL, "patch": BC_PRESSURE_OUTLET}

#: "00" .. "ff" and "000" .. "999": formatting by table look-up, two hex or
#: three decimal digits per gather.
_HEX_PAIRS = np.frombuffer("".join(f"{i:02x}" for i in range(256)).encode(), dtype=np.uint8).reshape(256, 2)
_HEX_PAIR_CODES = _HEX_PAIRS.copy().view(np.uint16).ravel()
_DEC_TRIPLES = np.frombuffer("".join(f"{i:03d}" for i in range(1000)).encode(), dtype=np.uint8).reshape(1000, 3)
_CHUNK_ROWS = 200_000


def fluent_name(name: str) -> str:
    """A zone name Fluent and OpenFOAM both accept (no blanks, brackets or quotes)."""
    cleaned = re.sub(r"[^A-Za-z0-9_.\-]", "_", name)
    return cleaned or "zone"


def _hex_width(max_value: int) -> int:
    """Hex digits for values up to ``max_value``, rounded up to whole bytes."""
    return 2 * max(1, (int(max_value).bit_length() + 7) // 8)


def hex_lines(values: np.ndarray, width: int, prefix: bytes = b"") -> bytes:
    """Format an integer table as zero-padded lowercase hex, one row per line.

    Fixed widths let the whole block be built as one byte array by table
    look-up (no Python loop over rows); leading zeros are valid hexadecimal for
    every reader.

    Parameters
    ----------
    values : (r, c) int, each >= 0 and below ``16 ** width``
    width : int
        Even number of hex digits per value.
    prefix : bytes
        Written at the start of every line (e.g. ``b"3 "``, the node count of
        a mixed-face line).

    Returns
    -------
    bytes
        ``r`` lines, each ending in ``\n``.
    """
    values = np.asarray(values)
    n_rows, n_cols = values.shape
    n_bytes = width // 2
    field = width + 1
    lead = len(prefix)
    out = []
    for start in range(0, n_rows, _CHUNK_ROWS):
        chunk = values[start:start + _CHUNK_ROWS].astype(np.int64, copy=False)
        rows = len(chunk)
        pairs = np.empty((rows, n_cols, n_bytes), dtype=np.uint16)
        for k in range(n_bytes):
            pairs[:, :, k] = _HEX_PAIR_CODES[(chunk >> (8 * (n_bytes - 1 - k))) & 255]
        block = np.empty((rows, lead + n_cols * field), dtype=np.uint8)
        if lead:
            block[:, :lead] = np.frombuffer(prefix, dtype=np.uint8)
        body = block[:, lead:].reshape(rows, n_cols, field)
        body[:, :, :width] = pairs.view(np.uint8).reshape(rows, n_cols, width)
        body[:, :, width] = ord(" ")
        body[:, -1, width] = ord("\n")
        out.append(block.tobytes())
    return b"".join(out)


def decimal_lines(values: np.ndarray, decimals: int = 9) -> bytes:
    """Format floats as fixed-point decimals, one row per line, built as one byte array.

    Each number is right-aligned in a common width (blanks before the sign), so
    the block needs no Python loop over values; ``decimals`` digits after the
    point (9: 1e-9 mm, far below any mesh size). Digits are looked up three
    at a time.

    Parameters
    ----------
    values : (r, c) float64
        Finite, with ``|value| < 1e9``.
    decimals : int
        A multiple of 3.

    Returns
    -------
    bytes
    """
    values = np.asarray(values, dtype=np.float64)
    n_rows, n_cols = values.shape
    if n_rows == 0:
        return b""
    if not np.isfinite(values).all() or np.abs(values).max() >= 1e9:
        raise ExportError("coordinates must be finite and below 1e9 mm in magnitude")
    if decimals % 3:
        raise ValueError(f"decimals must be a multiple of 3, got {decimals}")
    scale = 10 ** decimals
    # Width from the rounded largest value: 999.9999999996 prints as 1000.000000000.
    int_digits = len(str(int(np.rint(np.abs(values).max() * scale)) // scale))
    int_triples = -(-int_digits // 3)
    int_width = 3 * int_triples
    field = 1 + int_width + 1 + decimals  # sign or blank, digits, point, decimals
    line_len = n_cols * (field + 1)
    powers = 10 ** np.arange(1, int_width + 1, dtype=np.int64)  # 10, 100, ...: digit counts by search
    out = []
    for start in range(0, n_rows, _CHUNK_ROWS):
        chunk = values[start:start + _CHUNK_ROWS].ravel()
        scaled = np.rint(np.abs(chunk) * scale).astype(np.int64)
        whole, frac = np.divmod(scaled, scale)
        chars = np.empty((len(chunk), field + 1), dtype=np.uint8)
        chars[:, 0] = ord(" ")
        for j in range(int_triples):
            column = 1 + 3 * j
            chars[:, column:column + 3] = _DEC_TRIPLES[(whole // 10 ** (3 * (int_triples - 1 - j))) % 1000]
        # Leading zeros become blanks; a minus sign takes the blank before the first digit.
        n_digits = np.searchsorted(powers, whole, side="right") + 1
        lead = int_width - n_digits
        digits = chars[:, 1:1 + int_width]
        digits[np.arange(int_width)[None, :] < lead[:, None]] = ord(" ")
        negative = np.flatnonzero((chunk < 0) & (scaled > 0))
        chars[negative, lead[negative]] = ord("-")
        chars[:, 1 + int_width] = ord(".")
        for j in range(decimals // 3):
            column = 2 + int_width + 3 * j
            chars[:, column:column + 3] = _DEC_TRIPLES[(frac // 10 ** (decimals - 3 - 3 * j)) % 1000]
        chars[:, field] = ord(" ")
        block = chars.reshape(-1, line_len)
        block[:, -1] = ord("\n")
        out.append(block.tobytes())
    return b"".join(out)


def _face_keys(nodes: np.ndarray) -> np.ndarray:
    keys = np.ascontiguousarray(np.sort(nodes, axis=1))
    return keys.view([("", keys.dtype)] * keys.shape[1]).ravel()


def _locate_faces(sorted_keys: np.ndarray, wanted_nodes: np.ndarray) -> np.ndarray:
    """Index of each wanted face in ``sorted_keys`` (-1 where absent)."""
    if len(wanted_nodes) == 0:
        return np.empty(0, dtype=np.int64)
    keys = _face_keys(wanted_nodes)
    at = np.searchsorted(sorted_keys, keys)
    at = np.minimum(at, len(sorted_keys) - 1)
    found = sorted_keys[at] == keys
    return np.where(found, at, -1)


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
    topo = mesh.topology
    if topo.overused:
        raise ExportError(f"{topo.overused} faces are shared by more than two wedges; the mesh is not conforming")
    n_tri = len(topo.tri_nodes)
    n_cells = mesh.n_cells

    # Cells: one contiguous range per zone.
    cell_order = np.argsort(mesh.cell_zone, kind="stable")
    cell_id = np.empty(n_cells, dtype=index_dtype(0, n_cells + 1))
    cell_id[cell_order] = np.arange(1, n_cells + 1)
    del cell_order
    zone_counts = np.bincount(mesh.cell_zone, minlength=len(mesh.zone_names))

    owner = np.concatenate([topo.tri_owner, topo.quad_owner])
    neighbour = np.concatenate([topo.tri_neighbour, topo.quad_neighbour])
    boundary = neighbour < 0
    set_of_face, set_names = _assign_face_sets(mesh, topo, n_tri)

    # Zone ids: nodes 1, cell zones, interior zones, face-set zones, leftovers.
    zone_entries = []  # (id, type name, name) for section 45
    next_id = 2
    cell_sections = []
    first = 1
    for zone, count in enumerate(zone_counts):
        if count == 0:
            continue
        cell_sections.append((next_id, first, first + count - 1))
        zone_entries.append((next_id, "fluid", fluent_name(mesh.zone_names[zone])))
        first += count
        next_id += 1

    # Face zone of every face, as (bc code, type, name) groups.
    groups = []  # (face indices, bc code, type name, zone name)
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
    used_names = [g[3] for g in groups] + [e[2] for e in zone_entries]
    if len(set(used_names)) != len(used_names):
        raise ExportError(f"zone names collide after cleaning for Fluent: {', '.join(used_names)}")

    # Face rows: Fluent's right-hand normal points into c0. Our nodes run outward
    # from the owner, i.e. toward the neighbour: interior faces keep their order
    # with c0 = neighbour, c1 = owner; boundary faces are reversed, c0 = owner, c1 = 0.
    n_points = mesh.n_points
    id_width = _hex_width(max(n_points, n_cells))

    def face_text(faces, nodes, size, offset):
        """The lines of some faces of one shape (``faces`` index ``nodes``)."""
        global_faces = faces.astype(np.int64) + offset
        flip = boundary[global_faces]
        table = np.empty((len(faces), size + 2), dtype=np.int64)
        rows = nodes[faces] + 1
        table[:, :size] = np.where(flip[:, None], rows[:, ::-1], rows)
        own_id = cell_id[owner[global_faces]]
        table[:, size] = np.where(flip, own_id, cell_id[np.maximum(neighbour[global_faces], 0)])
        table[:, size + 1] = np.where(flip, 0, own_id)
        return hex_lines(table, id_width, prefix=b"%d " % size)

    def pieces():
        """The file in order: bytes, or callables that format a chunk of it."""
        nonlocal next_id
        yield b'(0 "pentamesh layered wedge mesh, units mm")\n(2 3)\n'
        yield f"(10 (0 1 {n_points:x} 0 3))\n".encode()
        yield f"(10 (1 1 {n_points:x} 1 3)(\n".encode()
        points = np.asarray(mesh.points)
        for start in range(0, n_points, _CHUNK_ROWS):
            yield functools.partial(decimal_lines, points[start:start + _CHUNK_ROWS])
        yield b"))\n"
        yield f"(12 (0 1 {n_cells:x} 0))\n".encode()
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
                for start in range(0, len(faces), _CHUNK_ROWS):
                    yield functools.partial(face_text, faces[start:start + _CHUNK_ROWS], nodes, size, offset)
            yield b"))\n"
            zone_entries.append((zone_id, type_name, name))
        for zone_id, type_name, name in zone_entries:
            yield f"(45 ({zone_id} {type_name} {name})())\n".encode()

    with open(path, "wb") as out:
        write_in_order(out, pieces())


def write_in_order(out, pieces, workers: int = 2, ahead: int = 3) -> None:
    """Write a sequence of bytes and chunk formatters, formatting on threads.

    Parameters
    ----------
    out : binary file
    pieces : iterable of bytes or callable
        Callables take no argument and return bytes; they run on ``workers``
        threads (numpy's formatting work releases the GIL), at most
        ``ahead`` of them waiting to be written, so memory stays bounded.
    """
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=workers) as pool:
        waiting = deque()
        for piece in pieces:
            waiting.append(pool.submit(piece) if callable(piece) else piece)
            while len(waiting) > ahead:
                first = waiting.popleft()
                out.write(first if isinstance(first, bytes) else first.result())
        for piece in waiting:
            out.write(piece if isinstance(piece, bytes) else piece.result())


register_format("fluent", (".msh",), write_fluent, "Fluent mesh, ASCII, face-based, with zones", default=False)
