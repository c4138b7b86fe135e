"""OpenFOAM's face checks, computed the way ``checkMesh`` computes them.

pentamesh uses them to leave out the few columns whose cells ``checkMesh``
would reject (face skewness above 4, non-orthogonality above 90 degrees), so
that meshes of real scans pass the solver's own check the first time.
Formulas follow OpenFOAM's ``primitiveMeshTools`` (faceSkewness,
faceOrthogonality); cell centres are exact wedge centroids, which equal
OpenFOAM's pyramid-decomposition centres for wedges with planar faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import vec3
from .topology import FaceTopology, face_topology
from .threads import pool_size
from .volume import WEDGE_TETRAHEDRA

#: checkMesh calls a face highly skewed above this value.
FOAM_MAX_SKEWNESS = 4.0
#: checkMesh counts a face as an orthogonality error above this angle (degrees).
FOAM_MAX_NON_ORTHOGONALITY_DEG = 90.0


def _wedge_centroids_t(points_t: np.ndarray, wedges: np.ndarray) -> np.ndarray:
    """(3, k) float64: volume centroids of wedges (the tetrahedra of :data:`mesher.volume.WEDGE_TETRAHEDRA`).

    ``points_t`` (3, n) holds the node coordinates component-first.
    """
    corner = [vec3.gather(points_t, wedges[:, k]) for k in range(6)]
    total = np.zeros((3, len(wedges)))
    weight = np.zeros(len(wedges))
    for a, b, c, d in WEDGE_TETRAHEDRA:
        pa = corner[a]
        vol = vec3.dot(corner[b] - pa, vec3.cross(corner[c] - pa, corner[d] - pa))
        total += vol * (pa + corner[b] + corner[c] + corner[d])
        weight += vol
    # The factors 1/6 (volumes) and 1/4 (tetrahedron centroids) cancel to 1/4.
    weight *= 4.0
    weight[weight == 0] = 1.0
    total /= weight
    return total


def _face_centres_areas_t(corner: list) -> tuple[np.ndarray, np.ndarray]:
    """Centres and area vectors (3, f) of faces from their s corners (3, f) each.

    OpenFOAM's ``primitiveMeshFaceCentresAndAreas``: a triangle's centre is
    its vertex mean; a polygon is split into triangles to its vertex mean,
    whose centres are averaged by area.
    """
    s = len(corner)
    if s == 3:
        centres = corner[0] + corner[1]
        centres += corner[2]
        centres /= 3.0
        areas = vec3.cross(corner[1] - corner[0], corner[2] - corner[0])
        areas *= 0.5
        return centres, areas
    mid = corner[0] + corner[1]
    for k in range(2, s):
        mid += corner[k]
    mid /= s
    centres = np.zeros_like(mid)
    areas = np.zeros_like(mid)
    mags = np.zeros(mid.shape[1])
    for k in range(s):
        a, b = corner[k], corner[(k + 1) % s]
        n = vec3.cross(b - a, mid - a)
        m = vec3.norm(n)
        centres += m * (a + b + mid)
        areas += n
        mags += m
    mags *= 3.0
    mags[mags == 0] = 1.0
    centres /= mags
    areas *= 0.5
    return centres, areas


@dataclass(frozen=True)
class FoamFaceChecks:
    """Per-face skewness and non-orthogonality.

    Attributes
    ----------
    owner, neighbour : (f,) int64
        Cells on either side of each internal face.
    skewness : (f,) float64
    non_orthogonality_deg : (f,) float64
    """

    owner: np.ndarray
    neighbour: np.ndarray
    skewness: np.ndarray
    non_orthogonality_deg: np.ndarray


#: Faces per block: keeps temporaries in cache and lets two threads share the work.
BLOCK_FACES = 16384


def _block_checks(points_t, cc_t, nodes, own, nei):
    """Skewness and non-orthogonality of one block of faces of one shape.

    ``points_t`` (3, n) and ``cc_t`` (3, k) are node and cell centres,
    component-first; ``nodes`` (f, s), ``own`` and ``nei`` (f,) the faces.
    """
    corner = [vec3.gather(points_t, nodes[:, k]) for k in range(nodes.shape[1])]
    fc, sf = _face_centres_areas_t(corner)
    internal = nei >= 0
    cpf = fc - vec3.gather(cc_t, own)
    sf_mag = vec3.norm(sf)
    # Inside, d joins the two cell centres; on the boundary it is the owner's
    # offset to the face along the face normal (OpenFOAM mirrors the owner).
    d = vec3.gather(cc_t, np.where(internal, nei, own))
    d -= vec3.gather(cc_t, own)
    boundary = ~internal
    if boundary.any():
        unit = sf[:, boundary] / (sf_mag[boundary] + 1e-300)
        d[:, boundary] = unit * vec3.dot(unit, cpf[:, boundary])
    sf_d = vec3.dot(sf, d)
    sv = cpf - (vec3.dot(sf, cpf) / (sf_d + 1e-300)) * d
    sv_mag = vec3.norm(sv)
    sv_hat = sv / (sv_mag + 1e-300)
    d_mag = vec3.norm(d)
    # OpenFOAM normalises by 0.2 |d| inside and 0.4 |d| on the boundary.
    fd = np.where(internal, 0.2, 0.4) * d_mag + 1e-300
    for point in corner:
        np.maximum(fd, np.abs(vec3.dot(sv_hat, point - fc)), out=fd)
    cos = sf_d / (sf_mag * d_mag + 1e-300)
    non_orth = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    non_orth[boundary] = 0.0
    return sv_mag / fd, non_orth


def foam_face_checks(points: np.ndarray, wedges: np.ndarray, topology: FaceTopology | None = None,
                     cells: np.ndarray | None = None, checkpoint=None) -> FoamFaceChecks:
    """OpenFOAM's skewness and non-orthogonality of every face.

    Boundary faces get OpenFOAM's boundary skewness (the owner centre mirrored
    across the face) and a non-orthogonality of 0; their ``neighbour`` is -1.
    Blocks of faces run on two threads (numpy releases the GIL).

    Parameters
    ----------
    cells : (k,) bool, optional
        Check only the faces of these cells (both sides of each face are
        still used); by default every face.
    """
    from concurrent.futures import ThreadPoolExecutor

    topology = topology or face_topology(wedges)
    jobs = []
    for nodes, own, nei in ((topology.tri_nodes, topology.tri_owner, topology.tri_neighbour),
                            (topology.quad_nodes, topology.quad_owner, topology.quad_neighbour)):
        if cells is not None:
            keep = cells[own] | ((nei >= 0) & cells[np.maximum(nei, 0)])
            nodes, own, nei = nodes[keep], own[keep], nei[keep]
        jobs += [(nodes[start:start + BLOCK_FACES], own[start:start + BLOCK_FACES], nei[start:start + BLOCK_FACES])
                 for start in range(0, len(nodes), BLOCK_FACES)]
    if not jobs:
        empty = np.zeros(0)
        return FoamFaceChecks(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), empty, empty)
    points_t = np.ascontiguousarray(points.T)
    # Centroids of the cells the faces touch, indexed by cell id (component-first).
    needed = np.unique(np.concatenate([np.concatenate([own, nei[nei >= 0]]) for _, own, nei in jobs]))
    cc_t = np.zeros((3, len(wedges)))
    with ThreadPoolExecutor(max_workers=pool_size(2)) as pool:
        blocks = [needed[start:start + BLOCK_FACES] for start in range(0, len(needed), BLOCK_FACES)]
        for rows, centres in zip(blocks, pool.map(lambda r: _wedge_centroids_t(points_t, wedges[r]), blocks)):
            cc_t[:, rows] = centres
        check = checkpoint or (lambda: None)

        def block(job):
            check()
            return _block_checks(points_t, cc_t, *job)

        results = list(pool.map(block, jobs))
    return FoamFaceChecks(np.concatenate([job[1] for job in jobs]), np.concatenate([job[2] for job in jobs]),
                          np.concatenate([r[0] for r in results]), np.concatenate([r[1] for r in results]))


def foam_aspect_ratio(points: np.ndarray, wedges: np.ndarray, topology: FaceTopology | None = None) -> np.ndarray:
    """(k,) float64: OpenFOAM's cell aspect ratio (``cellClosedness``).

    The larger of max/min over x, y, z of the summed absolute face-area
    components, and ``sum / 6 / V^(2/3)`` (the hydraulic aspect ratio);
    checkMesh fails cells above 1000.
    """
    topology = topology or face_topology(wedges)
    k = len(wedges)
    points_t = np.ascontiguousarray(points.T)
    summed = np.zeros((3, k))
    for nodes, own, nei in ((topology.tri_nodes, topology.tri_owner, topology.tri_neighbour),
                            (topology.quad_nodes, topology.quad_owner, topology.quad_neighbour)):
        magnitude = np.empty((3, len(nodes)))
        for start in range(0, len(nodes), BLOCK_FACES):
            block = slice(start, start + BLOCK_FACES)
            corner = [vec3.gather(points_t, nodes[block, j]) for j in range(nodes.shape[1])]
            np.abs(_face_centres_areas_t(corner)[1], out=magnitude[:, block])
        internal = nei >= 0
        for axis in range(3):
            summed[axis] += np.bincount(own, weights=magnitude[axis], minlength=k)
            summed[axis] += np.bincount(nei[internal], weights=magnitude[axis, internal], minlength=k)
    from .volume import wedge_volumes

    volume = np.maximum(wedge_volumes(points, wedges), 1e-300)
    cartesian = summed.max(axis=0) / (summed.min(axis=0) + 1e-300)
    hydraulic = summed.sum(axis=0) / 6.0 / volume ** (2.0 / 3.0)
    return np.maximum(cartesian, hydraulic)


def foam_summary(points: np.ndarray, wedges: np.ndarray, topology: FaceTopology | None = None,
                 checkpoint=None) -> dict:
    """The figures checkMesh prints, as pentamesh computes them (JSON-ready); ``checkpoint``
    is called between blocks of faces (Cancel)."""
    topology = topology or face_topology(wedges)
    checks = foam_face_checks(points, wedges, topology, checkpoint=checkpoint)
    internal = checks.neighbour >= 0
    non_orth = checks.non_orthogonality_deg[internal]
    aspect = foam_aspect_ratio(points, wedges, topology)
    return {
        "max_skewness": float(checks.skewness.max()),
        "highly_skew_faces": int((checks.skewness > FOAM_MAX_SKEWNESS).sum()),
        "max_non_orthogonality_deg": float(non_orth.max()) if len(non_orth) else 0.0,
        "average_non_orthogonality_deg": float(non_orth.mean()) if len(non_orth) else 0.0,
        "severely_non_orthogonal_faces": int((non_orth > 70.0).sum()),
        "max_aspect_ratio": float(aspect.max()),
        "high_aspect_ratio_cells": int((aspect > 1000.0).sum()),
        "source": "OpenFOAM primitiveMeshTools formulas (checkMesh), computed by pentamesh",
    }
