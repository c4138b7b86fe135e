"""Problem 2 end to end: a face and landmarks with depths -> a wedge mesh of the tissue layer.

The virtual (bone) surface is built from the landmarks (:mod:`mesher.virtual`)
and the layer between bone (surface 1, below) and skin (surface 2) is meshed
by :func:`mesher.pipeline.mesh_two_surfaces`, so the face sets are named
``bone``, ``skin`` and ``lateral``. Rays run along +z from bone to skin: the
face must be in a frame where +z is anterior.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable

from .errors import ParameterError
from .landmarks import LandmarkSet
from .surface import Surface
from .virtual import METHODS, OFFSETS, VirtualSurface, virtual_surface

#: Face set names of a tissue mesh.
TISSUE_SURFACE_NAMES = ("bone", "skin")

#: Default base grid of a tissue mesh (mm): about the paper's face model
#: density on the NIOSH face crop with 1 mm layers.
TISSUE_GRID_MM = 5.0


def tissue_settings(spacing_mm: float | None = 1.0, layers: int | None = None, grid_mm: float = TISSUE_GRID_MM,
                    **other):
    """MeshSettings for a tissue layer: uniform 1 mm spacing (the paper) or ``layers`` layers.

    Parameters
    ----------
    spacing_mm : float, optional
        Layer spacing (mm); ignored when ``layers`` is given.
    layers : int, optional
        Layer count in every column.
    grid_mm : float
        Base grid size (mm).
    **other
        Any other :class:`~mesher.pipeline.MeshSettings` field.

    Cells beyond Fluent skewness 0.94, aspect ratio 300 or squish 0.95 (better
    than the paper's face model allowed) are left out by default: a finite
    element model is only as good as its worst elements, and the worst ones sit
    on cliffs at the edge of a cropped face.
    """
    from .levels import UniformCount, UniformSpacing
    from .pipeline import MeshSettings
    from .tolerances import CFD_MAX_ASPECT_RATIO, CFD_MAX_SKEWNESS, CFD_MAX_SQUISH

    other = {"max_cell_skewness": CFD_MAX_SKEWNESS, "max_aspect_ratio": CFD_MAX_ASPECT_RATIO,
             "max_squish": CFD_MAX_SQUISH, **other}
    if layers is not None:
        rule = UniformCount(layers)
    elif spacing_mm is not None:
        rule = UniformSpacing(spacing_mm)
    else:
        raise ParameterError("give a layer spacing (mm) or a layer count")
    return MeshSettings(grid_mm=grid_mm, layers=rule, surface_names=TISSUE_SURFACE_NAMES, **other)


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
        (thickness report), ``method``, ``offset`` and ``landmarks``; seconds
        include the virtual surface's and the total.
    mesh_result : MeshResult
        The pipeline's full result (frame, footprint, columns).
    """

    mesh: object
    virtual: VirtualSurface
    report: dict
    mesh_result: object


def mesh_tissue(face: Surface, landmarks: LandmarkSet, settings=None, method: str = "smooth",
                offset: str = "z", progress: Callable[[float, str], None] | None = None,
                cancel: Callable[[], bool] | None = None) -> TissueResult:
    """Mesh the soft-tissue layer between a face and its virtual bone surface.

    Parameters
    ----------
    face : Surface
        Skin (mm), +z anterior.
    landmarks : LandmarkSet
        At least three landmarks on ``face`` with depths (mm).
    settings : MeshSettings, optional
        Default :func:`tissue_settings` (1 mm layer spacing). The surface
        names are always set to ``("bone", "skin")``.
    method : {"paper", "smooth"}
    offset : {"z", "normal"}
    progress, cancel : callable, optional
        As for :func:`mesher.pipeline.mesh_two_surfaces`.

    Returns
    -------
    TissueResult
    """
    from .pipeline import Cancelled, mesh_two_surfaces

    if method not in METHODS or offset not in OFFSETS:
        raise ParameterError(f"method {method!r}, offset {offset!r}; expected one of {METHODS} and {OFFSETS}")
    settings = tissue_settings() if settings is None else settings
    if tuple(settings.surface_names) != TISSUE_SURFACE_NAMES:
        settings = dataclasses.replace(settings, surface_names=TISSUE_SURFACE_NAMES)
    start = time.perf_counter()
    virtual = virtual_surface(face, landmarks, method=method, offset=offset)
    seconds_virtual = time.perf_counter() - start
    if progress is not None:
        progress(0.1, "virtual surface")
    if cancel is not None and cancel():
        raise Cancelled("cancelled after the virtual surface; nothing was produced")

    def scaled(fraction, stage):
        if progress is not None:
            progress(0.1 + 0.9 * fraction, stage)

    result = mesh_two_surfaces(virtual.surface, face, settings, progress=scaled, cancel=cancel)
    seconds = {"virtual": seconds_virtual, **result.report.seconds, "total": time.perf_counter() - start}
    report = dataclasses.replace(
        result.report, problem="tissue", seconds=seconds,
        warnings=tuple(virtual.warnings) + tuple(result.report.warnings),
        details={**result.report.details, "virtual": virtual.report, "method": method, "offset": offset,
                 "landmarks": landmarks.as_list()})
    return TissueResult(result.mesh, virtual, report, result)
