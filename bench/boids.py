"""Cost of one Boids update of a large flock (`swarm.boids.boids_step`).

* ``boids_step_ms_n1000``: median wall time (ms) of `boids_step` for 1000 members spread
  uniformly over a 1 km square, flying random courses at 0 to 8 m/s toward a waypoint at its
  centre, with the default `BoidsParams`: k-d tree pairs within d_lim = 25 m for the repulsion
  (960 here) and within d_sep + t_sep * 2 max|v| = 35 + 3 * 16 = 83 m for the separation (9852),
  the all-member means as sums. The first call is untimed (imports and caches). Goal: under
  20 ms; about 4 ms on the 2-core development machine.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from swarm.boids import DEFAULT_PARAMS, boids_step
from swarm.types import SwarmGoal


def boids_step_ms(n: int = 1000, repeats: int = 20) -> float:
    """Median wall time (ms) of one `boids_step` of ``n`` random members over a 1 km square."""
    if n < 1 or repeats < 1:
        raise ValueError(f"n and repeats must be >= 1, got {n} and {repeats}")
    rng = np.random.default_rng(20260101)
    P = rng.uniform(0.0, 1000.0, (n, 2))
    course = rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(0.0, DEFAULT_PARAMS.v_max_mps, n)
    V = np.stack((speed * np.cos(course), speed * np.sin(course)), axis=1)
    goal = SwarmGoal(500.0, 500.0)
    boids_step(P, V, goal, DEFAULT_PARAMS, 0.1)  # untimed: first-call costs
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        boids_step(P, V, goal, DEFAULT_PARAMS, 0.1)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e3


def figures(quick: bool = False) -> dict[str, float]:
    return {"boids_step_ms_n1000": boids_step_ms(1000, 10 if quick else 20)}


if __name__ == "__main__":
    for key, value in figures().items():
        print(f"{key}: {value:.3f}")
