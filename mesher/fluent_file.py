"""What a Fluent mesh file (``.msh``, ASCII) holds: nodes, faces with their cells, zones and names.

The sections are found by their brackets (strings skipped) in the memory-mapped
file; the bodies of node, cell and face sections hold numbers only and are
parsed in chunks of :data:`BODY_CHUNK_BYTES`, whole arrays at a time:

- coordinates by numpy's decimal parser;
- hexadecimal ids column by column where lines of one length keep their
  numbers in the same columns (zero-padded files, as pentamesh writes them),
  number by number elsewhere (:func:`mesher.fluent_hex.hex_lines`).

:mod:`mesher.fluent_reader` turns the result, a :class:`FluentContent`, into
wedges. Binary sections (``2010``, ``3013``, ...), 2D meshes, polygon faces and
cell zones of other elements are refused with an
:class:`~mesher.errors.InputFileError` that names the file and line; sections
that carry nothing a wedge mesh needs (periodic shadows, trees of adapted
meshes, ...) are skipped.
"""

from __future__ import annotations

import mmap
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputFileError
from .fluent_hex import HexLines, hex_lines, hex_tokens
from .indexing import index_dtype

#: Bytes of a section body parsed at once (bodies are split at line ends).
BODY_CHUNK_BYTES = 1 << 25

#: The Fluent face-zone boundary type of walls (the fourth number of a ``13`` header).
BC_WALL = 3

#: Fluent element types of cell zones (the fifth number of a ``12`` header).
ELEMENT_TYPES = {0: "mixed", 1: "triangle", 2: "tetrahedron", 3: "quadrilateral", 4: "hexahedron",
                 5: "pyramid", 6: "wedge", 7: "polyhedron"}
WEDGE = 6

#: Fluent face types (the fifth number of a ``13`` header): nodes per face, 0 for mixed.
FACE_NODES = {0: 0, 2: 2, 3: 3, 4: 4, 5: -1}

#: Sections read here; every other ASCII section is skipped.
NODES, CELLS, FACES, DIMENSIONS, NAMES = 10, 12, 13, 2, (39, 45)

_SPACE = re.compile(rb"\s*")
_SECTION = re.compile(rb"\(\s*(\d+)")
_HEADER = re.compile(rb"\s*\(([^()]*)\)")
_PAREN_OR_QUOTE = re.compile(rb'[()"]')
_NAME_HEADER = re.compile(rb"\(\s*\d+\s*\(([^()]*)\)")


#: Bytes that may appear in decimal coordinates (digits, sign, point, exponent, whitespace).
_DECIMAL_BYTE = np.zeros(256, dtype=bool)
_DECIMAL_BYTE[list(b"0123456789+-.eEdD \t\n\r\f\v")] = True



def looks_like_fluent(path) -> bool:
    """True if a file starts like a Fluent mesh: its first non-blank byte is ``(``.

    Gmsh files start with ``$MeshFormat`` (or ``$Comments``); Fluent files
    with a section, usually ``(0 "comment")``, ``(1 "header")`` or ``(2 3)``.
    """
    try:
        with open(path, "rb") as stream:
            start = stream.read(4096)
    except OSError:
        return False
    return start.lstrip().startswith(b"(")


@dataclass(frozen=True)
class FaceTable:
    """The faces of one shape (triangles or quads) of every face zone, zone after zone.

    Attributes
    ----------
    nodes : (f, s) int32 or int64
        0-based node numbers, in the file's order (``s`` = 3 or 4).
    cells : (f, 2) int32 or int64
        ``(c0, c1)``, 0-based cell numbers, -1 where the file has 0 (no
        cell); the nodes' right-hand normal points into ``c0``.
    bounds : (z + 1,) int64
        The faces of face zone ``i`` are rows ``bounds[i]:bounds[i + 1]``.
    """

    nodes: np.ndarray
    cells: np.ndarray
    bounds: np.ndarray

    def zone_rows(self, zone: int) -> slice:
        """The rows of face zone ``zone`` (its number in file order)."""
        return slice(int(self.bounds[zone]), int(self.bounds[zone + 1]))


@dataclass(frozen=True)
class FluentContent:
    """What a Fluent mesh file holds, before the wedges are rebuilt.

    Attributes
    ----------
    points : (n, 3) float64
        NaN where no node section gave a node.
    n_cells : int
    cell_zones : list of (zone_id, first, last)
        1-based, inclusive cell ranges of each cell zone, in file order.
    face_zones : list of (zone_id, bc)
        Each face section in file order with its Fluent boundary type
        (2 interior, 3 wall, 5 pressure-outlet, ...).
    tris, quads : FaceTable
    zone_names : dict of int to (str, str)
        Zone id -> (Fluent type, name), from the ``39`` / ``45`` sections.
    """

    points: np.ndarray
    n_cells: int
    cell_zones: list
    face_zones: list
    tris: FaceTable
    quads: FaceTable
    zone_names: dict


class _Reader:
    """One file's bytes (memory-mapped) and the error messages that point into them."""

    def __init__(self, path: Path, data):
        self.path = path
        self.data = data

    def fail(self, offset: int, message: str):
        line = self.data[:max(offset, 0)].count(b"\n") + 1
        raise InputFileError(f"{self.path}: line {line}: {message}")

    def skip_space(self, pos: int) -> int:
        return _SPACE.match(self.data, pos).end()

    def sections(self):
        """Yield every top-level section as ``(index, start, end, header, body)``.

        ``end`` is one past the section's ``)``. For the data sections (nodes,
        cells, faces) ``header`` is the list of words between the header's
        brackets and ``body`` the byte range inside the body's brackets (None
        when there is no body); both are None for other sections.
        """
        data, pos = self.data, 0
        while True:
            pos = self.skip_space(pos)
            if pos >= len(data):
                return
            match = _SECTION.match(data, pos)
            if match is None:
                self.fail(pos, f"found {bytes(data[pos:pos + 20])!r}; expected a section '(index ...)'")
            index = int(match.group(1))
            if index >= 1000:
                self.fail(pos, f"binary section ({index} ...); pentamesh reads ASCII Fluent meshes only "
                               "(as written by --format fluent); expected sections 10, 12, 13 in ASCII")
            if index in (NODES, CELLS, FACES):
                end, header, body = self.data_section(index, pos, match.end())
            else:
                end, header, body = self.balanced_end(pos, index), None, None
            yield index, pos, end, header, body
            pos = end

    def truncated(self, start: int, index: int):
        self.fail(start, f"section ({index} ...) is not closed: the file ends inside it (truncated?); expected ')'")

    def balanced_end(self, start: int, index: int) -> int:
        """One past the ``)`` that closes the section opened at ``start`` (strings skipped)."""
        data, depth, pos = self.data, 0, start
        while True:
            match = _PAREN_OR_QUOTE.search(data, pos)
            if match is None:
                self.truncated(start, index)
            pos = match.end()
            char = match.group()
            if char == b'"':
                close = data.find(b'"', pos)
                if close < 0:
                    self.fail(start, f"a string in section ({index} ...) is not closed; expected '\"'")
                pos = close + 1
            elif char == b"(":
                depth += 1
            else:
                depth -= 1
                if depth == 0:
                    return pos

    def data_section(self, index: int, start: int, after_index: int):
        """End, header words and body span of a node, cell or face section.

        The body holds numbers only, so its end is the next ``)``: no scan
        for nested brackets or strings through hundreds of megabytes.
        """
        match = _HEADER.match(self.data, after_index)
        if match is None:
            self.fail(start, f"section ({index} ...) has no header; expected ({index} (zone first last ...) ...)")
        header = match.group(1).split()
        pos = self.skip_space(match.end())
        body = None
        while self.data[pos:pos + 1] == b"(":  # the body; some writers add an empty "()" after it
            close = self.data.find(b")", pos + 1)
            if close < 0:
                self.truncated(start, index)
            body = body or (pos + 1, close)
            pos = self.skip_space(close + 1)
        if pos >= len(self.data):
            self.truncated(start, index)
        if self.data[pos:pos + 1] != b")":
            self.fail(pos, f"found {bytes(self.data[pos:pos + 20])!r} in section ({index} ...); "
                           "expected ')' closing it")
        return pos + 1, header, body

    def spans(self, body):
        """Byte ranges ``(start, stop)`` of a body of about :data:`BODY_CHUNK_BYTES`, each ending at a line end."""
        start, end = body
        while start < end:
            stop = min(end, start + BODY_CHUNK_BYTES)
            if stop < end:
                line_end = self.data.rfind(b"\n", start, stop)
                stop = line_end + 1 if line_end > start else stop
            yield start, stop
            start = stop

    def chunks(self, body):
        """``(offset, (b,) uint8)`` pieces of a body (:meth:`spans`)."""
        for start, stop in self.spans(body):
            yield start, np.frombuffer(self.data[start:stop], dtype=np.uint8)


def _hex_header(reader: _Reader, index: int, start: int, header: list, least: int) -> list[int]:
    try:
        numbers = [int(word, 16) for word in header]
    except ValueError:
        numbers = []
    if len(numbers) < least or min(numbers) < 0:
        reader.fail(start, f"section ({index} ({b' '.join(header).decode(errors='replace')}) ...): expected "
                           f"at least {least} hex numbers, none negative, in its header")
    return numbers


def _read_nodes(reader: _Reader, numbers: list, body, start: int, points: np.ndarray) -> None:
    """Fill ``points`` rows ``first - 1 .. last - 1`` from a node section body (decimal floats)."""
    zone, first, last = numbers[:3]
    given = numbers[4] if len(numbers) > 4 else 3
    if given != 3:
        reader.fail(start, f"node zone {zone} has {given} coordinates per node; expected 3")
    if first < 1 or last > len(points):
        reader.fail(start, f"node zone {zone} gives nodes {first} to {last}; the file declares {len(points)}")
    parts = []
    for lo, hi in reader.spans(body):
        text = reader.data[lo:hi]
        try:
            with warnings.catch_warnings():  # older numpy warns where it stops; the count tells
                warnings.simplefilter("ignore")
                parts.append(np.fromstring(text, dtype=np.float64, sep=" "))
        except ValueError:
            odd = np.flatnonzero(~_DECIMAL_BYTE[np.frombuffer(text, np.uint8)])
            reader.fail(lo + (int(odd[0]) if len(odd) else 0),
                        f"node zone {zone}: found {text[odd[0]:odd[0] + 12] if len(odd) else text[:12]!r}; "
                        "expected decimal coordinates")
    values = np.concatenate(parts) if parts else np.empty(0)
    expected = 3 * (last - first + 1)
    if len(values) != expected:
        reader.fail(start, f"node zone {zone} holds {len(values)} numbers before its first non-number or its end; "
                           f"expected {expected} (3 per node)")
    points[first - 1:last] = values.reshape(-1, 3)


def _face_rows(reader: _Reader, zone: int, face_type: int, body, start: int, limits, dtype):
    """The faces of a face section body, split into triangles and quads.

    Parameters
    ----------
    limits : (int, int or None)
        Node and cell counts the file declares (None: no cell count).
    dtype : numpy integer type of the results

    Returns
    -------
    list of (nodes, cells) pairs
        Triangles ``(t, 3)``, ``(t, 2)`` then quads ``(q, 4)``, ``(q, 2)``:
        0-based, -1 for no cell.
    """
    size = FACE_NODES.get(face_type)
    if size not in (0, 3, 4):
        kind = {2: "edges (a 2D mesh)", -1: "polygons"}.get(size, f"faces of unknown type {face_type}")
        reader.fail(start, f"face zone {zone} holds {kind}; expected triangles and quads (faces of wedges)")
    parts = {3: [], 4: []}
    carry = np.empty(0, np.int64)
    for offset, chars in reader.chunks(body):
        lines = hex_lines(chars)
        if lines.bad >= 0:
            reader.fail(offset + lines.bad, f"face zone {zone}: found {bytes(chars[lines.bad:lines.bad + 12])!r}; "
                                            "expected hexadecimal numbers")
        if size:  # one shape: the numbers in groups of size + 2, lines or not
            values = np.concatenate([carry, lines.values])
            whole = len(values) - len(values) % (size + 2)
            carry = values[whole:]
            rows = {size: values[:whole].reshape(-1, size + 2)}
        else:
            rows = _mixed_faces(reader, zone, lines, offset)
        for shape, table in rows.items():
            parts[shape].append(_narrow_faces(reader, zone, start, table, shape, limits, dtype))
    if len(carry):
        reader.fail(body[1], f"face zone {zone} ends inside a face ({len(carry)} numbers left over); "
                             f"expected {size + 2} numbers per face")
    out = []
    for shape in (3, 4):
        pairs = parts[shape] or [(np.empty((0, shape), dtype), np.empty((0, 2), dtype))]
        out.append((np.concatenate([n for n, _ in pairs]), np.concatenate([c for _, c in pairs])))
    return out


def _narrow_faces(reader: _Reader, zone: int, start: int, table: np.ndarray, shape: int, limits, dtype):
    """0-based ``(nodes, cells)`` of 1-based face rows, after checking their ranges."""
    n_points, n_cells = limits
    nodes, cells = table[:, :shape], table[:, shape:]
    if len(table) and (nodes.min() < 1 or nodes.max() > n_points):
        wrong = nodes.max() if nodes.max() > n_points else nodes.min()
        reader.fail(start, f"face zone {zone} uses node {wrong:x} (hex); expected 1 to {n_points:x}, "
                           "the node count the file declares")
    if len(table) and (cells.min() < 0 or (n_cells is not None and cells.max() > n_cells)):
        wrong = cells.min() if cells.min() < 0 else cells.max()
        reader.fail(start, f"face zone {zone} names cell {wrong:x} (hex); expected 0 to {n_cells:x}, "
                           "the cell count the file declares")
    return (nodes - 1).astype(dtype), (cells - 1).astype(dtype)


def _mixed_faces(reader: _Reader, zone: int, lines: HexLines, offset: int):
    """Triangle and quad rows of mixed faces: one face per line, ``n``, ``n`` nodes, ``c0``, ``c1``."""
    first, values = lines.first, lines.values
    nodes = values[first]
    wrong = np.flatnonzero(lines.count != nodes + 3)
    if len(wrong):
        line = wrong[0]
        reader.fail(offset + int(lines.offset[line]), f"face zone {zone}: a line of {lines.count[line]} numbers "
                                                      f"starting with {nodes[line]:x}; expected one face per line: "
                                                      "the node count n, n nodes, then c0 and c1")
    other = np.flatnonzero((nodes != 3) & (nodes != 4))
    if len(other):
        reader.fail(offset + int(lines.offset[other[0]]), f"face zone {zone}: a face with {nodes[other[0]]} nodes; "
                                                          "expected triangles and quads (faces of wedges)")
    return {size: values[first[nodes == size][:, None] + np.arange(1, size + 3)] for size in (3, 4)}


def _check_cell_types(reader: _Reader, zone: int, element: int, body, start: int) -> None:
    """Refuse cell zones of anything but wedges: element type 6, or mixed (0) with every listed type 6.

    A mixed zone without a body lists no types; its faces tell what its cells are.
    """
    found = {element}
    if element == 0:
        found = set()
        for offset, chars in reader.chunks(body) if body else ():
            values, _, bad = hex_tokens(chars)
            if len(bad):
                reader.fail(offset + int(bad[0]), f"cell zone {zone}: expected hexadecimal element types")
            found.update(np.unique(values).tolist())
    found.discard(WEDGE)
    if found:
        names = ", ".join(ELEMENT_TYPES.get(t, f"type {t}") for t in sorted(found))
        reader.fail(start, f"cell zone {zone} holds {names} cells; expected 6-node wedges only")


def read_content(path) -> FluentContent:
    """Parse a Fluent mesh file into nodes, cell zones, face zones and names (no wedges yet).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    FluentContent

    Raises
    ------
    InputFileError
        The file is missing, empty, binary, truncated or not a 3D mesh of
        triangle and quad faces.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    with open(path, "rb") as stream:
        if path.stat().st_size == 0:
            raise InputFileError(f"{path}: the file is empty; expected a Fluent mesh")
        data = mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            reader = _Reader(path, data)
            content = _Content(reader)
            for section in reader.sections():
                content.section(*section)
            return content.done()
        finally:
            data.close()


class _Content:
    """Collects the sections of a file in order; :meth:`done` gives the FluentContent."""

    def __init__(self, reader: _Reader):
        self.reader = reader
        self.points = None
        self.n_cells = None
        self.cell_zones, self.face_zones, self.names = [], [], {}
        self.faces = {3: ([], [], [0]), 4: ([], [], [0])}  # nodes, cells, cumulative counts

    def section(self, index: int, start: int, end: int, header, body) -> None:
        reader = self.reader
        if index == DIMENSIONS:
            words = reader.data[start:end].strip(b"()").split()
            if len(words) > 1 and words[1] != b"3":
                reader.fail(start, f"a {words[1].decode(errors='replace')}D mesh; expected a 3D mesh")
        elif index in NAMES:
            match = _NAME_HEADER.match(reader.data, start)
            words = match.group(1).split() if match else []
            if len(words) >= 3 and words[0].isdigit():
                self.names[int(words[0])] = tuple(w.decode(errors="replace") for w in words[1:3])
        elif index in (NODES, CELLS, FACES):
            numbers = _hex_header(reader, index, start, header, 4)
            if numbers[0] == 0:  # the declaration of a total
                self.declare(index, numbers[2], start)
            elif index == NODES:
                self.nodes(numbers, body, start)
            elif index == CELLS:
                _check_cell_types(reader, numbers[0], numbers[4] if len(numbers) > 4 else 0, body, start)
                self.cell_zones.append(tuple(numbers[:3]))
            else:
                self.face_zone(numbers, body, start)

    def declare(self, index: int, count: int, start: int) -> None:
        """Take a declared node or cell count, if the file is large enough to hold it."""
        # A node takes at least 6 bytes ("x y z\n"), a cell more than 10 (its share of five face lines).
        least = {NODES: 6, CELLS: 10}.get(index)
        if least is None:
            return
        size = len(self.reader.data)
        if count * least > size:
            what = "nodes" if index == NODES else "cells"
            self.reader.fail(start, f"declares {count} {what}, more than a file of {size} bytes can hold; "
                                    "expected the count of the file's own " + what)
        if index == NODES:
            self.points = np.full((count, 3), np.nan)
        else:
            self.n_cells = count

    def nodes(self, numbers, body, start) -> None:
        if self.points is None:
            self.reader.fail(start, "a node zone before the node count (10 (0 1 n 0 3)); expected the count first")
        if body is None:
            self.reader.fail(start, f"node zone {numbers[0]} has no coordinates; expected ( x y z ... )")
        _read_nodes(self.reader, numbers, body, start, self.points)

    def face_zone(self, numbers, body, start) -> None:
        zone, first, last, bc = numbers[:4]
        if self.points is None:
            self.reader.fail(start, "faces before the node count (10 (0 1 n 0 3)); expected the count first")
        if body is None:
            self.reader.fail(start, f"face zone {zone} has no faces; expected ( n nodes c0 c1 ... )")
        limits = (len(self.points), self.n_cells)
        dtype = index_dtype(len(self.points), self.n_cells if self.n_cells is not None else 2 ** 31)
        face_type = numbers[4] if len(numbers) > 4 else 0
        shapes = _face_rows(self.reader, zone, face_type, body, start, limits, dtype)
        found = sum(len(nodes) for nodes, _ in shapes)
        if found != last - first + 1:
            self.reader.fail(start, f"face zone {zone} holds {found} faces; its header says "
                                    f"{last - first + 1} ({first:x} to {last:x})")
        for shape, (nodes, cells) in zip((3, 4), shapes):
            all_nodes, all_cells, bounds = self.faces[shape]
            all_nodes.append(nodes)
            all_cells.append(cells)
            bounds.append(bounds[-1] + len(nodes))
        self.face_zones.append((zone, bc))

    def done(self) -> FluentContent:
        if self.points is None or not self.face_zones:
            found = "no node count (10 (0 1 n 0 3))" if self.points is None else "no face zones (13 ...)"
            raise InputFileError(f"{self.reader.path}: {found}; expected a Fluent mesh with nodes and faces")
        n_cells = self.n_cells
        if n_cells is None:
            n_cells = max((last for _, _, last in self.cell_zones), default=0)
        tables = []
        for shape in (3, 4):
            nodes, cells, bounds = self.faces[shape]
            tables.append(FaceTable(np.concatenate(nodes), np.concatenate(cells), np.asarray(bounds, np.int64)))
            nodes.clear()
            cells.clear()
        return FluentContent(self.points, n_cells, self.cell_zones, self.face_zones, *tables, self.names)
