"""The column layout: base triangles, columns and their node levels, one type for every problem.

A layered mesh is fixed by its base triangles (over Segment K), the columns
standing on their corners and the node levels along each column. A column
starts at its footprint position ``(x, y, 0)`` (local frame) and runs along
its direction ``d``; the node at level ``s`` sits at ``(x, y, 0) + s d``.
Vertical columns (``d`` = +z, the default and the paper's) make ``s`` the
node's z and give the wedges vertical side edges; for them the layout has
fast paths that need no wedges at all (:mod:`mesher.column_checks`, exact
volumes from base areas). A layout with a direction field (tilted columns)
falls back to the general paths on its wedges: the same results for the
vertical case, a slower route for any other.

The face topology comes from the structure alone (which cell is above which,
which base triangles share an edge), so it is the same for either case.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .column_checks import FoamCellWorst, column_cells, column_foam_worst, column_regular
from .extrude import ExtrudedMesh, column_face_topology, column_wedge_volumes, extrude_columns
from .volume import wedge_volumes


@dataclass(frozen=True, eq=False)
class ColumnLayout:
    """Columns over base triangles with their node levels (local frame).

    Attributes
    ----------
    nodes : (c,) int64
        Footprint node each column stands on.
    xy : (c, 2) float64
        Column positions (mm).
    triangles : (a, 3) int64
        Base triangles on the columns (indices into ``nodes``), counter-clockwise.
    levels : (c, n + 1) float64
        Node levels along each column (mm), increasing: z for vertical columns.
    direction : (c, 3) float64, optional
        Unit direction of each column, pointing up (``d_z > 0``); None: +z.
    """

    nodes: np.ndarray
    xy: np.ndarray
    triangles: np.ndarray
    levels: np.ndarray
    direction: np.ndarray | None = None

    def __post_init__(self):
        c = len(self.nodes)
        if self.xy.shape != (c, 2) or self.levels.ndim != 2 or len(self.levels) != c:
            raise ValueError(f"column layout of {c} columns with xy {self.xy.shape} and levels {self.levels.shape}; "
                             f"expected ({c}, 2) and ({c}, n + 1)")
        if self.direction is not None:
            d = np.asarray(self.direction, dtype=np.float64)
            if d.shape != (c, 3) or not np.all(d[:, 2] > 0):
                raise ValueError(f"column directions of shape {d.shape}; expected ({c}, 3) with d_z > 0")
            object.__setattr__(self, "direction", d / np.linalg.norm(d, axis=1, keepdims=True))

    @property
    def n_layers(self) -> int:
        return self.levels.shape[1] - 1

    @property
    def vertical(self) -> bool:
        """True when every column runs along +z (the fast paths apply)."""
        return self.direction is None

    def points(self) -> np.ndarray:
        """(c * (n + 1), 3) float64: node positions (mm), numbered ``column * (n + 1) + level``."""
        n_levels = self.levels.shape[1]
        if self.vertical:
            points = np.empty((len(self.xy) * n_levels, 3))
            points[:, 0] = np.repeat(self.xy[:, 0], n_levels)
            points[:, 1] = np.repeat(self.xy[:, 1], n_levels)
            points[:, 2] = self.levels.ravel()
            return points
        base = np.column_stack([self.xy, np.zeros(len(self.xy))])
        return (base[:, None, :] + self.levels[:, :, None] * self.direction[:, None, :]).reshape(-1, 3)

    def extrude(self, interface_levels=()) -> ExtrudedMesh:
        """The wedges, layer and column of each cell, and the bottom, top and lateral face sets."""
        extruded = extrude_columns(self.xy, self.triangles, self.levels, interface_levels)
        if self.vertical:
            return extruded
        return ExtrudedMesh(self.points(), extruded.wedges, extruded.cell_layer, extruded.cell_column,
                            extruded.face_sets)

    def face_topology(self, wedges: np.ndarray):
        """FaceTopology of the extruded wedges, from the structure (any direction)."""
        return column_face_topology(wedges, self.triangles, self.n_layers)

    def wedge_volumes(self) -> np.ndarray:
        """(a * n,) float64: exact volume of each wedge (mm^3), in extrusion order."""
        if self.vertical:
            return column_wedge_volumes(self.xy, self.triangles, self.levels)
        return wedge_volumes(self.points(), self.extrude().wedges)

    def cells(self, cells: np.ndarray):
        """Some wedges on their own nodes: ``(points (6 s, 3), wedges (s, 6))`` (see :func:`column_cells`)."""
        if self.vertical:
            return column_cells(self.xy, self.triangles, self.levels, cells)
        wedges = self._wedges[cells]
        points = self.points()[wedges.ravel()]
        return points, np.arange(len(points), dtype=np.int64).reshape(-1, 6)

    def regular(self) -> np.ndarray:
        """(a, n) bool: cells no check can reject; for tilted columns none (all are judged)."""
        if self.vertical:
            return column_regular(self.xy, self.triangles, self.levels)
        return np.zeros((len(self.triangles), self.n_layers), dtype=bool)

    def foam_worst(self, checked: np.ndarray | None = None) -> FoamCellWorst:
        """Worst OpenFOAM face figures over the cells of each base triangle (see :func:`column_foam_worst`)."""
        if self.vertical:
            return column_foam_worst(self.xy, self.triangles, self.levels, checked)
        from .foam_checks import foam_face_checks

        n, t = self.n_layers, len(self.triangles)
        wedges = self._wedges
        cells = None if checked is None else np.repeat(checked, n)
        faces = foam_face_checks(self.points(), wedges, self.face_topology(wedges), cells=cells)
        skew, cosine = np.zeros(t), np.ones(t)
        face_cos = np.cos(np.radians(faces.non_orthogonality_deg))
        for side in (faces.owner, faces.neighbour):
            inside = side >= 0
            np.maximum.at(skew, side[inside] // n, faces.skewness[inside])
            np.minimum.at(cosine, side[inside] // n, face_cos[inside])
        return FoamCellWorst(skew, np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))

    def rows_of(self, nodes: np.ndarray) -> np.ndarray:
        """(m,) int64: the column of each of some footprint nodes (all of them columns here, sorted)."""
        return np.searchsorted(self.nodes, nodes)

    @cached_property
    def _wedges(self) -> np.ndarray:
        """Wedges of a tilted layout, kept for its general checks."""
        return extrude_columns(self.xy, self.triangles, self.levels).wedges
