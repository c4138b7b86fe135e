"""Landmarks on a surface: the data model, and landmarks snapped onto a surface.

A :class:`Landmark` lives on a triangle of a surface (triangle id and
barycentric coordinates), so it always lies exactly on the surface; its
position is derived from those. A :class:`LandmarkSet` is an immutable, ordered
collection with unique names; every edit returns a new set, which is what an
undo stack needs (keep the old set, show the new one).

Depths are soft-tissue thicknesses in mm: the distance from the skin point down
to the bone (the virtual surface) along the chosen offset direction. Closest points and
points from barycentric coordinates are :mod:`mesher.surface_points`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, SurfaceError
from .surface import Surface
from .surface_points import point_from_barycentric, snap_to_surface
from .tolerances import LANDMARK_SNAP_MM, MAX_TISSUE_DEPTH_MM


#: Accepted values of :attr:`Landmark.side`.
SIDES = (None, "L", "R")


def _vector3(value, what: str) -> np.ndarray:
    array = np.array(value, dtype=np.float64).reshape(-1)
    if array.shape != (3,):
        raise ParameterError(f"{what} has {array.size} values; expected 3")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Landmark:
    """One landmark on a surface.

    Attributes
    ----------
    name : str
        Unique within its set, e.g. ``"Glabella"`` or ``"Gonion L"``.
    code : str
        Landmark code used to look up depth tables (e.g. ``"g"``).
    triangle : int
        Index of the surface triangle the landmark lies on.
    barycentric : (3,) float64
        Barycentric coordinates in that triangle (non-negative, sum 1).
    position : (3,) float64
        Point on the surface (mm): ``barycentric @ points[triangles[triangle]]``.
    depth_mm : float
        Soft-tissue depth (mm), finite and non-negative.
    sd_mm : float or None
        Standard deviation of the depth (mm), if known.
    source : str
        Where the depth came from: a table name, or ``"user"``.
    side : {"L", "R", None}
        Side of a bilateral landmark.
    """

    name: str
    code: str
    triangle: int
    barycentric: np.ndarray
    position: np.ndarray
    depth_mm: float
    sd_mm: float | None = None
    source: str = "user"
    side: str | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError(f"landmark name {self.name!r}: expected a non-empty string")
        object.__setattr__(self, "code", str(self.code) if self.code not in (None, "") else self.name)
        object.__setattr__(self, "triangle", int(self.triangle))
        object.__setattr__(self, "barycentric", _vector3(self.barycentric, f"landmark {self.name}: barycentric"))
        object.__setattr__(self, "position", _vector3(self.position, f"landmark {self.name}: position"))
        object.__setattr__(self, "depth_mm", _check_depth(self.depth_mm, self.name, "depth"))
        if self.sd_mm is not None:
            object.__setattr__(self, "sd_mm", _check_depth(self.sd_mm, self.name, "SD"))
        if self.side not in SIDES:
            raise ParameterError(f"landmark {self.name}: side {self.side!r}; expected 'L', 'R' or None")
        if not np.isfinite(self.position).all():
            raise ParameterError(f"landmark {self.name}: position {self.position} is not finite")

    def __eq__(self, other):
        if not isinstance(other, Landmark):
            return NotImplemented
        return (
            (self.name, self.code, self.triangle, self.depth_mm, self.sd_mm, self.source, self.side)
            == (other.name, other.code, other.triangle, other.depth_mm, other.sd_mm, other.source, other.side)
            and np.array_equal(self.barycentric, other.barycentric)
            and np.array_equal(self.position, other.position)
        )

    __hash__ = None

    def replace(self, **changes) -> "Landmark":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """JSON-ready dict; floats keep all their digits (``repr`` round trip)."""
        return {
            "name": self.name,
            "code": self.code,
            "triangle": self.triangle,
            "barycentric": [float(v) for v in self.barycentric],
            "position": [float(v) for v in self.position],
            "depth_mm": self.depth_mm,
            "sd_mm": self.sd_mm,
            "source": self.source,
            "side": self.side,
        }


def _check_depth(value, name: str, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"landmark {name}: {what} {value!r} is not a number; expected mm") from None
    if not math.isfinite(number):
        raise ParameterError(f"landmark {name}: {what} is {number}; expected a finite number of mm")
    if number < 0:
        raise ParameterError(f"landmark {name}: {what} is {number:g} mm; expected 0 mm or more")
    if what == "depth" and number > MAX_TISSUE_DEPTH_MM:
        raise ParameterError(f"landmark {name}: depth {number:g} mm; facial soft tissue is at most "
                             f"{MAX_TISSUE_DEPTH_MM:g} mm deep (a slip, e.g. 500 for 5.00?)")
    return number


def landmark_on_surface(surface: Surface, name: str, triangle: int, barycentric, depth_mm: float,
                        code: str | None = None, sd_mm: float | None = None, source: str = "user",
                        side: str | None = None, exact: bool = False) -> Landmark:
    """Build a landmark at a triangle and barycentric coordinates of ``surface``.

    The barycentric coordinates are clipped to the triangle and renormalised
    (unless ``exact``), and the position computed from them, so the landmark
    lies on the surface. ``exact`` keeps stored coordinates bit for bit (a
    second renormalisation could change their last bits); they must then be
    non-negative and sum to 1 within 1e-9.

    Raises
    ------
    ParameterError
        Triangle index out of range or barycentric coordinates not finite.
    """
    triangle = int(triangle)
    if not 0 <= triangle < surface.n_triangles:
        raise ParameterError(
            f"landmark {name}: triangle {triangle} is outside the surface {surface.name} "
            f"(it has {surface.n_triangles} triangles)"
        )
    bary = np.asarray(barycentric, dtype=np.float64).reshape(3)
    if not np.isfinite(bary).all():
        raise ParameterError(f"landmark {name}: barycentric coordinates {bary} are not finite")
    if exact:
        if (bary < 0).any() or abs(bary.sum() - 1.0) > 1e-9:
            raise ParameterError(
                f"landmark {name}: barycentric coordinates {bary} are not in the triangle "
                "(expected non-negative numbers that sum to 1)"
            )
    else:
        bary = np.clip(bary, 0.0, None)
        total = bary.sum()
        bary = bary / total if total > 0 else np.full(3, 1.0 / 3.0)
    position = point_from_barycentric(surface, np.array([triangle]), bary[None])[0]
    return Landmark(name, code or name, triangle, bary, position, depth_mm, sd_mm, source, side)


@dataclass(frozen=True)
class LandmarkSet:
    """An ordered set of landmarks with unique names; edits return new sets.

    Attributes
    ----------
    landmarks : tuple of Landmark
    """

    landmarks: tuple = ()

    def __post_init__(self):
        landmarks = tuple(self.landmarks)
        for item in landmarks:
            if not isinstance(item, Landmark):
                raise ParameterError(f"a landmark set holds {type(item).__name__}; expected Landmark")
        names = [item.name for item in landmarks]
        seen, duplicates = set(), []
        for name in names:
            if name in seen and name not in duplicates:
                duplicates.append(name)
            seen.add(name)
        if duplicates:
            raise ParameterError(
                f"duplicate landmark names: {', '.join(duplicates)}; expected each name once"
            )
        object.__setattr__(self, "landmarks", landmarks)

    def __len__(self) -> int:
        return len(self.landmarks)

    def __iter__(self):
        return iter(self.landmarks)

    def __contains__(self, name) -> bool:
        return any(item.name == name for item in self.landmarks)

    @property
    def names(self) -> tuple:
        return tuple(item.name for item in self.landmarks)

    @property
    def positions(self) -> np.ndarray:
        """(p, 3) float64: landmark positions (mm)."""
        if not self.landmarks:
            return np.zeros((0, 3))
        return np.array([item.position for item in self.landmarks])

    @property
    def depths(self) -> np.ndarray:
        """(p,) float64: depths (mm)."""
        return np.array([item.depth_mm for item in self.landmarks], dtype=np.float64)

    def by_name(self, name: str) -> Landmark:
        for item in self.landmarks:
            if item.name == name:
                return item
        raise ParameterError(f"no landmark named {name!r}; the set has: {', '.join(self.names) or 'none'}")

    def _index(self, name: str) -> int:
        for i, item in enumerate(self.landmarks):
            if item.name == name:
                return i
        raise ParameterError(f"no landmark named {name!r}; the set has: {', '.join(self.names) or 'none'}")

    def _with(self, index: int, landmark: Landmark) -> "LandmarkSet":
        items = list(self.landmarks)
        items[index] = landmark
        return LandmarkSet(tuple(items))

    def added(self, landmark: Landmark) -> "LandmarkSet":
        """A set with ``landmark`` appended (its name must be new)."""
        return LandmarkSet(self.landmarks + (landmark,))

    def placed(self, name: str, surface: Surface, triangle: int, barycentric, depth_mm: float | None = None,
               code: str | None = None, sd_mm: float | None = None, source: str = "user",
               side: str | None = None) -> "LandmarkSet":
        """Place ``name`` at a triangle and barycentric coordinates of ``surface``.

        A new name is appended (``depth_mm`` required). Re-placing an existing
        name moves it and replaces whichever of depth, code, SD, source, side
        are given; the others are kept.
        """
        if name in self:
            old = self.by_name(name)
            landmark = landmark_on_surface(
                surface, name, triangle, barycentric,
                old.depth_mm if depth_mm is None else depth_mm,
                code=old.code if code is None else code,
                sd_mm=old.sd_mm if sd_mm is None else sd_mm,
                source=old.source if depth_mm is None else source,
                side=old.side if side is None else side,
            )
            return self._with(self._index(name), landmark)
        if depth_mm is None:
            raise ParameterError(f"landmark {name}: a new landmark needs a depth (mm)")
        return self.added(landmark_on_surface(surface, name, triangle, barycentric, depth_mm,
                                              code=code, sd_mm=sd_mm, source=source, side=side))

    def moved(self, name: str, surface: Surface, triangle: int, barycentric) -> "LandmarkSet":
        """Move ``name`` to a new triangle and barycentric coordinates; the rest is kept."""
        old = self.by_name(name)
        landmark = landmark_on_surface(surface, name, triangle, barycentric, old.depth_mm,
                                       old.code, old.sd_mm, old.source, old.side)
        return self._with(self._index(name), landmark)

    def moved_to_point(self, name: str, surface: Surface, point) -> "LandmarkSet":
        """Move ``name`` to the surface point closest to ``point`` (mm)."""
        tri, bary, _, _ = snap_to_surface(surface, np.asarray(point, dtype=np.float64).reshape(1, 3))
        return self.moved(name, surface, tri[0], bary[0])

    def removed(self, name: str) -> "LandmarkSet":
        index = self._index(name)
        return LandmarkSet(self.landmarks[:index] + self.landmarks[index + 1:])

    def with_depth(self, name: str, depth_mm: float, sd_mm: float | None = None,
                   source: str = "user") -> "LandmarkSet":
        """Set the depth of ``name`` (source ``"user"`` unless given); SD kept unless given."""
        old = self.by_name(name)
        landmark = old.replace(depth_mm=depth_mm, source=source,
                               sd_mm=old.sd_mm if sd_mm is None else sd_mm)
        return self._with(self._index(name), landmark)

    def updated(self, landmark: Landmark) -> "LandmarkSet":
        """A set with the landmark of the same name replaced by ``landmark``."""
        return self._with(self._index(landmark.name), landmark)

    def renamed(self, name: str, new_name: str) -> "LandmarkSet":
        return self._with(self._index(name), self.by_name(name).replace(name=new_name))

    def check_surface(self, surface: Surface) -> None:
        """Raise unless every landmark's triangle exists on ``surface`` and its
        position is the one its barycentric coordinates give there."""
        if not self.landmarks:
            return
        tri = np.array([item.triangle for item in self.landmarks])
        bad = (tri < 0) | (tri >= surface.n_triangles)
        if bad.any():
            name = self.landmarks[int(np.flatnonzero(bad)[0])].name
            raise SurfaceError(
                f"landmark {name} lies on triangle {tri[bad][0]} but {surface.name} has "
                f"{surface.n_triangles} triangles; the landmarks belong to another surface"
            )
        rebuilt = point_from_barycentric(surface, tri, np.array([item.barycentric for item in self.landmarks]))
        gap = np.linalg.norm(rebuilt - self.positions, axis=1)
        if gap.max() > LANDMARK_SNAP_MM:
            worst = int(np.argmax(gap))
            raise SurfaceError(
                f"landmark {self.landmarks[worst].name} is {gap[worst]:.3g} mm away from its triangle "
                f"on {surface.name}; the landmarks belong to another surface"
            )

    def as_list(self) -> list:
        return [item.as_dict() for item in self.landmarks]

    @classmethod
    def from_list(cls, items, surface: Surface | None = None, where: str = "landmarks") -> "LandmarkSet":
        """Rebuild a set from :meth:`as_list` output.

        With ``surface``, positions are recomputed from triangle and barycentric
        coordinates (bit for bit as when they were placed), and a landmark whose
        stored position disagrees by more than :data:`LANDMARK_SNAP_MM` is an error.
        """
        if not isinstance(items, list):
            raise ParameterError(f"{where}: landmarks are {type(items).__name__}; expected a list")
        out = []
        for i, item in enumerate(items):
            if not isinstance(item, dict):
                raise ParameterError(f"{where}: landmark {i} is {type(item).__name__}; expected an object")
            missing = [k for k in ("name", "triangle", "barycentric", "depth_mm") if k not in item]
            if missing:
                raise ParameterError(f"{where}: landmark {i} lacks {', '.join(missing)}")
            try:
                if surface is not None:
                    landmark = landmark_on_surface(
                        surface, item["name"], item["triangle"], item["barycentric"], item["depth_mm"],
                        code=item.get("code"), sd_mm=item.get("sd_mm"), source=item.get("source", "user"),
                        side=item.get("side"), exact=True,
                    )
                    if "position" in item:
                        gap = float(np.linalg.norm(landmark.position - _vector3(item["position"], "position")))
                        if gap > LANDMARK_SNAP_MM:
                            raise SurfaceError(
                                f"{where}: landmark {item['name']} is stored at a point {gap:.3g} mm from "
                                f"its triangle on {surface.name}; the landmarks belong to another surface"
                            )
                else:
                    landmark = Landmark(
                        item["name"], item.get("code"), item["triangle"], item["barycentric"],
                        item["position"], item["depth_mm"], item.get("sd_mm"), item.get("source", "user"),
                        item.get("side"),
                    )
            except (TypeError, KeyError, ValueError) as exc:
                if isinstance(exc, (ParameterError, SurfaceError)):
                    raise
                raise ParameterError(f"{where}: landmark {i} is malformed ({exc})") from None
            out.append(landmark)
        return cls(tuple(out))


def snap_landmarks(surface: Surface, names, points, depths, codes=None, sd=None, sources=None,
                   sides=None, max_distance_mm: float = LANDMARK_SNAP_MM, where: str = "landmarks") -> LandmarkSet:
    """Snap named points onto ``surface`` and build a :class:`LandmarkSet`.

    Parameters
    ----------
    names : sequence of str, length p
    points : (p, 3) array_like of float (mm)
    depths : (p,) array_like of float (mm)
    codes, sd, sources, sides : sequences of length p, optional
    max_distance_mm : float
        A point farther than this from the surface is an error.

    Raises
    ------
    SurfaceError
        A point is farther than ``max_distance_mm`` from the surface.
    ParameterError
        Duplicate names, NaN or negative depths.
    """
    names = list(names)
    p = len(names)
    points = np.asarray(points, dtype=np.float64).reshape(p, 3)
    # Beyond this the squared distances of the snap overflow; such a point is on no surface.
    wild = np.flatnonzero(~(np.abs(points) <= 1e9).all(axis=1))
    if len(wild):
        raise SurfaceError(
            f"{where}: landmark {names[wild[0]]} at {points[wild[0]].tolist()} is not a finite point within "
            f"1e9 mm; expected a point on {surface.name}"
        )
    tri, bary, _, dist = snap_to_surface(surface, points)
    far = np.flatnonzero(dist > max_distance_mm)
    if len(far):
        listing = ", ".join(f"{names[i]} ({dist[i]:.3g} mm)" for i in far[:5])
        raise SurfaceError(
            f"{where}: {len(far)} of {p} landmarks are off the surface {surface.name}: {listing}; "
            f"expected each within {max_distance_mm:g} mm (wrong surface or other units?)"
        )
    codes = codes or [None] * p
    sd = sd or [None] * p
    sources = sources or ["user"] * p
    sides = sides or [None] * p
    return LandmarkSet(tuple(
        landmark_on_surface(surface, names[i], tri[i], bary[i], depths[i], code=codes[i], sd_mm=sd[i],
                            source=sources[i], side=sides[i])
        for i in range(p)
    ))
