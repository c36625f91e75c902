"""Swarm algorithm cost: the entropy, the RPSO step (and, later, the Boids step).

* ``entropy_ms_n1000``: wall time of Balch's exact hierarchic social entropy
  (``swarm.entropy.hierarchic_social_entropy``) of 1000 members spread over 2 km, the median of
  several calls; the first call compiles (or loads the cached kernels) and is not timed.
* ``entropy_speedup_vs_paper_n100``: time of the paper's appendix algorithm (``paper_row_entropy``,
  O(N^4)) over the time of the exact one (O(N^2)), both on the same 100 members in the same run.
* ``rpso_step_ms_n1000``: wall time of one whole-swarm RPSO step (``rpso_swarm_step``) of 1000
  members, the median of several calls, compile not timed. Each member evaluates the entropy twice,
  so the step is O(N^3), run in parallel over the members.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from swarm.entropy import hierarchic_social_entropy, paper_row_entropy
from swarm.rpso import DEFAULT_PARAMS, rpso_swarm_step

SPREAD_M = 2000.0  # the large swarms below are spread uniformly over a square of this side
DELTA_S_M = 1.0  # the paper algorithm's row-suppression distance


def _median_s(call: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``repeats`` calls (s), after one untimed call (compile, caches)."""
    call()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _positions(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, SPREAD_M, (n, 2))


def entropy_ms(n: int, repeats: int) -> float:
    x = _positions(n, seed=1)
    return 1e3 * _median_s(lambda: hierarchic_social_entropy(x), repeats)


def entropy_speedup_vs_paper(n: int, repeats: int) -> float:
    x = _positions(n, seed=2)
    t_paper = _median_s(lambda: paper_row_entropy(x, DELTA_S_M), max(1, repeats // 4))
    t_exact = _median_s(lambda: hierarchic_social_entropy(x), repeats)
    return t_paper / t_exact


def rpso_step_ms(n: int, repeats: int) -> float:
    rng = np.random.default_rng(3)
    P = _positions(n, seed=3)
    V_ref = rng.uniform(-5.0, 5.0, (n, 2))
    P_best = P + rng.uniform(-20.0, 20.0, (n, 2))
    F_best = rng.uniform(0.5, 2.0, n)
    goal_ne = (SPREAD_M, SPREAD_M)
    return 1e3 * _median_s(
        lambda: rpso_swarm_step(P, V_ref, P_best, F_best, goal_ne, DEFAULT_PARAMS, rng), repeats
    )


def figures(quick: bool = False) -> dict[str, float]:
    repeats = 3 if quick else 9
    return {
        "entropy_ms_n1000": entropy_ms(1000, repeats),
        "entropy_speedup_vs_paper_n100": entropy_speedup_vs_paper(100, repeats),
        "rpso_step_ms_n1000": rpso_step_ms(1000, max(2, repeats // 3)),
    }
