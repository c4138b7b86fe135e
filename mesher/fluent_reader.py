"""Read a Fluent mesh file (``.msh``, ASCII, face-based) into a :class:`~mesher.volume.VolumeMesh`.

A Fluent mesh lists nodes, then faces with the two cells on either side of
each, never the cells' nodes (the format is described in
:mod:`mesher.export.fluent`, which writes it). The wedges are rebuilt from
their faces:

1. every cell must have two triangle faces and three quad faces;
2. its first triangle is the bottom, ordered so that its right-hand normal
   points into the cell (Fluent's normal points into ``c0`` and out of ``c1``);
3. the node above each bottom node is its neighbour along a side quad that is
   not on the bottom: read outward from the cell from its bottom edge, a side
   quad is ``(b[a], b[a + 1], t[a + 1], t[a])``. The wedge comes out in Gmsh's
   prism order (node ``k + 3`` above node ``k``, positive volume for a valid
   mesh), and faces listed against Fluent's orientation rule are refused.

Everything is done on whole arrays (cells in blocks of :data:`CELL_BLOCK`);
the faces are also handed to the mesh as its known
:class:`~mesher.topology.FaceTopology`, so that quality metrics and face-based
writers need not find them again.

Zones come back as pentamesh writes them:

- each cell zone (``12`` section) is a zone, named by its ``45`` / ``39``
  section;
- each boundary face zone is a face set, of kind ``"wall"`` (Fluent type 3,
  ``wall``) or ``"patch"`` (any other boundary type, e.g. ``pressure-outlet``);
- an interior face zone is a face set of kind ``"interface"`` (given from the
  side of the lower zone, as pentamesh gives interfaces), except the plain
  interior of the mesh: zones named ``interior``, ``interior-...`` (pentamesh
  writes ``interior-<cell zone>``, Fluent ``interior-<n>``) or
  ``default-interior...``;
- empty face zones are left out; a name that comes twice becomes
  ``<name>-<zone id>`` the second time. Boundary faces pentamesh wrote in no
  set come back as the wall set ``unassigned-boundary``.

The file itself is parsed by :mod:`mesher.fluent_file`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputFileError
from .fluent_file import BC_WALL, FaceTable, FluentContent, looks_like_fluent, read_content
from .indexing import index_dtype
from .topology import FaceTopology
from .volume import VolumeMesh

__all__ = ["looks_like_fluent", "read_fluent", "wedges_from_faces"]

#: Cells rebuilt at once from their faces.
CELL_BLOCK = 1 << 20


# --------------------------------------------------------------------------- wedges from faces


def faces_per_cell(cells: np.ndarray, n_cells: int, per_cell: int) -> np.ndarray:
    """The faces of every cell, for cells with the same number of faces of one shape.

    Parameters
    ----------
    cells : (f, 2) int
        ``(c0, c1)`` of each face, -1 for none; every cell in ``[0, n_cells)``.
    n_cells : int
    per_cell : {2, 3}
        Faces each cell must have (checked by the caller).

    Returns
    -------
    (n_cells, per_cell) int64
        Entries ``2 * face + side`` (side 0: the cell is ``c0``), in file order.
    """
    flat = cells.ravel()
    entry = np.flatnonzero(flat >= 0)
    cell = flat[entry]
    low = np.full(n_cells, len(flat), dtype=np.int64)
    np.minimum.at(low, cell, entry)
    high = np.full(n_cells, -1, dtype=np.int64)
    np.maximum.at(high, cell, entry)
    if per_cell == 2:
        return np.column_stack([low, high])
    total = np.bincount(cell, weights=entry, minlength=n_cells)  # exact: sums far below 2 ** 53
    return np.column_stack([low, total.astype(np.int64) - low - high, high])


@dataclass(frozen=True)
class RebuiltWedges:
    """Wedges rebuilt from faces, and where each face sits in its cells.

    Attributes
    ----------
    wedges : (k, 6) int64
        Gmsh prism order.
    tri_local, quad_local : (t, 2) int8, (q, 2) int8
        Local face number (:data:`mesher.volume.WEDGE_FACES`) of each face in
        its cells ``c0`` and ``c1``; -1 where there is no cell.
    bad : (b,) int64
        Cells whose faces do not join into a wedge (their rows of ``wedges``
        are meaningless).
    """

    wedges: np.ndarray
    tri_local: np.ndarray
    quad_local: np.ndarray
    bad: np.ndarray


def wedges_from_faces(tri_nodes, tri_cells, quad_nodes, quad_cells, n_cells: int) -> RebuiltWedges:
    """Rebuild wedges from their triangle and quad faces.

    Parameters
    ----------
    tri_nodes : (t, 3) int
        Triangle faces; the right-hand normal of the node list points into
        cell ``c0``, out of ``c1``.
    tri_cells : (t, 2) int
        ``(c0, c1)``, -1 for none. Every cell has exactly two triangles.
    quad_nodes : (q, 4) int
        Quad faces, nodes in order around the face.
    quad_cells : (q, 2) int
        Every cell has exactly three quads.
    n_cells : int

    Returns
    -------
    RebuiltWedges
    """
    tri_entries = faces_per_cell(tri_cells, n_cells, 2)
    quad_entries = faces_per_cell(quad_cells, n_cells, 3)
    wedges = np.empty((n_cells, 6), dtype=np.int64)
    tri_local = np.full(2 * len(tri_nodes), -1, dtype=np.int8)
    quad_local = np.full(2 * len(quad_nodes), -1, dtype=np.int8)
    bad = []
    for lo in range(0, n_cells, CELL_BLOCK):
        cells = slice(lo, min(lo + CELL_BLOCK, n_cells))
        wedges[cells], local, ok = _wedge_block(tri_nodes, tri_entries[cells], quad_nodes, quad_entries[cells])
        tri_local[tri_entries[cells, 0]] = 0
        tri_local[tri_entries[cells, 1]] = 1
        quad_local[quad_entries[cells].ravel()] = local.ravel()
        bad.append(lo + np.flatnonzero(~ok))
    return RebuiltWedges(wedges, tri_local.reshape(-1, 2), quad_local.reshape(-1, 2), np.concatenate(bad))


#: Corner where a side quad's bottom edge starts, by the bit pattern of its
#: corners on the bottom triangle (bit i: corner i); -1 unless two adjacent corners.
_BOTTOM_EDGE_START = np.full(16, -1, dtype=np.int64)
_BOTTOM_EDGE_START[[0b0011, 0b0110, 0b1100, 0b1001]] = [0, 1, 2, 3]


def _wedge_block(tri_nodes, tri_entries, quad_nodes, quad_entries):
    """Wedges of a block of cells from their two triangles and three quads.

    The bottom is the first triangle, turned so that its right-hand normal
    points into the cell. A side quad read outward from the cell and started
    at its bottom edge is ``(b[a], b[a + 1], t[a + 1], t[a])``: it gives the
    nodes ``t`` above two bottom nodes, and it is the wedge's local face
    ``2 + a`` (:data:`mesher.volume.WEDGE_FACES`).

    Parameters
    ----------
    tri_entries : (c, 2) int64
        ``2 * face + side`` of each cell's triangles (side 0: the cell is ``c0``).
    quad_entries : (c, 3) int64

    Returns
    -------
    wedges : (c, 6) int64
    quad_local : (c, 3) int8
        Local face number (2, 3 or 4) of each quad.
    ok : (c,) bool
        The faces join into a wedge.
    """
    c = len(tri_entries)
    bottom = tri_nodes[tri_entries[:, 0] // 2]
    inward = tri_entries[:, 0] % 2 == 0  # the cell is c0: the normal points into it, as wanted
    bottom[~inward] = bottom[~inward][:, [0, 2, 1]]
    quads = quad_nodes[quad_entries // 2]  # (c, 3, 4)

    b = bottom[:, None, None, :]
    on_bottom = (quads == b[..., 0]) | (quads == b[..., 1]) | (quads == b[..., 2])
    edge_start = _BOTTOM_EDGE_START[np.packbits(on_bottom, axis=2, bitorder="little")[..., 0]].ravel()
    flat = quads.ravel()
    first = np.arange(0, len(flat), 4)
    corner = [flat[first + ((edge_start + k) & 3)] for k in range(4)]  # from the bottom edge's start
    # Quads whose cell is c1 run outward as they are; the others backward.
    outward = (quad_entries % 2 == 1).ravel()
    lower_a = np.where(outward, corner[0], corner[1]).reshape(c, 3)
    lower_b = np.where(outward, corner[1], corner[0]).reshape(c, 3)
    upper_b = np.where(outward, corner[2], corner[3]).reshape(c, 3)
    upper_a = np.where(outward, corner[3], corner[2]).reshape(c, 3)

    a = (lower_a == bottom[:, 1:2]) + 2 * (lower_a == bottom[:, 2:3])  # (c, 3): which bottom edge
    rows = np.repeat(np.arange(c), 3).reshape(c, 3)
    top = np.full_like(bottom, -1)
    top[rows, a] = upper_a
    after = (a + 1) % 3
    ok = (
        (edge_start >= 0).reshape(c, 3).all(axis=1)
        & ((1 << a).sum(axis=1) == 7)  # the three quads stand on the three bottom edges
        & (lower_b == bottom[rows, after]).all(axis=1)  # ... each in the bottom's direction
        & (upper_b == top[rows, after]).all(axis=1)  # ... and agree on the nodes above
        & (np.sort(top, axis=1) == np.sort(tri_nodes[tri_entries[:, 1] // 2], axis=1)).all(axis=1)
        & (bottom[:, 0] != bottom[:, 1]) & (bottom[:, 1] != bottom[:, 2]) & (bottom[:, 2] != bottom[:, 0])
    )
    return np.concatenate([bottom, top], axis=1).astype(np.int64), (2 + a).astype(np.int8), ok


# --------------------------------------------------------------------------- the mesh


def _default_interior(name: str) -> bool:
    """True for the names of the plain interior of a mesh: Fluent's and pentamesh's own."""
    return name == "interior" or name.startswith(("interior-", "default-interior"))


def _check_counts(path, tris: FaceTable, quads: FaceTable, n_cells: int) -> None:
    """Every cell has two triangles and three quads."""
    n_tris = np.bincount(tris.cells[tris.cells >= 0], minlength=n_cells)
    n_quads = np.bincount(quads.cells[quads.cells >= 0], minlength=n_cells)
    if len(n_tris) > n_cells or len(n_quads) > n_cells:
        raise InputFileError(f"{path}: faces name cells up to {max(len(n_tris), len(n_quads))}; "
                             f"the cell zones hold {n_cells}")
    wrong = np.flatnonzero((n_tris != 2) | (n_quads != 3))
    if len(wrong):
        cell = wrong[0]
        raise InputFileError(
            f"{path}: {len(wrong)} of {n_cells} cells are not wedges (cell {cell + 1} has {n_tris[cell]} "
            f"triangle and {n_quads[cell]} quad faces); expected 2 triangles and 3 quads per cell"
        )


def _cell_zones(path, content: FluentContent):
    """(k,) int32 zone of every cell, and the zone names in file order."""
    zone = np.full(content.n_cells, -1, dtype=np.int32)
    zone_names = []
    for number, (zone_id, first, last) in enumerate(content.cell_zones):
        if first < 1 or last > content.n_cells:
            raise InputFileError(f"{path}: cell zone {zone_id} gives cells {first} to {last}; "
                                 f"the file declares {content.n_cells}")
        zone[first - 1:last] = number
        zone_names.append(content.zone_names.get(zone_id, ("fluid", f"zone{zone_id}"))[1])
    orphans = np.flatnonzero(zone < 0)
    if len(orphans):
        raise InputFileError(f"{path}: {len(orphans)} cells (first: {orphans[0] + 1}) are in no cell zone; "
                             "expected every cell in a (12 (zone first last 1 6)) section")
    return zone, tuple(zone_names)


def seen_from_c1(cells: np.ndarray, cell_zone: np.ndarray) -> np.ndarray:
    """The side each face is taken from, in face sets and as the topology's owner.

    Boundary faces from their one cell; interior faces from the cell of the
    lower zone (interfaces are given from there), ``c1`` on a tie.

    Parameters
    ----------
    cells : (f, 2) int
        ``(c0, c1)``, -1 for none.
    cell_zone : (k,) int32

    Returns
    -------
    (f,) bool
        True where the face is taken from ``c1``.
    """
    c0, c1 = cells[:, 0], cells[:, 1]
    return (c1 >= 0) & ((c0 < 0) | (cell_zone[np.maximum(c1, 0)] <= cell_zone[np.maximum(c0, 0)]))


def _taken_side(table: FaceTable, local: np.ndarray, from_c1: np.ndarray, rows=slice(None)):
    """Cell, other cell and local face of faces seen from the side :func:`seen_from_c1` picks."""
    side = from_c1[rows].astype(np.intp)
    picked = np.arange(len(side))
    cells = table.cells[rows]
    return cells[picked, side], cells[picked, 1 - side], local[rows][picked, side]


def _face_sets(content: FluentContent, shapes):
    """Face sets ``(cell, local_face)`` and their kinds, one per face zone that is neither
    empty nor the plain interior.

    ``shapes`` holds ``(FaceTable, local (f, 2), from_c1 (f,))`` for triangles and quads.
    """
    sets, kinds = {}, {}
    for number, (zone_id, bc) in enumerate(content.face_zones):
        name = content.zone_names.get(zone_id, ("", f"zone{zone_id}"))[1]
        cells = [table.cells[table.zone_rows(number)] for table, _, _ in shapes]
        interior = all((c >= 0).all() for c in cells)
        if sum(len(c) for c in cells) == 0 or (interior and _default_interior(name)):
            continue
        if name in sets:  # two zones of one name stay two sets
            name = f"{name}-{zone_id}"
        parts = []
        for table, local, from_c1 in shapes:
            cell, _, face = _taken_side(table, local, from_c1, table.zone_rows(number))
            parts.append(np.column_stack([cell, face]).astype(np.int64))
        sets[name] = np.concatenate(parts)
        kinds[name] = "interface" if interior else "wall" if bc == BC_WALL else "patch"
    return sets, kinds


def _topology(shapes, dtype) -> FaceTopology:
    """The file's faces as a FaceTopology, each owned by the cell its face set takes it from."""
    arrays = []
    for table, local, from_c1 in shapes:
        owner, neighbour, owner_face = _taken_side(table, local, from_c1)
        # Fluent's normal points out of c1: the nodes run outward from c1 as they are.
        nodes = np.where(from_c1[:, None], table.nodes, table.nodes[:, ::-1])
        arrays += [np.asarray(a, dtype=dtype) for a in (nodes, owner, neighbour, owner_face)]
    return FaceTopology(*arrays, overused=0)


def _check_nodes_given(path, points: np.ndarray, wedges: np.ndarray) -> None:
    """Every node of a wedge has finite coordinates (NaN: in no node section)."""
    missing = np.flatnonzero(~np.isfinite(points).all(axis=1))
    if len(missing):
        used = np.zeros(len(points), dtype=bool)
        used[wedges.ravel()] = True
        missing = missing[used[missing]]
    if len(missing):
        raise InputFileError(f"{path}: {len(missing)} nodes of the cells (first: {missing[0] + 1:x} hex) are in "
                             "no node section or not finite; expected coordinates for every node")


def read_fluent(path) -> VolumeMesh:
    """Read a Fluent ASCII mesh of wedges into a :class:`~mesher.volume.VolumeMesh`.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    VolumeMesh
        Points, wedges in Gmsh prism order, one zone per cell zone, one face
        set per boundary or interface face zone (module docstring); layers
        are unknown (0) and each cell is its own column. The file's faces
        are its ``known_topology``, each face owned by the cell its face set
        takes it from.

    Raises
    ------
    InputFileError
        The file cannot be parsed (see :func:`read_content`), or its cells are
        not wedges.
    """
    path = Path(path)
    content = read_content(path)
    n_cells = content.n_cells
    if n_cells == 0:
        raise InputFileError(f"{path}: no cells (12 (0 1 k 0)); expected a volume mesh of wedges")
    tris, quads = content.tris, content.quads
    _check_counts(path, tris, quads, n_cells)
    cell_zone, zone_names = _cell_zones(path, content)
    rebuilt = wedges_from_faces(tris.nodes, tris.cells, quads.nodes, quads.cells, n_cells)
    if len(rebuilt.bad):
        raise InputFileError(f"{path}: the faces of {len(rebuilt.bad)} cells (first: cell {rebuilt.bad[0] + 1}) "
                             "do not join into a wedge; expected two triangles and three quads around each "
                             "cell, their nodes listed with the right-hand normal into c0")
    _check_nodes_given(path, content.points, rebuilt.wedges)

    shapes = [(table, local, seen_from_c1(table.cells, cell_zone))
              for table, local in ((tris, rebuilt.tri_local), (quads, rebuilt.quad_local))]
    face_sets, kinds = _face_sets(content, shapes)
    return VolumeMesh(
        points=content.points,
        wedges=rebuilt.wedges,
        cell_zone=cell_zone,
        cell_layer=np.zeros(n_cells, np.int32),
        cell_column=np.arange(n_cells),
        zone_names=zone_names,
        face_sets=face_sets,
        face_set_kinds=kinds,
        known_topology=_topology(shapes, index_dtype(len(content.points), n_cells)),
    )
