"""The tissue mesh's thickness at each landmark, measured on the mesh, against its depth (problem 2).

The thickness at a landmark is the distance between the mesh's skin and bone
faces along the line through the landmark's skin point in the offset
direction (+z, or the landmark's normal): rays from a little outside the
skin, along minus that direction, onto each face set (Open3D's ray caster),
the bone's distance minus the skin's.
"""

from __future__ import annotations

import numpy as np

#: Rays start this far (mm) outside the skin point along the offset direction.
RAY_OUTSIDE_MM = 1.0

#: A landmark is a node of the mesh, so its ray runs exactly through a vertex
#: or an edge, where float32 ray casting can slip between the triangles. Where
#: it does, four rays this far (mm) to its sides are cast and the mean of those
#: that meet both faces is taken (a landmark on the mesh's border has mesh on one side only).
RAY_SIDE_MM = 1e-3


def _first_hits(points: np.ndarray, triangles: np.ndarray, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(k,) float64: distance (mm) along each ray to its first hit on the triangles; inf if none."""
    import open3d as o3d

    if len(triangles) == 0:
        return np.full(len(origins), np.inf)
    # Relative to the first origin: float32 rounding of head coordinates (~1e-5 mm) stays far below 0.01 mm.
    shift = origins[0] if len(origins) else np.zeros(3)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor((points - shift).astype(np.float32)),
                        o3d.core.Tensor(triangles.astype(np.uint32)))
    rays = np.hstack([origins - shift, directions]).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)


def _thickness(mesh, start: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(k,) float64: distance (mm) from the skin to the bone faces along each ray (start, -direction); nan if missed."""
    t_skin = _first_hits(mesh.points, mesh.face_nodes("skin")[0], start, -directions)
    t_bone = _first_hits(mesh.points, mesh.face_nodes("bone")[0], start, -directions)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(t_skin) & np.isfinite(t_bone), t_bone - t_skin, np.nan)


def landmark_errors(mesh, names, skin_points: np.ndarray, directions: np.ndarray, depths: np.ndarray,
                    offset: str, turned: np.ndarray | None = None) -> dict:
    """JSON-ready: the thickness of the mesh at each landmark and its error against the depth.

    Parameters
    ----------
    mesh : VolumeMesh
        With face sets ``bone`` and ``skin``.
    names : sequence of str
    skin_points : (p, 3) float64
        Each landmark's point on the skin (mm).
    directions : (p, 3) float64
        Unit offset direction at each landmark (pointing out of the body).
    depths : (p,) float64
        The landmarks' depths (mm).
    offset : str
        ``"z"`` or ``"normal"`` (for the record).
    turned : (p,) bool, optional
        Landmarks whose offset the fold guard had to turn away from ``directions``.

    Returns
    -------
    dict
        ``max_error_mm`` and ``mean_error_mm`` over the landmarks the mesh
        covers, ``worst`` (its name), ``not_meshed`` (names), and per landmark
        ``thickness_mm`` and ``error_mm`` (None where not meshed); with
        ``turned``, also ``turned_by_fold_guard`` (names) and
        ``max_error_kept_mm`` over the others.
    """
    skin_points = np.asarray(skin_points, dtype=np.float64).reshape(-1, 3)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    depths = np.asarray(depths, dtype=np.float64).reshape(-1)
    thickness = _thickness(mesh, skin_points + RAY_OUTSIDE_MM * directions, directions)
    missed = ~np.isfinite(thickness)
    if missed.any():
        d = directions[missed]
        # Two unit vectors across each ray: from x, or from y where the ray runs nearly along x.
        across = np.where((np.abs(d[:, 0]) > 0.9)[:, None], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
        side = np.cross(d, across)
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        other = np.cross(d, side)
        start = skin_points[missed] + RAY_OUTSIDE_MM * d
        # All side rays in one cast (each cast builds the faces' scenes).
        aside = np.vstack([start + RAY_SIDE_MM * o for o in (side, -side, other, -other)])
        around = _thickness(mesh, aside, np.tile(d, (4, 1))).reshape(4, -1)
        hit = np.isfinite(around)
        total = np.where(hit, around, 0.0).sum(axis=0)
        count = hit.sum(axis=0)
        thickness[missed] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    meshed = np.isfinite(thickness)
    error = np.abs(thickness - depths)
    per = [{"name": name, "depth_mm": float(d), "thickness_mm": float(t) if ok else None,
            "error_mm": float(e) if ok else None}
           for name, d, t, e, ok in zip(names, depths, thickness, error, meshed)]
    worst = int(np.argmax(np.where(meshed, error, -1.0))) if meshed.any() else -1
    out = {"offset": offset, "landmarks": len(depths), "meshed": int(meshed.sum()),
           "max_error_mm": float(error[meshed].max()) if meshed.any() else None,
           "mean_error_mm": float(error[meshed].mean()) if meshed.any() else None,
           "worst": names[worst] if worst >= 0 else None,
           "not_meshed": [n for n, ok in zip(names, meshed) if not ok], "per_landmark": per}
    if turned is not None:
        turned = np.asarray(turned, dtype=bool)
        kept = meshed & ~turned
        out["turned_by_fold_guard"] = [n for n, t in zip(names, turned) if t]
        out["max_error_kept_mm"] = float(error[kept].max()) if kept.any() else None
        out["kept_meshed"] = int(kept.sum())
    return out


def error_line(check: dict) -> str:
    """One line for the terminal from :func:`landmark_errors`' result."""
    if check.get("max_error_mm") is None:
        return f"landmarks: none of the {check['landmarks']} lies over the mesh"
    along = "z" if check["offset"] == "z" else "the normal"
    return (f"landmarks: thickness along {along} within {check['max_error_mm']:.2g} mm of the depth at "
            f"{check['meshed']} of {check['landmarks']} (worst {check['worst']}, mean {check['mean_error_mm']:.2g} mm)"
            + (f"; not meshed: {', '.join(check['not_meshed'])}" if check["not_meshed"] else "")
            + (f"; within {check['max_error_kept_mm']:.2g} mm at the {check['kept_meshed']} the fold guard kept "
               f"(it turned {', '.join(check['turned_by_fold_guard'])})"
               if check.get("turned_by_fold_guard") and check.get("max_error_kept_mm") is not None else ""))
