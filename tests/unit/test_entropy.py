"""Hierarchic social entropy: hand cases, invariances, brute force, and the paper's row algorithm."""

from __future__ import annotations

import itertools
import math
from collections import deque

import numpy as np
import pytest
from scipy.cluster.hierarchy import linkage
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial.distance import pdist, squareform

from swarm.entropy import (
    hierarchic_social_entropy,
    level_entropy,
    merge_heights,
    paper_row_entropy,
    paper_row_level_entropy,
)

LOG2_3 = math.log2(3.0)


# --------------------------------------------------------------------------------------------------
# Brute force, straight from the definition (no MST): clusters by BFS over links of length <= h.


def _clusters_entropy(D: np.ndarray, h: float) -> float:
    """H(h) = -sum p_k log2 p_k over the single-linkage clusters at level h, found by BFS."""
    n = D.shape[0]
    seen = np.zeros(n, dtype=bool)
    H = 0.0
    for start in range(n):
        if seen[start]:
            continue
        seen[start] = True
        queue = deque([start])
        size = 0
        while queue:
            i = queue.popleft()
            size += 1
            for j in np.flatnonzero((D[i] <= h) & ~seen):
                seen[j] = True
                queue.append(j)
        p = size / n
        H -= p * math.log2(p)
    return H


def brute_force_entropy(positions, h_max: float, n_steps: int) -> float:
    """integral_0^h_max H(h) dh by the midpoint rule; H by BFS at every h. Stops once H = 0
    (one cluster: adding links cannot split it again)."""
    x = np.asarray(positions, dtype=float)
    D = squareform(pdist(x))
    dh = h_max / n_steps
    S = 0.0
    for k in range(n_steps):
        H = _clusters_entropy(D, (k + 0.5) * dh)
        if H == 0.0:
            break
        S += H * dh
    return S


def breakpoint_entropy(positions) -> float:
    """The integral exactly: H is constant between consecutive distinct pairwise distances (the only
    levels where a link appears), so sum H(midpoint) times the gap. Still BFS, still no MST."""
    x = np.asarray(positions, dtype=float)
    D = squareform(pdist(x))
    levels = np.unique(np.concatenate([[0.0], pdist(x)]))
    return sum(
        _clusters_entropy(D, 0.5 * (lo + hi)) * (hi - lo) for lo, hi in itertools.pairwise(levels)
    )


def _random_cloud(rng, n, dim=2, scale=100.0):
    return rng.uniform(-scale, scale, (n, dim))


# --------------------------------------------------------------------------------------------------
# Hand cases


def test_two_members_at_distance_d_have_S_equal_to_d():
    # H = log2 2 = 1 bit for h < d (two singletons), 0 from h = d on (one cluster): S = 1 * d
    d = 37.5
    x = [[0.0, 0.0], [0.6 * d, 0.8 * d]]
    assert hierarchic_social_entropy(x) == pytest.approx(d, rel=1e-14)
    assert level_entropy(x, 0.99 * d) == pytest.approx(1.0)
    assert level_entropy(x, d) == 0.0


@pytest.mark.parametrize(("a", "b"), [(1.0, 2.0), (3.0, 10.0), (5.0, 2.0)])
def test_three_collinear_members_at_0_a_a_plus_b(a, b):
    # Members at 0, a, a + b. Let lo = min(a, b), hi = max(a, b).
    #   h < lo:       three singletons, H = log2 3
    #   lo <= h < hi: a pair and a singleton, H = -(2/3) log2(2/3) - (1/3) log2(1/3) = log2 3 - 2/3
    #   h >= hi:      one cluster, H = 0
    # S = lo log2 3 + (hi - lo) (log2 3 - 2/3)
    lo, hi = min(a, b), max(a, b)
    H_pair = -(2 / 3) * math.log2(2 / 3) - (1 / 3) * math.log2(1 / 3)
    assert H_pair == pytest.approx(LOG2_3 - 2 / 3)
    expected = lo * LOG2_3 + (hi - lo) * H_pair
    x = [[0.0, 0.0], [a, 0.0], [a + b, 0.0]]
    assert hierarchic_social_entropy(x) == pytest.approx(expected, rel=1e-14)


def test_square_merges_all_at_its_side():
    # Four corners of a square of side L: the MST is three sides, all of length L, so H drops from
    # log2 4 = 2 to 0 at h = L: S = 2 L (the diagonals, L sqrt 2, never matter)
    L = 25.0
    x = [[0, 0], [L, 0], [L, L], [0, L]]
    assert hierarchic_social_entropy(x) == pytest.approx(2 * L, rel=1e-14)


def test_regular_tetrahedron_in_3d():
    # Four members pairwise L apart: one merge height, S = log2(4) L = 2 L
    L = 12.0
    x = L / math.sqrt(2.0) * np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    assert np.allclose(pdist(x), L)
    assert hierarchic_social_entropy(x) == pytest.approx(2 * L, rel=1e-13)


def test_all_coincident_members_have_zero_entropy():
    assert hierarchic_social_entropy(np.full((7, 2), 3.25)) == 0.0
    assert hierarchic_social_entropy(np.zeros((4, 3))) == 0.0


def test_two_coincident_and_one_apart():
    # The coincident pair is linked at h = 0 (distance 0 <= h): H = log2 3 - 2/3 on [0, d)
    d = 10.0
    x = [[0.0, 0.0], [0.0, 0.0], [d, 0.0]]
    assert hierarchic_social_entropy(x) == pytest.approx(d * (LOG2_3 - 2 / 3), rel=1e-14)


def test_empty_and_single_member_swarms_have_zero_entropy():
    assert hierarchic_social_entropy(np.empty((0, 2))) == 0.0
    assert hierarchic_social_entropy([]) == 0.0
    assert hierarchic_social_entropy([[1.0, 2.0]]) == 0.0
    assert hierarchic_social_entropy([[1.0, 2.0, 3.0]]) == 0.0


@pytest.mark.parametrize(
    "bad",
    [
        [[0.0, np.nan], [1.0, 1.0]],
        [[0.0, np.inf], [1.0, 1.0]],
        np.zeros((3, 4)),
        np.zeros((3, 1)),
        np.zeros(3),
        np.zeros((2, 2, 2)),
    ],
)
def test_bad_positions_are_refused(bad):
    with pytest.raises(ValueError, match="positions"):
        hierarchic_social_entropy(bad)
    with pytest.raises(ValueError, match="positions"):
        paper_row_entropy(bad, 0.0)


# --------------------------------------------------------------------------------------------------
# Invariances


@pytest.mark.parametrize("dim", [2, 3])
def test_permutation_translation_rotation_invariance_and_scaling(dim):
    rng = np.random.default_rng(11 + dim)
    x = _random_cloud(rng, 40, dim)
    S = hierarchic_social_entropy(x)
    assert hierarchic_social_entropy(x[rng.permutation(40)]) == pytest.approx(S, rel=1e-12)
    assert hierarchic_social_entropy(x + rng.uniform(-1e3, 1e3, dim)) == pytest.approx(S, rel=1e-9)
    Q, _ = np.linalg.qr(rng.normal(size=(dim, dim)))  # a random rotation (or reflection)
    assert hierarchic_social_entropy(x @ Q.T) == pytest.approx(S, rel=1e-12)
    for c in (0.01, 3.0, 250.0):
        assert hierarchic_social_entropy(c * x) == pytest.approx(c * S, rel=1e-12)


def test_a_planar_swarm_has_the_same_entropy_in_2d_and_3d():
    rng = np.random.default_rng(5)
    x2 = _random_cloud(rng, 25, 2)
    x3 = np.column_stack([x2, np.full(25, -150.0)])
    assert hierarchic_social_entropy(x3) == pytest.approx(hierarchic_social_entropy(x2), rel=1e-14)


# --------------------------------------------------------------------------------------------------
# Against brute force and independent references


@pytest.mark.parametrize(("n", "dim", "seed"), [(5, 2, 0), (9, 3, 1), (17, 2, 2), (30, 2, 3), (30, 3, 4)])  # fmt: skip
def test_agrees_with_numerical_integration_of_the_definition(n, dim, seed):
    x = _random_cloud(np.random.default_rng(seed), n, dim)
    h_max = float(pdist(x).max())
    exact = hierarchic_social_entropy(x)
    assert exact == pytest.approx(brute_force_entropy(x, h_max, 3000), rel=1e-3)
    assert exact == pytest.approx(breakpoint_entropy(x), rel=1e-12)


def test_agrees_with_scipy_single_linkage_for_a_large_swarm():
    # scipy's single-linkage dendrogram gives every merge height and the merged cluster sizes
    x = _random_cloud(np.random.default_rng(9), 600, 2, scale=1000.0)
    n = len(x)
    Z = linkage(x, method="single")
    sizes = np.ones(2 * n - 1)
    S = 0.0
    for k, (i, j, h, size) in enumerate(Z):
        a, b = sizes[int(i)], sizes[int(j)]
        sizes[n + k] = size
        S += h * (size * math.log2(size) - a * math.log2(a) - b * math.log2(b)) / n
    assert hierarchic_social_entropy(x) == pytest.approx(S, rel=1e-12)


def test_merge_heights_are_the_minimum_spanning_tree_edges():
    x = _random_cloud(np.random.default_rng(3), 200, 3)
    T = minimum_spanning_tree(squareform(pdist(x))).toarray()
    np.testing.assert_allclose(merge_heights(x), np.sort(T[T > 0]), rtol=1e-14)


def test_level_entropy_matches_bfs_clusters():
    x = _random_cloud(np.random.default_rng(21), 20, 2)
    D = squareform(pdist(x))
    heights = merge_heights(x)
    assert level_entropy(x, 0.0) == pytest.approx(math.log2(20))
    assert level_entropy(x, heights[-1]) == 0.0
    for h in np.linspace(0.0, heights[-1] * 1.1, 37):
        assert level_entropy(x, h) == pytest.approx(_clusters_entropy(D, h), abs=1e-12)


# --------------------------------------------------------------------------------------------------
# The paper's appendix algorithm (row entropy)


def _hand_row_entropy_collinear(a, b):
    # Members at 0, a, a + b with a < b; rows of D: [0, a, a+b], [a, 0, b], [a+b, b, 0].
    #   h = a:     row counts 2, 2, 1 -> p = 2/3, 2/3, 1/3 -> H = (4/3) log2(3/2) + (1/3) log2 3
    #   h = b:     row counts 2, 3, 2 -> p = 2/3, 1, 2/3   -> H = (4/3) log2(3/2)
    #   h = a + b: all rows full       -> p = 1, 1, 1       -> H = 0
    L = math.log2(1.5)
    return a * ((4 / 3) * L + LOG2_3 / 3) + b * (4 / 3) * L


def test_paper_row_entropy_hand_case_three_collinear():
    a, b = 1.5, 4.0
    x = [[0.0, 0.0], [a, 0.0], [a + b, 0.0]]
    assert paper_row_entropy(x, 0.0) == pytest.approx(_hand_row_entropy_collinear(a, b), rel=1e-14)


def test_paper_row_entropy_of_two_members_is_zero_where_balchs_is_their_distance():
    # the only distinct nonzero distance is d itself, where both rows are full: H(d) = 0
    x = [[0.0, 0.0], [30.0, 40.0]]
    assert paper_row_entropy(x, 0.0) == 0.0
    assert hierarchic_social_entropy(x) == pytest.approx(50.0)


def test_paper_row_suppression_keeps_leaders_in_index_order():
    # Members at 0, 0.6, 1.2, 5 on a line, delta_s = 1. Row 1 (0.6 from the kept row 0) is dropped;
    # row 2 is 1.2 from row 0 and only 0.6 from the dropped row 1, so it is kept; row 3 is kept.
    # Kept rows of D: [0, .6, 1.2, 5], [1.2, .6, 0, 3.8], [5, 4.4, 3.8, 0]; N = 4.
    #   h = 0.6: counts 2, 2, 1 -> p = 1/2, 1/2, 1/4 -> H = 1/2 + 1/2 + 1/2 = 3/2
    #   h = 1.2: counts 3, 3, 1 -> p = 3/4, 3/4, 1/4 -> H = (3/2) log2(4/3) + 1/2
    #   h = 3.8: counts 3, 4, 2 -> p = 3/4, 1, 1/2   -> H = (3/4) log2(4/3) + 1/2
    #   h = 4.4: counts 3, 4, 3 -> p = 3/4, 1, 3/4   -> H = (3/2) log2(4/3)
    #   h = 5:   all full       -> H = 0
    x = [[0.0, 0.0], [0.6, 0.0], [1.2, 0.0], [5.0, 0.0]]
    q = math.log2(4 / 3)
    expected = 0.6 * 1.5 + 1.2 * (1.5 * q + 0.5) + 3.8 * (0.75 * q + 0.5) + 4.4 * 1.5 * q
    assert paper_row_entropy(x, 1.0) == pytest.approx(expected, rel=1e-14)
    # dropping every row with any earlier member within delta_s would also drop row 2: not this
    D = squareform(pdist(np.asarray(x)))
    only_rows_0_3 = sum(
        h * -sum((D[i] <= h).mean() * math.log2((D[i] <= h).mean()) for i in (0, 3))
        for h in np.unique(D[[0, 3]][D[[0, 3]] != 0])
    )
    assert paper_row_entropy(x, 1.0) != pytest.approx(only_rows_0_3)


def test_paper_row_entropy_without_suppression_is_the_literal_loop():
    x = _random_cloud(np.random.default_rng(2), 8, 3)
    dist = squareform(pdist(x))
    n = len(x)
    literal = 0.0
    for h in sorted(set(dist[dist != 0].tolist())):
        p = (dist <= h).sum(axis=1) / n
        literal += h * -(p * np.log2(p)).sum()
    assert paper_row_entropy(x, 0.0) == pytest.approx(literal, rel=1e-13)
    assert paper_row_level_entropy(x, float(np.median(dist)), 0.0) > 0.0


def test_paper_row_entropy_is_not_balchs_and_its_H_outlives_the_last_merge():
    x = _random_cloud(np.random.default_rng(7), 30, 2)
    S_balch = hierarchic_social_entropy(x)
    S_row = paper_row_entropy(x, 0.0)
    assert abs(S_row - S_balch) > 0.5 * S_balch
    # at the last merge height the swarm is one cluster: Balch's H is 0, the row "H" is not
    h_last = merge_heights(x)[-1]
    assert level_entropy(x, h_last) == 0.0
    assert paper_row_level_entropy(x, h_last, 0.0) > 0.5
    # it reaches 0 only once every row is full, at the largest distance (the diameter here)
    diameter = pdist(x).max()
    assert paper_row_level_entropy(x, 0.999 * diameter, 0.0) > 0.0
    assert paper_row_level_entropy(x, diameter, 0.0) == 0.0


def test_paper_row_H_is_not_a_partition_entropy():
    # overlapping balls: sum p_i > 1, and "H" goes above log2 N, which no partition can
    x = _random_cloud(np.random.default_rng(8), 50, 2)
    D = squareform(pdist(x))
    H_max = max(paper_row_level_entropy(x, h, 0.0) for h in np.quantile(D, [0.2, 0.3, 0.4]))
    assert H_max > 2.0 * math.log2(50)


def test_paper_row_entropy_refuses_a_bad_delta_s():
    for delta_s in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="delta_s"):
            paper_row_entropy([[0.0, 0.0], [1.0, 0.0]], delta_s)
