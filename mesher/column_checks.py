"""OpenFOAM's face checks and the regular-cell screen, straight from the columns.

A layered mesh is fixed by its base triangles and the node heights of its
columns (:func:`mesher.extrude.extrude_columns`): its wedges have vertical
side edges, its level faces are triangles over the base triangles and its
side faces are vertical trapezoids over the base edges. The checks here work
on that structure, ``(levels, base triangles)`` arrays with ``x`` and ``y``
shared by every level, without building the wedges or their face topology:
the repair judges a mesh before it exists and builds it once, at the end.

The figures equal :func:`mesher.foam_checks.foam_face_checks` on the
extruded mesh, reduced over the faces of each base triangle's cells, to
rounding (tested):

* cell centres are exact wedge centroids (over a triangle of area ``A``
  with corner heights ``h_i`` and level sums ``s_i``:
  ``x = (sum x * H + sum x_i h_i) / 4H``, ``z = (H sum s + sum h_i s_i) / 8H``,
  ``H = sum h_i``);
* face centres and area vectors follow OpenFOAM's
  ``primitiveMeshFaceCentresAndAreas`` (a quad is split into four
  triangles to its vertex mean); a side quad lies in a vertical plane, so
  the split is done in the plane's (along-edge, z) coordinates;
* skewness and non-orthogonality follow ``primitiveMeshTools``, with the
  owner centre mirrored across boundary faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .edges import edge_sides
from .foam_checks import FOAM_MAX_NON_ORTHOGONALITY_DEG, FOAM_MAX_SKEWNESS
from .tolerances import REGULAR_MAX_HEIGHT_CELLS, REGULAR_MAX_SLOPE, REGULAR_MIN_HEIGHT_CELLS

@dataclass(frozen=True)
class FoamCellWorst:
    """Worst figure of the faces of the cells of each base triangle.

    Attributes
    ----------
    skewness : (t,) float64
    non_orthogonality_deg : (t,) float64
        0 where no face was checked.
    """

    skewness: np.ndarray
    non_orthogonality_deg: np.ndarray

    def bad_triangles(self, max_skewness=FOAM_MAX_SKEWNESS, max_non_orth=FOAM_MAX_NON_ORTHOGONALITY_DEG) -> np.ndarray:
        """Sorted base triangles next to a face that checkMesh would reject."""
        return np.flatnonzero((self.skewness > max_skewness) | (self.non_orthogonality_deg > max_non_orth))


#: Faces (levels times base triangles or edges) per block: cache-sized temporaries.
BLOCK_FACES = 16384

_TINY = 1e-300


def column_centres(xy: np.ndarray, triangles: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """(3, n, t) float64: exact centroids of the wedges over each base triangle, layer by layer (mm).

    Parameters
    ----------
    xy : (p, 2) float64
    triangles : (t, 3) int
    levels : (p, n + 1) float64
    """
    z_t = np.ascontiguousarray(levels.T)
    n = z_t.shape[0] - 1
    out = np.empty((3, n, len(triangles)))
    step = max(1, BLOCK_FACES // max(n, 1))
    for start in range(0, len(triangles), step):
        block = slice(start, start + step)
        tri = triangles[block]
        heights, sums = [], []
        for k in range(3):
            z = z_t[:, tri[:, k]]
            heights.append(z[1:] - z[:-1])
            sums.append(z[1:] + z[:-1])
        total = heights[0] + heights[1] + heights[2]
        total[total == 0] = 1.0
        for axis in range(2):
            x = [xy[tri[:, k], axis] for k in range(3)]
            out[axis, :, block] = ((x[0] + x[1] + x[2]) * total + x[0] * heights[0] + x[1] * heights[1]
                                   + x[2] * heights[2]) / (4.0 * total)
        out[2, :, block] = ((sums[0] + sums[1] + sums[2]) * total + heights[0] * sums[0] + heights[1] * sums[1]
                            + heights[2] * sums[2]) / (8.0 * total)
    return out


def _level_faces(xy, z_t, centres, tri, block):
    """Worst skewness and cosine of the level triangles of a block of base triangles: (b,) each.

    Level ``j`` of a base triangle joins its cell ``j - 1`` (the owner,
    below) to cell ``j``; levels 0 and ``n`` are boundary faces.
    """
    x = [xy[tri[:, k], 0] for k in range(3)]
    y = [xy[tri[:, k], 1] for k in range(3)]
    z = [z_t[:, tri[:, k]] for k in range(3)]  # (n + 1, b)
    dx1, dy1, dx2, dy2 = x[1] - x[0], y[1] - y[0], x[2] - x[0], y[2] - y[0]
    dz1, dz2 = z[1] - z[0], z[2] - z[0]
    xc, yc = (x[0] + x[1] + x[2]) / 3.0, (y[0] + y[1] + y[2]) / 3.0
    zc = (z[0] + z[1] + z[2]) / 3.0
    rx = [xk - xc for xk in x]
    ry = [yk - yc for yk in y]
    sf = (0.5 * (dy1 * dz2 - dz1 * dy2), 0.5 * (dz1 * dx2 - dx1 * dz2), 0.5 * (dx1 * dy2 - dy1 * dx2))
    c = centres[:, :, block]  # (3, n, b)
    n = c.shape[1]

    def judge(rows, own, d):
        """Skewness and cosine of the faces at ``rows`` with owner centres ``own``; d None: boundary."""
        sfx, sfy, sfz = sf[0][rows], sf[1][rows], sf[2]
        sf_mag = np.sqrt(sfx * sfx + sfy * sfy + sfz * sfz)
        zf = zc[rows]
        cpf = (xc - own[0], yc - own[1], zf - own[2])
        sf_cpf = sfx * cpf[0] + sfy * cpf[1] + sfz * cpf[2]
        if d is None:
            along = sf_cpf / (sf_mag + _TINY)
            d = (sfx * (along / (sf_mag + _TINY)), sfy * (along / (sf_mag + _TINY)), sfz * (along / (sf_mag + _TINY)))
        sf_d = sfx * d[0] + sfy * d[1] + sfz * d[2]
        ratio = sf_cpf / (sf_d + _TINY)
        sv = (cpf[0] - ratio * d[0], cpf[1] - ratio * d[1], cpf[2] - ratio * d[2])
        d_mag = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        dots = [sv[0] * rx[k] + sv[1] * ry[k] + sv[2] * (z[k][rows] - zf) for k in range(3)]
        return sv, d_mag, dots, sf_d / (sf_mag * d_mag + _TINY)

    own = c[:, :-1]
    sv, d_mag, dots, cosine = judge(slice(1, n), own, c[:, 1:] - own)
    skew = _skewness(sv, d_mag, dots, 0.2)
    sv, d_mag, dots, _ = judge([0, n], c[:, [0, n - 1]], None)
    skew_b = _skewness(sv, d_mag, dots, 0.4)
    return np.maximum(skew.max(axis=0, initial=0.0), skew_b.max(axis=0)), cosine.min(axis=0, initial=1.0)


def _skewness(sv, d_mag, corner_dots, factor):
    """OpenFOAM's face skewness from the skewness vector ``sv`` (3 arrays), ``|d|`` and ``sv . (corner - centre)``."""
    sv_mag = np.sqrt(sv[0] * sv[0] + sv[1] * sv[1] + sv[2] * sv[2])
    reach = np.abs(corner_dots[0])
    for dots in corner_dots[1:]:
        np.maximum(reach, np.abs(dots), out=reach)
    # fd: the face's reach along sv_hat, at least factor |d|.
    fd = np.maximum(factor * d_mag + _TINY, reach / (sv_mag + _TINY))
    return sv_mag / fd


def _side_faces(xy, z_t, centres, a, b, own, nei):
    """Worst skewness and cosine over the layers of the side quads of a block of base edges: (e,) each.

    A side quad ``(a_k, b_k, b_k+1, a_k+1)`` is a trapezoid in the vertical
    plane through base edge ``a -> b``: with side heights ``ha``, ``hb`` its
    centre lies ``(ha + 2 hb) / 3 (ha + hb)`` of the way from ``a`` to ``b``,
    its area vector is ``(ha + hb) / 2 * (dy, -dx, 0)``. ``nei`` is None for
    boundary edges (all of the block).
    """
    xa, ya = xy[a, 0], xy[a, 1]
    dx, dy = xy[b, 0] - xa, xy[b, 1] - ya
    length = np.hypot(dx, dy)
    za, zb = z_t[:, a], z_t[:, b]  # (n + 1, e)
    za0, za1, zb0, zb1 = za[:-1], za[1:], zb[:-1], zb[1:]
    ha, hb = za1 - za0, zb1 - zb0
    sa, sb = za0 + za1, zb0 + zb1
    total = ha + hb
    total[total == 0] = 1.0
    fraction = (ha + 2.0 * hb) / (3.0 * total)
    fz = (2.0 * ha * sa + ha * sb + hb * sa + 2.0 * hb * sb) / (6.0 * total)
    c_own = centres[:, :, own]  # (3, n, e)
    cpf = (xa + fraction * dx - c_own[0], ya + fraction * dy - c_own[1], fz - c_own[2])
    # Dot products with the area vector, per unit of (ha + hb) / 2.
    cpf_n = dy * cpf[0] - dx * cpf[1]
    if nei is None:
        # The owner mirrored across the face: d is cpf's normal part.
        d_mag = np.abs(cpf_n) / length
        sv = (cpf[0] - dy * cpf_n / length ** 2, cpf[1] + dx * cpf_n / length ** 2, cpf[2])
        cosine = None
    else:
        d = centres[:, :, nei] - c_own
        d_n = dy * d[0] - dx * d[1]
        ratio = cpf_n / (d_n + _TINY)
        sv = (cpf[0] - ratio * d[0], cpf[1] - ratio * d[1], cpf[2] - ratio * d[2])
        d_mag = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        cosine = (d_n / (length * d_mag + _TINY)).min(axis=0)
    # Corners less the centre: along the edge by -fraction or 1 - fraction, and in z.
    along = sv[0] * dx + sv[1] * dy
    dots = [sv[2] * (z - fz) for z in (za0, zb0, zb1, za1)]
    dots[0] -= fraction * along
    dots[3] -= fraction * along
    dots[1] += (1.0 - fraction) * along
    dots[2] += (1.0 - fraction) * along
    skew = _skewness(sv, d_mag, dots, 0.2 if nei is not None else 0.4).max(axis=0)
    return skew, (np.ones(len(a)) if cosine is None else cosine)


def column_foam_worst(xy: np.ndarray, triangles: np.ndarray, levels: np.ndarray,
                      checked: np.ndarray | None = None) -> FoamCellWorst:
    """The worst OpenFOAM face figures over the cells of each base triangle.

    Parameters
    ----------
    xy : (p, 2) float64
        Column positions (mm, local frame).
    triangles : (t, 3) int
        Base triangles, counter-clockwise.
    levels : (p, n + 1) float64
        Node heights of each column, increasing.
    checked : (t,) bool, optional
        Judge only the faces of these triangles' cells (both sides of each
        face are updated); by default every face.

    Returns
    -------
    FoamCellWorst
        ``(t,)`` arrays: the worst skewness and non-orthogonality (degrees)
        of the faces of each base triangle's cells; 0 where none was judged.
    """
    t = len(triangles)
    skew = np.zeros(t)
    cosine = np.ones(t)
    if t == 0:
        return FoamCellWorst(skew, np.zeros(t))
    z_t = np.ascontiguousarray(levels.T)
    n = z_t.shape[0] - 1
    centres = column_centres(xy, triangles, levels)
    own_tri, own_edge, nei_tri, _ = edge_sides(triangles)
    a = triangles[own_tri, own_edge]
    b = triangles[own_tri, (own_edge + 1) % 3]
    rows = np.arange(t) if checked is None else np.flatnonzero(checked)
    edges = np.arange(len(own_tri))
    if checked is not None:
        edges = edges[checked[own_tri] | ((nei_tri >= 0) & checked[np.maximum(nei_tri, 0)])]
    # Inner edges first, then the boundary: blocks of one kind each.
    edges = np.concatenate([edges[nei_tri[edges] >= 0], edges[nei_tri[edges] < 0]])
    n_inner = int((nei_tri[edges] >= 0).sum())
    edge_skew = np.zeros(len(edges))
    edge_cosine = np.ones(len(edges))
    step = max(1, BLOCK_FACES // max(n, 1))

    def level_block(start):
        block = rows[start:start + step]
        skew[block], cosine[block] = _level_faces(xy, z_t, centres, triangles[block], block)

    def side_block(start):
        stop = min(start + step, n_inner) if start < n_inner else start + step
        e = edges[start:stop]
        edge_skew[start:stop], edge_cosine[start:stop] = _side_faces(
            xy, z_t, centres, a[e], b[e], own_tri[e], nei_tri[e] if start < n_inner else None)

    side_starts = list(range(0, n_inner, step)) + list(range(n_inner, len(edges), step))
    jobs = [(level_block, s) for s in range(0, len(rows), step)] + [(side_block, s) for s in side_starts]
    # One thread: two gain nothing here (measured), the blocks are bound by numpy's per-call work.
    for job, start in jobs:
        job(start)
    # Each side face counts for the triangles on both of its sides.
    for side in (own_tri[edges], nei_tri[edges]):
        inside = side >= 0
        np.maximum.at(skew, side[inside], edge_skew[inside])
        np.minimum.at(cosine, side[inside], edge_cosine[inside])
    non_orth = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return FoamCellWorst(skew, non_orth)


def column_regular(xy: np.ndarray, triangles: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """(t, n) bool: the wedges of wedges that no check can reject, per base triangle and layer.

    A wedge is regular when its bottom and top slope at most
    ``REGULAR_MAX_SLOPE`` along each base edge and its three side edges are
    between ``REGULAR_MIN_HEIGHT_CELLS`` and ``REGULAR_MAX_HEIGHT_CELLS``
    times its longest base edge.
    """
    z_t = np.ascontiguousarray(levels.T)
    n = z_t.shape[0] - 1
    out = np.empty((len(triangles), n), dtype=bool)
    step = max(1, BLOCK_FACES // max(n, 1))
    for start in range(0, len(triangles), step):
        tri = triangles[start:start + step]
        z = [z_t[:, tri[:, k]] for k in range(3)]  # (n + 1, b)
        length2 = []
        flat = np.ones(z[0].shape, dtype=bool)  # level faces gentle along every edge
        for i, j in ((0, 1), (1, 2), (2, 0)):
            d = xy[tri[:, i]] - xy[tri[:, j]]
            l2 = d[:, 0] ** 2 + d[:, 1] ** 2
            length2.append(l2)
            dz = z[i] - z[j]
            flat &= dz * dz <= REGULAR_MAX_SLOPE ** 2 * l2
        size2 = np.maximum(np.maximum(length2[0], length2[1]), length2[2])
        heights = [zk[1:] - zk[:-1] for zk in z]
        low = np.minimum(np.minimum(heights[0], heights[1]), heights[2])
        high = np.maximum(np.maximum(heights[0], heights[1]), heights[2])
        ok = flat[:-1] & flat[1:]
        ok &= low * low >= REGULAR_MIN_HEIGHT_CELLS ** 2 * size2
        ok &= high * high <= REGULAR_MAX_HEIGHT_CELLS ** 2 * size2
        out[start:start + step] = ok.T
    return out


def column_cells(xy: np.ndarray, triangles: np.ndarray, levels: np.ndarray, cells: np.ndarray):
    """Some wedges of the extruded mesh on their own nodes, e.g. to judge their cell metrics.

    Parameters
    ----------
    cells : (s,) int
        Cell numbers ``triangle * n + layer``, as :func:`mesher.extrude.extrude_columns` numbers them.

    Returns
    -------
    points : (6 s, 3) float64
    wedges : (s, 6) int64
        ``arange(6 s)`` in rows: wedge ``i`` is cell ``cells[i]``.
    """
    n = levels.shape[1] - 1
    layer = cells % n
    columns = triangles[cells // n]  # (s, 3)
    node = columns * (n + 1) + layer[:, None]  # bottom nodes, as extrude numbers them
    node = np.concatenate([node, node + 1], axis=1).ravel()  # (6 s,) in wedge order
    corner = np.concatenate([columns, columns], axis=1).ravel()
    points = np.empty((len(node), 3))
    points[:, 0] = np.take(xy[:, 0], corner)
    points[:, 1] = np.take(xy[:, 1], corner)
    points[:, 2] = np.take(levels.ravel(), node)
    return points, np.arange(len(node), dtype=np.int64).reshape(-1, 6)
