"""Triangle surfaces: loading, welding, cleaning, validation and units.

A :class:`Surface` is an immutable pair of arrays, always in millimetres.
Files are read with meshio (STL ASCII and binary, OBJ, PLY, OFF, VTK, VTU);
polygons are triangulated, coincident vertices welded, degenerate and duplicate
triangles dropped, and what was changed is kept in a :class:`CleanupReport`.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import os
import warnings
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputFileError, SurfaceError
from .indexing import unique_rows
from .orientation import consistent_winding
from .tolerances import DEGENERATE_AREA_MM2, PLAUSIBLE_SIZE_MM, WELD_TOLERANCE_MM

#: Scale factors from each accepted unit to millimetres.
UNIT_SCALE_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

#: File endings pentamesh reads surfaces from, and meshio's name for each.
SURFACE_FORMATS = {
    ".stl": "stl",
    ".obj": "obj",
    ".ply": "ply",
    ".off": "off",
    ".vtk": "vtk",
    ".vtu": "vtu",
}


@dataclass(frozen=True)
class CleanupReport:
    """What loading changed in a surface.

    Attributes
    ----------
    welded_vertices : int
        Vertices merged into another vertex at the same position.
    degenerate_triangles : int
        Triangles dropped for zero area or repeated vertices.
    duplicate_triangles : int
        Triangles dropped because another triangle has the same three vertices.
    triangulated_polygons : int
        Quads and polygons split into triangles.
    unused_vertices : int
        Vertices referenced by no triangle, dropped.
    reoriented_triangles : int
        Triangles whose winding was turned to agree with their neighbours'
        (see :mod:`mesher.orientation`).
    warnings : tuple of str
        Notes for the user (for example a size that suggests other units).
    """

    welded_vertices: int = 0
    degenerate_triangles: int = 0
    duplicate_triangles: int = 0
    triangulated_polygons: int = 0
    unused_vertices: int = 0
    reoriented_triangles: int = 0
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Surface:
    """A triangle surface in millimetres.

    Attributes
    ----------
    points : (n, 3) float64
        Vertex coordinates (mm).
    triangles : (m, 3) int64
        Vertex indices of each triangle.
    name : str
        A short name for messages and the GUI (the file stem by default).
    source : str or None
        The file the surface was read from, if any.
    units : str
        The units of the file it came from (the arrays are always mm).
    cleanup : CleanupReport
        What loading changed.
    """

    points: np.ndarray
    triangles: np.ndarray
    name: str = "surface"
    source: str | None = None
    units: str = "mm"
    cleanup: CleanupReport = field(default_factory=CleanupReport)

    def __post_init__(self):
        points = np.ascontiguousarray(self.points, dtype=np.float64)
        triangles = np.ascontiguousarray(self.triangles, dtype=np.int64)
        points.setflags(write=False)
        triangles.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "triangles", triangles)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64: minimum and maximum corner of the bounding box (mm)."""
        return np.array([self.points.min(axis=0), self.points.max(axis=0)])

    @property
    def size_mm(self) -> float:
        """Diagonal of the bounding box (mm)."""
        lo, hi = self.bounds
        return float(np.linalg.norm(hi - lo))

    def triangle_normals(self) -> np.ndarray:
        """(m, 3) float64: area-weighted normals (length = 2 * area, mm^2)."""
        p = self.points[self.triangles]
        return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])

    def area_mm2(self) -> float:
        return float(0.5 * np.linalg.norm(self.triangle_normals(), axis=1).sum())

    @functools.cached_property
    def closed(self) -> bool:
        """True if every edge is shared by exactly two triangles (watertight)."""
        return bool(len(self.triangles)) and bool(np.all(edge_use_counts(self.triangles) == 2))

    def is_closed(self) -> bool:
        return self.closed

    def transformed(self, points: np.ndarray) -> "Surface":
        """A copy with new vertex positions (same triangles)."""
        return dataclasses.replace(self, points=points)


def edge_use_counts(triangles: np.ndarray) -> np.ndarray:
    """How many triangles use each undirected edge.

    Parameters
    ----------
    triangles : (m, 3) int64

    Returns
    -------
    (e,) int64
        One count per distinct edge (order of ``np.unique``).
    """
    from .edges import edge_incidence

    triangles = np.asarray(triangles, dtype=np.int64)
    return edge_incidence(triangles, int(triangles.max()) + 1)[2]


def surface_from_arrays(points, triangles, name="surface", source=None, units="mm") -> Surface:
    """Validate, scale to mm, weld and clean a surface given as arrays.

    Parameters
    ----------
    points : (n, 3) array_like of float
        Vertex coordinates in ``units``.
    triangles : (m, 3) array_like of int
        Vertex indices.
    name, source : str
        Used in messages.
    units : {"mm", "cm", "m"}

    Returns
    -------
    Surface

    Raises
    ------
    SurfaceError
        Empty surface, NaN or infinite coordinates, indices out of range,
        or nothing left after cleaning.
    """
    where = source or name
    if units not in UNIT_SCALE_TO_MM:
        raise SurfaceError(f"{where}: unknown units {units!r}; expected one of mm, cm, m")
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles)
    if points.ndim != 2 or points.shape[1] != 3:
        raise SurfaceError(f"{where}: points have shape {points.shape}; expected (n, 3)")
    if triangles.ndim != 2 or triangles.shape[1] != 3:
        raise SurfaceError(f"{where}: triangles have shape {triangles.shape}; expected (m, 3)")
    if len(points) == 0 or len(triangles) == 0:
        raise SurfaceError(
            f"{where}: {len(points)} vertices and {len(triangles)} triangles; "
            "expected a surface with at least one triangle"
        )
    if not np.issubdtype(triangles.dtype, np.integer):
        raise SurfaceError(f"{where}: triangle indices are {triangles.dtype}; expected integers")
    triangles = triangles.astype(np.int64)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise SurfaceError(
            f"{where}: {int(bad.sum())} of {len(points)} vertices have NaN or infinite "
            f"coordinates (first: vertex {int(np.flatnonzero(bad)[0])}); expected finite numbers"
        )
    if triangles.min() < 0 or triangles.max() >= len(points):
        raise SurfaceError(
            f"{where}: triangle indices range over [{triangles.min()}, {triangles.max()}] "
            f"but there are {len(points)} vertices; expected indices in [0, {len(points) - 1}]"
        )
    if np.abs(points).max() > 1e9:
        raise SurfaceError(
            f"{where}: coordinates reach {np.abs(points).max():.3g}; expected a surface "
            "of a human head or smaller (|x| < 1e9)"
        )
    points = points * UNIT_SCALE_TO_MM[units]
    return clean_surface(points, triangles, name=name, source=source, units=units)


def area_weighted_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(n, 3) float64: unit vertex normals, the area-weighted sum of the triangles' normals.

    Zero for a vertex in no triangle (or where the normals cancel).

    Parameters
    ----------
    points : (n, 3) float64
    triangles : (m, 3) int
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    face = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    normals = np.zeros_like(p)
    for k in range(3):
        for axis in range(3):
            normals[:, axis] += np.bincount(t[:, k], weights=face[:, axis], minlength=len(p))
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def clean_surface(points, triangles, name="surface", source=None, units="mm",
                  triangulated_polygons=0) -> Surface:
    """Weld coincident vertices and drop degenerate, duplicate and unused parts.

    Parameters
    ----------
    points : (n, 3) float64
        Coordinates in mm.
    triangles : (m, 3) int64

    Returns
    -------
    Surface
    """
    where = source or name
    n_in = len(points)
    keys = np.round(points / WELD_TOLERANCE_MM).astype(np.int64)
    first, inverse = unique_rows(keys)
    # Unique rows come sorted by position; renumber by first appearance so
    # vertex numbers (e.g. MediaPipe's landmark numbering) survive loading.
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    inverse = rank[inverse.reshape(-1)]
    welded_points = points[first[order]]
    triangles = inverse[triangles]
    welded = n_in - len(welded_points)

    p = welded_points[triangles]
    doubled_area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    repeated = (
        (triangles[:, 0] == triangles[:, 1])
        | (triangles[:, 1] == triangles[:, 2])
        | (triangles[:, 2] == triangles[:, 0])
    )
    degenerate = repeated | (0.5 * doubled_area <= DEGENERATE_AREA_MM2)
    triangles = triangles[~degenerate]

    sorted_tri = np.sort(triangles, axis=1)
    kept = np.sort(unique_rows(sorted_tri)[0])
    duplicates = len(triangles) - len(kept)
    triangles = triangles[kept]
    if len(triangles) == 0:
        raise SurfaceError(
            f"{where}: all {n_in and len(sorted_tri) + int(degenerate.sum())} triangles are "
            "degenerate (zero area); expected a surface with area"
        )

    triangles, reoriented = consistent_winding(welded_points, triangles)

    used = np.zeros(len(welded_points), dtype=bool)
    used[triangles] = True
    renumber = np.cumsum(used) - 1
    final_points = welded_points[used]
    triangles = renumber[triangles]

    notes = []
    size = float(np.linalg.norm(final_points.max(axis=0) - final_points.min(axis=0)))
    lo, hi = PLAUSIBLE_SIZE_MM
    if size < lo or size > hi:
        notes.append(
            f"{where}: size {size:.4g} mm is outside [{lo:g}, {hi:g}] mm expected for a "
            f"head; is the file in other units than {units}? (use --units)"
        )
    report = CleanupReport(
        welded_vertices=int(welded),
        degenerate_triangles=int(degenerate.sum()),
        duplicate_triangles=int(duplicates),
        triangulated_polygons=int(triangulated_polygons),
        unused_vertices=int((~used).sum()),
        reoriented_triangles=int(reoriented),
        warnings=tuple(notes),
    )
    return Surface(final_points, triangles, name=name, source=source, units=units, cleanup=report)


def _triangles_from_cells(cells, where: str) -> tuple[np.ndarray, int]:
    """Triangulate meshio cell blocks (fan split of quads and polygons)."""
    parts = []
    polygons = 0
    for block in cells:
        data = np.asarray(block.data)
        if block.type == "triangle":
            parts.append(data.reshape(-1, 3))
        elif block.type == "quad" or block.type.startswith("polygon"):
            k = data.shape[1] if data.ndim == 2 else 0
            if k < 3:
                # e.g. the last face line of a truncated OBJ ("f 34")
                raise InputFileError(
                    f"{where}: holds {len(data)} face(s) of {k} vertices; expected faces of 3 or more "
                    "vertices (is the file truncated?)"
                )
            polygons += len(data)
            fan = np.stack(
                [np.repeat(data[:, :1], k - 2, axis=1), data[:, 1:-1], data[:, 2:]], axis=2
            )
            parts.append(fan.reshape(-1, 3))
        elif block.type in ("vertex", "line"):
            continue
        else:
            raise InputFileError(
                f"{where}: holds {block.type} cells; expected a surface of triangles or polygons"
            )
    if not parts:
        raise InputFileError(f"{where}: holds no triangles or polygons; expected a surface")
    return np.concatenate(parts).astype(np.int64), polygons


def _checked_path(path) -> tuple[Path, str]:
    """The path and its meshio format, or InputFileError naming what is wrong with it."""
    path = Path(path)
    where = str(path)
    if not path.exists():
        raise InputFileError(f"{where}: no such file")
    if not path.is_file():
        raise InputFileError(f"{where}: is not a file")
    suffix = path.suffix.lower()
    if suffix not in SURFACE_FORMATS:
        raise InputFileError(
            f"{where}: unknown surface format {suffix or '(no extension)'!r}; expected one of "
            + ", ".join(sorted(SURFACE_FORMATS))
        )
    if path.stat().st_size == 0:
        raise InputFileError(f"{where}: the file is empty; expected a {suffix[1:].upper()} surface")
    if not os.access(path, os.R_OK):
        raise InputFileError(f"{where}: permission denied")
    return path, SURFACE_FORMATS[suffix]


def _surface_from_meshio(mesh, path: Path, units: str, name: str | None) -> Surface:
    where = str(path)
    triangles, polygons = _triangles_from_cells(mesh.cells, where)
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.ndim == 2 and points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    surface = surface_from_arrays(points, triangles, name=name or path.stem, source=where, units=units)
    if polygons:
        surface = dataclasses.replace(
            surface, cleanup=dataclasses.replace(surface.cleanup, triangulated_polygons=polygons)
        )
    return surface


def read_surface(path, units: str = "mm", name: str | None = None) -> Surface:
    """Read a surface file into a cleaned :class:`Surface` in mm.

    Parameters
    ----------
    path : str or Path
        An STL (ASCII or binary), OBJ, PLY, OFF, VTK or VTU file.
    units : {"mm", "cm", "m"}
        Units of the file's coordinates.
    name : str, optional
        Defaults to the file stem.

    Raises
    ------
    InputFileError
        Missing, unreadable, unknown format, or no triangles in it.
    SurfaceError
        Bad geometry (see :func:`surface_from_arrays`).
    """
    import meshio

    path, file_format = _checked_path(path)
    said = io.StringIO()
    try:
        # meshio prints progress and warnings of its own; keep them off the CLI.
        with warnings.catch_warnings(), redirect_stdout(said), redirect_stderr(said):
            warnings.simplefilter("ignore")
            mesh = meshio.read(path, file_format=file_format)
    except (Exception, SystemExit) as exc:
        # meshio raises many types for malformed files, and for some (VTU, VTK,
        # PLY) prints its ReadError and calls sys.exit(1): what it printed is the detail.
        printed = [line.strip() for line in said.getvalue().splitlines() if line.strip()]
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if isinstance(exc, SystemExit):
            detail = printed[0] if printed else "meshio gave up on it"
        raise InputFileError(
            f"{path}: cannot be read as {path.suffix[1:].upper()} ({detail[:200]})"
        ) from None
    return _surface_from_meshio(mesh, path, units, name)


def read_surfaces(paths, units: str = "mm") -> list[Surface]:
    """Read several surface files at once, on two threads; as :func:`read_surface` each.

    meshio's readers and the cleanup are mostly numpy work that releases the
    GIL. The redirection of meshio's printing is process-wide, so it wraps all
    the reads at once; when any file fails, the files are read again one by
    one, so the error is the one :func:`read_surface` gives for the first bad file.

    Parameters
    ----------
    paths : sequence of str or Path
    units : {"mm", "cm", "m"}

    Returns
    -------
    list of Surface
        In the order of ``paths``.
    """
    import meshio
    from concurrent.futures import ThreadPoolExecutor

    checked = [_checked_path(path) for path in paths]
    if len(checked) < 2:
        return [read_surface(path, units) for path, _ in checked]

    def read(item):
        path, file_format = item
        return _surface_from_meshio(meshio.read(path, file_format=file_format), path, units, None)

    try:
        with warnings.catch_warnings(), redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            with ThreadPoolExecutor(max_workers=2) as pool:
                return list(pool.map(read, checked))
    except (Exception, SystemExit):
        return [read_surface(path, units) for path, _ in checked]


def write_surface(surface: Surface, path) -> None:
    """Write a surface (mm) to any meshio surface format, atomically."""
    import meshio

    from .atomic import atomic_output

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SURFACE_FORMATS:
        raise InputFileError(f"{path}: unknown surface format {suffix!r}")
    mesh = meshio.Mesh(np.asarray(surface.points), [("triangle", np.asarray(surface.triangles))])
    with atomic_output(path) as tmp:
        kwargs = {"binary": True} if suffix == ".stl" else {}
        meshio.write(tmp, mesh, file_format=SURFACE_FORMATS[suffix], **kwargs)
