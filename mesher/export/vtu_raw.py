"""VTK XML unstructured grid (``.vtu``) with raw appended binary data.

meshio's VTU writer base64-encodes every array inside the XML, which took
a third of the export of a 277,000-wedge mesh; raw appended data is what VTK's
own writer produces by default and is written straight from memory. VTK,
ParaView and meshio read it.

Layout (VTK file format, "XML file formats", version 1.0 with UInt64 headers):
each ``DataArray`` has ``format="appended"`` and an ``offset`` into the
``AppendedData`` block, which starts with ``_`` and holds, per array, its
byte count as a UInt64 followed by its bytes, little-endian. Field data (one
array per name, any length) sits in ``<FieldData>`` before the ``<Piece>``,
where VTK's reader and meshio's both look for it.
"""

from __future__ import annotations

from pathlib import Path
import numpy as np

from ..indexing import index_dtype
from .xml_text import quoted

#: VTK type names of the numpy dtypes written.
_VTK_TYPES = {
    np.dtype("<f8"): "Float64", np.dtype("<f4"): "Float32",
    np.dtype("<i8"): "Int64", np.dtype("<i4"): "Int32", np.dtype("<u1"): "UInt8",
}


def _little_endian(array: np.ndarray) -> np.ndarray:
    array = np.asarray(array)
    if array.dtype == np.bool_:
        array = array.astype(np.uint8)
    elif array.dtype.kind in "iu" and array.dtype not in _VTK_TYPES:
        array = array.astype(np.int64)
    elif array.dtype.kind == "f" and array.dtype not in _VTK_TYPES:
        array = array.astype(np.float64)
    return np.ascontiguousarray(array.astype(array.dtype.newbyteorder("<"), copy=False))


def write_vtu_raw(path: Path, points: np.ndarray, cells: np.ndarray, cell_type: int, cell_data: dict,
                  field_data: dict | None = None, comment: str = "written by pentamesh") -> None:
    """Write one block of same-type cells with cell data.

    Parameters
    ----------
    path : Path
        The file to write (the caller makes the write atomic).
    points : (n, 3) float64
        Node coordinates (mm).
    cells : (k, m) int
        Node indices of each cell, in the file's node order.
    cell_type : int
        VTK cell type (13 for ``VTK_WEDGE``, 73 for ``VTK_LAGRANGE_WEDGE``).
    cell_data : dict of str to (k,) array
        One value per cell; bool, integer or float.
    field_data : dict of str to (j,) array, optional
        Arrays that describe the whole file (bool, integer or float; any
        length of at least 1).
    comment : str
        Text of the XML comment after the ``VTKFile`` tag (no ``--``).

    Raises
    ------
    ValueError
        A cell data array does not hold one value per cell, a field data
        array is empty or not one-dimensional, or the comment holds ``--``.
    """
    n, (k, _) = len(points), cells.shape
    if "--" in comment or comment.endswith("-"):
        raise ValueError(f"XML comment {comment!r} holds '--' or ends with '-'; expected neither")
    sections = _sections(points, cells, cell_type, cell_data, field_data or {})
    header = _header(sections, n, k, comment)
    with open(path, "wb") as out:
        out.write(header.encode("utf-8"))
        for arrays in sections.values():
            for _, array, _ in arrays:
                out.write(np.uint64(array.nbytes).tobytes())
                out.write(memoryview(array).cast("B"))
        out.write(b"\n</AppendedData>\n</VTKFile>\n")


def _sections(points: np.ndarray, cells: np.ndarray, cell_type: int, cell_data: dict,
              field_data: dict) -> dict[str, list]:
    """The arrays of each XML section, in the order their data is appended.

    Returns
    -------
    dict of str to list of (name, array, components)
        ``FieldData``, ``Points``, ``Cells`` and ``CellData``, each array
        contiguous and little-endian.

    Raises
    ------
    ValueError
        A cell data array does not hold one value per cell, or a field data
        array is empty or not one-dimensional.
    """
    n, (k, m) = len(points), cells.shape
    index = np.dtype(index_dtype(max(n, k * m), 0))
    point_arrays = [("Points", np.ascontiguousarray(points, dtype="<f8"), 3)]
    cell_arrays = [
        ("connectivity", np.ascontiguousarray(cells, dtype=index), 1),
        ("offsets", np.arange(m, k * m + 1, m, dtype=index), 1),
        ("types", np.full(k, cell_type, dtype="<u1"), 1),
    ]
    data_arrays = [(name, _little_endian(values), 1) for name, values in cell_data.items()]
    for name, array, _ in data_arrays:
        if array.shape != (k,):
            raise ValueError(f"cell data {name!r} has shape {array.shape}; expected ({k},), one value per cell")
    field_arrays = [(name, _little_endian(values), 1) for name, values in field_data.items()]
    for name, array, _ in field_arrays:
        if array.ndim != 1 or len(array) == 0:
            raise ValueError(f"field data {name!r} has shape {array.shape}; expected (j,) with j >= 1")
    # Appended blocks go in the order of the tags; field data comes first in the XML.
    return {"FieldData": field_arrays, "Points": point_arrays, "Cells": cell_arrays, "CellData": data_arrays}


def _header(sections: dict, n: int, k: int, comment: str) -> str:
    """The XML before the appended data: a ``DataArray`` tag per array with its offset into the data."""
    offset = 0
    tags = {}
    for section, arrays in sections.items():
        tags[section] = []
        for name, array, components in arrays:
            # Scalars leave NumberOfComponents out: meshio reads an explicit 1 as (k, 1).
            count = f' NumberOfComponents="{components}"' if components > 1 else ""
            # VTK needs the tuple count of field data (it has no Piece to take it from).
            tuples = f' NumberOfTuples="{len(array)}"' if section == "FieldData" else ""
            tags[section].append(f'<DataArray type="{_VTK_TYPES[array.dtype]}" Name={quoted(name)}{count}{tuples} '
                                 f'format="appended" offset="{offset}"/>')
            offset += 8 + array.nbytes
    return "\n".join([
        '<?xml version="1.0"?>',
        '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
        f"<!--{comment}-->",
        "<UnstructuredGrid>",
        *(["<FieldData>", *tags["FieldData"], "</FieldData>"] if tags["FieldData"] else []),
        f'<Piece NumberOfPoints="{n}" NumberOfCells="{k}">',
        "<Points>", *tags["Points"], "</Points>",
        "<Cells>", *tags["Cells"], "</Cells>",
        "<CellData>", *tags["CellData"], "</CellData>",
        "</Piece>",
        "</UnstructuredGrid>",
        '<AppendedData encoding="raw">',
        "_",
    ])
