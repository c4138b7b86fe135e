"""The quality metrics of one block of wedges, every cell at once (the kernel of :mod:`mesher.quality`).

A block of n wedges is held component first, (3, rows, n): every operation
runs on contiguous rows, and stacking the rows that play the same part (the
9 edges, the 5 faces, the 12 quad corners) makes one numpy call do the work
of many, which is what the time went into when each row was its own array.
Wedge node k + 3 lies above node k, and quad k is (k, k+1, k+4, k+3) with
k + 1 taken mod 3 (:data:`mesher.wedge.WEDGE_FACES`).

:func:`block_metrics` runs the steps in order; each step takes the rows the
earlier ones made and writes its metrics into the block's views of the
output arrays. The formulas and their sources are in
:class:`mesher.quality.CellQuality` and the docstring of :mod:`mesher.quality`.
"""

from __future__ import annotations

import numpy as np

from . import vec3

_RAD_TO_DEG = 180.0 / np.pi


def _with_next(ufunc, a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``ufunc(a[..., k + 1, :], b[..., k, :])`` along an axis of length 3 (k + 1 mod 3)."""
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    ufunc(a[..., 1:, :], b[..., :2, :], out=out[..., :2, :])
    ufunc(a[..., 0, :], b[..., 2, :], out=out[..., 2, :])
    return out


def _next(rows: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``rows`` rolled along an axis of length 3: row k holds row k + 1 (mod 3)."""
    if out is None:
        out = np.empty_like(rows)
    out[..., :2, :] = rows[..., 1:, :]
    out[..., 2, :] = rows[..., 0, :]
    return out


def _degrees(cos: np.ndarray) -> np.ndarray:
    """Angles (degrees) of cosines, clipped to [-1, 1] first (overwrites ``cos``)."""
    # np.minimum and np.maximum: np.clip's Python wrapper costs more per call.
    np.minimum(cos, 1.0, out=cos)
    np.maximum(cos, -1.0, out=cos)
    np.arccos(cos, out=cos)
    cos *= _RAD_TO_DEG
    return cos


def block_metrics(points_t: np.ndarray, wedges_t: np.ndarray, out: dict) -> None:
    """Every per-cell metric of one block of n wedges, but the neighbour term.

    Parameters
    ----------
    points_t : (3, N) float64
        Node coordinates, component first.
    wedges_t : (6, n) int64
        Node indices, node first.
    out : dict of str to ndarray
        Views of the block in the output arrays, written here: the metrics of
        :class:`mesher.quality.CellQuality` as (n,), ``orthogonal_quality``
        holding only the face term ``min_i cos(A_i, f_i)``, ``centroid``
        (3, n), and ``maybe_nonpositive`` (n,) bool: the cells whose volume by
        :func:`mesher.wedge.wedge_volumes` may be <= 0 (the others are
        provably positive).
    """
    x = np.take(points_t, wedges_t, axis=1)  # (3, 6, n)
    edge, inv_length, inv_corner = _edges(x, out)
    skew = _triangle_skewness(edge, inv_corner)
    quad_cos = _quad_corner_cosines(edge, inv_length)
    normal, norm2, back = _face_normals(x, edge)
    corner, corner_n = _quad_skewness(edge, normal, norm2, quad_cos, skew, out)
    face_centroid, quad_mean = _face_centroids(x, norm2, back, corner_n)
    _scaled_jacobian(edge, normal, inv_length, inv_corner, out)
    offset, pyramid, moment, estimate = _volume_centroid(normal, face_centroid, out)
    _volume(edge, normal, corner, quad_mean, pyramid, estimate, out)
    _centroid_terms(x, normal, norm2, offset, moment, out)


def _edges(x: np.ndarray, out: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edge vectors and their inverse lengths; writes ``edge_ratio``.

    Returns
    -------
    edge : (3, 12, n) float64
        Rows e_k = x_{k+1} - x_k on the bottom (0-2) and top (t_k, 3-5),
        v_k = x_{k+3} - x_k (6-8), as in :data:`mesher.quality.EDGES`; then
        v_{k+1} (9-11), so that the edges meeting at the quad corners line up
        row by row.
    inv_length : (12, n) float64
        1 / |edge| of the same rows.
    inv_corner : (2, 3, n) float64
        Triangle corners, row k for the corner at node k + 1 (mod 3) between
        e_{k+1} and e_k: 1 / (|e_{k+1}| |e_k|).
    """
    n = x.shape[2]
    triangles = x.reshape(3, 2, 3, n)
    edge = np.empty((3, 12, n))
    loops = edge.reshape(3, 4, 3, n)[:, :2]  # (3, 2, 3, n): the triangles' loops
    _with_next(np.subtract, triangles, triangles, out=loops)
    v, v_next = edge[:, 6:9], edge[:, 9:]
    np.subtract(x[:, 3:], x[:, :3], out=v)
    _next(v, out=v_next)
    inv_length = np.empty((12, n))
    length = inv_length[:9]
    np.sqrt(vec3.dot(edge[:, :9], edge[:, :9], out=length), out=length)
    ratio = np.maximum.reduce(length)
    np.divide(ratio, np.minimum.reduce(length), out=out["edge_ratio"])
    np.divide(1.0, length, out=length)
    _next(inv_length[6:9], out=inv_length[9:])
    inv_loops = inv_length[:6].reshape(2, 3, n)
    inv_corner = _with_next(np.multiply, inv_loops, inv_loops)
    return edge, inv_length, inv_corner


def _triangle_skewness(edge: np.ndarray, inv_corner: np.ndarray) -> np.ndarray:
    """(n,) float64: equiangle skewness of the two triangles, the larger of them.

    The formula is monotone in each angle, so only the extreme cosines go
    through arccos. A triangle's corner between e_{k+1} and e_k has
    cos = -e_{k+1} . e_k / (|e_{k+1}| |e_k|).
    """
    n = edge.shape[2]
    loops = edge.reshape(3, 4, 3, n)[:, :2]
    minus_cos = np.empty((2, 3, n))
    vec3.dot(loops[:, :, 1:], loops[:, :, :2], out=minus_cos[:, :2])
    vec3.dot(loops[:, :, 0], loops[:, :, 2], out=minus_cos[:, 2])
    minus_cos *= inv_corner
    minus_cos = minus_cos.reshape(6, n)
    theta_max = _degrees(np.negative(np.maximum.reduce(minus_cos)))
    theta_min = _degrees(np.negative(np.minimum.reduce(minus_cos)))
    skew = np.subtract(theta_max, 60.0, out=theta_max)
    skew *= 1.0 / 120.0
    theta_min -= 60.0
    theta_min *= -1.0 / 60.0
    np.maximum(skew, theta_min, out=skew)
    return skew


def _quad_corner_cosines(edge: np.ndarray, inv_length: np.ndarray) -> np.ndarray:
    """(12, n) float64: cosines of the quads' corner angles.

    Quad k's corners: k (e_k, v_k), k+4 (t_k, v_{k+1}) with a + sign, and
    k+1 (e_k, v_{k+1}), k+3 (t_k, v_k) with a - sign: rows (4, 3, n).
    """
    n = edge.shape[2]
    e, t, v, v_next = edge[:, :3], edge[:, 3:6], edge[:, 6:9], edge[:, 9:]
    quad_cos = np.empty((12, n))
    vec3.dot(edge[:, :6], edge[:, 6:], out=quad_cos[:6])
    vec3.dot(e, v_next, out=quad_cos[6:9])
    vec3.dot(t, v, out=quad_cos[9:])
    quad_cos.reshape(2, 6, n)[:] *= inv_length[:6]
    quad_cos[:6] *= inv_length[6:]
    quad_cos[6:9] *= inv_length[9:]
    quad_cos[9:] *= inv_length[6:9]
    np.negative(quad_cos[6:], out=quad_cos[6:])
    return quad_cos


def _face_normals(x: np.ndarray, edge: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face area vectors N = 2 A (outward), in WEDGE_FACES order.

    Bottom e_0 x e_2, top t_2 x t_0 = -(t_0 x t_2), quads
    (x_{k+4} - x_k) x (x_{k+3} - x_{k+1}).

    Returns
    -------
    normal : (3, 5, n) float64
    norm2 : (5, n) float64
        |N|^2.
    back : (3, 3, n) float64
        The quads' diagonals x_{k+1} - x_{k+3}.
    """
    n = x.shape[2]
    bottom, top = x[:, :3], x[:, 3:]
    loops = edge.reshape(3, 4, 3, n)[:, :2]
    normal = np.empty((3, 5, n))
    vec3.cross(loops[:, :, 0], loops[:, :, 2], out=normal[:, :2])
    np.negative(normal[:, 1], out=normal[:, 1])
    diagonal = _with_next(np.subtract, top, bottom)  # x_{k+4} - x_k
    back = _with_next(np.subtract, bottom, top)  # x_{k+1} - x_{k+3}
    vec3.cross(back, diagonal, out=normal[:, 2:])
    norm2 = vec3.dot(normal, normal)  # (5, n)
    return normal, norm2, back


def _quad_skewness(edge: np.ndarray, normal: np.ndarray, norm2: np.ndarray, quad_cos: np.ndarray,
                   skew: np.ndarray, out: dict) -> tuple[np.ndarray, np.ndarray]:
    """The quads' equiangle skewness; writes ``skewness`` (the worst with the triangles' ``skew``).

    Corner normals around quad k's loop (k, k+1, k+4, k+3): c_0 = e_k x v_k,
    c_1 = e_k x v_{k+1}, c_2 and c_3, with c_0 + c_2 = c_1 + c_3 = N (the two
    diagonal splits). Verdict (quad_minimum_maximum_angle) takes the largest
    angle of a quad as reflex, 360 - angle, when a corner normal opposes N,
    c_i . N < 0: when c_0 . N or c_1 . N lies outside [0, |N|^2]. Reflex
    corners are rare, so the angles go through arccos once per cell.

    Returns
    -------
    corner : (3, 2, 3, n) float64
        c_0 and c_1 of each quad.
    corner_n : (2, 3, n) float64
        c_0 . N and c_1 . N.
    """
    n = edge.shape[2]
    e = edge[:, :3]
    v_pair = edge.reshape(3, 4, 3, n)[:, 2:]  # (3, 2, 3, n): v_k, v_{k+1}
    quad_normal = normal[:, 2:]
    quad_norm2 = norm2[2:]
    quad_min_cos = np.minimum.reduce(quad_cos.reshape(4, 3, n))  # (3, n)
    corner = vec3.cross(e[:, None], v_pair)  # (3, 2, 3, n): c_0, c_1
    corner_n = vec3.dot(corner, quad_normal[:, None])  # (2, 3, n)
    reflex = np.minimum.reduce(corner_n) < 0.0
    reflex |= np.maximum.reduce(corner_n) > quad_norm2
    theta_max = _degrees(np.minimum.reduce(quad_min_cos))
    concave = np.flatnonzero(reflex.any(axis=0))
    if len(concave):
        angle = _degrees(quad_min_cos[:, concave])
        np.subtract(360.0, angle, out=angle, where=reflex[:, concave])
        theta_max[concave] = np.maximum.reduce(angle)
    theta_min = _degrees(np.maximum.reduce(quad_cos))
    theta_max -= 90.0
    theta_min -= 90.0
    np.negative(theta_min, out=theta_min)
    np.maximum(theta_max, theta_min, out=theta_max)
    theta_max *= 1.0 / 90.0
    np.maximum(skew, theta_max, out=out["skewness"])
    return corner, corner_n


def _face_centroids(x: np.ndarray, norm2: np.ndarray, back: np.ndarray,
                    corner_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face centroids, and the quads' vertex means; overwrites ``back``.

    Vertex means of the triangles; for quads the split (k, k+1, k+4) +
    (k, k+4, k+3), each triangle weighted by its area projected on N:
    w1 = c_1 . N / |N|^2 and w2 = 1 - w1.

    Returns
    -------
    face_centroid : (3, 5, n) float64
    quad_mean : (3, 3, n) float64
    """
    n = x.shape[2]
    bottom, top = x[:, :3], x[:, 3:]
    quad_norm2 = norm2[2:]
    face_centroid = np.empty((3, 5, n))
    np.add.reduce(x.reshape(3, 2, 3, n), axis=2, out=face_centroid[:, :2])
    face_centroid[:, :2] *= 1.0 / 3.0
    pillar = np.add(bottom, top)  # x_k + x_{k+3}
    quad_mean = _with_next(np.add, pillar, pillar)
    quad_mean *= 0.25
    quad_centroid = face_centroid[:, 2:]
    _with_next(np.add, top, pillar, out=quad_centroid)  # x_k + x_{k+3} + x_{k+4}
    weight = np.divide(corner_n[1], quad_norm2)
    back *= weight
    quad_centroid += back
    quad_centroid *= 1.0 / 3.0
    flat = quad_norm2 == 0.0
    if flat.any():
        np.copyto(quad_centroid, quad_mean, where=flat)
    return face_centroid, quad_mean


def _scaled_jacobian(edge: np.ndarray, normal: np.ndarray, inv_length: np.ndarray, inv_corner: np.ndarray,
                     out: dict) -> None:
    """Writes ``scaled_jacobian``: Verdict's corner Jacobians, in the rows of the triangle corners.

    At bottom node k + 1, v_{k+1} . (e_{k+1} x -e_k) = -v_{k+1} . N_bottom;
    at top node k + 4, v_{k+1} . N_top.
    """
    n = edge.shape[2]
    v_next = edge[:, 9:]
    jacobian = vec3.dot(v_next[:, None], normal[:, :2, None])  # (2, 3, n)
    np.negative(jacobian[0], out=jacobian[0])
    jacobian *= inv_corner
    jacobian *= inv_length[9:]
    np.multiply(np.minimum.reduce(jacobian.reshape(6, n)), 2.0 / np.sqrt(3.0), out=out["scaled_jacobian"])


def _volume_centroid(normal: np.ndarray, face_centroid: np.ndarray,
                     out: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Writes ``centroid``: the volume centroid from pyramids on the faces (OpenFOAM's construction).

    Taken relative to the mean of the face centroids; ``face_centroid`` is
    overwritten with the offsets from it.

    Returns
    -------
    offset : (3, 5, n) float64
        Face centroids minus the estimate (``face_centroid`` itself).
    pyramid : (5, n) float64
        6 x the pyramid volumes.
    moment : (3, n) float64
        Centroid minus the estimate.
    estimate : (3, n) float64
        Mean of the face centroids.
    """
    estimate = np.add.reduce(face_centroid, axis=1)
    estimate *= 0.2
    offset = face_centroid
    offset -= estimate[:, None]
    pyramid = vec3.dot(normal, offset)  # (5, n): 6 x pyramid volumes
    six_volume = np.add.reduce(pyramid)
    moment = np.einsum("ijk,jk->ik", offset, pyramid)
    moment *= 0.75 / six_volume
    empty = six_volume == 0.0
    if empty.any():
        moment[:, empty] = 0.0
    np.add(estimate, moment, out=out["centroid"])
    return offset, pyramid, moment, estimate


def _volume(edge: np.ndarray, normal: np.ndarray, corner: np.ndarray, quad_mean: np.ndarray,
            pyramid: np.ndarray, estimate: np.ndarray, out: dict) -> None:
    """Writes ``volume`` (Verdict's 11 tetrahedra) and ``maybe_nonpositive``; overwrites ``quad_mean`` and ``pyramid``.

    Verdict's volume takes the faces' vertex means, not centroids.
    :func:`mesher.wedge.wedge_volumes` splits each quad along one diagonal:
    it differs from this volume by at most half the quads' warp tetrahedra
    (warp / 12); the margin doubles that and adds room for rounding.
    """
    # 6 |tet(k, k+1, k+4, k+3)|: how far the quad's two diagonal splits differ.
    warp = np.add.reduce(np.abs(vec3.dot(corner[:, 1], edge[:, 6:9])))
    quad_mean -= estimate[:, None]
    volume = np.add.reduce(vec3.dot(normal[:, 2:], quad_mean))
    volume += pyramid[0]
    volume += pyramid[1]
    np.multiply(volume, 1.0 / 6.0, out=out["volume"])
    magnitude = np.add.reduce(np.abs(pyramid, out=pyramid))
    volume -= warp
    np.less_equal(volume, 1e-9 * magnitude, out=out["maybe_nonpositive"])


def _centroid_terms(x: np.ndarray, normal: np.ndarray, norm2: np.ndarray, offset: np.ndarray,
                    moment: np.ndarray, out: dict) -> None:
    """Writes ``squish``, the face term of ``orthogonal_quality`` and ``aspect_ratio``; overwrites ``x`` and ``offset``.

    Cosines from the cell centroid to the face centroids; squared distances
    from it to the faces (along their normals) and to the nodes.
    """
    n = x.shape[2]
    to_face = offset
    to_face -= moment[:, None]
    along = vec3.dot(normal, to_face)  # (5, n)
    cos_face = vec3.dot(to_face, to_face)
    cos_face *= norm2
    np.sqrt(cos_face, out=cos_face)
    np.divide(along, cos_face, out=cos_face)
    distance2 = np.empty((11, n))
    np.multiply(along, along, out=distance2[:5])
    distance2[:5] /= norm2
    x -= out["centroid"][:, None]
    vec3.dot(x, x, out=distance2[5:])
    min_cos_face = np.minimum.reduce(cos_face, out=out["orthogonal_quality"])
    np.subtract(1.0, min_cos_face, out=out["squish"])
    ratio = np.maximum.reduce(distance2)
    ratio /= np.minimum.reduce(distance2)
    np.sqrt(ratio, out=out["aspect_ratio"])
