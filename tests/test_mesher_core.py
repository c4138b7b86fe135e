"""Each stage of the two-surface mesher on tiny inputs with answers known by hand.

Rays (``mesher.project``), hit selection (``mesher.columns``), Segment K
(``mesher.footprint``), node distribution (``mesher.levels``), extrusion
(``mesher.extrude``), smoothing (``mesher.smooth``) and the projection frame
(``mesher.frame``). The end-to-end analytic cases are in ``test_pipeline.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from synthetic import closed_box_surface, grid_points, grid_triangles, z_ray_hits

from mesher.column_skewness import column_cell_skewness
from mesher.columns import (CONTACT, FOLD1, FOLD2, NO_SURFACE1, NO_SURFACE2, STATUS_NAMES, THIN, VALID,
                            select_columns)
from mesher.edges import edge_incidence, split_keys
from mesher.errors import ParameterError
from mesher.extrude import column_face_topology, extrude_columns
from mesher.footprint import (boundary_edges, build_footprint, coarse_lattice, refinement_levels,
                              triangle_components)
from mesher.frame import Frame, frame_from_axis, identity_frame, oriented_toward, pca_frame
from mesher.levels import MAX_LAYERS, Graded, UniformCount, UniformSpacing, cap_wall_layers, column_levels
from mesher.quality import cell_quality
from mesher.project import Lattice, RayHits, cast_z_rays, close_shell_seams, surface_orientation
from mesher.smooth import SMOOTHING_METHODS, Smoothing, smooth_levels
from mesher.topology import face_topology
from mesher.volume import wedge_volumes


def full_query(shape) -> np.ndarray:
    """(nx, ny) int64: every lattice node is a query, numbered row by row."""
    return np.arange(shape[0] * shape[1], dtype=np.int64).reshape(shape)


def hits_of(hits, q):
    """z and facing of the hits of query ``q``."""
    s = hits.starts()
    return hits.z[s[q]:s[q + 1]], hits.facing[s[q]:s[q + 1]]


# --------------------------------------------------------------------------- rays

#: One triangle (0, 0), (2, 0), (0, 2) on the plane z = 1 + 0.5 x + 0.25 y.
TRI_POINTS = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 2.0], [0.0, 2.0, 1.5]])
TRI = np.array([[0, 1, 2]], dtype=np.int64)
#: Nodes at -1, -0.5, ..., 3 in x and y: the triangle's corners and edges fall on nodes.
LATTICE = Lattice(np.array([-1.0, -1.0]), 0.5, (9, 9))


def plane_height(x, y):
    return 1.0 + 0.5 * x + 0.25 * y


def test_single_triangle_inside_outside_edge_and_vertex_each_counted_once():
    query = full_query(LATTICE.shape)
    hits = cast_z_rays(TRI_POINTS, TRI, LATTICE, query)
    i, j = np.meshgrid(np.arange(9), np.arange(9), indexing="ij")
    xy = LATTICE.xy(i.ravel(), j.ravel())
    x, y = xy[:, 0], xy[:, 1]
    tol = 1e-12
    inside_or_on = (x >= -tol) & (y >= -tol) & (x + y <= 2 + tol)
    counts = hits.counts()
    assert counts.max() == 1
    np.testing.assert_array_equal(counts == 1, inside_or_on)
    # 15 nodes: the 3 vertices, 9 on edges (not vertices), 3 strictly inside.
    assert counts.sum() == 15
    assert hits.n_queries == 81
    # Height from the triangle's plane in float64 (paper eq. 4).
    np.testing.assert_allclose(hits.z, plane_height(x[hits.query], y[hits.query]), rtol=0, atol=1e-12)
    assert np.all(hits.facing == 1)  # counter-clockwise from +z
    assert np.all(hits.triangle == 0)
    # The vertex (2, 0) is node (6, 2) and the mid-edge point (1, 1) is node (4, 4).
    for node, z in (((6, 2), 2.0), ((4, 4), 1.75), ((2, 2), 1.0)):
        zs, _ = hits_of(hits, query[node])
        assert zs.tolist() == [pytest.approx(z, abs=1e-12)]


def test_clockwise_triangle_faces_down():
    hits = cast_z_rays(TRI_POINTS, TRI[:, ::-1], LATTICE, full_query(LATTICE.shape))
    assert hits.counts().sum() == 15
    assert np.all(hits.facing == -1)


def test_query_grid_minus_one_casts_no_ray():
    query = full_query(LATTICE.shape)
    query[:, :4] = -1  # only y >= 1 asked
    renumbered = np.where(query >= 0, np.cumsum(query.ravel() >= 0).reshape(query.shape) - 1, -1)
    hits = cast_z_rays(TRI_POINTS, TRI, LATTICE, renumbered)
    # Nodes with y >= 1 (j >= 4) inside the triangle: y = 1 (3 nodes), 1.5 (2), 2 (1).
    assert hits.counts().sum() == 6
    assert hits.n_queries == int(renumbered.max()) + 1


def test_shared_edge_and_shared_vertex_counted_once():
    # A 4 x 4 grid of squares over [0, 2]^2, vertices and all edges on lattice nodes;
    # the inner vertex (1, 1) is shared by six triangles, the diagonals by two.
    pts = grid_points(2.0, 4, z=lambda x, y: 0.3 * x - 0.2 * y + 5.0, center=(1.0, 1.0))
    tris = grid_triangles(4, 4)
    hits = cast_z_rays(pts, tris, LATTICE, full_query(LATTICE.shape))
    i, j = np.meshgrid(np.arange(9), np.arange(9), indexing="ij")
    xy = LATTICE.xy(i.ravel(), j.ravel())
    on = (xy >= -1e-12).all(axis=1) & (xy <= 2 + 1e-12).all(axis=1)
    np.testing.assert_array_equal(hits.counts(), on.astype(int))
    np.testing.assert_allclose(hits.z, 0.3 * xy[hits.query, 0] - 0.2 * xy[hits.query, 1] + 5.0, atol=1e-12)


def test_closed_box_gives_two_hits_with_opposite_facing():
    box = closed_box_surface((0.25, 0.25, 1.0), (1.75, 1.75, 3.0))
    query = full_query(LATTICE.shape)
    hits = cast_z_rays(box.points, box.triangles, LATTICE, query)
    counts = hits.counts().reshape(LATTICE.shape)
    expected = np.zeros(LATTICE.shape, dtype=int)
    expected[3:6, 3:6] = 2  # x, y in {0.5, 1.0, 1.5}
    np.testing.assert_array_equal(counts, expected)
    for q in np.flatnonzero(counts.ravel()):
        z, facing = hits_of(hits, q)
        np.testing.assert_allclose(z, [1.0, 3.0], atol=1e-12)
        # Outward normals: the bottom faces -z, the top +z.
        assert facing.tolist() == [-1, 1]
    assert surface_orientation(box.points, box.triangles) == 1
    assert surface_orientation(box.points, box.triangles[:, ::-1]) == -1


def test_box_whose_walls_lie_on_lattice_lines_still_gives_two_hits():
    # Rays along the vertical walls touch them edge-on: the walls must not add hits.
    box = closed_box_surface((0.0, 0.0, 1.0), (1.5, 1.5, 3.0))
    hits = cast_z_rays(box.points, box.triangles, LATTICE, full_query(LATTICE.shape))
    counts = hits.counts().reshape(LATTICE.shape)
    expected = np.zeros(LATTICE.shape, dtype=int)
    expected[2:6, 2:6] = 2  # x, y in {0, 0.5, 1, 1.5}, walls included
    np.testing.assert_array_equal(counts, expected)
    assert set(hits.facing[::2].tolist()) == {-1} and set(hits.facing[1::2].tolist()) == {1}


def test_rays_agree_with_brute_force_on_a_bumpy_surface():
    rng = np.random.default_rng(3)
    pts = grid_points(10.0, 7, z=lambda x, y: np.sin(x) * np.cos(0.7 * y))
    pts[:, :2] += rng.uniform(-0.2, 0.2, size=(len(pts), 2)) * (np.abs(pts[:, :2]) < 4.9)
    from mesher.surface import Surface

    surface = Surface(pts, grid_triangles(7, 7))
    lattice = Lattice(np.array([-5.37, -5.11]), 0.31, (35, 34))
    hits = cast_z_rays(surface.points, surface.triangles, lattice, full_query(lattice.shape))
    i, j = np.meshgrid(np.arange(35), np.arange(34), indexing="ij")
    xy = lattice.xy(i.ravel(), j.ravel())
    brute = z_ray_hits(surface, xy)
    assert hits.counts().tolist() == [len(z) for z, _ in brute]
    np.testing.assert_allclose(hits.z, np.concatenate([z for z, _ in brute]), atol=1e-9)


def test_close_shell_seams_joins_a_glued_wall_but_keeps_a_real_gap():
    # One ray through a wall made of two glued shells: in at 1.0, out at 1.05,
    # in again at 1.1, out at 3.0 (outward surface: in = facing -1).
    hits = RayHits(
        query=np.array([0, 0, 0, 0, 1, 1, 1, 1]),
        z=np.array([1.0, 1.05, 1.1, 3.0, 1.0, 2.0, 4.0, 6.0]),
        facing=np.array([-1, 1, -1, 1, -1, 1, -1, 1], dtype=np.int8),
        triangle=np.arange(8),
        n_queries=2,
    )
    joined = close_shell_seams(hits, outward=1)
    assert joined.counts().tolist() == [2, 4]
    z0, f0 = hits_of(joined, 0)
    assert z0.tolist() == [1.0, 3.0] and f0.tolist() == [-1, 1]


# --------------------------------------------------------------------------- hit selection

def make_hits(per_query: list[list[tuple[float, int]]]) -> RayHits:
    """RayHits from ``[[(z, facing), ...] per query]`` (sorted by z within a query)."""
    q, z, f = [], [], []
    for i, rows in enumerate(per_query):
        for zz, ff in sorted(rows):
            q.append(i)
            z.append(zz)
            f.append(ff)
    return RayHits(np.array(q, dtype=np.int64), np.array(z, dtype=np.float64), np.array(f, dtype=np.int8),
                   np.arange(len(q), dtype=np.int64), len(per_query))


def test_select_columns_open_surfaces_every_status():
    cases = [
        # (surface 1 hits, surface 2 hits, expected status)
        ([(0.0, 1)], [(2.0, 1)], VALID),
        ([], [(2.0, 1)], NO_SURFACE1),
        ([(0.0, 1)], [], NO_SURFACE2),
        ([(0.0, 1), (1.0, -1), (1.5, 1)], [(3.0, 1)], FOLD1),  # nose seen along z
        ([(0.0, 1)], [(2.0, 1), (2.5, -1), (3.0, 1)], FOLD2),
        ([(0.0, 1)], [(-1.0, 1)], CONTACT),  # mask pressed into the skin
        ([(0.0, 1)], [(0.0, 1)], CONTACT),  # touching
        ([(0.0, 1)], [(0.05, 1)], THIN),
        ([(0.0, 1), (1.0, 1)], [], NO_SURFACE2),  # a fold without surface 2 is not counted as one
    ]
    h1 = make_hits([c[0] for c in cases])
    h2 = make_hits([c[1] for c in cases])
    cols = select_columns(h1, h2, False, False, 1, 1, min_thickness_mm=0.1)
    got = [STATUS_NAMES[s] for s in cols.status]
    assert got == [STATUS_NAMES[c[2]] for c in cases]
    assert cols.z1[0] == 0.0 and cols.z2[0] == 2.0 and cols.thickness[0] == 2.0
    assert np.isnan(cols.z1[1]) and np.isnan(cols.z2[2])
    assert cols.hits1.tolist() == [len(c[0]) for c in cases]
    assert cols.hits2.tolist() == [len(c[1]) for c in cases]
    assert cols.valid.tolist() == [s == VALID for s in cols.status]


def test_select_columns_closed_head_and_mask_shell():
    # Surface 1: a closed head with outward normals, back at -100 (facing -1),
    # front at 0 (facing +1). Surface 2: a closed shell wall, outward normals:
    # entering it from inside the cup is facing -1, leaving it +1.
    head = [(-100.0, -1), (0.0, 1)]
    cases = [
        (head, [(5.0, -1), (7.0, 1)], VALID, 5.0),  # inner side of the wall is surface 2
        (head, [(-1.0, -1), (2.0, 1)], CONTACT, np.nan),  # the front lies inside the wall
        (head, [(-60.0, -1), (-55.0, 1), (5.0, -1), (7.0, 1)], VALID, 5.0),  # a flap inside the head is ignored
        (head, [(5.0, -1), (6.0, 1), (8.0, -1), (9.0, 1)], FOLD2, np.nan),  # the wall crossed twice above
        ([(-100.0, -1), (-20.0, 1), (-10.0, -1), (0.0, 1), (5.0, -1), (6.0, 1)], [(9.0, -1), (10.0, 1)], FOLD1, np.nan),
        ([(-100.0, -1), (0.0, -1)], [(5.0, -1), (7.0, 1)], FOLD1, np.nan),  # last hit faces away from surface 2
        (head, [(0.05, -1), (7.0, 1)], THIN, np.nan),
    ]
    h1 = make_hits([c[0] for c in cases])
    h2 = make_hits([c[1] for c in cases])
    cols = select_columns(h1, h2, True, True, 1, 1, min_thickness_mm=0.1)
    assert [STATUS_NAMES[s] for s in cols.status] == [STATUS_NAMES[c[2]] for c in cases]
    for k, case in enumerate(cases):
        if case[2] == VALID:
            assert cols.z1[k] == 0.0 and cols.z2[k] == case[3]


def test_select_columns_respects_inward_orientation():
    # The same head and shell with inward normals (outward = -1): same answer.
    head = [(-100.0, 1), (0.0, -1)]
    h1 = make_hits([head, head])
    h2 = make_hits([[(5.0, 1), (7.0, -1)], [(-1.0, 1), (2.0, -1)]])
    cols = select_columns(h1, h2, True, True, -1, -1, min_thickness_mm=0.1)
    assert cols.status.tolist() == [VALID, CONTACT]


# --------------------------------------------------------------------------- Segment K

def mesh_edges(triangles):
    keys, inverse, counts = edge_incidence(triangles, int(triangles.max()) + 1)
    return split_keys(keys, int(triangles.max()) + 1), inverse, counts


def assert_conforming_rectangle(fp, lo, hi):
    """No hanging nodes, CCW triangles, area of the rectangle ``lo``-``hi``."""
    xy = fp.xy
    areas = fp.triangle_areas()
    assert areas.min() > 0  # all counter-clockwise, none degenerate
    assert areas.sum() == pytest.approx(np.prod(np.subtract(hi, lo)), rel=1e-12)
    edges, _, counts = mesh_edges(fp.triangles)
    assert counts.max() == 2
    # Edges used once are on the rectangle's outline; all others are shared by two.
    a, b = xy[edges[:, 0]], xy[edges[:, 1]]
    on_outline = np.zeros(len(edges), dtype=bool)
    for axis in (0, 1):
        for value in (lo[axis], hi[axis]):
            on_outline |= np.isclose(a[:, axis], value) & np.isclose(b[:, axis], value)
    np.testing.assert_array_equal(counts == 1, on_outline)
    # No node lies inside another triangle's edge (a hanging node).
    d = b - a
    rel = xy[None, :, :] - a[:, None, :]
    cross = d[:, None, 0] * rel[..., 1] - d[:, None, 1] * rel[..., 0]
    t = np.einsum("ek,enk->en", d, rel) / np.einsum("ek,ek->e", d, d)[:, None]
    hanging = (np.abs(cross) < 1e-9) & (t > 1e-9) & (t < 1 - 1e-9)
    assert not hanging.any()
    # Every node is used.
    assert np.array_equal(np.unique(fp.triangles), np.arange(fp.n_nodes))


def test_uniform_footprint_is_the_paper_grid():
    coarse = coarse_lattice(np.array([[0.0, 0.0], [6.0, 4.0]]), 1.0)
    assert coarse.shape == (7, 5)
    np.testing.assert_allclose(coarse.origin, [0.0, 0.0])
    fp = build_footprint(coarse)
    assert fp.n_nodes == 35 and len(fp.triangles) == 2 * 6 * 4
    assert_conforming_rectangle(fp, (0, 0), (6, 4))
    np.testing.assert_array_equal(fp.triangle_size_mm, 1.0)


def test_coarse_lattice_is_centred_on_bounds_it_covers():
    coarse = coarse_lattice(np.array([[0.0, 0.0], [5.5, 3.2]]), 1.0)
    assert coarse.shape == (7, 5)  # 6 x 4 cells cover 5.5 x 3.2
    lo = coarse.origin
    hi = coarse.origin + (np.array(coarse.shape) - 1) * coarse.spacing_mm
    np.testing.assert_allclose(0.5 * (lo + hi), [2.75, 1.6])
    assert np.all(lo <= [0.0, 0.0]) and np.all(hi >= [5.5, 3.2])


@pytest.mark.parametrize("levels", [1, 2, 3])
def test_refined_footprint_is_balanced_and_conforming(levels):
    coarse = coarse_lattice(np.array([[0.0, 0.0], [8.0, 7.0]]), 2.0)
    ncx, ncy = coarse.shape[0] - 1, coarse.shape[1] - 1
    refine = np.zeros((ncx, ncy), dtype=bool)
    refine[1, 1] = True
    refine[2, 1] = True
    fp = build_footprint(coarse, levels, refine)
    lo = coarse.origin
    hi = lo + np.array([ncx, ncy]) * 2.0
    assert_conforming_rectangle(fp, lo, hi)
    fine = 2.0 / 2 ** levels
    assert fp.lattice.spacing_mm == pytest.approx(fine)
    # The marked cells are refined to the fine size all over.
    centroids = fp.xy[fp.triangles].mean(axis=1)
    cell = np.floor((centroids - lo) / 2.0).astype(int)
    in_marked = refine[cell[:, 0], cell[:, 1]]
    np.testing.assert_allclose(fp.triangle_size_mm[in_marked], fine)
    assert fp.triangle_areas()[in_marked].sum() == pytest.approx(2 * 4.0)  # two 2 mm cells
    # 2:1 balance: triangles sharing an edge differ by at most one level.
    edges, inverse, counts = mesh_edges(fp.triangles)
    flat = inverse.ravel()
    order = np.argsort(flat, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    shared = counts == 2
    t1 = order[starts[shared]] // 3
    t2 = order[starts[shared] + 1] // 3
    ratio = fp.triangle_size_mm[t1] / fp.triangle_size_mm[t2]
    assert set(np.round(np.log2(ratio)).astype(int).tolist()) <= {-1, 0, 1}
    np.testing.assert_allclose(ratio, 2.0 ** np.round(np.log2(ratio)))
    # Cells far from the marked ones stay coarse.
    assert fp.triangle_size_mm.max() == pytest.approx(2.0)
    if levels == 3:
        assert set(np.unique(fp.triangle_size_mm).tolist()) == {0.25, 0.5, 1.0, 2.0}


def test_boundary_edges_and_components():
    tris = grid_triangles(3, 2)
    owner, local = boundary_edges(tris)
    assert len(owner) == 2 * (3 + 2)
    # Two separate squares (two triangles each) are two components.
    two = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    labels = triangle_components(two, 8)
    assert labels[0] == labels[1] and labels[2] == labels[3] and labels[0] != labels[2]
    # Touching at one vertex only is not connected (no shared edge).
    bow = np.array([[0, 1, 2], [2, 3, 4]])
    labels = triangle_components(bow, 5)
    assert labels[0] != labels[1]
    # A square's two triangles part along a closed edge (a seal line), and only there.
    square = np.array([[0, 1, 2], [0, 2, 3]])
    assert len(set(triangle_components(square, 4, closed_keys=np.array([0 * 4 + 2])).tolist())) == 2
    assert len(set(triangle_components(square, 4, closed_keys=np.array([0 * 4 + 1])).tolist())) == 1


@pytest.mark.parametrize("grid, refine, expected", [(1.0, None, 0), (1.0, 1.0, 0), (2.0, 1.0, 1), (5.0, 0.625, 3)])
def test_refinement_levels_accepts_powers_of_two(grid, refine, expected):
    assert refinement_levels(grid, refine) == expected


@pytest.mark.parametrize("grid, refine", [(1.0, 0.3), (2.0, 3.0), (1.0, 0.0), (1.0, -0.5), (0.0, None),
                                          (-1.0, None), (float("nan"), None), (1.0, 1.0 / 128)])
def test_refinement_levels_refuses_the_rest(grid, refine):
    with pytest.raises(ParameterError):
        refinement_levels(grid, refine)


# --------------------------------------------------------------------------- levels

THICK = np.array([0.5, 1.0, 3.0, 7.25, 20.0])


@pytest.mark.parametrize("rule", [UniformCount(1), UniformCount(7), UniformSpacing(0.6),
                                  Graded(0.1, 1.3, 8), Graded(0.2, 1.5, 6, side="top"), Graded(0.05, 1.0, 4)])
def test_levels_are_monotone_with_end_nodes_on_the_surfaces(rule):
    z1 = np.array([-3.0, 0.0, 1.1, 2.5, 100.0])
    z2 = z1 + THICK
    levels, capped = column_levels(z1, z2, rule)
    assert levels.shape == (5, rule.n_layers(THICK) + 1)
    assert np.all(levels[:, 0] == z1) and np.all(levels[:, -1] == z2)
    assert np.all(np.diff(levels, axis=1) > 0)
    assert not capped.any()


def test_uniform_count_and_spacing():
    levels, _ = column_levels(np.zeros(5), THICK, UniformCount(4))
    np.testing.assert_allclose(np.diff(levels, axis=1), np.repeat(THICK[:, None] / 4, 4, axis=1), rtol=1e-14)
    rule = UniformSpacing(0.6)
    assert rule.n_layers(THICK) == 34  # ceil(20 / 0.6)
    levels, _ = column_levels(np.zeros(5), THICK, rule)
    heights = np.diff(levels, axis=1)
    assert heights.max() <= 0.6 + 1e-12
    np.testing.assert_allclose(heights, np.repeat(THICK[:, None] / 34, 34, axis=1), rtol=1e-12)
    assert UniformSpacing(1.0).n_layers(np.array([3.0])) == 3  # exact multiple: no extra layer


def test_graded_first_height_and_growth():
    rule = Graded(first_mm=0.1, growth=1.3, n=8)
    t = np.array([10.0])
    heights = np.diff(rule.offsets(t, 8), axis=1)[0]
    assert heights[0] == pytest.approx(0.1, rel=1e-12)
    # Graded layers grow by the ratio; the rest are equal and no thinner.
    m = int(np.sum(np.isclose(heights, 0.1 * 1.3 ** np.arange(8), rtol=1e-9)))
    assert m == 7  # all but one fit under 10 mm
    np.testing.assert_allclose(heights[1:m] / heights[:m - 1], 1.3, rtol=1e-9)
    assert heights.sum() == pytest.approx(10.0, rel=1e-14)
    assert np.all(np.diff(heights) >= -1e-12)  # never shrinking away from the wall
    # A thinner column grades fewer layers and keeps the rest uniform.
    heights = np.diff(rule.offsets(np.array([1.5]), 8), axis=1)[0]
    assert heights[0] == pytest.approx(0.1)
    assert np.all(np.diff(heights) >= -1e-12)
    assert heights.sum() == pytest.approx(1.5)
    # Thinner than n * first: equal layers.
    heights = np.diff(rule.offsets(np.array([0.4]), 8), axis=1)[0]
    np.testing.assert_allclose(heights, 0.05)
    # From the top: the mirror image.
    top = Graded(0.1, 1.3, 8, side="top")
    np.testing.assert_allclose(np.diff(top.offsets(t, 8), axis=1)[0], np.diff(rule.offsets(t, 8), axis=1)[0][::-1])
    # At most n_graded graded layers.
    limited = np.diff(Graded(0.1, 1.3, 8, n_graded=2).offsets(t, 8), axis=1)[0]
    np.testing.assert_allclose(limited[:2], [0.1, 0.13])
    np.testing.assert_allclose(limited[2:], (10.0 - 0.23) / 6)


def test_cap_wall_layers_keeps_order_and_ends():
    offsets = np.array([
        [0.0, 4.0, 8.0, 12.0, 16.0],  # every layer 4 mm: capped to 1 mm at both ends
        [0.0, 0.5, 1.0, 1.5, 2.0],  # below the cap: untouched
        [0.0, 0.1, 0.3, 0.7, 10.0],  # only the last layer is too tall
    ])
    cap = np.array([1.0, 1.0, 1.0])
    new, capped = cap_wall_layers(offsets, cap)
    assert capped.tolist() == [True, False, True]
    np.testing.assert_array_equal(new[:, 0], offsets[:, 0])
    np.testing.assert_array_equal(new[:, -1], offsets[:, -1])
    assert np.all(np.diff(new, axis=1) > 0)
    heights = np.diff(new, axis=1)
    assert np.all(heights[:, 0] <= cap + 1e-12) and np.all(heights[:, -1] <= cap + 1e-12)
    np.testing.assert_array_equal(new[1], offsets[1])
    np.testing.assert_allclose(new[0], [0.0, 1.0, 8.0, 15.0, 16.0])
    assert new[2, 1] == pytest.approx(0.1)  # the first layer was fine and stays
    # Fewer than three layers: nothing to stretch, nothing changed.
    two = np.array([[0.0, 5.0, 10.0]])
    same, c = cap_wall_layers(two, np.array([1.0]))
    np.testing.assert_array_equal(same, two)
    assert not c.any()
    # Through column_levels: end nodes still exactly on the surfaces.
    levels, capped = column_levels(np.array([1.0, 2.0]), np.array([21.0, 2.5]), UniformCount(5), wall_cap_mm=np.array([1.0, 1.0]))
    assert capped.tolist() == [True, False]
    assert levels[0, 0] == 1.0 and levels[0, -1] == 21.0 and levels[0, 1] - levels[0, 0] == pytest.approx(1.0)
    assert np.all(np.diff(levels, axis=1) > 0)


@pytest.mark.parametrize("bad", [0, -1, MAX_LAYERS + 1, 100000, 2.5, True])
def test_absurd_layer_counts_are_refused(bad):
    with pytest.raises(ParameterError):
        UniformCount(bad)


def test_uniform_spacing_refuses_too_many_layers():
    with pytest.raises(ParameterError, match="layers"):
        UniformSpacing(0.001).n_layers(np.array([50.0]))


@pytest.mark.parametrize("kwargs", [dict(first_mm=0.0), dict(first_mm=-1.0), dict(first_mm=0.1, growth=0.9),
                                    dict(first_mm=0.1, growth=float("nan")), dict(first_mm=0.1, side="left")])
def test_graded_refuses_bad_settings(kwargs):
    with pytest.raises(ParameterError):
        Graded(**kwargs)


# --------------------------------------------------------------------------- extrusion

def test_extrusion_counts_order_and_faces():
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    levels = np.array([[0.0, 1.0, 2.0, 3.0], [0.5, 1.0, 1.5, 2.0], [0.0, 0.1, 0.2, 0.3], [1.0, 2.0, 4.0, 8.0]])
    ext = extrude_columns(xy, tris, levels)
    assert ext.wedges.shape == (6, 6) and len(ext.points) == 16
    np.testing.assert_array_equal(ext.wedges[0], [0, 4, 8, 1, 5, 9])  # node = column * 4 + level
    np.testing.assert_array_equal(ext.cell_layer, [0, 1, 2, 0, 1, 2])
    np.testing.assert_array_equal(ext.cell_column, [0, 0, 0, 1, 1, 1])
    p = ext.points[ext.wedges]
    det = np.linalg.det(np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]], axis=1))
    assert np.all(det > 0)
    vol = wedge_volumes(ext.points, ext.wedges)
    assert np.all(vol > 0)
    thickness = levels[:, -1] - levels[:, 0]
    assert vol.sum() == pytest.approx(0.5 * (thickness[[0, 1, 2]].mean() + thickness[[0, 2, 3]].mean()), rel=1e-14)
    assert len(ext.face_sets["bottom"]) == 2 and len(ext.face_sets["top"]) == 2
    assert len(ext.face_sets["lateral"]) == 4 * 3
    # The structured topology equals the general one.
    topo = face_topology(ext.wedges)
    fast = column_face_topology(ext.wedges, tris, 3)
    assert fast.overused == topo.overused == 0
    assert fast.n_boundary == topo.n_boundary == 2 + 2 + 12
    key = lambda nodes: sorted(map(tuple, np.sort(nodes, axis=1).tolist()))
    assert key(fast.tri_nodes) == key(topo.tri_nodes) and key(fast.quad_nodes) == key(topo.quad_nodes)


# --------------------------------------------------------------------------- smoothing

def square_grid_columns(n=12, h=1.0):
    """(c, 2) xy and (t, 3) triangles of an n x n grid of squares."""
    pts = grid_points(n * h, n, 0.0)
    return pts[:, :2], grid_triangles(n, n)


def roughness(levels, triangles, level):
    """Sum of squared height differences along the base edges at one level."""
    edges, _, _ = mesh_edges(triangles)
    z = levels[:, level]
    return float(np.sum((z[edges[:, 0]] - z[edges[:, 1]]) ** 2))


def test_smoothing_off_changes_nothing():
    xy, tris = square_grid_columns()
    rng = np.random.default_rng(0)
    levels = np.linspace(0, 5, 6)[None, :] + rng.uniform(-0.2, 0.2, (len(xy), 6)) * [0, 1, 1, 1, 1, 0]
    out, info = smooth_levels(xy, levels, tris, (0, 5), Smoothing(iterations=0))
    np.testing.assert_array_equal(out, levels)
    assert info["max_move_mm"] == 0.0 and info["frozen_steps"] == 0


@pytest.mark.parametrize("vertical", [True, False])
def test_smoothing_keeps_surfaces_and_reduces_roughness(vertical):
    xy, tris = square_grid_columns()
    rng = np.random.default_rng(1)
    z1 = 0.1 * np.sin(xy[:, 0]) * np.cos(xy[:, 1])
    z2 = 5.0 + 0.1 * np.cos(xy[:, 0])
    levels, _ = column_levels(z1, z2, UniformCount(5))
    noisy = levels.copy()
    noisy[:, 1:-1] += rng.uniform(-0.3, 0.3, (len(xy), 4))
    out, info = smooth_levels(xy, noisy, tris, (0, 5), Smoothing(iterations=20, vertical=vertical, method="taubin"))
    np.testing.assert_array_equal(out[:, 0], z1)
    np.testing.assert_array_equal(out[:, -1], z2)
    assert info["max_move_mm"] > 0
    for level in range(1, 5):
        assert roughness(out, tris, level) < 0.3 * roughness(noisy, tris, level)
    assert np.all(np.diff(out, axis=1) >= Smoothing().min_height_mm)


@pytest.mark.parametrize("method", SMOOTHING_METHODS)
def test_smoothing_keeps_interface_levels_fixed(method):
    xy, tris = square_grid_columns(6)
    rng = np.random.default_rng(2)
    levels = np.linspace(0, 6, 7)[None, :] + rng.uniform(-0.45, 0.45, (len(xy), 7)) * [0, 1, 1, 1, 1, 1, 0]
    out, _ = smooth_levels(xy, levels, tris, (0, 3, 6), Smoothing(iterations=10, method=method))
    np.testing.assert_array_equal(out[:, [0, 3, 6]], levels[:, [0, 3, 6]])
    assert not np.array_equal(out, levels)


@pytest.mark.parametrize("method", SMOOTHING_METHODS)
def test_smoothing_never_makes_a_gap_smaller_than_min_height(method):
    # Columns of very different thickness side by side: unguarded smoothing would
    # pull the interior levels of the thin columns through their top surface.
    xy, tris = square_grid_columns(10)
    thick = np.where(xy[:, 0] < 5.0, 20.0, 1.0)
    levels, _ = column_levels(np.zeros(len(xy)), thick, UniformCount(5))
    settings = Smoothing(iterations=30, min_height_mm=0.15, method=method)
    out, info = smooth_levels(xy, levels, tris, (0, 5), settings)
    assert np.diff(out, axis=1).min() >= 0.15
    if method == "taubin":
        assert info["frozen_steps"] > 0  # the guard was needed
    else:
        assert info["max_move_mm"] > 0 and info["cells_worse"] == 0 and info["cells_better"] > 0
    np.testing.assert_array_equal(out[:, [0, -1]], levels[:, [0, -1]])


def test_quality_smoothing_lowers_the_worst_level_faces_and_no_cell_gets_worse():
    """A 4 mm ridge in the top surface: linear levels carry it down to the flat bottom.
    The quality method lowers the skewed cells and spoils none; the paper's Taubin spoils many."""
    xy, tris = square_grid_columns(12)
    top = 6.0 + 4.0 * np.exp(-xy[:, 0] ** 2 / 4.0)
    levels, _ = column_levels(np.zeros(len(xy)), top, UniformCount(6))
    before = column_cell_skewness(xy, tris, levels)
    out, info = smooth_levels(xy, levels, tris, (0, 6), Smoothing())
    after = column_cell_skewness(xy, tris, out)
    assert (after <= before + 1e-12).all() and info["cells_worse"] == 0
    assert (after > 0.5).sum() < 0.8 * (before > 0.5).sum()  # measured 144 of 192
    assert (np.diff(out, axis=1) > 0).all()
    taubin, info = smooth_levels(xy, levels, tris, (0, 6), Smoothing(method="taubin"))
    assert (column_cell_skewness(xy, tris, taubin) > before + 1e-12).any() and info["cells_worse"] > 0


def test_column_cell_skewness_is_the_quality_module_s():
    xy, tris = square_grid_columns(6)
    rng = np.random.default_rng(3)
    levels = np.linspace(0, 6, 7)[None, :] + rng.uniform(-0.45, 0.45, (len(xy), 7)) * [0, 1, 1, 1, 1, 1, 0]
    levels[:, 0] += 0.4 * np.sin(xy[:, 0])  # every layer still at least 0.15 mm tall
    extruded = extrude_columns(xy, tris, levels, ())
    np.testing.assert_allclose(column_cell_skewness(xy, tris, levels).ravel(),
                               cell_quality(extruded.points, extruded.wedges).skewness, atol=1e-12)


@pytest.mark.parametrize("kwargs", [dict(iterations=-1), dict(iterations=2.5), dict(lam=0.0), dict(lam=1.0),
                                    dict(mu=-0.4), dict(mu=-1.0), dict(min_height_mm=0.0)])
def test_smoothing_refuses_bad_settings(kwargs):
    with pytest.raises(ParameterError):
        Smoothing(**kwargs)


def test_smoothing_refuses_an_unknown_method():
    with pytest.raises(ParameterError, match="expected one of quality, taubin"):
        Smoothing(method="laplace")


# --------------------------------------------------------------------------- frame

def assert_proper_rotation(frame: Frame):
    r = frame.rotation
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("axis", [(0, 0, 1), (0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (1, 2, 3),
                                  (-0.3, 0.1, -5.0), (1e-6, 0, 0)])
def test_axis_frame_is_a_proper_rotation_with_z_along_the_axis(axis):
    origin = np.array([1.0, -2.0, 3.0])
    frame = frame_from_axis(axis, origin)
    assert_proper_rotation(frame)
    np.testing.assert_allclose(frame.axis, np.asarray(axis) / np.linalg.norm(axis), atol=1e-12)
    rng = np.random.default_rng(4)
    p = rng.normal(size=(50, 3)) * 30
    np.testing.assert_allclose(frame.to_global(frame.to_local(p)), p, atol=1e-12)
    # The origin maps to the local origin; distances are kept.
    np.testing.assert_allclose(frame.to_local(origin[None]), [[0.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(frame.to_local(p) - frame.to_local(p[:1]), axis=1),
                               np.linalg.norm(p - p[:1], axis=1), atol=1e-10)


@pytest.mark.parametrize("axis", [(0, 0, 0), (np.nan, 0, 1), (np.inf, 0, 0)])
def test_axis_frame_refuses_no_direction(axis):
    with pytest.raises(ParameterError):
        frame_from_axis(axis)


def test_frame_refuses_a_mirror():
    with pytest.raises(ParameterError):
        Frame(np.zeros(3), np.diag([1.0, 1.0, -1.0]))


def test_pca_frame_is_proper_and_finds_the_normal_of_a_plane():
    rng = np.random.default_rng(5)
    normal = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    u = np.cross(normal, [0, 0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    a, b = rng.uniform(-40, 40, 500), rng.uniform(-20, 20, 500)
    p = a[:, None] * u + b[:, None] * v + [5.0, 6.0, 7.0] + rng.normal(scale=0.01, size=(500, 1)) * normal
    frame = pca_frame(p)
    assert_proper_rotation(frame)
    assert abs(frame.axis @ normal) == pytest.approx(1.0, abs=1e-4)
    assert abs(frame.rotation[0] @ u) == pytest.approx(1.0, abs=1e-3)  # the long direction is x
    np.testing.assert_allclose(frame.origin, p.mean(axis=0))
    np.testing.assert_allclose(frame.to_global(frame.to_local(p)), p, atol=1e-10)
    # A mirrored point cloud still gives a proper rotation.
    assert_proper_rotation(pca_frame(p * [-1.0, 1.0, 1.0]))


def test_oriented_toward_turns_z_from_surface_1_to_surface_2():
    low = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    high = low + [0.0, 0.0, 5.0]
    frame, turned = oriented_toward(identity_frame(), low, high)
    assert not turned and frame.is_identity()
    frame, turned = oriented_toward(identity_frame(), high, low)
    assert turned
    assert_proper_rotation(frame)
    np.testing.assert_allclose(frame.axis, [0.0, 0.0, -1.0])
    assert np.median(frame.to_local(low)[:, 2]) > np.median(frame.to_local(high)[:, 2])
    assert Frame.from_dict(frame.as_dict()).as_dict() == frame.as_dict()


def test_column_graph_sums_are_the_sparse_products():
    """The smoothing's neighbour sums (numpy bincounts) against scipy's sparse
    matrix product of the same graph (boundary columns listen along the boundary only)."""
    from scipy.sparse import csr_matrix
    from scipy.spatial import Delaunay

    from mesher.smooth import column_graph

    rng = np.random.default_rng(3)
    points = rng.random((400, 2))
    graph = column_graph(Delaunay(points).simplices, len(points))
    matrix = csr_matrix((np.ones(len(graph.listener)), (graph.listener, graph.speaker)), shape=(400, 400))
    values = rng.random((5, 400))
    np.testing.assert_allclose(graph.neighbour_sums(values), (matrix @ values.T).T, rtol=1e-14)
    np.testing.assert_array_equal(graph.counts(), np.asarray(matrix.sum(axis=1)).ravel())
    assert graph.on_boundary.sum() > 10 and not graph.on_boundary.all()
