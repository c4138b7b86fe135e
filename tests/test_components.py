"""mesher.components gives scipy's connected-component labels without importing scipy."""

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as scipy_components

from mesher.components import connected_components


def scipy_labels(n, a, b):
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    return scipy_components(graph, directed=False)[1]


@pytest.mark.parametrize("seed", range(12))
def test_same_labels_as_scipy_on_random_graphs(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    e = int(rng.integers(0, 2 * n))
    a, b = rng.integers(0, n, e), rng.integers(0, n, e)
    np.testing.assert_array_equal(connected_components(n, a, b), scipy_labels(n, a, b))


def test_long_paths_and_isolated_nodes():
    n = 100_000
    order = np.random.default_rng(1).permutation(n - 10)  # one long path in scrambled order, 10 isolated nodes
    a, b = order[:-1], order[1:]
    np.testing.assert_array_equal(connected_components(n, a, b), scipy_labels(n, a, b))
    assert connected_components(3, np.zeros(0, int), np.zeros(0, int)).tolist() == [0, 1, 2]
