"""Problem 2 end to end: a face and landmarks with depths -> a wedge mesh of the tissue layer.

The virtual (bone) surface is built from the landmarks (:mod:`mesher.virtual`),
by default under the landmarks' region only (:mod:`mesher.tissue_region`: the
skin and bone are cut to it; the settings' painted triangles grow or shrink
it), and the layer between bone (surface 1, below)
and skin (surface 2) is meshed
by :func:`mesher.pipeline.mesh_two_surfaces`, so the face sets are named
``bone``, ``skin`` and ``lateral``. Rays run along +z from bone to skin: the
face must be in a frame where +z is anterior.

Every landmark is a vertex of the skin (:mod:`mesher.landmark_vertices`), and
its xy and its bone point's are nodes of Segment K (:mod:`mesher.footprint_pins`),
so the mesh's thickness at a landmark is its depth; the report measures it on
the mesh (:mod:`mesher.landmark_check`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import ParameterError
from .landmark_check import landmark_errors
from .landmarks import LandmarkSet
from .settings import TISSUE_SURFACE_NAMES, TissueSettings
from .surface import Surface
from .virtual import VirtualSurface, virtual_surface

__all__ = ["TISSUE_GRID_MM", "TISSUE_SURFACE_NAMES", "TissueResult", "mesh_tissue", "tissue_settings"]

#: Default base grid of a tissue mesh (mm): about the paper's face model
#: density on the NIOSH face crop with 1 mm layers.
TISSUE_GRID_MM = TissueSettings().grid_mm


def tissue_settings(spacing_mm: float | None = 1.0, layers: int | None = None, grid_mm: float = TISSUE_GRID_MM,
                    **other) -> TissueSettings:
    """TissueSettings with uniform spacing (the paper's 1 mm) or ``layers`` layers.

    Parameters
    ----------
    spacing_mm : float, optional
        Layer spacing (mm); ignored when ``layers`` is given.
    layers : int, optional
        Layer count in every column.
    grid_mm : float
        Base grid size (mm).
    **other
        Any other :class:`~mesher.settings.TissueSettings` field.
    """
    from .levels import UniformCount, UniformSpacing

    if layers is not None:
        rule = UniformCount(layers)
    elif spacing_mm is not None:
        rule = UniformSpacing(spacing_mm)
    else:
        raise ParameterError("give a layer spacing (mm) or a layer count")
    return TissueSettings(grid_mm=grid_mm, layers=rule, **other)


@dataclass(frozen=True)
class TissueResult:
    """A tissue-layer mesh.

    Attributes
    ----------
    mesh : VolumeMesh
        Face sets ``bone``, ``skin`` and ``lateral``.
    virtual : VirtualSurface
        The bone surface and the thickness per face vertex.
    report : MeshReport
        The mesh's report (problem ``"tissue"``) with the sections ``virtual``
        (thickness report, with ``landmark_error``: the thickness at each
        landmark measured on the mesh, :func:`mesher.landmark_check.landmark_errors`),
        ``method``, ``offset`` and ``landmarks``; seconds include the virtual surface's.
    mesh_result : MeshResult
        The pipeline's full result (frame, footprint, columns).
    """

    mesh: object
    virtual: VirtualSurface
    report: dict
    mesh_result: object


def mesh_tissue(face: Surface, landmarks: LandmarkSet, settings: TissueSettings | None = None,
                method: str | None = None, offset: str | None = None,
                progress: Callable[[float, str], None] | None = None,
                cancel: Callable[[], bool] | None = None, refine_near: Surface | None = None) -> TissueResult:
    """Mesh the soft-tissue layer between a face and its virtual bone surface.

    Parameters
    ----------
    face : Surface
        Skin (mm), +z anterior.
    landmarks : LandmarkSet
        At least three landmarks on ``face`` with depths (mm).
    settings : TissueSettings, optional
        Default :class:`~mesher.settings.TissueSettings` (1 mm layer spacing).
    method, offset : str, optional
        Override ``settings.method`` and ``settings.offset``.
    progress, cancel, refine_near : optional
        As for :func:`mesher.pipeline.mesh_two_surfaces`.

    Returns
    -------
    TissueResult
    """
    from .pipeline import Cancelled, mesh_two_surfaces

    settings = TissueSettings() if settings is None else settings
    if not isinstance(settings, TissueSettings):
        raise ParameterError(f"settings {type(settings).__name__}; expected TissueSettings")
    changes = {k: v for k, v in (("method", method), ("offset", offset)) if v is not None}
    if changes:
        settings = settings.replace(**changes)
    method, offset = settings.method, settings.offset
    start = time.perf_counter()
    virtual = virtual_surface(face, landmarks, method=method, offset=offset, region_margin_mm=settings.region_margin(),
                              region_paint=settings.region_paint())
    seconds_virtual = time.perf_counter() - start
    if progress is not None:
        progress(0.1, "virtual surface")
    if cancel is not None and cancel():
        raise Cancelled("cancelled after the virtual surface; nothing was produced")

    def scaled(fraction, stage):
        if progress is not None:
            progress(0.1 + 0.9 * fraction, stage)

    # The skin with every landmark a vertex (the bone is its offset, triangle for triangle).
    bone, skin = virtual.surface, virtual.skin
    if virtual.region is not None:
        # Only the skin over the region: the rest of a bust (the back of the
        # head at the same x, y) is not the layer's and would hide it from the rays.
        bone, skin = bone.subset(virtual.region.triangles), skin.subset(virtual.region.triangles)
    # A column through every landmark and through its bone point (the same
    # column with offset z), so the mesh's faces pass through both.
    skin_points = virtual.skin.points[virtual.landmark_vertices]
    pins = np.vstack([skin_points, virtual.landmark_bone_points()])
    result = mesh_two_surfaces(bone, skin, settings, progress=scaled, cancel=cancel, pinned_points=pins,
                               refine_near=refine_near)
    seconds = {"virtual": seconds_virtual, **result.report.seconds}
    check = landmark_errors(result.mesh, landmarks.names, skin_points, virtual.landmark_directions,
                            landmarks.depths, offset, turned=virtual.landmark_turned)
    report = dataclasses.replace(
        result.report, problem="tissue", seconds=seconds,
        warnings=tuple(virtual.warnings) + tuple(result.report.warnings),
        details={**result.report.details, "virtual": {**virtual.report, "landmark_error": check},
                 "method": method, "offset": offset, "landmarks": landmarks.as_list()})
    return TissueResult(result.mesh, virtual, report, result)
