"""Gmsh 2.2 (written through meshio) and VTU (raw appended binary, :mod:`.vtu_raw`).

Gmsh files carry one physical volume per zone and one physical surface per face
set, so ``gmshToFoam`` turns the face sets into named patches. (Gmsh 4.1 has
its own writer, :mod:`mesher.export.gmsh41`: meshio's needs a Gmsh model.)

VTU and the wedge convention
----------------------------
VTK changed the node order of its linear wedge (``VTK_WEDGE``, type 13) in 9.7
(VTK merge request 12988), and a ``.vtu`` file says nothing about which order
it holds (VTK 9.7 reads old files in the new order: the file version changes
nothing, measured with versions 0.1 to 3.0), so no type-13 file is positive in
every VTK: in Gmsh order it is inside out in VTK 9.2 to 9.6 (every ParaView
release through 6.1), in the old order (0 2 1 3 5 4) inside out from 9.7 on.
A 6-node ``VTK_LAGRANGE_WEDGE`` (type 73) in Gmsh order has the right volume
in every VTK measured, but VTK garbles its cell data when clipping or slicing
it and VTK 9.3 (ParaView 5.12 and 5.13) crashed clipping a real mesh, so it
cannot be the default of a file made to be cut open and coloured by quality.

The default ``vtu`` is therefore what every ParaView release reads right
side out, clips, slices and colours (and what meshio reads as Gmsh order):
the old order. For VTK 9.7 and later (PyPI ``vtk`` 9.7, PyVista on it, the
ParaView releases to come) write ``vtu-linear``; ``vtu-lagrange`` is right
side out in every VTK for viewing and thresholding, not for clipping.

Measured here with VTK 9.3.1 and 9.7.2 on pentamesh's 16-wedge block of
8 mm^3, a warped copy of it, and a 7,110-wedge mesh of the NIOSH face and the
Invert mask at 3 mm (others saw Cell Size of type 73 positive in 9.2 and 9.6):

=========================  ==================  ==================  ==============  ================
filter, VTK version        13, Gmsh order      13, old order       73, Gmsh order  42, polyhedron
=========================  ==================  ==================  ==============  ================
vtkCellSizeFilter 9.7      positive            negative            positive        91 of 7,110
vtkCellSizeFilter 9.3      negative            positive            positive        wrong (8 zero)
vtkDataSetSurfaceFilter    normals in (both)   out (both)          out (both)      out (both)
vtkGeometryFilter 9.7      out                 in                  out             out
vtkGeometryFilter 9.3      in                  out                 out             out
vtkMeshQuality, both       volume positive     volume negative     NaN             NaN
vtkCellValidator 9.7       valid               wrongly oriented    "wrong number   valid
vtkCellValidator 9.3       wrongly oriented    valid               of points"      2,098 invalid
vtkClipDataSet, both       positive, exact     negative            positive,       positive, 0.8 %
                                                                   exact           short
vtkTableBasedClipDataSet   9.7 +, 9.3 -        9.7 -, 9.3 +        positive,       as above
                                                                   exact
vtkCutter (area), both     exact               exact               exact           9.3: block 8 %
                                                                                   short
cell data on clipped or    right               right               garbage (both)  not measured
sliced pieces, both                                                9.3 clip can
                                                                   crash
vtkThreshold, both         right               right               right           not measured
vtkProbeFilter (found)     all                 all                 all             9.3: 83 %
=========================  ==================  ==================  ==============  ================

"Exact": a plane through the centre clips the block to 4.000 mm^3, and the
NIOSH mesh to the same half (78,595 mm^3) and cut area (1,893.19 mm^2) in
every right case. Type 73 Cell Size equals pentamesh's own volumes
(:func:`mesher.volume.wedge_volumes`) to 1e-15 when the side faces are planar,
as in every pentamesh mesh (a column's edges are parallel); on the warped block,
whose quads are not planar, VTK splits the wedge differently and the two
differ by up to 10 %.

The polyhedron (type 42) has no node order to get wrong, but VTK gets 91 of
the 7,110 real volumes wrong (8 of them 0), 9.3 loses cells in probing and
cutting, vtkMeshQuality gives nothing, and meshio reads it as faces, not
wedges. A wedge written as a hexahedron with the last node of each triangle
repeated (type 12) has right Cell Size, clips and slices (cell data too) in
both versions, but it is no longer a wedge to any reader, solver or quality
metric. Both rejected.

What type 73 costs (VTK defects, in 9.3.1 and 9.7.2 alike):

- Clipping or slicing (``vtkClipDataSet``, ``vtkTableBasedClipDataSet``,
  ``vtkCutter``: ParaView's Clip and Slice) gives the right geometry but reads
  the cell data of the pieces out of bounds: zone, layer and quality on them
  are garbage, and VTK 9.3 crashed (segmentation fault) clipping the NIOSH
  mesh with its ten cell arrays. (``vtkHigherOrderWedge`` copies a cell's data
  into a one-tuple table, then asks its linear pieces for tuple ``cellId``.)
  Colouring the whole mesh, thresholding and probing are right. ``vtu``
  (VTK <= 9.6, ParaView up to 6.1) and ``vtu-linear`` (VTK >= 9.7) clip
  and slice with their values.
- ``vtkMeshQuality`` (ParaView's Mesh Quality) gives NaN for every type-73
  cell, and ``vtkCellValidator`` calls them "wrong number of points".
  pentamesh's own quality arrays are in the cell data (Fluent skewness, aspect
  ratio, squish, orthogonal quality; Verdict scaled Jacobian, edge ratio;
  volume); VTK's own metrics work on ``vtu`` and ``vtu-linear`` as above.
- meshio 5.3 reads type 73 as a cell block named ``"VTK_LAGRANGE_WEDGE"`` in
  file order, which is Gmsh order (it permutes only type 13), but its Abaqus,
  Gmsh, XDMF, Exodus, MED and Nastran writers stop with
  ``KeyError: 'VTK_LAGRANGE_WEDGE'``. A meshio user renames the block, with no
  reordering::

      mesh.cells = [meshio.CellBlock("wedge", b.data) if b.type == "VTK_LAGRANGE_WEDGE" else b
                    for b in mesh.cells]

  (and, for CalculiX, writes Abaqus with ``float_fmt=".12e"``: ccx reads at
  most 20 characters a number), or runs ``pentamesh convert mesh.vtu
  mesh.inp``. A type-13 file in Gmsh order comes out of meshio inside out:
  that is how the old default ``.vtu`` gave CalculiX "nonpositive jacobian".

The formats:

- ``vtu`` (default for ``.vtu``): type 13 in the old order, for VTK 9.6 and
  older (every ParaView release through 6.1) and meshio, which reads it
  back in Gmsh order; inside out in VTK 9.7.
- ``vtu-linear``: type 13 in Gmsh order, for VTK 9.7 and later.
- ``vtu-lagrange``: type 73 in Gmsh order; right side out in VTK 9.2 to 9.7
  and through meshio (as ``"VTK_LAGRANGE_WEDGE"``), but clipping and slicing
  garble its cell data (above).

Each file says which it is in its field data: the Int32 array
``pentamesh_wedge_convention`` holds the VTK cell type followed by
``file_order`` (file node ``j`` of a wedge is Gmsh node ``file_order[j]``),
e.g. ``73 0 1 2 3 4 5``, and the XML comment after ``<VTKFile>`` says the same
in words. All carry the cell data ``zone``, ``layer``, ``column`` and every
quality metric of :func:`mesher.quality.cell_quality` (float64, one value per
cell).
"""

from __future__ import annotations

import io
import warnings
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..volume import VolumeMesh
from . import register_format
from .gmsh41 import gmsh_physical_tags
from .vtu_raw import write_vtu_raw

#: VTK's cell type of the linear wedge.
VTK_WEDGE = 13

#: VTK's cell type of the Lagrange wedge (6 nodes: the linear one).
VTK_LAGRANGE_WEDGE = 73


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

#: Gmsh's prism order, pentamesh's own.
GMSH_WEDGE_ORDER = (0, 1, 2, 3, 4, 5)

#: Name of the field data array that says how the file's wedges are stored.
WEDGE_CONVENTION_FIELD = "pentamesh_wedge_convention"


@dataclass(frozen=True)
class VtuWedges:
    """How one VTU format stores a wedge.

    Attributes
    ----------
    cell_type : int
        VTK cell type: 73 (``VTK_LAGRANGE_WEDGE``) or 13 (``VTK_WEDGE``).
    file_order : (6,) tuple of int
        File node ``j`` of a wedge is Gmsh prism node ``file_order[j]``.
    label : str
        The same in words, for the file's XML comment.
    """

    cell_type: int
    file_order: tuple
    label: str

    def field_value(self) -> np.ndarray:
        """(7,) int32: the :data:`WEDGE_CONVENTION_FIELD` array, cell type then ``file_order``."""
        return np.array([self.cell_type, *self.file_order], dtype=np.int32)


#: The wedge storage of each VTU format (see the module docstring).
VTU_WEDGES = {
    "vtu": VtuWedges(VTK_WEDGE, OLD_VTK_WEDGE_ORDER,
                     "VTK_WEDGE (13), old VTK node order 0 2 1 3 5 4; positive in VTK 9.6 and older "
                     "(ParaView up to 6.1) and through meshio"),
    "vtu-linear": VtuWedges(VTK_WEDGE, GMSH_WEDGE_ORDER,
                            "VTK_WEDGE (13), Gmsh prism node order; positive in VTK 9.7 and later only"),
    "vtu-lagrange": VtuWedges(VTK_LAGRANGE_WEDGE, GMSH_WEDGE_ORDER,
                              "VTK_LAGRANGE_WEDGE (73), Gmsh prism node order; positive in VTK 9.2 to 9.7"),
}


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


def write_vtu_as(mesh: VolumeMesh, path: Path, fmt: str) -> None:
    """Write a VTU whose wedges are stored as ``VTU_WEDGES[fmt]`` says, tagged in its field data.

    Parameters
    ----------
    mesh : VolumeMesh
    path : Path
    fmt : {"vtu", "vtu-linear", "vtu-lagrange"}
    """
    wedges_as = VTU_WEDGES[fmt]
    wedges = np.asarray(mesh.wedges)[:, list(wedges_as.file_order)]
    write_vtu_raw(
        path, np.asarray(mesh.points), wedges, wedges_as.cell_type, vtu_cell_data(mesh),
        field_data={WEDGE_CONVENTION_FIELD: wedges_as.field_value()},
        comment=f"written by pentamesh; wedges: {wedges_as.label}",
    )


def write_vtu(mesh: VolumeMesh, path: Path) -> None:
    """VTU of linear wedges (type 13) in the old VTK order: VTK <= 9.6 (ParaView up to 6.1) and meshio."""
    write_vtu_as(mesh, path, "vtu")


def write_vtu_linear(mesh: VolumeMesh, path: Path) -> None:
    """VTU of linear wedges (type 13) in Gmsh order, for VTK 9.7 and later."""
    write_vtu_as(mesh, path, "vtu-linear")


def write_vtu_lagrange(mesh: VolumeMesh, path: Path) -> None:
    """VTU of 6-node Lagrange wedges (type 73) in Gmsh order: right side out in every VTK, not for clipping."""
    write_vtu_as(mesh, path, "vtu-lagrange")


register_format("gmsh22", (".msh",), write_gmsh22, "Gmsh 2.2 ASCII with physical groups", default=False)
register_format(
    "vtu", (".vtu",), write_vtu,
    "VTK unstructured grid with zone, layer and quality cell data, linear wedges in the old VTK order: "
    "for VTK <= 9.6, every ParaView up to 6.1, and meshio (inside out in VTK 9.7)",
)
register_format(
    "vtu-linear", (".vtu",), write_vtu_linear,
    "VTK unstructured grid, linear wedges (type 13) in Gmsh order: for VTK >= 9.7 (inside out in older VTK)",
    default=False,
)
register_format(
    "vtu-lagrange", (".vtu",), write_vtu_lagrange,
    "VTK unstructured grid, 6-node Lagrange wedges (type 73): right side out in VTK 9.2 to 9.7, "
    "but VTK garbles cell data when clipping or slicing them",
    default=False,
)
