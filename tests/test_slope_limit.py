"""Slope limits of height fields, and the CFD stack's steep-wall rule on the real mask."""

import numpy as np
import pytest

from mesher.edges import edge_incidence, split_keys
from mesher.slope_limit import lower_to_slope, raise_to_slope


def _grid(m=12, size=1.0):
    """A right-triangle grid: nodes (m*m, 2), edges (e, 2), edge lengths (e,)."""
    g = np.arange(m) * size
    x, y = np.meshgrid(g, g, indexing="ij")
    xy = np.column_stack([x.ravel(), y.ravel()])
    idx = np.arange(m * m).reshape(m, m)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tri = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    keys, _, _ = edge_incidence(tri, m * m)
    edges = split_keys(keys, m * m)
    return xy, edges, np.hypot(*(xy[edges[:, 0]] - xy[edges[:, 1]]).T)


def test_a_step_becomes_the_steepest_ramp_below_it():
    x = np.arange(20.0)
    step = np.where(x >= 10, 10.0, 0.0)
    edges = np.column_stack([np.arange(19), np.arange(1, 20)])
    lowered = lower_to_slope(edges, np.ones(19), step, 2.0)
    np.testing.assert_allclose(lowered, np.clip(2.0 * (x - 9.0), 0.0, 10.0))  # the top comes down
    raised = raise_to_slope(edges, np.ones(19), step, 2.0)
    np.testing.assert_allclose(raised, np.clip(2.0 * (x - 5.0), 0.0, 10.0))  # the foot comes up


def test_every_edge_meets_the_limit_and_gentle_parts_stay():
    xy, edges, lengths = _grid()
    rng = np.random.default_rng(3)
    heights = 0.3 * xy[:, 0] + np.where(rng.random(len(xy)) < 0.05, rng.uniform(5, 20, len(xy)), 0.0)
    lowered = lower_to_slope(edges, lengths, heights, 1.0)
    rise = np.abs(lowered[edges[:, 0]] - lowered[edges[:, 1]])
    assert (rise <= lengths + 1e-12).all()
    assert (lowered <= heights + 1e-12).all()
    # The plane (slope 0.3) is within the limit: lowered only next to the spikes, and never below it.
    assert (lowered >= 0.3 * xy[:, 0] - 1e-12).all()
    spikes = heights > 0.3 * xy[:, 0] + 1e-9
    assert np.allclose(lowered[~spikes], heights[~spikes])
    # Greatest such field: each lowered spike is as high as its neighbours allow.
    assert (lowered[spikes] > 0.3 * xy[spikes, 0] - 1e-12).all()


def test_fields_in_order_stay_in_order():
    xy, edges, lengths = _grid()
    rng = np.random.default_rng(4)
    low = rng.uniform(0, 10, len(xy))
    high = low + rng.uniform(0, 5, len(xy))
    both = lower_to_slope(edges, lengths, np.column_stack([low, high]), 2.0)
    assert (both[:, 0] <= both[:, 1] + 1e-12).all()
    np.testing.assert_allclose(both[:, 0], lower_to_slope(edges, lengths, low, 2.0))


@pytest.fixture(scope="module")
def niosh_pair(shared_data):
    from mesher.surface_io import read_surfaces

    return read_surfaces([shared_data / "headforms" / "niosh_medium_20k.stl",
                          shared_data / "respirators" / "invert_m_on_niosh_medium.stl"])


def test_steep_cup_sides_no_longer_cut_the_deadspace_off_on_a_fine_grid(niosh_pair):
    """On 1 mm cells with thin layers the cup's edge-on sides once gave a ring of rejected columns
    around the cup's front; the largest piece left then held a third of the deadspace."""
    from mesher.levels import Graded
    from mesher.settings import paper_settings
    from mesher.stack import mesh_cfd

    paper = paper_settings()
    fine = dict(grid_mm=2.0, refine_mm=1.0, min_layer_mm=paper.min_layer_mm / 2, gap_layers=10, wall_layers=2,
                outside_layers=Graded(0.25, paper.outside_layers.growth, 52, "bottom", 12))
    coarse = mesh_cfd(*niosh_pair, paper)
    limited = mesh_cfd(*niosh_pair, paper_settings(**fine))
    as_found = mesh_cfd(*niosh_pair, paper_settings(**fine, max_wall_slope=None))
    deadspace = {name: r.report["zone_volume_mm3"]["deadspace"] for name, r in
                 (("coarse", coarse), ("limited", limited), ("as_found", as_found))}
    assert deadspace["limited"] == pytest.approx(deadspace["coarse"], rel=0.05)
    assert deadspace["as_found"] < 0.6 * deadspace["coarse"]
    report = limited.report["respirator_slope_limit"]
    assert report["columns_lowered"] > 0 and report["max_lowered_mm"] <= 2.5 + 1e-9
    assert report["max_lowered_across_mm"] <= report["max_lowered_mm"]
    assert limited.report["fluent_checks"]["max_skewness"] <= 0.94
