"""Hierarchic social entropy of a swarm (Balch's exact S), and the paper's appendix algorithm.

Balch's hierarchic social entropy
---------------------------------
Balch, T. (2000), "Hierarchic social entropy: an information theoretic measure of robot group
diversity", Autonomous Robots 8(3), 209-238. For a level h >= 0 the members are grouped into
clusters by single linkage: two members are in the same cluster iff a chain of members joins them
in which every link is at most h long. With p_k the fraction of the N members in cluster k::

    H(h) = -sum_k p_k log2 p_k          (Shannon entropy of the partition at level h, bits)
    S    = integral_0^inf H(h) dh       (metres x bits; reported here in metres)

H(0) = log2 N when no two members coincide, and H(h) = 0 once the swarm is one cluster, so the
integral is finite. S is invariant to permutations, translations and rotations of the members, and
scales with the swarm: S(c x) = c S(x).

The exact algorithm (``hierarchic_social_entropy``): the single-linkage partition only changes at
the merge heights, which are the edge lengths of the Euclidean minimum spanning tree (MST). With the
MST edges sorted, e_1 <= ... <= e_{N-1}, and H_k the entropy after the k shortest have merged
(H_0 = log2 N, H_{N-1} = 0), summing by parts::

    S = sum_{k=0}^{N-2} H_k (e_{k+1} - e_k) = sum_{k=1}^{N-1} e_k (H_{k-1} - H_k)

and a merge of clusters of sizes a and b lowers H by
``((a + b) log2 (a + b) - a log2 a - b log2 b) / N``, so a union-find with cluster sizes gives each
term in O(1). The MST comes from Prim's algorithm on the implicit complete graph, with the distances
computed on the fly (no N x N matrix): O(N^2) time and O(N) memory in all, plus O(N log N) for the
sort. Every term of the sum is non-negative, so there is no cancellation. Compiled with numba; the
first call compiles (or loads the cache).

The paper's appendix algorithm (``paper_row_entropy``)
------------------------------------------------------
The appendix of Artaxo et al. ("Entropy computation algorithm") computes, literally::

    D_ij = ||x_i - x_j||; suppress some rows of D (those of agents within delta_s of another);
    for every distinct nonzero value h of D:
        M_ij = [D_ij <= h];  p_i = sum_j M_ij / N over the N' kept rows;
        H(h) = -sum_i p_i log2 p_i;  S += h H(h)

That is not Balch's S, for three reasons:

* the rows are not a partition. p_i is the fraction of the swarm within h of member i (a ball
  around each kept member), and the balls overlap, so sum_i p_i is up to N' rather than 1. The "H"
  is not the entropy of any clustering; it can exceed log2 N (for N' rows with p_i near 1/e it is
  about 0.53 N' bits).
* H does not drop to 0 when the swarm becomes one cluster (at Balch's last merge height, the
  longest MST edge): it stays positive until every kept row is full, at h = the largest distance in
  a kept row (about the swarm's diameter). Two members at distance d have H = 0 at the only sample
  h = d, so their row entropy is 0, where Balch's S is d.
* S is a sum of h H(h) over the sample points, weighted by h, not an integral over dh: it depends
  on how many distinct distances there are (N' N / 2 of them in general, so it grows with N and
  with the far end of the range), and is dominated by the largest h.

Its cost is O(N' N) per sample h, O(N^4) in all for distinct distances. It is kept as the paper's
reference; the RPSO controller uses Balch's exact S (``swarm/rpso.py``).

Row suppression ("Suppress rows of D, where agents distance is below a parameter delta_s") is
ambiguous; the interpretation here is leader clustering in index order: row i is kept unless some
kept row j < i has D_ji < delta_s (member i duplicates the cluster centre j). Kept centres are
therefore at least delta_s apart, every dropped member is within delta_s of a kept one, and
delta_s = 0 keeps every row. The distinct values h are taken from the kept N' x N rows, as the
algorithm orders its steps; coincident members (D_ij = 0) give no sample.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_bridge.jit import njit

_jit = njit(cache=True)


def _as_positions(positions: ArrayLike) -> NDArray[np.float64]:
    """Positions as a C-contiguous float64 (N, 2) or (N, 3) array; ValueError otherwise."""
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim == 1 and x.size == 0:
        return np.empty((0, 2))
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise ValueError(f"positions must have shape (N, 2) or (N, 3), got {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError("positions must be finite (got NaN or inf)")
    return np.ascontiguousarray(x)


# --------------------------------------------------------------------------------------------------
# Compiled kernels


@_jit
def _prim_mst(x):
    """Euclidean MST of the points x (N, 2 or 3) by Prim's algorithm, O(N^2) time, O(N) memory.

    Returns (lengths, a, b): edge k joins members a[k] and b[k] and is lengths[k] long, in the
    order Prim added them (not sorted). The members outside the tree are kept in compact arrays
    (swap-remove), so each pass over them is a branch-free, contiguous loop.
    """
    n, dim = x.shape
    m = max(n - 1, 0)
    lengths = np.empty(m)
    a = np.empty(m, np.int64)
    b = np.empty(m, np.int64)
    if n < 2:
        return lengths, a, b
    # coordinates, squared distance to the tree and nearest tree member of each outside member
    o0 = x[1:, 0].copy()
    o1 = x[1:, 1].copy()
    o2 = x[1:, 2].copy() if dim == 3 else np.zeros(m)
    ident = np.arange(1, n)
    best_d2 = np.full(m, np.inf)
    parent = np.zeros(m, np.int64)
    last = 0  # the member last added to the tree
    l0 = x[0, 0]
    l1 = x[0, 1]
    l2 = x[0, 2] if dim == 3 else 0.0
    for k in range(m):
        n_out = m - k
        for i in range(n_out):
            d0 = o0[i] - l0
            d1 = o1[i] - l1
            d2 = o2[i] - l2
            dd = d0 * d0 + d1 * d1 + d2 * d2
            closer = dd < best_d2[i]
            best_d2[i] = dd if closer else best_d2[i]
            parent[i] = last if closer else parent[i]
        i_min = 0
        d_min = best_d2[0]
        for i in range(1, n_out):
            if best_d2[i] < d_min:
                d_min = best_d2[i]
                i_min = i
        last = ident[i_min]
        lengths[k] = math.sqrt(d_min)
        a[k] = parent[i_min]
        b[k] = last
        l0 = o0[i_min]
        l1 = o1[i_min]
        l2 = o2[i_min]
        j = n_out - 1
        o0[i_min] = o0[j]
        o1[i_min] = o1[j]
        o2[i_min] = o2[j]
        ident[i_min] = ident[j]
        best_d2[i_min] = best_d2[j]
        parent[i_min] = parent[j]
    return lengths, a, b


@_jit
def _find(root, i):
    while root[i] != i:
        root[i] = root[root[i]]  # path halving
        i = root[i]
    return i


@_jit
def _entropy_from_tree(n, lengths, a, b):
    """Balch's S from the MST edges: sum over merges, in length order, of e_k (H_{k-1} - H_k)."""
    if n < 2:
        return 0.0
    order = np.argsort(lengths, kind="mergesort")
    root = np.arange(n)
    size = np.ones(n, np.int64)
    total = 0.0  # sum_k e_k N (H_{k-1} - H_k)
    for k in order:
        ra = _find(root, a[k])
        rb = _find(root, b[k])
        sa = size[ra]
        sb = size[rb]
        s = sa + sb
        drop = s * math.log2(s)
        if sa > 1:
            drop -= sa * math.log2(sa)
        if sb > 1:
            drop -= sb * math.log2(sb)
        total += lengths[k] * drop
        if sa < sb:
            ra, rb = rb, ra
        root[rb] = ra
        size[ra] = s
    return total / n


@_jit
def hse_kernel(x):
    """Balch's S of x (N, 2 or 3), compiled, for use inside other numba kernels (no checks)."""
    lengths, a, b = _prim_mst(x)
    return _entropy_from_tree(x.shape[0], lengths, a, b)


@_jit
def _level_entropy_kernel(n, lengths, a, b, h):
    """H(h) of the single-linkage partition: merge every MST edge of length <= h."""
    root = np.arange(n)
    size = np.ones(n, np.int64)
    for k in range(lengths.shape[0]):
        if lengths[k] <= h:
            ra = _find(root, a[k])
            rb = _find(root, b[k])
            if size[ra] < size[rb]:
                ra, rb = rb, ra
            root[rb] = ra
            size[ra] += size[rb]
    t = 0.0  # sum_k n_k log2 n_k over the clusters
    for i in range(n):
        if root[i] == i and size[i] > 1:
            t += size[i] * math.log2(size[i])
    return max(math.log2(n) - t / n, 0.0)


# --------------------------------------------------------------------------------------------------
# Balch's exact hierarchic social entropy


def hierarchic_social_entropy(positions: ArrayLike) -> float:
    """Balch's hierarchic social entropy S = integral_0^inf H(h) dh of the swarm (metres).

    positions: (N, 2) or (N, 3) array of member positions (m), any frame. Exact, O(N^2).
    N = 0 or 1 gives 0.0; an empty sequence counts as N = 0. ValueError on another shape or on
    non-finite values.
    """
    x = _as_positions(positions)
    if x.shape[0] < 2:
        return 0.0
    return float(hse_kernel(x))


def merge_heights(positions: ArrayLike) -> NDArray[np.float64]:
    """The single-linkage merge heights (m): the N - 1 Euclidean MST edge lengths, sorted."""
    x = _as_positions(positions)
    lengths, _, _ = _prim_mst(x)
    return np.sort(lengths)


def level_entropy(positions: ArrayLike, h_m: float) -> float:
    """H(h) in bits: the Shannon entropy of the single-linkage partition of the swarm at level h."""
    x = _as_positions(positions)
    if not math.isfinite(h_m) or h_m < 0.0:
        raise ValueError(f"h_m must be finite and >= 0, got {h_m}")
    n = x.shape[0]
    if n < 2:
        return 0.0
    lengths, a, b = _prim_mst(x)
    return float(_level_entropy_kernel(n, lengths, a, b, float(h_m)))


# --------------------------------------------------------------------------------------------------
# The paper's appendix algorithm, literally


def _distance_matrix(x: NDArray[np.float64]) -> NDArray[np.float64]:
    diff = x[:, None, :] - x[None, :, :]
    return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))


def _kept_rows(D: NDArray[np.float64], delta_s_m: float) -> NDArray[np.intp]:
    """Rows kept by the suppression step: i is kept unless a kept j < i has D_ji < delta_s."""
    kept: list[int] = []
    for i in range(D.shape[0]):
        if not any(D[j, i] < delta_s_m for j in kept):
            kept.append(i)
    return np.array(kept, dtype=np.intp)


def _check_delta_s(delta_s_m: float) -> None:
    if not math.isfinite(delta_s_m) or delta_s_m < 0.0:
        raise ValueError(f"delta_s must be finite and >= 0 (m), got {delta_s_m}")


def _row_entropy(D_kept: NDArray[np.float64], n: int, h: float) -> float:
    M = D_kept <= h
    p = M.sum(axis=1) / n  # >= 1/n: the member's own zero distance is always within h
    return float(-(p * np.log2(p)).sum())


def paper_row_entropy(positions: ArrayLike, delta_s: float) -> float:
    """The entropy of the paper's appendix algorithm, as written (metres x bits). Not Balch's S.

    positions: (N, 2) or (N, 3) (m); delta_s: the row-suppression distance (m, >= 0). Rows are
    suppressed by leader clustering in index order (module docstring); every distinct nonzero
    distance h of the kept rows adds h H(h), with H(h) = -sum_i p_i log2 p_i over the kept rows and
    p_i the fraction of the swarm within h of member i. O(N^4) for distinct distances.
    """
    x = _as_positions(positions)
    _check_delta_s(delta_s)
    n = x.shape[0]
    if n < 2:
        return 0.0
    D = _distance_matrix(x)
    D_kept = D[_kept_rows(D, delta_s)]
    S = 0.0
    for h in np.unique(D_kept[D_kept != 0.0]):
        S += h * _row_entropy(D_kept, n, h)
    return float(S)


def paper_row_level_entropy(positions: ArrayLike, h_m: float, delta_s: float) -> float:
    """The paper's row "H(h)" (bits) at one level h, over the rows kept by the suppression step."""
    x = _as_positions(positions)
    _check_delta_s(delta_s)
    if not math.isfinite(h_m) or h_m < 0.0:
        raise ValueError(f"h_m must be finite and >= 0, got {h_m}")
    n = x.shape[0]
    if n < 2:
        return 0.0
    D = _distance_matrix(x)
    return _row_entropy(D[_kept_rows(D, delta_s)], n, h_m)
