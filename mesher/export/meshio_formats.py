"""Gmsh 2.2 (written through meshio) and VTU (raw appended binary, :mod:`.vtu_raw`).

Gmsh files carry one physical volume per zone and one physical surface per face
set, so ``gmshToFoam`` turns the face sets into named patches. (Gmsh 4.1 has
its own writer, :mod:`mesher.export.gmsh41`: meshio's needs a Gmsh model.)

VTU and the wedge convention
----------------------------
VTK changed the node order of its linear wedge (``VTK_WEDGE``, type 13) in 9.7,
and the ``.vtu`` file says nothing about which order it holds, so one file
cannot show positive volumes in every VTK. Measured here with
``vtkCellSizeFilter``, ``vtkCellValidator`` and ``vtkMeshQuality`` (volume) on
the unit wedge:

==========  ========================  ===============================
VTK         Gmsh order (0 1 2 3 4 5)  old VTK order (0 2 1 3 5 4)
==========  ========================  ===============================
9.7.2       all positive, valid       all negative, "wrongly oriented"
9.6.2       all negative, invalid     all positive, valid
9.3.1       cell size negative,       cell size positive, valid;
            invalid; mesh quality     mesh quality volume negative
            volume positive
==========  ========================  ===============================

(VTK 9.3's own filters disagree with each other; from 9.7 on VTK agrees with
Gmsh, Verdict, Abaqus, Exodus, MED and Nastran.)

pentamesh therefore writes two formats:

- ``vtu`` (default for ``.vtu``): Gmsh order, i.e. VTK 9.7 and later, and
  ParaView built on it. In older ParaView (VTK up to 9.6) the geometry is
  right but Cell Size shows negative volumes and the faces' normals point in.
- ``vtu-legacy``: the old VTK order (what meshio writes), for ParaView on
  VTK 9.6 or older.

Both carry the cell data ``zone``, ``layer``, ``column`` and every quality
metric of :func:`mesher.quality.cell_quality` (float64, one value per cell).
"""

from __future__ import annotations

import io
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np

from ..volume import VolumeMesh
from . import register_format
from .gmsh41 import gmsh_physical_tags
from .vtu_raw import write_vtu_raw

#: VTK's cell type of the linear wedge.
VTK_WEDGE = 13


def _quiet_write(path, mesh, **kwargs):
    import meshio

    with warnings.catch_warnings(), redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        meshio.write(path, mesh, **kwargs)


def gmsh_mesh(mesh: VolumeMesh):
    """A meshio.Mesh with physical groups for zones (dim 3) and face sets (dim 2).

    Physical tags: zones are 1 .. n_zones; face sets follow in the order of
    ``mesh.face_sets`` (:func:`mesher.export.gmsh41.gmsh_physical_tags`).
    """
    import meshio

    zone_tags, set_tags = gmsh_physical_tags(mesh)
    cells, physical, field_data = [], [], {}
    for zone_id, zone in enumerate(mesh.zone_names):
        tag = zone_tags[zone_id]
        members = np.flatnonzero(mesh.cell_zone == zone_id)
        if len(members) == 0:
            continue
        cells.append(("wedge", mesh.wedges[members]))
        physical.append(np.full(len(members), tag, dtype=np.int32))
        field_data[zone] = np.array([tag, 3])
    for name, tag in zip(mesh.face_sets, set_tags):
        tris, quads = mesh.face_nodes(name)
        for kind, nodes in (("triangle", tris), ("quad", quads)):
            if len(nodes):
                cells.append((kind, nodes))
                physical.append(np.full(len(nodes), tag, dtype=np.int32))
        field_data[name] = np.array([tag, 2])
    return meshio.Mesh(
        np.asarray(mesh.points),
        cells,
        cell_data={"gmsh:physical": physical, "gmsh:geometrical": [p.copy() for p in physical]},
        field_data=field_data,
    )


def write_gmsh22(mesh: VolumeMesh, path: Path) -> None:
    _quiet_write(path, gmsh_mesh(mesh), file_format="gmsh22", binary=False)


#: The old VTK wedge order (meshio applies it when writing VTU and undoes it
#: on reading): a permutation of Gmsh order that is its own inverse.
OLD_VTK_WEDGE_ORDER = (0, 2, 1, 3, 5, 4)


def vtu_cell_data(mesh: VolumeMesh, quality=None) -> dict:
    """Cell data written to VTU: zone, layer, column, then every quality metric.

    Parameters
    ----------
    mesh : VolumeMesh
    quality : mesher.quality.CellQuality, optional
        Metrics already computed; computed here when None.

    Returns
    -------
    dict of str to (k,) array
    """
    data = {
        "zone": np.asarray(mesh.cell_zone),
        "layer": np.asarray(mesh.cell_layer),
        "column": np.asarray(mesh.cell_column),
    }
    if quality is None:
        quality = mesh.quality
    for name, values in quality.as_dict().items():
        data[name] = np.asarray(values, dtype=np.float64)
    return data


def _write_vtu(mesh: VolumeMesh, path: Path, file_order: tuple) -> None:
    wedges = np.asarray(mesh.wedges)[:, list(file_order)]
    write_vtu_raw(path, np.asarray(mesh.points), wedges, VTK_WEDGE, vtu_cell_data(mesh))


def write_vtu(mesh: VolumeMesh, path: Path) -> None:
    """VTU in Gmsh wedge order (VTK >= 9.7), with cell data (see the module docstring)."""
    _write_vtu(mesh, path, file_order=(0, 1, 2, 3, 4, 5))


def write_vtu_legacy(mesh: VolumeMesh, path: Path) -> None:
    """VTU in the old VTK wedge order (VTK <= 9.6, current ParaView releases)."""
    _write_vtu(mesh, path, file_order=OLD_VTK_WEDGE_ORDER)


register_format("gmsh22", (".msh",), write_gmsh22, "Gmsh 2.2 ASCII with physical groups", default=False)
register_format("vtu", (".vtu",), write_vtu, "VTK unstructured grid, VTK >= 9.7 wedge order, with quality cell data")
register_format(
    "vtu-legacy", (".vtu",), write_vtu_legacy,
    "VTK unstructured grid, old wedge order for VTK <= 9.6 / older ParaView", default=False,
)
