"""The built-in demo case: a synthetic face and a respirator-like cup over it.

Both are made here from formulas (no scanned data), deterministically, so the
committed files ``assets/demo/face.stl`` and ``assets/demo/cup.stl`` can be
regenerated bit for bit with ``python -m mesher.demo assets/demo``.

Frame and units as the real data: mm, +x lateral, +y superior, +z anterior.

- The face is an **open** height field ``z = face_height(x, y)`` over an
  ellipse of 150 x 200 mm: an ellipsoid cap with a nose, eye sockets, brows,
  cheeks, lips and a chin. The nose tip is the highest point, at about
  (0, 0, 0). Every ray along +z inside the ellipse meets it once.
- The cup is a **closed** shell 2.5 mm thick over the nose and mouth: an inner
  dome, the same dome offset 2.5 mm along its normal, and a rim strip joining
  their boundaries. Its rim follows the face with a gap that varies from about
  -0.8 mm (the rim dips into the skin over the chin, a quarter of the rim) to
  +4.8 mm (floating over the nose bridge), like the real pair in
  ``../shared/data``. Inside its footprint every ray along +z meets it twice:
  the inner wall (or the rim strip), then the outer wall.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InternalError
from .surface import Surface, surface_from_arrays
from .surface_io import write_surface


@dataclass(frozen=True)
class Bump:
    """An anisotropic Gaussian added to the face height (mm).

    ``height * exp(-dx^2 / (2 sx^2) - dy^2 / (2 sy^2))`` with ``sy`` taken
    as ``sy_up`` above the centre and ``sy_down`` below it.
    """

    x: float
    y: float
    height: float
    sx: float
    sy_up: float
    sy_down: float


#: Features of the demo face (centre mm, height mm, widths mm); mirrored in x
#: where paired.
FACE_BUMPS = (
    Bump(0.0, 2.0, 24.0, 8.5, 26.0, 7.0),      # nose: long ridge above, steep below
    Bump(0.0, -9.0, 5.0, 13.0, 4.0, 4.0),      # nostril wings
    Bump(32.0, 36.0, -9.0, 12.0, 9.0, 9.0),    # eye sockets
    Bump(28.0, 52.0, 4.0, 16.0, 5.0, 5.0),     # brow ridges
    Bump(40.0, -8.0, 6.0, 17.0, 18.0, 18.0),   # cheeks
    Bump(0.0, -33.0, 5.0, 17.0, 5.0, 6.0),     # lips
    Bump(0.0, -43.0, -2.5, 14.0, 3.0, 3.0),    # groove under the lower lip
    Bump(0.0, -70.0, 8.0, 15.0, 10.0, 12.0),   # chin
)

#: Face outline: ellipse semi-axes (mm) and the y of its centre.
FACE_SEMI_AXES_MM = (75.0, 100.0)
FACE_CENTER_Y_MM = -10.0
#: Rings of the face's disk mesh (6 * n^2 triangles).
FACE_RINGS = 30

#: Cup footprint (inner rim) ellipse: semi-axes (mm) and centre (mm).
CUP_SEMI_AXES_MM = (46.0, 56.0)
CUP_CENTER_MM = (0.0, -20.0)
CUP_RINGS = 20
#: Height of the cup's dome above its rim at the centre (mm).
CUP_DOME_MM = 46.0
#: Wall thickness (mm), along the inner wall's normal.
CUP_WALL_MM = 2.5
#: Rim gap to the face (mm): GAP_MEAN - GAP_SWING * cos(angle - GAP_ANGLE);
#: negative where the rim dips into the skin (a quarter of the rim, at the chin).
CUP_GAP_MEAN_MM = 2.0
CUP_GAP_SWING_MM = 2.83
CUP_GAP_ANGLE = -0.5 * np.pi


def disk_mesh(n_rings: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A triangulated unit disk of nearly equilateral triangles.

    Ring ``i`` (radius ``i / n_rings``) holds ``6 i`` points at equal angles,
    starting at angle 0; neighbouring rings are zipped together in angle
    order, as in a hexagonal lattice.

    Returns
    -------
    uv : (1 + 3 n (n + 1), 2) float64
        Points; 0 is the centre, ring ``i`` starts at ``1 + 3 i (i - 1)``.
    triangles : (6 n^2, 3) int64
        Counter-clockwise in uv.
    boundary : (6 n,) int64
        The outer ring, counter-clockwise from angle 0.
    """
    rings = np.arange(1, n_rings + 1)
    counts = 6 * rings
    starts = 1 + 3 * rings * (rings - 1)
    ring_of = np.repeat(rings, counts)
    index_in_ring = np.arange(counts.sum()) - np.repeat(starts - 1, counts)
    angle = 2 * np.pi * index_in_ring / np.repeat(counts, counts)
    radius = ring_of / n_rings
    uv = np.vstack([[0.0, 0.0], np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])])

    parts = [np.column_stack([np.zeros(6, np.int64), 1 + np.arange(6), 1 + (np.arange(1, 7) % 6)])]
    for i in rings[1:]:
        # Zip ring i - 1 (n0 points) to ring i (n1): one triangle per point
        # advanced, in the order of the angle it advances to (outer first on ties).
        n0, n1 = 6 * (i - 1), 6 * i
        s0, s1 = 1 + 3 * (i - 1) * (i - 2), 1 + 3 * i * (i - 1)
        key = np.concatenate([(np.arange(n0) + 1) / n0, (np.arange(n1) + 1) / n1 - 1e-9])
        outer = np.concatenate([np.zeros(n0, bool), np.ones(n1, bool)])[np.argsort(key, kind="stable")]
        done_outer = np.cumsum(outer) - outer
        done_inner = np.cumsum(~outer) - ~outer
        a = s0 + done_inner % n0
        b = s1 + done_outer % n1
        third = np.where(outer, s1 + (done_outer + 1) % n1, s0 + (done_inner + 1) % n0)
        parts.append(np.column_stack([a, b, third]))
    triangles = np.concatenate(parts).astype(np.int64)
    p = uv[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    triangles[signed < 0] = triangles[signed < 0][:, [0, 2, 1]]
    boundary = np.arange(starts[-1], starts[-1] + counts[-1], dtype=np.int64)
    return uv, triangles, boundary


def _raw_face_height(x, y) -> np.ndarray:
    """The face formula before its shift: an ellipsoid cap plus :data:`FACE_BUMPS` (mm)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    # Ellipsoid cap: 95 mm half-width, 125 mm half-height, 90 mm deep.
    q = (x / 95.0) ** 2 + ((y - FACE_CENTER_Y_MM) / 125.0) ** 2
    z = 90.0 * np.sqrt(np.clip(1.0 - q, 0.0, None)) - 90.0
    for bump in FACE_BUMPS:
        centres = (bump.x, -bump.x) if bump.x else (bump.x,)
        dy = y - bump.y
        sy = np.where(dy > 0, bump.sy_up, bump.sy_down)
        for cx in centres:
            z = z + bump.height * np.exp(-0.5 * ((x - cx) / bump.sx) ** 2 - 0.5 * (dy / sy) ** 2)
    return z


def _face_xy() -> np.ndarray:
    """(n, 2) float64: xy of the face mesh's vertices (mm)."""
    uv, _, _ = disk_mesh(FACE_RINGS)
    return np.column_stack([FACE_SEMI_AXES_MM[0] * uv[:, 0], FACE_CENTER_Y_MM + FACE_SEMI_AXES_MM[1] * uv[:, 1]])


#: Raw height of the face mesh's highest vertex (the nose tip), moved to z = 0.
_NOSE_TIP_Z_MM = float(_raw_face_height(*_face_xy().T).max())


def face_height(x, y) -> np.ndarray:
    """Height of the demo face (mm) at positions ``x``, ``y`` (mm), any equal shapes.

    The face mesh's highest vertex (the nose tip) is at z = 0.
    """
    return _raw_face_height(x, y) - _NOSE_TIP_Z_MM


def demo_face() -> Surface:
    """The demo face: open, about 150 x 200 mm, 5,400 triangles, normals +z.

    Returns
    -------
    Surface
        Named ``"demo face"``; its highest vertex (the nose tip) at z = 0.
    """
    _, triangles, _ = disk_mesh(FACE_RINGS)
    xy = _face_xy()
    points = np.column_stack([xy, face_height(xy[:, 0], xy[:, 1])])
    return _surface(points, triangles, "demo face")


def rim_gap(angle) -> np.ndarray:
    """Gap (mm) between the cup's inner rim and the face at a rim angle (radians)."""
    return CUP_GAP_MEAN_MM - CUP_GAP_SWING_MM * np.cos(np.asarray(angle) - CUP_GAP_ANGLE)


def _rim_coefficients() -> np.ndarray:
    """Complex Fourier coefficients of the inner rim height over the rim angle.

    The rim is sampled at the angles of the cup's boundary ring, so the
    harmonic extension :func:`cup_inner_height` meets ``face + gap`` exactly
    at the rim vertices.
    """
    n = 6 * CUP_RINGS
    angle = 2 * np.pi * np.arange(n) / n
    x = CUP_CENTER_MM[0] + CUP_SEMI_AXES_MM[0] * np.cos(angle)
    y = CUP_CENTER_MM[1] + CUP_SEMI_AXES_MM[1] * np.sin(angle)
    return np.fft.rfft(face_height(x, y) + rim_gap(angle)) / n


def cup_inner_height(x, y) -> np.ndarray:
    """Height of the cup's inner wall (mm) over its footprint ellipse.

    The rim heights extended harmonically into the ellipse
    (``sum r^k (a_k cos k t + b_k sin k t)`` in the ellipse's scaled polar
    coordinates, a polynomial in x and y, so smooth at the centre) plus a
    dome ``CUP_DOME_MM * (1 - r^2)``.
    """
    u = (np.asarray(x, dtype=np.float64) - CUP_CENTER_MM[0]) / CUP_SEMI_AXES_MM[0]
    v = (np.asarray(y, dtype=np.float64) - CUP_CENTER_MM[1]) / CUP_SEMI_AXES_MM[1]
    w = u + 1j * v
    c = _RIM_COEFFICIENTS
    n = 6 * CUP_RINGS
    # Real series of n samples: weight 1 for k = 0 and k = n / 2, 2 otherwise.
    weights = np.full(len(c), 2.0)
    weights[0] = 1.0
    if n % 2 == 0:
        weights[-1] = 1.0
    powers = w[..., None] ** np.arange(len(c))
    rim = np.real(powers @ (weights * c))
    return rim + CUP_DOME_MM * (1.0 - np.abs(w) ** 2)


_RIM_COEFFICIENTS = _rim_coefficients()


def _upward_normals(x, y, height, step_mm: float = 1e-3) -> np.ndarray:
    """(n, 3) unit normals of the height field ``height(x, y)``, pointing +z."""
    dzdx = (height(x + step_mm, y) - height(x - step_mm, y)) / (2 * step_mm)
    dzdy = (height(x, y + step_mm) - height(x, y - step_mm)) / (2 * step_mm)
    normals = np.column_stack([-dzdx, -dzdy, np.ones_like(dzdx)])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def demo_cup() -> Surface:
    """The demo cup: a closed shell over the nose and mouth, normals outward.

    Returns
    -------
    Surface
        Named ``"demo cup"``: inner wall (normals toward the face), outer wall
        2.5 mm out along the inner wall's normal, and a rim strip.
    """
    uv, triangles, boundary = disk_mesh(CUP_RINGS)
    x = CUP_CENTER_MM[0] + CUP_SEMI_AXES_MM[0] * uv[:, 0]
    y = CUP_CENTER_MM[1] + CUP_SEMI_AXES_MM[1] * uv[:, 1]
    inner = np.column_stack([x, y, cup_inner_height(x, y)])
    outer = inner + CUP_WALL_MM * _upward_normals(x, y, cup_inner_height)
    n = len(uv)
    b0, b1 = boundary, np.roll(boundary, -1)
    # Directed edges must pair up: the inner wall is reversed (faces -z), the
    # outer wall is not, so the strip runs b0 -> b1 on the inner side and
    # back from the outer side.
    strip = np.concatenate([
        np.column_stack([b0, b1, b1 + n]),
        np.column_stack([b0, b1 + n, b0 + n]),
    ])
    all_triangles = np.concatenate([triangles[:, [0, 2, 1]], triangles + n, strip])
    return _surface(np.vstack([inner, outer]), all_triangles, "demo cup")


def _surface(points: np.ndarray, triangles: np.ndarray, name: str) -> Surface:
    """A Surface in the vertex order built here (rings from the centre out).

    The arrays are checked the way files are (finite, indices in range, no
    degenerate or duplicate triangles) but not renumbered, so vertex ``i`` of
    the result is vertex ``i`` of the construction.
    """
    checked = surface_from_arrays(points, triangles, name=name)
    if checked.n_points != len(points) or checked.n_triangles != len(triangles):
        raise InternalError(f"{name}: the construction made duplicate vertices or degenerate triangles")
    return Surface(points, triangles, name=name)


def write_demo_assets(folder) -> list[Path]:
    """Write ``face.stl`` and ``cup.stl`` (binary STL, mm) into ``folder``.

    Returns
    -------
    list of Path
        The files written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, surface in (("face.stl", demo_face()), ("cup.stl", demo_cup())):
        path = folder / name
        write_surface(surface, path)
        written.append(path)
    return written


def main(argv=None) -> int:
    """``python -m mesher.demo FOLDER``: regenerate the demo surfaces."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m mesher.demo FOLDER", file=sys.stderr)
        return 2
    for path in write_demo_assets(argv[0]):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
