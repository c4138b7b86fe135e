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
    known_topology : FaceTopology, optional
        The faces of the wedges as their builder knows them (the column
        structure, :meth:`mesher.layout.ColumnLayout.face_topology`), so they
        are not searched for again; checked against the wedges' face counts.
        Default: found from the wedges when first asked for.
    known_volumes : (k,) float64, optional
        Exact wedge volumes (mm^3) as the builder computed them; default:
        computed from the nodes when first asked for.

    ``dataclasses.replace`` keeps both while the points and wedges stay the
    same arrays (other face sets or zones), and drops them when either changes.
    """

    points: np.ndarray
    wedges: np.ndarray
    cell_zone: np.ndarray
    cell_layer: np.ndarray
    cell_column: np.ndarray
    zone_names: tuple = ("volume",)
    face_sets: dict = field(default_factory=dict)
    face_set_kinds: dict = field(default_factory=dict)
    known_topology: object = field(default=None, repr=False, compare=False)
    known_volumes: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: The (points, wedges) arrays the known topology and volumes belong to.
    known_for: tuple | None = field(default=None, repr=False, compare=False)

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
        if self.known_for is not None and (self.known_for[0] is not self.points or self.known_for[1] is not self.wedges):
            # A copy with other nodes or wedges: what was known is not known any more.
            object.__setattr__(self, "known_topology", None)
            object.__setattr__(self, "known_volumes", None)
        object.__setattr__(self, "known_for", (self.points, self.wedges))
        if self.known_volumes is not None:
            volumes = np.asarray(self.known_volumes, dtype=np.float64)
            if volumes.shape != (self.n_cells,):
                raise ValueError(f"known volumes of shape {volumes.shape}; expected ({self.n_cells},), one per wedge")
            volumes.setflags(write=False)
            object.__setattr__(self, "known_volumes", volumes)
        if self.known_topology is not None:
            _check_topology(self.known_topology, self.n_cells)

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

    def cell_volumes(self) -> np.ndarray:
        """(k,) float64: exact volume of each wedge (mm^3), computed once."""
        return self._volumes

    @functools.cached_property
    def topology(self):
        """FaceTopology of the wedges: ``known_topology``, or found from the wedges once."""
        if self.known_topology is not None:
            return self.known_topology
        from .topology import face_topology

        return face_topology(self.wedges)

    @functools.cached_property
    def quality(self):
        """CellQuality of every wedge, computed once."""
        from .quality import cell_quality

        return cell_quality(self, topology=self.topology)

    def compute_quality(self, checkpoint=None):
        """:attr:`quality`, computed now if it is not yet, calling ``checkpoint``
        between blocks of cells (what it raises, e.g. Cancel, stops it and caches nothing)."""
        if "quality" not in self.__dict__:
            from .quality import cell_quality

            self.__dict__["quality"] = cell_quality(self, topology=self.topology, checkpoint=checkpoint)
        return self.quality

    @functools.cached_property
    def _volumes(self) -> np.ndarray:
        if self.known_volumes is not None:
            return self.known_volumes
        volumes = wedge_volumes(self.points, self.wedges)
        volumes.setflags(write=False)
        return volumes


def _check_topology(topology, n_cells: int) -> None:
    """Raise unless a FaceTopology has each wedge's two triangles and three quads, and no other cells.

    Every face counts once per cell it bounds (its owner, and its neighbour
    when inside), so the triangles must count ``2 k`` and the quads ``3 k``.
    """
    for kind, owner, neighbour, per_cell in (("triangle", topology.tri_owner, topology.tri_neighbour, 2),
                                              ("quad", topology.quad_owner, topology.quad_neighbour, 3)):
        uses = len(owner) + int(np.count_nonzero(neighbour >= 0))
        top = max(int(owner.max(initial=-1)), int(neighbour.max(initial=-1)))
        if uses != per_cell * n_cells or top >= n_cells:
            raise ValueError(f"known topology has {uses} {kind} face uses over cells up to {top}; expected "
                             f"{per_cell * n_cells} over {n_cells} wedges")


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
