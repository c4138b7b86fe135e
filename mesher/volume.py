"""The layered wedge mesh: the data model every stage, exporter and view shares.

Node order of a wedge is meshio's / Gmsh's prism order: bottom triangle
(0, 1, 2) counter-clockwise seen from +z, node ``k + 3`` above node ``k``. A
wedge is positive when ``det[x1 - x0, x2 - x0, x3 - x0] > 0``.

Local faces follow Abaqus C3D6 numbering (S1 to S5), written 0 to 4 here:

====  ==============  =====================
face  nodes           outward
====  ==============  =====================
0     (0, 2, 1)       bottom (-z side)
1     (3, 4, 5)       top (+z side)
2     (0, 1, 4, 3)    side opposite node 2
3     (1, 2, 5, 4)    side opposite node 0
4     (2, 0, 3, 5)    side opposite node 1
====  ==============  =====================
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

# Defined in mesher.wedge (which topology and quality import instead of this
# module, so that no import cycle runs through here); exporters and checks
# import them from here as well.
from .wedge import WEDGE_FACES, WEDGE_TETRAHEDRA, wedge_volumes


@dataclass(frozen=True)
class VolumeMesh:
    """A conforming mesh of 6-node wedges with zones and named boundary sets.

    Attributes
    ----------
    points : (n, 3) float64
        Node coordinates (mm), in the coordinates of the input surfaces.
    wedges : (k, 6) int64
        Node indices of each wedge, Gmsh prism order, positive volume.
    cell_zone : (k,) int32
        Zone index of each wedge into ``zone_names``.
    cell_layer : (k,) int32
        Layer of each wedge, 0 at surface 1, counted over the whole stack.
    cell_column : (k,) int64
        Base triangle (of Segment K) each wedge stands on.
    zone_names : tuple of str
        Name of each zone (problem 1 has one zone, ``"volume"``).
    face_sets : dict of str to (f, 2) int64
        Named sets of wedge faces, rows ``(cell, local_face)`` with local faces
        numbered as in the module docstring. Boundary sets (``surface1``,
        ``surface2``, ``lateral``) are the outside of the mesh; sets whose name
        starts with ``interface`` are interior faces between zones, given from
        the side of the lower zone.
    face_set_kinds : dict of str to str
        ``"wall"``, ``"patch"`` or ``"interface"`` for each face set, used by
        exporters that type their boundaries (Fluent, OpenFOAM).
    """

    points: np.ndarray
    wedges: np.ndarray
    cell_zone: np.ndarray
    cell_layer: np.ndarray
    cell_column: np.ndarray
    zone_names: tuple = ("volume",)
    face_sets: dict = field(default_factory=dict)
    face_set_kinds: dict = field(default_factory=dict)

    def __post_init__(self):
        for name, dtype in (
            ("points", np.float64),
            ("wedges", np.int64),
            ("cell_zone", np.int32),
            ("cell_layer", np.int32),
            ("cell_column", np.int64),
        ):
            array = np.ascontiguousarray(getattr(self, name), dtype=dtype)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_cells(self) -> int:
        return len(self.wedges)

    def face_nodes(self, name: str) -> list[np.ndarray]:
        """Node indices of a face set, split by face shape.

        Returns
        -------
        list of ndarray
            ``[triangles (t, 3) int64, quads (q, 4) int64]``, each face ordered
            outward from the cell that owns it in the set.
        """
        return faces_to_nodes(self.wedges, self.face_sets[name])

    def node_set(self, name: str) -> np.ndarray:
        """(p,) int64: sorted unique nodes of a face set."""
        tris, quads = self.face_nodes(name)
        return np.unique(np.concatenate([tris.ravel(), quads.ravel()]))

    def seed(self, topology=None, volumes: np.ndarray | None = None) -> "VolumeMesh":
        """Hand the mesh what its builder already knows, so it is not computed again.

        Parameters
        ----------
        topology : FaceTopology, optional
            The mesh's faces (e.g. from :func:`mesher.extrude.column_face_topology`).
        volumes : (k,) float64, optional
            Exact wedge volumes (mm^3).

        Returns
        -------
        VolumeMesh
            This mesh.
        """
        if topology is not None:
            self.__dict__["topology"] = topology
        if volumes is not None:
            volumes = np.asarray(volumes, dtype=np.float64)
            if volumes.shape != (self.n_cells,):
                raise ValueError(f"volumes of shape {volumes.shape}; expected ({self.n_cells},)")
            volumes.setflags(write=False)
            self.__dict__["_volumes"] = volumes
        return self

    def cell_volumes(self) -> np.ndarray:
        """(k,) float64: exact volume of each wedge (mm^3), computed once."""
        return self._volumes

    @functools.cached_property
    def topology(self):
        """FaceTopology of the wedges, computed once (the mesher seeds it from its structure)."""
        from .topology import face_topology

        return face_topology(self.wedges)

    @functools.cached_property
    def quality(self):
        """CellQuality of every wedge, computed once."""
        from .quality import cell_quality

        return cell_quality(self, topology=self.topology)

    @functools.cached_property
    def _volumes(self) -> np.ndarray:
        volumes = wedge_volumes(self.points, self.wedges)
        volumes.setflags(write=False)
        return volumes


def faces_to_nodes(wedges: np.ndarray, cell_faces: np.ndarray) -> list[np.ndarray]:
    """Turn ``(cell, local_face)`` rows into node index arrays.

    Parameters
    ----------
    wedges : (k, 6) int64
    cell_faces : (f, 2) int64

    Returns
    -------
    list of ndarray
        ``[triangles (t, 3) int64, quads (q, 4) int64]`` in the row order of
        ``cell_faces`` within each shape.
    """
    cell_faces = np.asarray(cell_faces, dtype=np.int64).reshape(-1, 2)
    out = []
    for shape_faces in ((0, 1), (2, 3, 4)):
        mask = np.isin(cell_faces[:, 1], shape_faces)
        rows = cell_faces[mask]
        size = 3 if shape_faces == (0, 1) else 4
        nodes = np.empty((len(rows), size), dtype=np.int64)
        for local in shape_faces:
            pick = rows[:, 1] == local
            nodes[pick] = wedges[rows[pick, 0]][:, list(WEDGE_FACES[local])]
        out.append(nodes)
    return out
