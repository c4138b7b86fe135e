"""The checks on columns equal the general face checks on the extruded wedges."""

import numpy as np
import pytest

from mesher.column_checks import column_cells, column_centres, column_foam_worst, column_regular
from mesher.extrude import column_face_topology, extrude_columns
from mesher.foam_checks import foam_face_checks


def _columns(seed=1, n_points=300, n_layers=6, jitter=0.5):
    """Random columns over a Delaunay triangulation, counter-clockwise, with rough levels."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 30.0, (n_points, 2))
    tri = Delaunay(xy).simplices
    p = xy[tri]
    cross = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    tri[cross < 0] = tri[cross < 0][:, [0, 2, 1]]
    base = 4.0 * np.sin(xy[:, 0] / 5.0) + rng.normal(0.0, jitter, n_points)
    heights = np.cumsum(rng.uniform(0.05, 2.0, (n_points, n_layers)), axis=1)
    return xy, tri, np.column_stack([base, base[:, None] + heights])


def _reference(xy, tri, levels, checked=None):
    """Worst skewness and non-orthogonality per base triangle from the general checks on the wedges."""
    n = levels.shape[1] - 1
    mesh = extrude_columns(xy, tri, levels)
    topology = column_face_topology(mesh.wedges, tri, n)
    cells = None if checked is None else checked[mesh.cell_column]
    faces = foam_face_checks(mesh.points, mesh.wedges, topology, cells)
    skew = np.zeros(len(tri))
    non_orth = np.zeros(len(tri))
    for side in (faces.owner, faces.neighbour):
        inside = side >= 0
        group = mesh.cell_column[side[inside]]
        np.maximum.at(skew, group, faces.skewness[inside])
        np.maximum.at(non_orth, group, faces.non_orthogonality_deg[inside])
    return skew, non_orth


@pytest.mark.parametrize("seed,n_layers", [(1, 6), (2, 1), (3, 30)])
def test_column_checks_equal_the_face_checks_on_the_wedges(seed, n_layers):
    xy, tri, levels = _columns(seed, n_layers=n_layers)
    skew, non_orth = _reference(xy, tri, levels)
    worst = column_foam_worst(xy, tri, levels)
    assert skew.max() > 1.0 and non_orth.max() > 30.0  # rough enough to matter
    np.testing.assert_allclose(worst.skewness, skew, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(worst.non_orthogonality_deg, non_orth, rtol=1e-9, atol=1e-9)


def test_checks_of_some_triangles_see_the_faces_of_their_cells_only():
    xy, tri, levels = _columns(4)
    checked = np.random.default_rng(0).random(len(tri)) < 0.2
    skew, non_orth = _reference(xy, tri, levels, checked)
    worst = column_foam_worst(xy, tri, levels, checked)
    np.testing.assert_allclose(worst.skewness, skew, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(worst.non_orthogonality_deg, non_orth, rtol=1e-9, atol=1e-9)
    # Triangles neither checked nor next to a checked one were not judged.
    near = np.zeros(int(tri.max()) + 1, dtype=bool)
    near[tri[checked].ravel()] = True
    far = ~near[tri].any(axis=1)
    assert far.any() and not worst.skewness[far].any()


def _wedge_centroids(points, wedges):
    """(k, 3) volume centroids from a split of each wedge into three tetrahedra."""
    p = points[wedges]
    total, weight = np.zeros((len(wedges), 3)), np.zeros(len(wedges))
    for a, b, c, d in ((0, 1, 2, 3), (1, 2, 3, 4), (2, 3, 4, 5)):
        volume = np.einsum("ij,ij->i", p[:, b] - p[:, a], np.cross(p[:, c] - p[:, a], p[:, d] - p[:, a])) / 6.0
        total += volume[:, None] * (p[:, a] + p[:, b] + p[:, c] + p[:, d]) / 4.0
        weight += volume
    return total / weight[:, None]


def test_column_centres_are_the_wedge_centroids():
    xy, tri, levels = _columns(5)
    mesh = extrude_columns(xy, tri, levels)
    centres = column_centres(xy, tri, levels)  # (3, n, t)
    np.testing.assert_allclose(centres.transpose(2, 1, 0).reshape(-1, 3), _wedge_centroids(mesh.points, mesh.wedges),
                               atol=1e-10)


def test_regular_screen_and_cells_follow_the_extruded_numbering():
    xy, tri, levels = _columns(6)
    mesh = extrude_columns(xy, tri, levels)
    regular = column_regular(xy, tri, levels).ravel()
    assert 0.1 < regular.mean() < 0.9
    cells = np.flatnonzero(~regular)
    points, wedges = column_cells(xy, tri, levels, cells)
    np.testing.assert_array_equal(points[wedges], mesh.points[mesh.wedges[cells]])
