"""Exodus II ``.exo`` / ``.e``: named element blocks, side sets and node sets, written with netCDF4.

The file follows the Exodus II layout of SEACAS's ``exodusII_int.h`` (netCDF
64-bit offset, "large model"), so the Exodus library, VTK's ``vtkIOSSReader``
(ParaView), meshio and netCDF tools read it:

- **nodes**: ``coordx``, ``coordy``, ``coordz`` (float64, mm), exact.
- **element blocks**: one per non-empty zone, ``connect<b>`` (``elem_type``
  ``WEDGE``, Gmsh's wedge order, which is Exodus's), block id ``eb_prop1`` =
  zone + 1, ``eb_names`` = zone names. Elements are numbered over the blocks
  in order, so the file's element ``e`` (1-based) is wedge
  ``zone_order(mesh)[e - 1]``.
- **side sets**: one per non-empty face set, named (``ss_names``), id = its
  position in ``mesh.face_sets`` + 1; ``elem_ss<s>`` holds element numbers and
  ``side_ss<s>`` Exodus WEDGE side numbers (:data:`EXODUS_WEDGE_SIDE`).
  Interfaces are given from the lower zone's side, as pentamesh gives them.
- **node sets**: the nodes of each face set, same names and ids.

Exodus WEDGE sides (SEACAS ``exodus-element-types.md``; nodes 1-based) and
pentamesh's local faces (:mod:`mesher.volume`, nodes 0-based):

====  ==============  ===========  ==============
side  Exodus nodes    local face   pentamesh nodes
====  ==============  ===========  ==============
1     1, 2, 5, 4      2            (0, 1, 4, 3)
2     2, 3, 6, 5      3            (1, 2, 5, 4)
3     1, 4, 6, 3      4            (2, 0, 3, 5)
4     1, 3, 2         0            (0, 2, 1)
5     4, 5, 6         1            (3, 4, 5)
====  ==============  ===========  ==============

(Each pair is the same cycle of nodes, so the side's outward normal is the
face's.) meshio cannot write side sets or block names, hence this writer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..volume import VolumeMesh
from . import register_format
from ._packages import require_package

#: Exodus WEDGE side number of each pentamesh local face 0 .. 4.
EXODUS_WEDGE_SIDE = np.array([4, 5, 1, 2, 3], dtype=np.int32)

#: Exodus API version whose file layout this writer follows (names, ids, status).
EXODUS_API_VERSION = np.float32(8.03)

#: Exodus's default name length (longer names widen ``len_name``).
EXODUS_NAME_LENGTH = 32

#: Largest node or element number the int32 variables hold.
_MAX_INT32 = np.iinfo(np.int32).max


def zone_order(mesh: VolumeMesh) -> np.ndarray:
    """(k,) int64: cells sorted by zone (stable), the element order of the file."""
    return np.argsort(mesh.cell_zone, kind="stable")


def exodus_sides(mesh: VolumeMesh, name: str, element_of_cell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A face set as Exodus side-set entries.

    Parameters
    ----------
    mesh : VolumeMesh
    name : str
        A key of ``mesh.face_sets``.
    element_of_cell : (k,) int64
        1-based Exodus element number of each wedge.

    Returns
    -------
    elements : (f,) int32
        Element number of each face's cell.
    sides : (f,) int32
        Exodus WEDGE side number (1 .. 5) of each face.
    """
    rows = np.asarray(mesh.face_sets[name], dtype=np.int64).reshape(-1, 2)
    if len(rows) and not ((0 <= rows[:, 1]) & (rows[:, 1] < 5)).all():
        raise ExportError(f"face set {name!r} has local faces outside 0 .. 4; expected wedge faces")
    return element_of_cell[rows[:, 0]].astype(np.int32), EXODUS_WEDGE_SIDE[rows[:, 1]]


def _char_table(names: list[str], width: int) -> np.ndarray:
    """(n, width) S1: names as NUL-padded netCDF character rows."""
    encoded = np.array([n.encode("utf-8") for n in names], dtype=f"S{width}")
    return encoded.view("S1").reshape(len(names), width)


class _Layout:
    """Dimensions, then variables (name, dtype, dims, data, attributes) of one file.

    netCDF-3 files are defined before any data is written (a later definition
    would move all data already written), so the writer collects the whole
    layout first.
    """

    def __init__(self):
        self.dimensions: dict[str, int | None] = {}
        self.variables: list[tuple] = []

    def dimension(self, name: str, size: int | None) -> str:
        self.dimensions[name] = size
        return name

    def variable(self, name: str, dtype: str, dims: tuple, data, attributes: dict | None = None) -> None:
        self.variables.append((name, dtype, dims, data, attributes or {}))

    def entities(self, prefix: str, count_dim: str, ids, names: list[str], name_dim: str) -> None:
        """``<prefix>_status``, ``<prefix>_prop1`` (ids) and ``<prefix>_names`` of blocks or sets."""
        width = self.dimensions[name_dim]
        self.variable(f"{prefix}_status", "i4", (count_dim,), np.ones(len(ids), np.int32))
        self.variable(f"{prefix}_prop1", "i4", (count_dim,), np.asarray(ids, np.int32), {"name": "ID"})
        self.variable(f"{prefix}_names", "S1", (count_dim, name_dim), _char_table(names, width))


def _check_counts(mesh: VolumeMesh) -> None:
    """Refuse meshes whose node or element numbers overflow the int32 variables."""
    for what, count in (("nodes", mesh.n_points), ("wedges", mesh.n_cells)):
        if count > _MAX_INT32:
            raise ExportError(
                f"Exodus: the mesh has {count} {what}; this writer's int32 numbers hold up to {_MAX_INT32}"
            )


def exodus_layout(mesh: VolumeMesh) -> _Layout:
    """The netCDF dimensions and variables of the Exodus file of ``mesh``.

    Returns
    -------
    _Layout
        ``dimensions`` (name to size, ``None`` for the unlimited ``time_step``)
        and ``variables`` in definition order.
    """
    _check_counts(mesh)
    zones = [z for z in range(len(mesh.zone_names)) if np.any(mesh.cell_zone == z)]
    sets = [(index, name) for index, (name, rows) in enumerate(mesh.face_sets.items()) if len(rows)]
    names = [mesh.zone_names[z] for z in zones] + [name for _, name in sets]
    name_length = max([EXODUS_NAME_LENGTH] + [len(n.encode("utf-8")) for n in names])

    layout = _Layout()
    for name, size in (("len_string", 33), ("len_line", 81), ("four", 4), ("len_name", name_length + 1),
                       ("time_step", None), ("num_dim", 3), ("num_nodes", mesh.n_points),
                       ("num_elem", mesh.n_cells), ("num_el_blk", len(zones))):
        layout.dimension(name, size)
    layout.variable("time_whole", "f8", ("time_step",), None)
    layout.variable("coor_names", "S1", ("num_dim", "len_name"), _char_table(["X", "Y", "Z"], name_length + 1))
    for axis, letter in enumerate("xyz"):
        layout.variable(f"coord{letter}", "f8", ("num_nodes",), np.asarray(mesh.points)[:, axis])
    _add_blocks(layout, mesh, zones)
    if sets:
        _add_sets(layout, mesh, sets)
    return layout


def _add_blocks(layout: _Layout, mesh: VolumeMesh, zones: list[int]) -> None:
    """One element block per zone in ``zones`` (the non-empty ones), id zone + 1."""
    layout.entities("eb", "num_el_blk", [z + 1 for z in zones], [mesh.zone_names[z] for z in zones], "len_name")
    wedges = np.asarray(mesh.wedges)[zone_order(mesh)]
    counts = np.bincount(mesh.cell_zone, minlength=len(mesh.zone_names))[zones]
    starts = np.concatenate([[0], np.cumsum(counts)])
    for block, count in enumerate(counts, start=1):
        rows = layout.dimension(f"num_el_in_blk{block}", int(count))
        per = layout.dimension(f"num_nod_per_el{block}", 6)
        connect = (wedges[starts[block - 1]:starts[block]] + 1).astype(np.int32)
        layout.variable(f"connect{block}", "i4", (rows, per), connect, {"elem_type": "WEDGE"})


def _add_sets(layout: _Layout, mesh: VolumeMesh, sets: list[tuple[int, str]]) -> None:
    """A side set and a node set per ``(index, name)`` of ``sets``, id index + 1."""
    element_of_cell = np.empty(mesh.n_cells, dtype=np.int64)
    element_of_cell[zone_order(mesh)] = np.arange(1, mesh.n_cells + 1)
    set_ids = [index + 1 for index, _ in sets]
    set_names = [name for _, name in sets]
    layout.dimension("num_side_sets", len(sets))
    layout.entities("ss", "num_side_sets", set_ids, set_names, "len_name")
    layout.dimension("num_node_sets", len(sets))
    layout.entities("ns", "num_node_sets", set_ids, set_names, "len_name")
    for number, name in enumerate(set_names, start=1):
        elements, sides = exodus_sides(mesh, name, element_of_cell)
        side_dim = layout.dimension(f"num_side_ss{number}", len(elements))
        layout.variable(f"elem_ss{number}", "i4", (side_dim,), elements)
        layout.variable(f"side_ss{number}", "i4", (side_dim,), sides)
        nodes = (mesh.node_set(name) + 1).astype(np.int32)
        node_dim = layout.dimension(f"num_nod_ns{number}", len(nodes))
        layout.variable(f"node_ns{number}", "i4", (node_dim,), nodes)


def write_exodus(mesh: VolumeMesh, path: Path) -> None:
    """Write ``mesh`` as Exodus II (see the module docstring), built in memory.

    The netCDF library never writes to the disk itself: when its write fails
    (a full disk), the half-closed dataset crashes the interpreter when it is
    collected. The file is built in an in-memory dataset, and the final write
    is an ordinary one whose errors are ordinary OSErrors (as for MED).

    Parameters
    ----------
    mesh : VolumeMesh
    path : Path

    Raises
    ------
    ExportError
        netCDF4 is not installed, more than 2^31 - 1 nodes or wedges, or a face
        set with local faces outside 0 .. 4.
    """
    netCDF4 = require_package("netCDF4", "Exodus")
    layout = exodus_layout(mesh)
    name_length = layout.dimensions["len_name"] - 1
    # memory: the initial buffer size in bytes; the buffer grows as needed.
    nc = netCDF4.Dataset(Path(path).name, "w", memory=1 << 16, format="NETCDF3_64BIT_OFFSET")
    try:
        # Fill stays on: unwritten padding would otherwise carry whatever the
        # buffer held, and the same mesh would give different bytes.
        nc.setncatts({
            "title": "pentamesh layered wedge mesh (mm)",
            "api_version": EXODUS_API_VERSION,
            "version": EXODUS_API_VERSION,
            "floating_point_word_size": np.int32(8),
            "file_size": np.int32(1),
            "maximum_name_length": np.int32(name_length),
            "int64_status": np.int32(0),
        })
        for name, size in layout.dimensions.items():
            nc.createDimension(name, size)
        handles = []
        for name, dtype, dims, data, attributes in layout.variables:
            variable = nc.createVariable(name, dtype, dims)
            variable.setncatts(attributes)
            handles.append((variable, data))
        for variable, data in handles:
            if data is not None and np.size(data):
                variable[:] = data
    finally:
        content = nc.close()
    # The in-memory file comes back in its whole buffer (at least 64 KiB,
    # grown in steps); what lies past the file's own end is stale memory.
    with open(path, "wb") as target:
        target.write(memoryview(content)[:netcdf3_length(content)])


#: Bytes of each netCDF-3 external type (NC_BYTE .. NC_DOUBLE).
_NC_TYPE_BYTES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8}


def netcdf3_length(content) -> int:
    """The length of a 64-bit-offset netCDF-3 file from its header, whatever follows it.

    The header (netCDF classic format specification) lists every variable
    with its ``vsize`` and ``begin`` offset; the file ends after the last
    fixed-size variable, or after ``numrecs`` records of the record variables.

    Parameters
    ----------
    content : bytes-like
        Starting with ``CDF\x02``.

    Returns
    -------
    int
    """
    data = memoryview(content).cast("B")
    if bytes(data[:4]) != b"CDF\x02":
        raise ValueError(f"not a 64-bit-offset netCDF-3 file (starts {bytes(data[:4])!r})")
    at = 4

    def take(n: int) -> bytes:
        nonlocal at
        at += n
        return bytes(data[at - n:at])

    def number(n: int = 4) -> int:
        return int.from_bytes(take(n), "big")

    def name() -> None:
        size = number()
        take(-(-size // 4) * 4)

    def attributes() -> None:
        number()  # NC_ATTRIBUTE or ABSENT
        for _ in range(number()):
            name()
            kind, count = number(), number()
            take(-(-(count * _NC_TYPE_BYTES[kind]) // 4) * 4)

    numrecs = number()
    number()  # NC_DIMENSION or ABSENT
    lengths = []
    for _ in range(number()):
        name()
        lengths.append(number())
    attributes()
    number()  # NC_VARIABLE or ABSENT
    end, record_begin, record_size = at, None, 0
    for _ in range(number()):
        name()
        dims = [number() for _ in range(number())]
        attributes()
        number()  # nc_type
        vsize, begin = number(), number(8)
        if dims and lengths[dims[0]] == 0:  # a record variable
            record_begin = begin if record_begin is None else min(record_begin, begin)
            record_size += vsize
        else:
            end = max(end, begin + vsize)
    if record_begin is not None:
        end = max(end, record_begin + numrecs * record_size)
    return end


register_format("exodus", (".exo", ".e"), write_exodus,
                "Exodus II (netCDF): named element block per zone, side sets and node sets per face set")
