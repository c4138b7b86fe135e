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
    n, (k, m) = len(points), cells.shape
    if "--" in comment or comment.endswith("-"):
        raise ValueError(f"XML comment {comment!r} holds '--' or ends with '-'; expected neither")
    index = np.dtype(index_dtype(max(n, k * m), 0))
    arrays = [("Points", np.ascontiguousarray(points, dtype="<f8"), 3)]
    cell_arrays = [
        ("connectivity", np.ascontiguousarray(cells, dtype=index), 1),
        ("offsets", np.arange(m, k * m + 1, m, dtype=index), 1),
        ("types", np.full(k, cell_type, dtype="<u1"), 1),
    ]
    data_arrays = [(name, _little_endian(values), 1) for name, values in cell_data.items()]
    for name, array, _ in data_arrays:
        if array.shape != (k,):
            raise ValueError(f"cell data {name!r} has shape {array.shape}; expected ({k},), one value per cell")
    field_arrays = [(name, _little_endian(values), 1) for name, values in (field_data or {}).items()]
    for name, array, _ in field_arrays:
        if array.ndim != 1 or len(array) == 0:
            raise ValueError(f"field data {name!r} has shape {array.shape}; expected (j,) with j >= 1")
    offset = 0
    tags = []
    # Appended blocks go in the order of the tags; field data comes first in the XML.
    blocks = field_arrays + arrays + cell_arrays + data_arrays
    for position, (name, array, components) in enumerate(blocks):
        # Scalars leave NumberOfComponents out: meshio reads an explicit 1 as (k, 1).
        count = f' NumberOfComponents="{components}"' if components > 1 else ""
        # VTK needs the tuple count of field data (it has no Piece to take it from).
        tuples = f' NumberOfTuples="{len(array)}"' if position < len(field_arrays) else ""
        tags.append(f'<DataArray type="{_VTK_TYPES[array.dtype]}" Name={quoted(name)}{count}{tuples} '
                    f'format="appended" offset="{offset}"/>')
        offset += 8 + array.nbytes
    n_field, n_point_tags, n_cell_tags = len(field_arrays), len(arrays), len(cell_arrays)
    point_start = n_field
    cell_start = point_start + n_point_tags
    data_start = cell_start + n_cell_tags
    header = "\n".join([
        '<?xml version="1.0"?>',
        '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
        f"<!--{comment}-->",
        "<UnstructuredGrid>",
        *(["<FieldData>", *tags[:n_field], "</FieldData>"] if n_field else []),
        f'<Piece NumberOfPoints="{n}" NumberOfCells="{k}">',
        "<Points>", *tags[point_start:cell_start], "</Points>",
        "<Cells>", *tags[cell_start:data_start], "</Cells>",
        "<CellData>", *tags[data_start:], "</CellData>",
        "</Piece>",
        "</UnstructuredGrid>",
        '<AppendedData encoding="raw">',
        "_",
    ])
    with open(path, "wb") as out:
        out.write(header.encode("utf-8"))
        for _, array, _ in blocks:
            out.write(np.uint64(array.nbytes).tobytes())
            out.write(memoryview(array).cast("B"))
        out.write(b"\n</AppendedData>\n</VTKFile>\n")
