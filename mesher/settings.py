"""The settings of every problem: one frozen type each, built from shared parts.

- :class:`MeshSettings`: problem 1, the volume between two surfaces.
- :class:`TissueSettings`: problem 2, the same fields with the tissue layer's
  defaults (5 mm grid, 1 mm layers, the Fluent cell limits on, face sets
  ``bone`` and ``skin``) plus the virtual surface's ``method`` and ``offset``.
- :class:`CfdSettings`: the three-zone CFD stack.

Every field is declared with :func:`setting`, whose metadata holds what the
command line and the application show of it: the flag, its metavar and help,
and the GUI label. Everything else comes from the fields themselves:

- the dict form (:meth:`as_dict`, :meth:`from_dict`), used by reports and
  session files;
- the command line's flags with their true defaults
  (:mod:`mesher.commands._settings_args`);
- the application's settings fields (``app.view.panels``).

Fields shared by the types (grid, refinement, smoothing, Fluent limits, frame,
pieces) are declared once, here, by the factories below.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .contact.material import TISSUE_POISSON, TISSUE_YOUNGS_MPA
from .errors import ParameterError
from .footprint import refinement_levels
from .levels import LAYER_RULES, Graded, UniformCount, UniformSpacing
from .settings_json import from_json, to_json
from .smooth import Smoothing
from .tissue_region import REGION_MARGIN_MM, TISSUE_REGIONS
from .tolerances import (CFD_MAX_ASPECT_RATIO, CFD_MAX_SKEWNESS, CFD_MAX_SQUISH, MAX_SLOPE, MAX_WALL_SLOPE,
                         MIN_AIR_GAP_MM, MIN_LAYER_MM, MIN_THICKNESS_MM, MIN_WALL_MM)

#: Virtual-surface interpolations and offset directions of problem 2.
METHODS = ("paper", "smooth")
OFFSETS = ("z", "normal")

#: What problem 1 meshes: the whole gap between the surfaces, or only the sealed air.
REGIONS = ("between", "sealed")

#: Face sets of the tissue layer: the virtual (bone) surface and the skin.
TISSUE_SURFACE_NAMES = ("bone", "skin")


def setting(default=dataclasses.MISSING, *, factory=None, flag: str | None = None, metavar: str | None = None,
            help: str = "", parse: str | None = None, choices: tuple | None = None, gui: str | None = None,
            unit: str = ""):
    """A settings field with what the command line and the GUI show of it.

    Parameters
    ----------
    default : object
        The default (or ``factory`` for a mutable one).
    flag : str, optional
        The command-line flag (e.g. ``"--grid"``); None: not on the command line
        on its own (composite settings such as layer rules have their own flags).
    metavar, help : str
        As argparse takes them; the default is added to the help by the parser.
    parse : {"positive_float", "positive_int"}, optional
        How the flag's text is read (None: as text, for ``choices``).
    choices : tuple, optional
    gui : str, optional
        Label of the application's field; None: not a GUI field.
    unit : str
        Unit shown after values ("mm").
    """
    metadata = {"flag": flag, "metavar": metavar, "help": help, "parse": parse, "choices": choices, "gui": gui,
                "unit": unit}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


# --------------------------------------------------------------------------- shared parts

def _grid(default: float):
    return setting(default, flag="--grid", metavar="MM", parse="positive_float", gui="Grid", unit="mm",
                   help="base cell size of Segment K")


def _refine(default: float | None, where: str):
    return setting(default, flag="--refine", metavar="MM", parse="positive_float", unit="mm",
                   help=f"cell size where {where} projects; grid / refine must be 2, 4, 8 ...")


def _limit(default: float | None, flag: str, metavar: str, what: str):
    return setting(default, flag=flag, metavar=metavar, parse="positive_float",
                   help=f"leave out cells beyond this Fluent {what}")


def _keep_pieces():
    return setting("largest", flag="--keep-pieces", choices=("largest", "all"),
                   help="keep the largest connected piece or all pieces")


def _check_positive(settings, names, allow_none=()):
    for name in names:
        value = getattr(settings, name)
        if value is None and name in allow_none:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name.replace('_', ' ')} {value!r}; expected a positive number"
                                 + (" or None" if name in allow_none else ""))


class _Settings:
    """The dict form shared by every settings type (fields and their codecs)."""

    def as_dict(self) -> dict:
        """Every setting as JSON-ready values, the frame included."""
        return {f.name: to_json(f.name, getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict, where: str = "settings"):
        """The inverse of :meth:`as_dict`; missing keys take the defaults.

        Raises
        ------
        ParameterError
            Unknown keys, unknown layer rules, or values the type refuses.
        """
        if not isinstance(data, dict):
            raise ParameterError(f"{where}: settings are {type(data).__name__}; expected an object")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(f"{where}: unknown settings {', '.join(unknown)}; expected some of {', '.join(sorted(known))}")
        try:
            return cls(**{name: from_json(name, value, where) for name, value in data.items()})
        except ParameterError:
            raise
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            # A value of the wrong type deep inside a rule (e.g. "n": "five").
            raise ParameterError(f"{where}: bad settings ({type(exc).__name__}: {exc})") from None

    def replace(self, **changes):
        """A copy with some fields changed (checked like a new one)."""
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------- problem 1

@dataclass(frozen=True)
class MeshSettings(_Settings):
    """Everything that decides the mesh of problem 1.

    Attributes
    ----------
    grid_mm : float
        Base grid cell size of Segment K (mm).
    refine_mm : float, optional
        Cell size where surface 2 projects (``grid_mm / 2**k``); None: uniform.
    layers : UniformCount, UniformSpacing or Graded
        Node distribution along the columns.
    smoothing : Smoothing
        Taubin settings; ``Smoothing(iterations=0)`` turns it off.
    min_thickness_mm : float
        Columns with a thinner gap are left out and reported as thin (mm).
    max_slope : float
        Base triangles on which either surface is steeper than this
        (|dz/dxy|, 4 is about 76 degrees) are left out and reported as steep.
    frame : "input", "pca", Frame, or (3,) axis
        The projection frame; +z is turned to point from surface 1 to surface 2.
    surface_names : (str, str)
        Names of the face sets on surface 1 and surface 2.
    zone_name : str
    min_component_cells : int
        Connected pieces of Segment K with fewer base triangles are dropped.
    bounds_xy : (2, 2) array_like, optional
        Segment K as ``[[xmin, ymin], [xmax, ymax]]`` in the local frame;
        default: where the two projections overlap.
    wall_layer_cells : float, optional
        The layers on the two surfaces are at most this many local cell sizes
        tall (see :func:`mesher.levels.cap_wall_layers`); None keeps the
        rule's distribution exactly (the paper's), which fails checkMesh on
        steep, deep regions.
    keep_pieces : {"largest", "all"}
        Keep only the largest connected piece of the mesh (one region for the
        solver) or every piece of at least ``min_component_cells``.
    max_cell_skewness, max_aspect_ratio, max_squish : float, optional
        Fluent's cell metrics (:mod:`mesher.quality`) beyond which a cell's
        columns are left out, like the cells checkMesh would reject; None
        (the default for problem 1) checks only OpenFOAM's criteria.
    region : {"between", "sealed"}
        ``"between"``: all the volume between the two surfaces along z (one
        gap per column, the paper's). ``"sealed"``: the air surface 2 (a
        respirator) seals against surface 1, with caps over its openings,
        found by connectivity (:mod:`mesher.sealed_region`); needs a layer
        count, not a spacing.
    report_sealed : bool
        With ``"between"``: also find the sealed deadspace and report how
        much of the mesh lies in it (about as long again as ``"sealed"``).
    """

    grid_mm: float = _grid(1.0)
    refine_mm: float | None = _refine(None, "surface 2")
    layers: object = setting(factory=lambda: UniformCount(5), help="node distribution along the columns",
                             gui="Layers")
    smoothing: Smoothing = setting(factory=Smoothing, help="Taubin smoothing along z", gui="Smoothing")
    min_thickness_mm: float = setting(MIN_THICKNESS_MM, flag="--min-thickness", metavar="MM", parse="positive_float",
                                      gui="Min. thickness", unit="mm", help="thinner gaps are left out and reported")
    max_slope: float = setting(MAX_SLOPE, flag="--max-slope", metavar="S", parse="positive_float",
                               help="leave out cells where a surface is steeper than |dz/dxy| = S")
    frame: object = setting("input", help="projection frame")
    surface_names: tuple = setting(("surface1", "surface2"), help="names of the boundary sets on the two surfaces")
    zone_name: str = setting("volume", help="name of the zone")
    min_component_cells: int = setting(8, help="pieces with fewer base triangles are left out")
    bounds_xy: object = setting(None, help="Segment K [[xmin, ymin], [xmax, ymax]] (local frame)")
    wall_layer_cells: float | None = setting(2.0, flag="--wall-layer-cells", metavar="K", parse="positive_float",
                                             help="layers on the surfaces at most K cell sizes tall")
    keep_pieces: str = _keep_pieces()
    max_cell_skewness: float | None = _limit(None, "--max-cell-skewness", "S", "equiangle skewness")
    max_aspect_ratio: float | None = _limit(None, "--max-aspect-ratio", "A", "aspect ratio")
    max_squish: float | None = _limit(None, "--max-squish", "Q", "squish")
    region: str = setting("between", flag="--region", choices=REGIONS, gui="Region",
                          help="between: all the volume between the surfaces along z; sealed: only the air "
                               "surface 2 (a respirator) seals against surface 1, openings capped")
    report_sealed: bool = setting(False, help="also find the sealed deadspace and report how much of the mesh "
                                              "lies in it (about as long again as --region sealed)")

    def __post_init__(self):
        _check_positive(self, ("grid_mm", "min_thickness_mm", "max_slope"))
        _check_positive(self, ("wall_layer_cells", "max_cell_skewness", "max_aspect_ratio", "max_squish"),
                        allow_none=("wall_layer_cells", "max_cell_skewness", "max_aspect_ratio", "max_squish"))
        refinement_levels(self.grid_mm, self.refine_mm)
        if not isinstance(self.layers, tuple(LAYER_RULES.values())):
            raise ParameterError(f"layers {self.layers!r}; expected UniformCount, UniformSpacing or Graded")
        if not isinstance(self.smoothing, Smoothing):
            raise ParameterError(f"smoothing {self.smoothing!r}; expected a Smoothing")
        if self.bounds_xy is not None:
            bounds = np.asarray(self.bounds_xy, dtype=float) if np.size(self.bounds_xy) == 4 else None
            if bounds is None or not np.isfinite(bounds).all() or np.any(bounds.reshape(2, 2)[1] <= bounds.reshape(2, 2)[0]):
                raise ParameterError(
                    f"bounds_xy {self.bounds_xy!r}; expected [[xmin, ymin], [xmax, ymax]] with finite numbers and min < max"
                )
        if self.keep_pieces not in ("largest", "all"):
            raise ParameterError(f"keep_pieces {self.keep_pieces!r}; expected 'largest' or 'all'")
        if self.region not in REGIONS:
            raise ParameterError(f"region {self.region!r}; expected one of {', '.join(REGIONS)}")
        if self.region == "sealed" and isinstance(self.layers, UniformSpacing):
            raise ParameterError(f"layers {self.layers!r} with region 'sealed'; the sealed region takes a layer "
                                 "count per air gap (--layers N or graded layers), not a spacing")
        if len(self.surface_names) != 2 or len(set(self.surface_names)) != 2 or "lateral" in self.surface_names:
            raise ParameterError(f"surface names {self.surface_names!r}; expected two different names other than 'lateral'")


# --------------------------------------------------------------------------- problem 2

@dataclass(frozen=True)
class TissueSettings(MeshSettings):
    """Problem 2: the tissue layer between a face and its virtual (bone) surface.

    The fields of :class:`MeshSettings` with the tissue layer's defaults: a
    5 mm grid (about the paper's face model on the NIOSH face crop), 1 mm
    layers (the paper), face sets ``bone`` and ``skin``, and cells beyond
    Fluent skewness 0.94, aspect ratio 300 or squish 0.95 left out (a finite
    element model is only as good as its worst elements, and the worst ones
    sit on cliffs at the edge of a cropped face). Also:

    Attributes
    ----------
    method : {"smooth", "paper"}
        Virtual-surface interpolation: a thin-plate spline or the paper's
        Delaunay interpolation.
    offset : {"z", "normal"}
        Depths applied along -z (the paper) or along the skin normal.
    tissue_region : {"landmarks", "whole"}
        Where the layer is: the landmarks' hull grown by ``region_margin_mm``
        (the depth tapers to zero across the margin; :mod:`mesher.tissue_region`),
        or the whole face (depths extrapolated everywhere).
    region_margin_mm : float
        Width of that taper (mm).
    region_added, region_removed : tuple of int
        Triangles of the face as read painted into and out of the landmarks'
        region (:func:`mesher.tissue_region.painted_region`; the application's
        brush); sorted, without repeats. Not used with ``tissue_region`` "whole".
    """

    grid_mm: float = _grid(5.0)
    layers: object = setting(factory=lambda: UniformSpacing(1.0), help="node distribution along the columns",
                             gui="Layers")
    surface_names: tuple = setting(TISSUE_SURFACE_NAMES, help="names of the boundary sets (bone, skin)")
    max_cell_skewness: float | None = _limit(CFD_MAX_SKEWNESS, "--max-cell-skewness", "S", "equiangle skewness")
    max_aspect_ratio: float | None = _limit(CFD_MAX_ASPECT_RATIO, "--max-aspect-ratio", "A", "aspect ratio")
    max_squish: float | None = _limit(CFD_MAX_SQUISH, "--max-squish", "Q", "squish")
    method: str = setting("smooth", flag="--method", choices=METHODS, gui="Interpolation",
                          help="virtual surface: the paper's Delaunay interpolation or a thin-plate spline")
    offset: str = setting("z", flag="--offset", choices=OFFSETS, gui="Offset",
                          help="apply depths along -z (the paper) or along the skin normal")
    tissue_region: str = setting("landmarks", flag="--tissue-region", choices=TISSUE_REGIONS, gui="Tissue region",
                                 help="the layer under the landmarks' hull and a margin, or under the whole face")
    region_margin_mm: float = setting(REGION_MARGIN_MM, flag="--region-margin", metavar="MM", parse="positive_float",
                                      gui="Region margin", unit="mm",
                                      help="the depth tapers to zero over this margin around the landmarks' hull")
    region_added: tuple = setting((), help="face triangles painted into the landmarks' region")
    region_removed: tuple = setting((), help="face triangles painted out of the landmarks' region")
    region: str = setting("between", help="the tissue layer is all the volume between bone and skin")

    def __post_init__(self):
        super().__post_init__()
        for name in ("region_added", "region_removed"):
            value = getattr(self, name)
            try:
                array = np.asarray(value if value is not None else (), dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                array = np.array([np.nan])
            if not (np.isfinite(array).all() and (array == np.round(array)).all() and (array >= 0).all()):
                raise ParameterError(f"{name.replace('_', ' ')} {value!r}; expected a list of triangle indices (>= 0)")
            object.__setattr__(self, name, tuple(int(v) for v in np.unique(array.astype(np.int64))))
        if self.method not in METHODS or self.offset not in OFFSETS:
            raise ParameterError(f"method {self.method!r}, offset {self.offset!r}; expected one of {METHODS} and {OFFSETS}")
        if self.tissue_region not in TISSUE_REGIONS:
            raise ParameterError(f"tissue region {self.tissue_region!r}; expected one of {', '.join(TISSUE_REGIONS)}")
        _check_positive(self, ("region_margin_mm",))
        if self.region != "between":
            raise ParameterError(f"region {self.region!r}; the tissue layer is the whole volume between bone and skin ('between')")
        if tuple(self.surface_names) != TISSUE_SURFACE_NAMES:
            raise ParameterError(f"surface names {self.surface_names!r}; the tissue layer's are {TISSUE_SURFACE_NAMES}")

    def as_dict(self) -> dict:
        """As :meth:`_Settings.as_dict`, without the painted triangles when there are
        none (the dict, and so sessions, reports and batch hashes, as before painting)."""
        data = super().as_dict()
        for name in ("region_added", "region_removed"):
            if not data[name]:
                del data[name]
        return data

    @classmethod
    def from_dict(cls, data: dict, where: str = "settings"):
        """As :meth:`_Settings.from_dict`; a full dict written before the tissue
        region existed (it has ``offset`` but no ``tissue_region``) meshed the
        whole face, and rebuilds so."""
        if isinstance(data, dict) and "offset" in data and "tissue_region" not in data:
            data = {**data, "tissue_region": "whole"}
        return super().from_dict(data, where)

    def region_margin(self) -> float | None:
        """The margin of the landmarks' region (mm), or None for the whole face."""
        return self.region_margin_mm if self.tissue_region == "landmarks" else None

    def region_paint(self) -> tuple:
        """(added, removed) triangles of the painted region; empty for the whole face."""
        return (self.region_added, self.region_removed) if self.tissue_region == "landmarks" else ((), ())


# --------------------------------------------------------------------------- the CFD stack

@dataclass(frozen=True)
class CfdSettings(_Settings):
    """Everything that decides the three-zone CFD mesh.

    Attributes
    ----------
    grid_mm, refine_mm : float
        Segment K's base cell and the cell where the respirator projects
        (``grid_mm / 2**k``; None: uniform).
    bounds_xy : (2, 2) array_like, optional
        Segment K as ``[[xmin, ymin], [xmax, ymax]]`` (local frame).
    size_xy : (2,) float, optional
        Segment K's size, centred on the respirator's footprint (the paper:
        232 x 251 mm). Used when ``bounds_xy`` is None.
    margin_mm : float
        Without bounds or size: the respirator's footprint grown by this.
    exterior_distance_mm : float
        Exterior plane this far above the highest point of head and
        respirator over Segment K.
    domain_depth_mm : float, optional
        Columns whose head lies deeper than this below the exterior are left
        out: the paper trims its headform to a domain 160 mm deep along z.
    gap_layers, wall_layers : int
        Layers of each air slot below a wall (zone I) and of each wall slot
        (zone II).
    outside_layers : UniformCount, UniformSpacing or Graded
        The top slot (zone III); its count is fixed by the rule.
    max_walls : int
        Wall slots (2 for a mask with a sealing lip under its cup).
    respirator_thickness_mm : float
        Wall thickness when the respirator is an open surface.
    min_gap_mm, min_wall_mm : float
        Thinner air gaps join walls or make contact; thinner walls are widened.
    blend_mm : float
        Distance over which virtual interfaces go from the respirator's
        heights to the far field, where all layers of a column are equal, and
        over which zone III's boundary layers blend into uniform layers.
    min_layer_mm : float
        No layer of a virtual slot is thinner than this.
    max_wall_slope : float, optional
        The respirator's interfaces are lowered where they are steeper
        (|dz/dxy| along a base edge, 5 is about 79 degrees) so that no
        base edge is: a cup side standing nearly vertical along z otherwise
        gives sliver cells that every check rejects, and on fine grids their
        ring cuts the deadspace off (see :mod:`mesher.slope_limit`). None:
        the walls as found.
    smoothing : Smoothing
    max_slope : float
        Base triangles on which the head is steeper (|dz/dxy|) are left out.
    min_component_cells : int
    keep_pieces : {"largest", "all"}
    repair : bool
        Leave out the columns whose cells checkMesh would reject, or that
        fail one of the Fluent limits below.
    max_skewness, max_aspect_ratio, max_squish : float, optional
        Fluent limits the repair holds every cell to (None: not checked).
    zone_names : (str, str, str)
        Deadspace, medium, outside.
    frame : "input", "pca", Frame or (3,) axis
        The projection frame, turned so +z points from the head to the respirator.
    """

    grid_mm: float = _grid(4.0)
    refine_mm: float | None = _refine(2.0, "the respirator")
    bounds_xy: object = setting(None, help="Segment K [[xmin, ymin], [xmax, ymax]] (local frame)")
    size_xy: object = setting(None, help="Segment K size, centred on the respirator (mm)")
    margin_mm: float = setting(30.0, flag="--margin", metavar="MM", parse="positive_float", unit="mm",
                               help="without --size: the respirator's footprint grown by this")
    exterior_distance_mm: float = setting(40.0, flag="--exterior-distance", metavar="MM", parse="positive_float",
                                          unit="mm", gui="Exterior distance",
                                          help="exterior plane this far above the highest point")
    domain_depth_mm: float | None = setting(None, flag="--domain-depth", metavar="MM", parse="positive_float",
                                            unit="mm",
                                            help="leave out columns whose head is deeper than this below the exterior (paper: 160)")
    gap_layers: int = setting(5, flag="--gap-layers", metavar="N", parse="positive_int", gui="Air gap layers",
                              help="layers of each air gap below a wall")
    wall_layers: int = setting(1, flag="--wall-layers", metavar="N", parse="positive_int", gui="Medium layers",
                               help="layers across the medium")
    outside_layers: object = setting(factory=lambda: Graded(0.5, 1.0, 26, "bottom", 6),
                                     help="layers of the outside air")
    max_walls: int = setting(2, flag="--max-walls", metavar="N", parse="positive_int",
                             help="walls one column can hold, counted from the top (lip and cup)")
    respirator_thickness_mm: float = setting(3.0, flag="--thickness", metavar="MM", parse="positive_float", unit="mm",
                                             gui="Open wall thickness",
                                             help="wall thickness of an open respirator surface")
    min_gap_mm: float = setting(MIN_AIR_GAP_MM, help="thinner air gaps join walls or make contact")
    min_wall_mm: float = setting(MIN_WALL_MM, help="thinner walls are widened")
    blend_mm: float = setting(20.0, help="distance over which virtual interfaces blend to the far field")
    min_layer_mm: float = setting(MIN_LAYER_MM, help="no layer of a virtual slot is thinner")
    max_wall_slope: float | None = setting(MAX_WALL_SLOPE, flag="--max-wall-slope", metavar="S", parse="positive_float",
                                           help="lower the respirator where it is steeper than |dz/dxy| = S along z "
                                                "(5 is about 79 degrees): nearly vertical cup sides otherwise give "
                                                "sliver cells")
    smoothing: Smoothing = setting(factory=lambda: Smoothing(0, vertical=False), help="Taubin smoothing along z")
    max_slope: float = setting(MAX_SLOPE, help="base triangles on which the head is steeper are left out")
    min_component_cells: int = setting(8, help="pieces with fewer base triangles are left out")
    keep_pieces: str = _keep_pieces()
    repair: bool = setting(True, help="leave out the cells checkMesh or the Fluent limits reject")
    max_skewness: float | None = _limit(CFD_MAX_SKEWNESS, "--max-cell-skewness", "S", "equiangle skewness")
    max_aspect_ratio: float | None = _limit(CFD_MAX_ASPECT_RATIO, "--max-aspect-ratio", "A", "aspect ratio")
    max_squish: float | None = _limit(CFD_MAX_SQUISH, "--max-squish", "Q", "squish")
    zone_names: tuple = setting(("deadspace", "medium", "outside"), help="deadspace, medium, outside")
    frame: object = setting("input", help="projection frame")

    def __post_init__(self):
        refinement_levels(self.grid_mm, self.refine_mm)
        _check_positive(self, ("margin_mm", "respirator_thickness_mm", "min_gap_mm", "min_wall_mm", "blend_mm",
                               "min_layer_mm", "max_slope", "exterior_distance_mm"))
        _check_positive(self, ("domain_depth_mm", "max_skewness", "max_aspect_ratio", "max_squish", "max_wall_slope"),
                        allow_none=("domain_depth_mm", "max_skewness", "max_aspect_ratio", "max_squish", "max_wall_slope"))
        for name in ("gap_layers", "wall_layers"):
            UniformCount(getattr(self, name))
        if not isinstance(self.outside_layers, tuple(LAYER_RULES.values())):
            raise ParameterError(f"outside layers {self.outside_layers!r}; expected UniformCount, UniformSpacing or Graded")
        if self.keep_pieces not in ("largest", "all"):
            raise ParameterError(f"keep_pieces {self.keep_pieces!r}; expected 'largest' or 'all'")
        if len(self.zone_names) != 3 or len(set(self.zone_names)) != 3:
            raise ParameterError(f"zone names {self.zone_names!r}; expected three different names")
        if self.size_xy is not None:
            size = np.asarray(self.size_xy, dtype=float).ravel()
            if size.shape != (2,) or not np.all(np.isfinite(size) & (size > 0)):
                raise ParameterError(f"Segment K size {self.size_xy!r}; expected two positive numbers (mm)")

    def repair_limits(self):
        """What the repair rejects (see :mod:`mesher.repair`)."""
        from .repair import RepairLimits

        return RepairLimits(skewness=self.max_skewness, aspect_ratio=self.max_aspect_ratio, squish=self.max_squish)


def paper_settings(**overrides) -> CfdSettings:
    """The paper's configuration (section 3), with the footprint sizes that nest.

    Segment K 232 x 251 mm centred on the respirator, 2 mm cells where the
    respirator projects and 4 mm elsewhere (the paper's 5 mm is not a
    power-of-two multiple of 2 mm, which the conforming quadtree needs), zone I
    5 layers per air slot, zone II 1 layer, zone III 6 x 0.5 mm then 20 layers,
    and a domain 160 mm deep along z.
    """
    base = dict(grid_mm=4.0, refine_mm=2.0, size_xy=(232.0, 251.0), gap_layers=5, wall_layers=1,
                outside_layers=Graded(0.5, 1.0, 26, "bottom", 6), domain_depth_mm=160.0)
    base.update(overrides)
    return CfdSettings(**base)


# --------------------------------------------------------------------------- contact (application 2)

@dataclass(frozen=True)
class ContactSettings(_Settings):
    """The respirator-to-face contact model (:mod:`mesher.contact`), besides its tissue mesh.

    Attributes
    ----------
    press_mm, force_n : float, optional
        Exactly one: move the respirator this far along -z (mm; default 2),
        or until it presses with this total force (N).
    youngs_kpa, poisson : float
        Small-strain constants of the neo-Hookean tissue (kPa; default Wei et
        al. 2021, see :mod:`mesher.contact.material`).
    penalty_mpa_per_mm : float, optional
        Contact penalty (slope of pressure over overclosure, MPa/mm); None:
        50 times the tissue's Young's modulus per mm.
    crop_mm : float
        The respirator is cut to what faces the skin within the press depth plus this (mm).
    max_overlap_mm : float
        Parts of the placed respirator deeper than this inside the skin (along z)
        are folded onto it (a flange or sealing lip folds onto the face when
        worn); the rest is lifted to just touch the skin.
    seal_thickness_mm : float
        Thickness of the rigid layer of wedges behind the seal surface.
    contact_type : {"surface", "node"}
        CalculiX's surface-to-surface or node-to-surface contact
        (see :data:`mesher.contact.calculix.CONTACT_TYPES`).
    """

    press_mm: float | None = setting(2.0, flag="--press", metavar="MM", parse="positive_float", unit="mm",
                                     help="move the respirator this far towards the face (along -z)")
    force_n: float | None = setting(None, flag="--force", metavar="N", parse="positive_float", unit="N",
                                    help="press the respirator towards the face with this total force")
    youngs_kpa: float = setting(TISSUE_YOUNGS_MPA * 1e3, flag="--youngs", metavar="KPA", parse="positive_float", unit="kPa",
                                help="tissue Young's modulus (neo-Hookean; Wei et al. 2021, facial soft tissue in vivo)")
    poisson: float = setting(TISSUE_POISSON, flag="--poisson", metavar="V", parse="positive_float",
                             help="tissue Poisson's ratio, below 0.5")
    penalty_mpa_per_mm: float | None = setting(None, flag="--penalty", metavar="MPA_PER_MM", parse="positive_float",
                                               help="contact penalty stiffness; off = 50 x Young's modulus per mm")
    crop_mm: float = setting(2.0, flag="--crop", metavar="MM", parse="positive_float", unit="mm",
                             help="keep the respirator's skin side within the press depth plus this")
    max_overlap_mm: float = setting(1.0, flag="--max-overlap", metavar="MM", parse="positive_float", unit="mm",
                                    help="fold parts of the placed respirator deeper inside the skin onto it; "
                                         "lift the rest to just touching")
    seal_thickness_mm: float = setting(1.0, help="thickness of the rigid layer behind the seal (mm)")
    contact_type: str = setting("surface", flag="--contact-type", choices=("surface", "node"),
                                help="CalculiX contact: surface to surface (robust; its nodal pressures "
                                     "overestimate the force where the contact is narrow) or node to surface "
                                     "(pressures that add up to the force; fails on knife-edge seals)")

    def __post_init__(self):
        if (self.press_mm is None) == (self.force_n is None):
            raise ParameterError(f"press depth {self.press_mm!r} mm and force {self.force_n!r} N; "
                                 "expected exactly one of them (--press MM or --force N)")
        _check_positive(self, ("press_mm", "force_n", "penalty_mpa_per_mm"), allow_none=("press_mm", "force_n",
                                                                                       "penalty_mpa_per_mm"))
        _check_positive(self, ("youngs_kpa", "poisson", "crop_mm", "max_overlap_mm", "seal_thickness_mm"))
        if self.contact_type not in ("surface", "node"):
            raise ParameterError(f"contact type {self.contact_type!r}; expected surface or node")
        if not self.poisson < 0.5:
            raise ParameterError(f"Poisson's ratio {self.poisson!r}; expected below 0.5")

    def material(self):
        """The tissue's :class:`~mesher.contact.material.NeoHookean` constants."""
        from .contact.material import NeoHookean

        return NeoHookean.from_youngs(self.youngs_kpa * 1e-3, self.poisson)

    def penalty(self) -> float:
        """The contact penalty (MPa/mm)."""
        return self.penalty_mpa_per_mm if self.penalty_mpa_per_mm is not None else 50.0 * self.youngs_kpa * 1e-3


#: The settings type of each problem (session modes and commands).
SETTINGS_TYPES = {"two-surfaces": MeshSettings, "tissue": TissueSettings, "cfd": CfdSettings}
