"""Smoothing that improves cells: z-only moves, and no wedge more skewed than before smoothing.

The paper's Taubin pass (:mod:`mesher.smooth`) evens out the levels but knows
nothing of the cells: on the shared NIOSH pair it makes about 45 % of them
more skewed (some over flat skin from 0.3 to 0.85) while it improves 35 %.
Every wedge of vertical columns is as skewed as the worse of its two level
faces (:mod:`mesher.column_skewness`), so "no wedge worse" is a budget per
level face: at most the smaller skewness, before smoothing, of the two wedges
it bounds (:func:`mesher.column_skewness.face_budget`). Two stages keep it:

1. :func:`take_back`: the Taubin result, restricted to a few rings of columns
   around the nodes at a face more skewed than :data:`NEAR_SKEWNESS`, with
   each node's move halved, then undone, while a face around it breaks its
   budget or a gap closes. What Taubin improves without spoiling a cell stays
   (under a 4 mm ridge the cells over 0.5 go from 192 to 144).
2. :func:`quality_sweeps`: every node at a face more skewed than
   :data:`ACTIVE_SKEWNESS` tries a few heights
   along its column - the Laplacian's step (``lambda`` times the neighbours'
   mean less the node) and steps up and down of a fraction of its room,
   grown after a sweep that moved it and cut after one that did not - and
   keeps the one that lowers ``sum f^8`` over its level faces most (close to
   their maximum, yet moved by the others) with every face within budget, or
   stays. A node stays between the midpoints to the nodes above and below,
   less half the minimum gap, so nodes of one column that move together
   cannot cross. A node changes only the faces of its own level at its own
   column: the nodes of columns that share no triangle move at once, one
   class per colour of the columns' graph (Gauss-Seidel), every movable level
   together.

A node's move that lowers one face and raises a tight one (a face that is
already the worse of one of its wedges) is refused, so on smooth, steep
walls, where every level face is tight, little moves; coherent moves of
whole regions would do more (not done).
"""

from __future__ import annotations

import numpy as np

from .column_skewness import PlanTriangles, face_budget, face_terms, face_terms_at, lifted_face_terms
from .edges import edge_incidence, split_keys

#: Power of the face terms in the measure each node lowers (8: three squarings).
POWER = 8


def _measure(f: np.ndarray) -> np.ndarray:
    """``f ** POWER`` by squaring (``np.power`` is several times slower)."""
    out = np.square(f)
    np.square(out, out=out)
    np.square(out, out=out)
    return out

#: The step a node tries up and down, as a fraction of its room: at first,
#: times these after a sweep that moved it or not, and the least worth trying.
STEP_START = 0.5
STEP_GROW = 1.5
STEP_CUT = 0.3
STEP_END = 0.03

#: The sweeps move only nodes at a level face more skewed than this: a node
#: changes only its own faces, so the others cannot lower a cell above it
#: (Segment K's right triangles lie at 0.25).
ACTIVE_SKEWNESS = 0.5


def column_colours(triangles: np.ndarray, n_cols: int) -> np.ndarray:
    """(c,) int64: a colour per column such that no triangle has two columns of one colour.

    Luby's rounds: an uncoloured column whose (fixed, pseudo-random) priority
    beats all its uncoloured neighbours' takes the round's colour.
    """
    keys, _, _ = edge_incidence(triangles, n_cols)
    edges = split_keys(keys, n_cols)
    a = np.concatenate([edges[:, 0], edges[:, 1]])
    b = np.concatenate([edges[:, 1], edges[:, 0]])
    priority = np.random.default_rng(0).permutation(n_cols)
    colour = np.full(n_cols, -1, dtype=np.int64)
    k = 0
    while (colour < 0).any():
        open_ = colour < 0
        both = open_[a] & open_[b]
        best = np.full(n_cols, -1, dtype=np.int64)
        np.maximum.at(best, a[both], priority[b[both]])
        colour[open_ & (priority > best)] = k
        k += 1
    return colour


class _Class:
    """The nodes of one colour, at every movable row, and the level faces around them.

    Attributes
    ----------
    node_rows, node_cols : (q,) int64
        The nodes (rows x columns, row-major).
    counts : (q,) int64
        How many faces each node has; they come node by node.
    owner : (p,) int64
        The node of each face.
    start : (q,) int64
        Where each node's faces begin.
    corner : (3, p) int64
        Flat indices into the level-major heights (L, c) of each face's corners.
    face : (p,) int64
        Flat indices of the faces into the (L, t) budget.
    plan_l2, plan_dot : (3, p) float64
        The faces' plan terms (:func:`mesher.column_skewness.lifted_face_terms`).
    """

    def __init__(self, plan: PlanTriangles, cols, incidence: "_Incidence", movable_rows, n_cols):
        counts = incidence.counts[cols]
        tris = incidence.of(cols)
        n_rows = len(movable_rows)
        self.node_rows = np.repeat(movable_rows, len(cols))
        self.node_cols = np.tile(cols, n_rows)
        self.counts = np.tile(counts, n_rows)
        self.owner = np.repeat(np.arange(len(self.node_rows)), self.counts)
        self.start = np.cumsum(self.counts) - self.counts
        rows = np.repeat(movable_rows, len(tris))
        tris = np.tile(tris, n_rows)
        self.corner = (rows * n_cols + plan.triangles[tris].T)
        self.face = rows * len(plan.triangles) + tris
        self.plan_l2 = np.ascontiguousarray(plan.length2[tris].T)
        self.plan_dot = np.ascontiguousarray(plan.corner_dot[tris].T)

    def subset(self, nodes: np.ndarray) -> "_Class":
        """The same for some of the nodes (sorted indices)."""
        out = object.__new__(_Class)
        keep = np.zeros(len(self.counts), dtype=bool)
        keep[nodes] = True
        faces = keep[self.owner]
        out.node_rows, out.node_cols, out.counts = self.node_rows[nodes], self.node_cols[nodes], self.counts[nodes]
        out.owner = np.repeat(np.arange(len(nodes)), out.counts)
        out.start = np.cumsum(out.counts) - out.counts
        out.corner, out.face = self.corner[:, faces], self.face[faces]
        out.plan_l2, out.plan_dot = self.plan_l2[:, faces], self.plan_dot[:, faces]
        return out

    def terms(self, zt: np.ndarray) -> np.ndarray:
        """(p,) float64: the face terms of the class's faces at heights ``zt`` (L, c)."""
        return lifted_face_terms(zt.ravel()[self.corner], self.plan_l2, self.plan_dot)

    def per_node(self, ufunc, values: np.ndarray) -> np.ndarray:
        """(q,): ``ufunc`` reduced over each node's faces of ``values`` (p,)."""
        return ufunc.reduceat(values, self.start)


def improve_cells(plan: PlanTriangles, start: np.ndarray, terms: np.ndarray, smoothed: np.ndarray, movable: np.ndarray,
                  gap: np.ndarray, laplacian, settings, checkpoint=None) -> np.ndarray:
    """Level-major heights (L, c): the Taubin result ``smoothed`` taken back where it spoils a cell,
    then improved node by node (see the module docstring).

    Parameters
    ----------
    plan : PlanTriangles
    start : (L, c) float64
        Heights before smoothing: no wedge may end more skewed than here.
    terms : (L, t) float64
        The face terms at ``start`` (:func:`mesher.column_skewness.face_terms`).
    smoothed : (L, c) float64
        The paper's Taubin result from ``start``.
    movable : (L,) bool
        The levels that may move.
    gap : (L - 1, c) float64
        Smallest gap allowed between consecutive levels (mm).
    laplacian : callable
        ``laplacian(zt) -> (L, c)``, as :func:`mesher.smooth._laplacian`.
    settings : Smoothing
    checkpoint : callable, optional
        Called between rounds and sweeps; raises to stop (Cancel).
    """
    checkpoint = checkpoint or (lambda: None)
    rows = np.flatnonzero(movable)
    if len(rows) == 0:
        return start.copy()
    bound = face_budget(terms)
    incidence = _Incidence(plan.triangles, start.shape[1])
    # Taubin's moves are kept near the skewed faces (a cut right at them
    # leaves kinks that spoil cells; far from them the take-back would undo
    # the moves anyway, at a cost); the sweeps move only nodes that can lower
    # a cell above ACTIVE_SKEWNESS.
    near = _nodes_at(plan, terms > NEAR_SKEWNESS, movable, start.shape[1]).any(axis=0)
    for _ in range(NEAR_RINGS):
        near[plan.triangles[near[plan.triangles].any(axis=1)].ravel()] = True
    zt = take_back(plan, start, np.where(near, smoothed, start), bound, gap, incidence, checkpoint)
    skewed = _nodes_at(plan, terms > ACTIVE_SKEWNESS, movable, start.shape[1])
    return quality_sweeps(plan, zt, bound.ravel(), skewed, incidence, rows, gap, laplacian, settings, checkpoint)


#: Taubin's moves are kept this many rings of columns around the nodes at a
#: face more skewed than NEAR_SKEWNESS.
NEAR_RINGS = 3
NEAR_SKEWNESS = 0.4


def _nodes_at(plan: PlanTriangles, faces: np.ndarray, movable: np.ndarray, n_cols: int) -> np.ndarray:
    """(L, c) bool: the movable nodes of the level faces marked in ``faces`` (L, t)."""
    nodes = np.zeros((len(faces), n_cols), dtype=bool)
    rows, tris = np.nonzero(faces)
    nodes[np.repeat(rows, 3), plan.triangles[tris].ravel()] = True
    nodes[~movable] = False
    return nodes


#: Rounds that halve the moves of the nodes of spoiled faces before those go back altogether.
HALVINGS = 1


def take_back(plan: PlanTriangles, start: np.ndarray, smoothed: np.ndarray, bound: np.ndarray,
              gap: np.ndarray, incidence: "_Incidence", checkpoint=lambda: None) -> np.ndarray:
    """``start + a * (smoothed - start)`` with a per node, 1 where no face around it breaks its budget.

    Each round finds the level faces over ``bound`` (L, t) and the gaps under
    ``gap`` (L - 1, c), and halves the moves of their nodes (after
    :data:`HALVINGS` rounds, takes them back whole), until none is left; a
    round looks again only at the faces around the nodes the round before
    changed. A face or gap whose nodes are all back is as it was, so this ends.
    """
    delta = smoothed - start
    share = np.ones(start.shape)
    triangles = plan.triangles
    n_levels, n_cols = start.shape
    n_tri = len(triangles)
    moved = delta != 0
    zt = smoothed.copy()
    rows, tris = np.nonzero(moved[:, triangles].any(axis=2))  # every face that changed
    columns = np.arange(n_cols)  # whose gaps to check
    for round_ in range(4 * start.size):
        checkpoint()
        over = face_terms_at(plan, zt, rows, tris) > bound[rows, tris]
        nodes = [np.repeat(rows[over], 3) * n_cols + triangles[tris[over]].ravel()]
        gap_rows, at = np.nonzero(np.diff(zt[:, columns], axis=0) < gap[:, columns])
        nodes += [gap_rows * n_cols + columns[at], (gap_rows + 1) * n_cols + columns[at]]
        nodes = _distinct(np.concatenate(nodes), start.size)
        nodes = nodes[moved.ravel()[nodes]]
        if len(nodes) == 0:
            return zt
        node_rows, node_cols = nodes // n_cols, nodes % n_cols
        share[node_rows, node_cols] *= 0.5 if round_ < HALVINGS else 0.0
        moved[node_rows, node_cols] = share[node_rows, node_cols] > 0
        zt[node_rows, node_cols] = start[node_rows, node_cols] + share[node_rows, node_cols] * delta[node_rows, node_cols]
        faces = _distinct(np.repeat(node_rows, incidence.counts[node_cols]) * n_tri + incidence.of(node_cols),
                          n_levels * n_tri)
        rows, tris = faces // n_tri, faces % n_tri
        columns = _distinct(node_cols, n_cols)
    raise AssertionError("take_back did not end")  # unreachable: every round moves a node back


def _distinct(keys: np.ndarray, size: int) -> np.ndarray:
    """The sorted distinct values of ``keys`` (m,) in [0, size): a mask, cheaper than np.unique's hash or sort."""
    mark = np.zeros(size, dtype=bool)
    mark[keys] = True
    return np.flatnonzero(mark)


class _Incidence:
    """The triangles at each column (CSR): ``column_triangles[first[c]:first[c + 1]]``."""

    def __init__(self, triangles: np.ndarray, n_cols: int):
        flat = triangles.ravel()
        order = np.argsort(flat, kind="stable")
        self.column_triangles = order // 3
        self.first = np.searchsorted(flat[order], np.arange(n_cols + 1))
        self.counts = np.diff(self.first)

    def of(self, cols: np.ndarray) -> np.ndarray:
        """The triangles at each of ``cols`` (m,), column by column."""
        counts = self.counts[cols]
        offsets = np.repeat(self.first[cols] - np.cumsum(counts) + counts, counts)
        return self.column_triangles[offsets + np.arange(counts.sum())]


def quality_sweeps(plan: PlanTriangles, zt: np.ndarray, bound: np.ndarray, skewed: np.ndarray, incidence: _Incidence,
                   rows: np.ndarray, gap: np.ndarray, laplacian, settings, checkpoint=lambda: None) -> np.ndarray:
    """Level-major heights (L, c) after ``settings.iterations`` node-by-node sweeps from ``zt``.

    ``bound``: the faces' budgets, flattened (L * t,); ``skewed`` (L, c):
    the nodes that may move; ``rows``: the movable levels.
    """
    zt = zt.copy()
    n_cols = zt.shape[1]
    colours = column_colours(plan.triangles, n_cols)
    classes = [_Class(plan, np.flatnonzero(colours == k), incidence, rows, n_cols) for k in range(colours.max() + 1)]
    # Each node's step (a fraction of its room): grown after a move, cut after none.
    steps = [np.where(skewed[cls.node_rows, cls.node_cols], STEP_START, 0.0) for cls in classes]
    # The class's nodes still moving and their part of it, rebuilt only when
    # a quarter of them has stopped (a stopped node tries no step: room 0).
    parts = [(np.arange(len(cls.counts)), cls) for cls in classes]
    for _ in range(settings.iterations):
        checkpoint()
        target = laplacian(zt)
        target *= settings.lam
        target += zt
        for k, step in enumerate(steps):
            nodes, part = parts[k]
            live = step[nodes] >= STEP_END
            if not live.any():
                continue
            if live.sum() < 0.75 * len(nodes):
                nodes = nodes[live]
                part = classes[k].subset(nodes)
                parts[k] = nodes, part
            tried = np.where(step[nodes] >= STEP_END, step[nodes], 0.0)
            moved = _move_class(zt, part, bound, gap, target, tried)
            step[nodes] = np.where(moved, np.minimum(tried * STEP_GROW, STEP_START), tried * STEP_CUT)
    return zt


def _move_class(zt: np.ndarray, cls: _Class, bound: np.ndarray, gap: np.ndarray, target: np.ndarray,
                step: np.ndarray) -> np.ndarray:
    """Move the nodes of one class to their best allowed height (in ``zt``); (q,) bool: which moved."""
    r, c = cls.node_rows, cls.node_cols
    z = zt[r, c]
    # Room: half-way to the neighbours above and below, less half their gaps.
    low = 0.5 * (zt[r - 1, c] + z + gap[r - 1, c])
    high = 0.5 * (zt[r + 1, c] + z - gap[r, c])
    room = np.maximum(np.minimum(high - z, z - low), 0.0)
    room *= step
    candidates = (np.where(step > 0, np.clip(target[r, c], low, high), z), z + room, z - room)
    limit = bound[cls.face]
    best = z.copy()
    best_score = cls.per_node(np.add, _measure(cls.terms(zt)))
    moved = np.zeros(len(z), dtype=bool)
    for cand in candidates:
        zt[r, c] = cand
        f = cls.terms(zt)
        score = cls.per_node(np.add, _measure(f))
        better = cls.per_node(np.logical_and, f <= limit) & (score < best_score * (1.0 - 1e-9))
        best[better] = cand[better]
        best_score[better] = score[better]
        moved |= better
    zt[r, c] = best
    return moved
