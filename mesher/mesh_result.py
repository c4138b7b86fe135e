"""What a mesher of problem 1 returns: the mesh and everything learned making it."""

from __future__ import annotations

from dataclasses import dataclass

from .columns import Columns
from .footprint import Footprint
from .frame import Frame
from .volume import VolumeMesh


@dataclass(frozen=True)
class MeshResult:
    """A mesh and everything learned while making it.

    Attributes
    ----------
    mesh : VolumeMesh
        In the coordinates of the input surfaces.
    report : dict
        JSON-ready: counts, areas (mm^2), seconds per stage, warnings.
    frame : Frame
        The projection frame used (local +z from surface 1 to surface 2).
    footprint : Footprint
        Segment K, all of it (also the columns left out).
    columns : Columns or None
        Bounding heights and status of every footprint node (None for the
        sealed region, meshed on the multi-zone stack).
    """

    mesh: VolumeMesh
    report: dict
    frame: Frame
    footprint: Footprint
    columns: Columns | None
