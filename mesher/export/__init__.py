"""Mesh exporters: one module per format, each registering itself here.

:func:`write_mesh` is the one entry point: it checks the mesh (no wedge with a
non-positive volume unless ``force``), picks the writer from the format name or
the file extension, and writes atomically (temporary file, then rename).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..atomic import atomic_output
from ..errors import ExportError, InternalError
from ..volume import VolumeMesh


@dataclass(frozen=True)
class MeshFormat:
    """A registered output format.

    Attributes
    ----------
    name : str
        The ``--format`` value.
    extensions : tuple of str
        File endings; the first format registered for an ending is its default.
    write : callable
        ``write(mesh, path)`` writes a :class:`VolumeMesh` to ``path``.
    description : str
    default : bool
        The format chosen for its extensions when no format is named (Gmsh 4.1
        for ``.msh``; Fluent's ``.msh`` needs ``--format fluent``).
    """

    name: str
    extensions: tuple
    write: Callable[[VolumeMesh, Path], None]
    description: str = ""
    default: bool = True


FORMATS: dict[str, MeshFormat] = {}


def register_format(name: str, extensions, write, description: str = "", default: bool = True) -> None:
    """Add a format to :data:`FORMATS` (called at the bottom of each module)."""
    FORMATS[name] = MeshFormat(name, tuple(extensions), write, description, default)


def format_for(path, fmt: str | None = None) -> MeshFormat:
    """The format named ``fmt``, or the default one for the file's extension."""
    _load_all()
    if fmt is not None:
        if fmt not in FORMATS:
            raise ExportError(f"unknown format {fmt!r}; expected one of {', '.join(sorted(FORMATS))}")
        return FORMATS[fmt]
    name = str(path).lower()
    for mesh_format in FORMATS.values():
        if mesh_format.default and any(name.endswith(ext) for ext in mesh_format.extensions):
            return mesh_format
    endings = sorted({ext for f in FORMATS.values() for ext in f.extensions})
    raise ExportError(f"{path}: unknown mesh extension; expected one of {', '.join(endings)} (or --format)")


def check_exportable(mesh: VolumeMesh, force: bool = False) -> None:
    """Refuse meshes with non-positive wedges or bad indices, unless ``force``."""
    if mesh.n_cells == 0:
        raise ExportError("the mesh has no cells; nothing to export")
    if mesh.wedges.min() < 0 or mesh.wedges.max() >= mesh.n_points:
        raise ExportError(
            f"wedge node indices range over [{mesh.wedges.min()}, {mesh.wedges.max()}] "
            f"but the mesh has {mesh.n_points} nodes"
        )
    if not np.isfinite(mesh.points).all():
        raise ExportError("the mesh has NaN or infinite node coordinates")
    volumes = mesh.cell_volumes()
    bad = np.flatnonzero(volumes <= 0)
    if len(bad) and not force:
        raise ExportError(
            f"{len(bad)} of {mesh.n_cells} wedges have non-positive volume (first: cell "
            f"{bad[0]}, {volumes[bad[0]]:.3g} mm^3); refusing to write an invalid mesh "
            "(use --force to write it anyway)"
        )


def write_mesh(mesh: VolumeMesh, path, fmt: str | None = None, force: bool = False) -> MeshFormat:
    """Check and write a mesh atomically.

    Parameters
    ----------
    mesh : VolumeMesh
    path : str or Path
    fmt : str, optional
        A key of :data:`FORMATS`; by default the extension decides.
    force : bool
        Write even if some wedges have non-positive volume.

    Returns
    -------
    MeshFormat
        The format that was written.
    """
    mesh_format = format_for(path, fmt)
    check_exportable(mesh, force=force)
    with atomic_output(path) as tmp:
        try:
            mesh_format.write(mesh, tmp)
        except InternalError:
            raise  # a bug in a writer, not a failed write: the CLI asks for a report
        except RuntimeError as exc:
            # Writers in C libraries (netCDF for Exodus, HDF5) report a failed
            # write, e.g. a full disk, as RuntimeError rather than OSError.
            detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ExportError(f"{path}: the {mesh_format.name} writer failed ({detail[:200]}){_disk_hint(tmp)}") from None
    return mesh_format


def _disk_hint(path) -> str:
    """"; the disk is full" when the folder has (almost) no free space left."""
    import shutil

    try:
        free = shutil.disk_usage(Path(path).parent).free
    except OSError:
        return ""
    return "; the disk is full" if free < 1024 ** 2 else ""


def _load_all() -> None:
    """Import every format module so that each registers itself."""
    import importlib
    import pkgutil

    for info in pkgutil.iter_modules(__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")
