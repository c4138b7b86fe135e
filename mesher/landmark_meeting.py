"""The bone surface moved near a landmark whose offset direction the fold guard turned,
so that the thickness along the landmark's own normal is still its depth.

With a normal offset the fold guard (:mod:`mesher.virtual`) sometimes has to turn
the direction at a landmark towards -z (on steep skin: the side of the jaw,
the chin). The landmark's bone vertex then no longer lies on its normal, and
the thickness measured along the normal differs from the typed depth (by up
to 5.6 mm on the NIOSH face crop). The depth along the normal only asks that
the bone surface pass through ``Q = L - D n`` (the landmark ``L``, its depth
``D``, its unit normal ``n``), not that the landmark's own vertex be there.

So the bone surface is moved to ``Q`` along z: with ``h`` the bone surface's
height over ``Q``'s (x, y), the bone vertices near ``Q`` move by
``-(h - Q_z) w / w_Q`` along z (``w`` a smooth bump, Wendland's C2 function of
the distance in (x, y) with support a multiple of the depth, ``w_Q`` the bump
interpolated at ``Q``), which puts the surface through ``Q``. Moving along z
keeps every vertex's (x, y), so it cannot fold the surface as the mesher sees
it. A bump that would take the bone through the skin on the other side (past
the fold guard's clamp, half the way there) is retried wider; if every width
does, the bump is not applied and the landmark is reported as not met. The
other landmarks' bone vertices do not move.
"""

from __future__ import annotations

import numpy as np

#: The bone surface passes this close (mm, along z) to the landmark's target point.
MEET_TOLERANCE_MM = 1e-5

#: Steps per bump width (the first puts the surface through the target; the
#: others only take up round-off).
MEET_STEPS = 3

#: Bump widths tried, as multiples of the landmark's depth.
MEET_RADII = (1.0, 1.5, 2.25, 3.4)


def _bump(distance: np.ndarray, radius: float) -> np.ndarray:
    """(k,) float64: Wendland's C2 bump, 1 at distance 0 and 0 from ``radius`` on."""
    u = np.clip(distance / radius, 0.0, 1.0)
    return (1.0 - u) ** 4 * (4.0 * u + 1.0)


def _height_near(points: np.ndarray, triangles: np.ndarray, target: np.ndarray,
                 weights: np.ndarray) -> tuple[float, float, int]:
    """The z (mm) of the triangle surface over ``target``'s (x, y) nearest to ``target``, the
    vertex ``weights`` interpolated there the same way, and that triangle; (nan, 0, -1) if no
    triangle lies over it.

    Parameters
    ----------
    points : (n, 3) float64
    triangles : (m, 3) int64
    target : (3,) float64
    weights : (n,) float64
    """
    corners = points[triangles]
    a, b, c = corners[:, 0, :2], corners[:, 1, :2], corners[:, 2, :2]
    p = target[:2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = ((p[0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (p[1] - a[:, 1]) * (c[:, 0] - a[:, 0])) / det
        v = ((b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[0] - a[:, 0])) / det
        tol = 1e-12
        inside = (det != 0) & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol)
    if not inside.any():
        return float("nan"), 0.0, -1
    rows = np.flatnonzero(inside)
    bary = np.column_stack([1 - u[rows] - v[rows], u[rows], v[rows]])
    z = (bary * corners[rows, :, 2]).sum(axis=1)
    best = int(np.argmin(np.abs(z - target[2])))
    return float(z[best]), float((bary[best] * weights[triangles[rows[best]]]).sum()), int(rows[best])


def meet_targets(bone: np.ndarray, triangles: np.ndarray, targets: np.ndarray, depths: np.ndarray, acceptable,
                 keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Move the bone surface along z through each target point, one landmark after the other.

    Parameters
    ----------
    bone : (n, 3) float64
        The bone surface's vertices (mm).
    triangles : (m, 3) int64
    targets : (k, 3) float64
        The points the bone surface must pass through (mm).
    depths : (k,) float64
        Each target's landmark depth (mm): the bumps' widths are multiples of it.
    acceptable : callable
        ``acceptable(bone (n, 3)) -> bool``: False if that bone surface passes
        through the skin where ``bone`` did not.
    keep : (n,) bool, optional
        Vertices that must not move (the other landmarks' bone vertices); the
        corners of the triangle each met target lies on join them.

    Returns
    -------
    bone : (n, 3) float64
        The moved vertices.
    met : (k,) bool
        Targets the bone surface now passes through (within :data:`MEET_TOLERANCE_MM` along z).
    """
    bone = np.asarray(bone, dtype=np.float64).copy()
    met = np.zeros(len(targets), dtype=bool)
    keep = np.zeros(len(bone), dtype=bool) if keep is None else np.array(keep, dtype=bool)
    for i, (target, d) in enumerate(zip(np.asarray(targets, float), np.asarray(depths, float))):
        for radius in MEET_RADII:
            w = _bump(np.linalg.norm(bone[:, :2] - target[:2], axis=1), radius * d)
            w[keep] = 0.0
            trial = bone.copy()
            for _ in range(MEET_STEPS):
                h, at_target, _ = _height_near(trial, triangles, target, w)
                if not np.isfinite(h) or abs(h - target[2]) < MEET_TOLERANCE_MM or at_target <= 0:
                    break
                trial[:, 2] -= (h - target[2]) / at_target * w
            h, _, row = _height_near(trial, triangles, target, w)
            if np.isfinite(h) and abs(h - target[2]) < MEET_TOLERANCE_MM and acceptable(trial):
                bone, met[i] = trial, True
                keep[triangles[row]] = True  # later bumps leave this target's triangle in place
                break
    return bone, met
