"""Per-cell quality of a wedge mesh: the numbers Fluent, VTK and OpenFOAM show.

All metrics are computed for every cell at once, with numpy, in blocks of
cells sized for the processor cache (optionally on both cores); nothing loops
over cells in Python. The metrics of one block are :mod:`mesher.wedge_metrics`;
this module runs the blocks and adds the neighbour term of orthogonal quality.
Wedges are in Gmsh prism order (see :mod:`mesher.volume`) and may have any
shape: pentamesh's own wedges have side edges along z, but no formula here
assumes it.

Geometry shared by the metrics
------------------------------
- Face area vectors ``A_i`` point out of the cell: ``A = (p1 - p0) x (p2 - p0) / 2``
  for a triangle and ``A = (p2 - p0) x (p3 - p1) / 2`` (the vector area of the
  loop) for a quad, faces and node order as in :data:`mesher.wedge.WEDGE_FACES`.
- Face centroids: the vertex mean for triangles; for quads the area centroid of
  the split into triangles (p0, p1, p2) and (p0, p2, p3), each weighted by its
  area projected on ``A``. Exact for planar quads (all of pentamesh's).
- Cell centroid: the volume centroid, as OpenFOAM computes it
  (``primitiveMeshCellCentresAndVols``): pyramids from the mean of the face
  centroids to each face, weighted by their volumes. Exact for planar faces.

Degenerate cells (a collapsed edge or face) get the worst value of each metric
instead of NaN: skewness 1, squish 1, orthogonal quality 0, scaled Jacobian 0,
and infinite aspect and edge ratios.
"""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import vec3
from .topology import FaceTopology, face_topology
from .threads import pool_size
from .wedge import wedge_volumes
from .wedge_metrics import block_metrics

#: The 9 edges of a wedge as (tail, head) node pairs: bottom, top, vertical.
EDGES = ((0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5))

#: Cells per block: the block's temporaries (a few MB) stay in the cache.
BLOCK_CELLS = 4096

#: Faces per block of the neighbour term.
FACE_BLOCK = 4 * BLOCK_CELLS

# Degenerate cells divide by zero; they get their worst values in _sanitise.
# np.errstate holds per thread, so each job sets it.
_QUIET = dict(divide="ignore", invalid="ignore", over="ignore")


@dataclass(frozen=True)
class MetricInfo:
    """How to read one metric.

    Attributes
    ----------
    name : str
        Key in :meth:`CellQuality.as_dict` and in reports.
    label : str
        Name for tables and plots.
    worse : str
        ``"high"`` when larger values are worse, ``"low"`` otherwise.
    limit : float or None
        The usual acceptance limit (beyond it the solver complains).
    source : str
        Whose definition this is.
    bounds : tuple of float or None
        Fixed range of the metric for histograms, if it has one.
    """

    name: str
    label: str
    worse: str
    limit: float | None
    source: str
    bounds: tuple | None = None


#: Every metric of :class:`CellQuality`, in report order.
METRICS = (
    MetricInfo("skewness", "equiangle skewness", "high", 0.95, "Fluent / Verdict wedge_equiangle_skew", (0.0, 1.0)),
    MetricInfo("aspect_ratio", "aspect ratio", "high", 1000.0, "Fluent"),
    MetricInfo("squish", "squish", "high", 0.99, "Fluent (our reading)", (0.0, 1.0)),
    MetricInfo("orthogonal_quality", "orthogonal quality", "low", 0.01, "Fluent", (0.0, 1.0)),
    MetricInfo("scaled_jacobian", "scaled Jacobian", "low", 0.0, "Verdict wedge_scaled_jacobian"),
    MetricInfo("edge_ratio", "edge ratio", "high", None, "Verdict wedge_edge_ratio"),
    MetricInfo("volume", "volume (mm^3)", "low", 0.0, "Verdict wedge_volume"),
)
METRIC_INFO = {m.name: m for m in METRICS}


@dataclass(frozen=True)
class CellQuality:
    """Quality metrics of every wedge of a mesh, all ``(k,) float64`` unless noted.

    Attributes
    ----------
    skewness : (k,) float64
        Normalised equiangle skewness, 0 (ideal) to 1 (degenerate). Over the
        corner angles of each face, ``max[(θmax - θe) / (180 - θe),
        (θe - θmin) / θe]`` with ``θe`` = 60° on the triangles and 90° on the
        quads, then the maximum over the five faces. This is Fluent's skewness
        for prisms and, term for term, Verdict's ``wedge_equiangle_skew``
        (``tri_equiangle_skew`` / ``quad_equiangle_skew`` of the five faces,
        sandialabs/verdict ``V_WedgeMetric.cpp`` and ``V_QuadMetric.cpp``),
        which vtkMeshQuality calls. Angles are those between the 3D edge
        vectors; as in Verdict, a quad with a corner whose normal
        ``e_{i-1} x e_i`` opposes the quad normal ``(p2 - p0) x (p3 - p1)``
        (a concave or bow-tie quad) has its largest angle taken as reflex,
        ``360 - θ``, so the skewness of such a cell exceeds 1.
    aspect_ratio : (k,) float64
        Fluent's aspect ratio: the largest over the smallest of the distances
        from the cell centroid to its nodes and the normal distances
        ``|A_i . f_i| / |A_i|`` from the cell centroid to its face centroids
        (Fluent User's Guide, mesh quality). A unit cube gives sqrt(3); a right
        prism on an equilateral triangle with all edges equal gives sqrt(7).
    squish : (k,) float64
        ``1 - min_i cos(A_i, f_i)`` over the five faces, ``f_i`` from the cell
        centroid to the face centroid. 0 is ideal, 1 is worst (a face seen
        from behind, cos < 0, counts as 1).
    orthogonal_quality : (k,) float64
        Fluent's orthogonal quality, ``min_i min(cos(A_i, f_i), cos(A_i, c_i))``,
        ``c_i`` from the cell centroid to the centroid of the cell across face
        ``i`` (boundary faces use the ``f_i`` term alone). 1 is ideal, 0 worst;
        like squish, clipped to Fluent's range [0, 1]. Its neighbour term is
        OpenFOAM's non-orthogonality: ``cos(A_i, c_i) = cos(angle)``.
    scaled_jacobian : (k,) float64
        Verdict's ``wedge_scaled_jacobian``: at each node k the determinant of
        its three edges, ``(x_b - x_k) . ((x_a - x_k) x (x_c - x_k))`` in
        Verdict's order, divided by the product of the three edge lengths; the
        minimum over the six nodes times ``2 / sqrt(3)``. 1 for a right prism
        on an equilateral triangle; negative when inverted.
    edge_ratio : (k,) float64
        Verdict's ``wedge_edge_ratio``: longest over shortest of the 9 edges.
    volume : (k,) float64
        Verdict's ``wedge_volume`` (mm^3): the 11 tetrahedra around the centres
        of the three quads, which sums to ``(1/3) sum_f A_f . (m_f - o)`` with
        ``m_f`` the vertex mean of face ``f`` (exact for planar faces).
    centroid : (k, 3) float64
        Volume centroid of each cell (mm).
    nonpositive : (k,) bool
        Cells whose :func:`mesher.wedge.wedge_volumes` is zero or negative:
        the same test the exporters refuse a mesh on.
    """

    skewness: np.ndarray
    aspect_ratio: np.ndarray
    squish: np.ndarray
    orthogonal_quality: np.ndarray
    scaled_jacobian: np.ndarray
    edge_ratio: np.ndarray
    volume: np.ndarray
    centroid: np.ndarray
    nonpositive: np.ndarray

    @property
    def n_cells(self) -> int:
        return len(self.volume)

    @property
    def equiangle_skew(self) -> np.ndarray:
        """Verdict's name for :attr:`skewness` (the same numbers)."""
        return self.skewness

    def as_dict(self) -> dict[str, np.ndarray]:
        """``{metric name: (k,) float64}`` in the order of :data:`METRICS`."""
        return {m.name: getattr(self, m.name) for m in METRICS}


def _neighbour_cosines(points_t: np.ndarray, centroid_t: np.ndarray, nodes: np.ndarray, owner, neighbour):
    """cos(A, c) for a block of interior faces.

    Parameters
    ----------
    points_t : (3, N) float64
    centroid_t : (3, k) float64
        Cell centroids, component first.
    nodes : (f, m) int64
        Face nodes (m = 3 or 4), ordered outward from ``owner``.
    owner, neighbour : (f,) int64

    Returns
    -------
    (f,) float64
        Cosine between the face area vector and the vector from the owner's
        centroid to the neighbour's; the same seen from either cell.
    """
    p = np.take(points_t, nodes.T, axis=1)  # (3, m, f)
    if len(nodes.T) == 3:
        normal = vec3.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    else:
        normal = vec3.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    between = np.take(centroid_t, neighbour, axis=1)
    between -= np.take(centroid_t, owner, axis=1)
    return vec3.dot(normal, between) / np.sqrt(vec3.dot(normal, normal) * vec3.dot(between, between))


def _sanitise(fields: dict) -> None:
    """Give degenerate cells the worst value of each metric instead of NaN."""
    worst = {
        "skewness": 1.0,
        "aspect_ratio": np.inf,
        "squish": 1.0,
        "orthogonal_quality": 0.0,
        "scaled_jacobian": 0.0,
        "edge_ratio": np.inf,
        "volume": 0.0,
    }
    for name, value in worst.items():
        array = fields[name]
        array[np.isnan(array)] = value
    np.maximum(fields["skewness"], 0.0, out=fields["skewness"])
    # Fluent's ranges; an inward-facing face (cos < 0) is simply the worst.
    np.clip(fields["squish"], 0.0, 1.0, out=fields["squish"])
    np.clip(fields["orthogonal_quality"], 0.0, 1.0, out=fields["orthogonal_quality"])


def cell_quality(
    mesh,
    wedges: np.ndarray | None = None,
    topology: FaceTopology | None = None,
    workers: int | None = None,
    checkpoint=None,
) -> CellQuality:
    """Compute every quality metric of every wedge.

    Parameters
    ----------
    mesh : VolumeMesh or (n, 3) float64
        The mesh, or its node coordinates (mm) when ``wedges`` is given.
    wedges : (k, 6) int64, optional
        Gmsh prism order; required when ``mesh`` is an array of points.
    topology : FaceTopology, optional
        :func:`mesher.topology.face_topology` of the wedges, if the caller
        has it already (for large meshes it takes longer than the metrics).
    workers : int, optional
        Threads working on blocks of cells (numpy releases the GIL in its
        loops); by default 1: on this 2-core machine two threads were slower
        (memory-bound), measured in benchmarks/bench_quality.py.
    checkpoint : callable, optional
        Called before each block of cells or faces; raises to stop (Cancel).

    Returns
    -------
    CellQuality
    """
    points, wedges = _points_and_wedges(mesh, wedges)
    n_cells = len(wedges)
    points_t = np.ascontiguousarray(points.T)
    if topology is None:
        topology = face_topology(wedges)
    fields, ortho = _output_arrays(n_cells)
    cell_jobs = [functools.partial(_cell_block, points_t, wedges, fields, start)
                 for start in range(0, n_cells, BLOCK_CELLS)]
    faces = (
        (topology.tri_nodes, topology.tri_owner, topology.tri_neighbour),
        (topology.quad_nodes, topology.quad_owner, topology.quad_neighbour),
    )
    cosines = [np.empty(len(owner)) for _, owner, _ in faces]
    face_jobs = [functools.partial(_face_block, points_t, fields["centroid"], nodes, owner, neighbour, cosine, start)
                 for (nodes, owner, neighbour), cosine in zip(faces, cosines)
                 for start in range(0, len(owner), FACE_BLOCK)]
    # The face jobs need every centroid: all cell jobs finish first.
    _run(cell_jobs, face_jobs, workers=pool_size(workers or 1), threaded=n_cells > BLOCK_CELLS, checkpoint=checkpoint)
    with np.errstate(**_QUIET):  # NaN cosines of degenerate cells
        for (_, owner, neighbour), cosine in zip(faces, cosines):
            np.minimum.at(ortho, owner, cosine)
            np.minimum.at(ortho, neighbour, cosine)

    # The exporters' own test, on the few cells that could fail it.
    nonpositive = np.zeros(n_cells, dtype=bool)
    suspects = np.flatnonzero(fields.pop("maybe_nonpositive"))
    nonpositive[suspects] = wedge_volumes(points, wedges[suspects]) <= 0.0

    _sanitise(fields)
    centroid = np.ascontiguousarray(fields.pop("centroid").T)
    for values in (*fields.values(), centroid, nonpositive):
        values.setflags(write=False)
    return CellQuality(centroid=centroid, nonpositive=nonpositive, **fields)


def _points_and_wedges(mesh, wedges) -> tuple[np.ndarray, np.ndarray]:
    """The ``(n, 3) float64`` points and ``(k, 6) int64`` wedges of either form :func:`cell_quality` takes."""
    if hasattr(mesh, "wedges"):
        # A VolumeMesh, recognised by its arrays: mesher.volume imports this
        # module (for VolumeMesh.quality), so this one must not import it.
        points, wedges = mesh.points, mesh.wedges
    else:
        if wedges is None:
            raise TypeError("cell_quality(points, wedges): wedges are required with an array of points")
        points = mesh
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    wedges = np.asarray(wedges, dtype=np.int64).reshape(-1, 6)
    return points, wedges


def _output_arrays(n_cells: int) -> tuple[dict, np.ndarray]:
    """Empty output arrays the blocks write into.

    Returns
    -------
    fields : dict of str to ndarray
        Every metric of :data:`METRICS` as (k,), ``centroid`` (3, k) and
        ``maybe_nonpositive`` (k,) bool (see :func:`mesher.wedge_metrics.block_metrics`).
    ortho : (k + 1,) float64
        ``fields["orthogonal_quality"]`` and one slot past the cells, which
        takes the neighbour term of boundary faces (neighbour -1), so that no
        face list needs masking.
    """
    fields = {m.name: np.empty(n_cells) for m in METRICS}
    ortho = np.empty(n_cells + 1)
    fields["orthogonal_quality"] = ortho[:n_cells]
    fields["centroid"] = np.empty((3, n_cells))
    fields["maybe_nonpositive"] = np.empty(n_cells, dtype=bool)
    return fields, ortho


def _cell_block(points_t: np.ndarray, wedges: np.ndarray, fields: dict, start: int) -> None:
    """The per-cell metrics of cells ``start`` to ``start + BLOCK_CELLS``, into ``fields``."""
    block = slice(start, start + BLOCK_CELLS)
    with np.errstate(**_QUIET):
        block_metrics(points_t, wedges[block].T, {name: values[..., block] for name, values in fields.items()})


def _face_block(points_t: np.ndarray, centroid_t: np.ndarray, nodes: np.ndarray, owner: np.ndarray,
                neighbour: np.ndarray, cosines: np.ndarray, start: int) -> None:
    """The neighbour cosines of faces ``start`` to ``start + FACE_BLOCK`` of one shape, into ``cosines``."""
    block = slice(start, start + FACE_BLOCK)
    cosine = cosines[block]
    with np.errstate(**_QUIET):
        cosine[:] = _neighbour_cosines(points_t, centroid_t, nodes[block], owner[block], neighbour[block])
    # A boundary face has no neighbour term: +inf leaves the minimum alone.
    cosine[neighbour[block] < 0] = np.inf


def _run(*job_lists, workers: int, threaded: bool, checkpoint=None) -> None:
    """Run lists of jobs (callables without arguments) one list after the other.

    With ``workers > 1`` and ``threaded``, each list runs on a pool of
    ``workers`` threads and is finished before the next starts.
    ``checkpoint`` is called before each job (what it raises stops the run).
    """
    check = checkpoint or (lambda: None)

    def run(job):
        check()
        job()

    if workers > 1 and threaded:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for jobs in job_lists:
                list(pool.map(run, jobs))
    else:
        for jobs in job_lists:
            for job in jobs:
                run(job)
