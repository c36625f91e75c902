"""Robotic Particle Swarm Optimization (RPSO, Couceiro et al. 2011), as the paper gives it.

Each member i is a particle that flies: it keeps its personal best position p_pb (where it scored
best), learns its neighbourhood's best p_nb (the best personal best any member has published), and
asks for the velocity (paper, eq. rpsoVel; the products are per axis)::

    v_ref = a v_ref_prev + b1 r1 (p_pb - x) + b2 r2 (p_nb - x) + b3 r3 (p_obs - x)

with r1, r2, r3 uniform in [0, 1), drawn per axis from the ``numpy.random.Generator`` passed in,
and the result clamped to ``v_max_mps``. Horizontal only (north, east), as the paper's 2-D world.

Fitness (paper, eq. costfun), higher is better::

    f = gamma_S^2 + gamma_d^2,  gamma_S = k_S exp(-S^2 / (2 R_S^2)),  gamma_d = k_d exp(-d^2 / (2 R_d^2))

with S the swarm's entropy and d the member's distance to the goal. S here is Balch's exact
hierarchic social entropy (``swarm.entropy.hierarchic_social_entropy``), computed on the members'
horizontal positions; the paper's appendix gives another algorithm (``paper_row_entropy``) that is
not Balch's S (see ``swarm/entropy.py``).

The step (paper, Algorithm "RPSO algorithm for a swarm of N robots in a dynamic environment"):

1. The environment moves, so the fitness of the stored personal best is recomputed: S with this
   member at its personal best and the others where they are now, d from the personal best to the
   goal where it is now. Then the fitness at the present position is computed (S of the swarm as
   it is); if it is at least the personal best's, the present position becomes the personal best.
2. The neighbourhood best is the best of this member's personal best and the personal bests the
   others published (``MemberState.best_*``; NaN: none yet, ignored). The paper initialises it to
   the origin with fitness 0 and takes any larger one; here the member's own personal best is the
   first candidate instead, so a fitness that underflows to 0 far from the goal never steers the
   swarm to the origin. Ties keep the earlier candidate (own first, then the others in order).
3. p_obs is the repulsion point (``repulsion_point``) and v_ref follows the equation above.

Decentralised: each member uses only what the others last published. The whole-swarm step
``rpso_swarm_step`` is the same computation for every member at once, each seeing the others'
personal bests as they were before the step (one step stale, as over the mesh); the paper's
centralised algorithm lets the second loop see the bests of the same step. Both functions run one
compiled kernel, so ``rpso_swarm_step`` equals ``rpso_agent_step`` called for each member in turn
with the same Generator (the random numbers are drawn as ``rng.random((N, 3, 2))``: member, term
r1/r2/r3, axis north/east; one member's call draws ``rng.random((3, 2))``, the same stream).

Cost per member per step: two entropies of the swarm, O(N^2) each, so O(N^3) for a whole-swarm
step (in parallel over members from ``PARALLEL_MIN_MEMBERS``). Pure: no I/O, clock or global RNG.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_bridge.param_schema import check_bounds, spec
from swarm.entropy import hse_kernel
from swarm.types import MemberState, SwarmGoal

PARALLEL_MIN_MEMBERS = 32  # below this a whole-swarm step runs serially (thread start-up)
N_TERMS = 3  # random factors per member and axis: r1 (cognitive), r2 (social), r3 (obstacle)

_jit = numba.njit(cache=True)


@dataclass(frozen=True, slots=True)
class RpsoParams:
    """RPSO weights, fitness shape and limits (paper section "Robotic Particle Swarm Optimization").

    The paper gives no values. These defaults are tuned (point-mass swarms of 4-7 members with a
    1-4 s velocity lag, goals 300-800 m away) for airships of about 8 m/s that should fly 15-40 m
    apart, with the step run at 10 Hz (0.1 s), the batch loop's control rate. ``a`` is per step, so
    another rate needs another ``a`` (a^(dt / 0.1 s) keeps the same memory time).

    * a = 0.9: v_ref forgets with a time constant of 0.1 s / (1 - a) = 1 s. PSO's momentum is what
      carries the best member on (its own p_pb and p_nb terms are zero), and 1 s is still shorter
      than the airship's speed response (seconds), so the reference stays smooth.
    * b1 = 0.05, b2 = 0.2 1/s: with the mean r = 1/2 and the steady-state gain 1 / (1 - a) = 10, an
      offset e to the neighbourhood best asks for about 1.0 e m/s (the 8 m/s limit beyond 8 m), so
      the swarm closes on its best member within seconds and flies as a group; the cognitive pull
      is a quarter of that, so stale personal bests behind the swarm hold it back little.
    * b3 = 0.5 1/s, d_obs = 30 m: a neighbour at r < d_obs asks for about 2.5 (d_obs - r) m/s away
      from it, two and a half times the social pull at equal offsets, so the repulsion wins at
      close range; members settle at 15-30 m from their nearest neighbour (measured minimum over
      the runs: 6 m).
    * R_S = 500 m, R_d = 400 m, k_S = k_d = 1: the goal's pull must beat the entropy's on the way
      in. Per metre, gamma_d^2 gains (2 d / R_d^2) exp(-d^2 / R_d^2) and gamma_S^2 loses about
      2 S / R_S^2 (S << R_S); Balch's S of 4-7 members 20-30 m apart is 40-100 m (5 members: about
      55 m), so the goal wins out to about 2 R_d: goals 800 m away are reached, 1000 m away the
      swarm stalls (it keeps compact, but does not close in). Within about 35 m of the goal
      (where 2 d / R_d^2 = 2 S / R_S^2) the entropy term takes over and holds the swarm together.
    """

    a: float = field(
        default=0.9,
        metadata=spec(0.0, 1.0, "-", "inertia: weight of the previous v_ref, per step"),
    )
    b1: float = field(
        default=0.05,
        metadata=spec(0.0, 10.0, "1/s", "cognitive weight: pull toward the personal best"),
    )
    b2: float = field(
        default=0.2,
        metadata=spec(0.0, 10.0, "1/s", "social weight: pull toward the neighbourhood best"),
    )
    b3: float = field(
        default=0.5,
        metadata=spec(0.0, 10.0, "1/s", "obstacle weight: push toward the repulsion point"),
    )
    k_S: float = field(  # noqa: N815 (the paper's symbol)
        default=1.0, metadata=spec(0.0, 100.0, "-", "weight of the entropy objective gamma_S")
    )
    k_d: float = field(
        default=1.0, metadata=spec(0.0, 100.0, "-", "weight of the distance objective gamma_d")
    )
    R_S_m: float = field(
        default=500.0,
        metadata=spec(1e-3, 1e6, "m", "width R_S of the entropy Gaussian gamma_S"),
    )
    R_d_m: float = field(
        default=400.0,
        metadata=spec(1e-3, 1e6, "m", "width R_d of the goal-distance Gaussian gamma_d"),
    )
    d_obs_m: float = field(
        default=30.0,
        metadata=spec(0.0, 1e4, "m", "repulsion range: neighbours closer than this push away"),
    )
    v_max_mps: float = field(
        default=8.0, metadata=spec(1e-3, 100.0, "m/s", "largest horizontal speed asked for")
    )

    def __post_init__(self) -> None:
        check_bounds(self)


DEFAULT_PARAMS = RpsoParams()


@dataclass(frozen=True, slots=True)
class RpsoMemory:
    """What one member remembers between steps: its personal best (NaN: none yet)."""

    best_north_m: float = math.nan  # personal best position, north of home (m)
    best_east_m: float = math.nan  # personal best position, east of home (m)
    best_fitness: float = math.nan  # fitness at the personal best when last evaluated (-)

    @property
    def best_ne_m(self) -> tuple[float, float]:
        return (self.best_north_m, self.best_east_m)


# --------------------------------------------------------------------------------------------------
# Compiled kernel: every function below works on the members' (N, 2) arrays


@_jit
def _fitness(S, d, k_S, k_d, R_S, R_d):
    g_S = k_S * math.exp(-(S * S) / (2.0 * R_S * R_S))
    g_d = k_d * math.exp(-(d * d) / (2.0 * R_d * R_d))
    return g_S * g_S + g_d * g_d


@_jit
def _repulsion_point(P, i, d_obs):
    """Own position plus, per member j within d_obs, (d_obs - r_ij) along the unit vector j -> i."""
    n0 = P[i, 0]
    e0 = P[i, 1]
    pn = n0
    pe = e0
    for j in range(P.shape[0]):
        if j == i:
            continue
        dn = n0 - P[j, 0]
        de = e0 - P[j, 1]
        r = math.sqrt(dn * dn + de * de)
        if 0.0 < r < d_obs:  # coincident members give no direction: the random terms part them
            w = (d_obs - r) / r
            pn += w * dn
            pe += w * de
    return pn, pe


@_jit
def _member_step(P, V_prev, P_best, F_best, i, goal_n, goal_e, S_now, prm, R, out_v, out_pb, out_f):
    """One member's RPSO step (Algorithm rpso2d for member i); writes row i of the outputs.

    prm = (a, b1, b2, b3, k_S, k_d, R_S, R_d, d_obs, v_max); R (3, 2) = r1, r2, r3 per axis.
    """
    a, b1, b2, b3, k_S, k_d, R_S, R_d, d_obs, v_max = prm
    xn = P[i, 0]
    xe = P[i, 1]
    # 1. personal best, re-evaluated in the present environment, against the present position
    f_x = _fitness(S_now, math.hypot(xn - goal_n, xe - goal_e), k_S, k_d, R_S, R_d)
    pbn = P_best[i, 0]
    pbe = P_best[i, 1]
    f_pb = -math.inf
    if math.isfinite(pbn) and math.isfinite(pbe):
        X = P.copy()
        X[i, 0] = pbn
        X[i, 1] = pbe
        S_pb = hse_kernel(X)
        f_pb = _fitness(S_pb, math.hypot(pbn - goal_n, pbe - goal_e), k_S, k_d, R_S, R_d)
    if f_x >= f_pb:
        pbn = xn
        pbe = xe
        f_pb = f_x
    # 2. neighbourhood best: own personal best first, then the others' published ones
    nbn = pbn
    nbe = pbe
    f_nb = f_pb
    for j in range(P.shape[0]):
        if j == i:
            continue
        fj = F_best[j]
        published = (
            math.isfinite(fj) and math.isfinite(P_best[j, 0]) and math.isfinite(P_best[j, 1])
        )
        if published and fj > f_nb:
            f_nb = fj
            nbn = P_best[j, 0]
            nbe = P_best[j, 1]
    # 3. repulsion point and the velocity reference
    obn, obe = _repulsion_point(P, i, d_obs)
    vn = a * V_prev[i, 0]
    ve = a * V_prev[i, 1]
    vn += b1 * R[0, 0] * (pbn - xn) + b2 * R[1, 0] * (nbn - xn) + b3 * R[2, 0] * (obn - xn)
    ve += b1 * R[0, 1] * (pbe - xe) + b2 * R[1, 1] * (nbe - xe) + b3 * R[2, 1] * (obe - xe)
    speed = math.hypot(vn, ve)
    if speed > v_max:
        vn *= v_max / speed
        ve *= v_max / speed
    out_v[i, 0] = vn
    out_v[i, 1] = ve
    out_pb[i, 0] = pbn
    out_pb[i, 1] = pbe
    out_f[i] = f_pb


@_jit
def _agent_kernel(P, V_prev, P_best, F_best, goal_n, goal_e, prm, R):
    """Member 0's step; the outputs' other rows are unused."""
    n = P.shape[0]
    out_v = np.zeros((n, 2))
    out_pb = np.zeros((n, 2))
    out_f = np.zeros(n)
    S_now = hse_kernel(P)
    _member_step(
        P, V_prev, P_best, F_best, 0, goal_n, goal_e, S_now, prm, R[0], out_v, out_pb, out_f
    )
    return out_v[0].copy(), out_pb[0].copy(), out_f[0]


@_jit
def _swarm_kernel_serial(P, V_prev, P_best, F_best, goal_n, goal_e, prm, R):
    n = P.shape[0]
    out_v = np.empty((n, 2))
    out_pb = np.empty((n, 2))
    out_f = np.empty(n)
    S_now = hse_kernel(P)
    for i in range(n):
        _member_step(P, V_prev, P_best, F_best, i, goal_n, goal_e, S_now, prm, R[i], out_v, out_pb, out_f)  # fmt: skip
    return out_v, out_pb, out_f


@numba.njit(cache=True, parallel=True)
def _swarm_kernel_parallel(P, V_prev, P_best, F_best, goal_n, goal_e, prm, R):
    n = P.shape[0]
    out_v = np.empty((n, 2))
    out_pb = np.empty((n, 2))
    out_f = np.empty(n)
    S_now = hse_kernel(P)
    for i in numba.prange(n):
        _member_step(P, V_prev, P_best, F_best, i, goal_n, goal_e, S_now, prm, R[i], out_v, out_pb, out_f)  # fmt: skip
    return out_v, out_pb, out_f


def _prm(params: RpsoParams) -> tuple[float, ...]:
    p = params
    return (p.a, p.b1, p.b2, p.b3, p.k_S, p.k_d, p.R_S_m, p.R_d_m, p.d_obs_m, p.v_max_mps)


# --------------------------------------------------------------------------------------------------
# Public functions


def fitness(entropy_m: float, distance_m: float, params: RpsoParams = DEFAULT_PARAMS) -> float:
    """The paper's fitness gamma_S^2 + gamma_d^2 (higher is better) of entropy S and distance d."""
    return float(
        _fitness(
            float(entropy_m), float(distance_m), params.k_S, params.k_d, params.R_S_m, params.R_d_m
        )
    )


def repulsion_point(
    own_ne_m: tuple[float, float],
    others_ne_m: ArrayLike,
    d_obs_m: float,
) -> tuple[float, float]:
    """The p_obs of the RPSO velocity: a point to move toward, away from neighbours within d_obs.

    p_obs = x + sum over members j with 0 < r_j < d_obs of (d_obs - r_j) (x - p_j) / r_j, with r_j
    = ||x - p_j||. For one neighbour it is the nearest point at d_obs from it, on the line through
    both; several add up, so a member squeezed between two is pushed by both. The push grows as the
    gap closes (the paper's Boids repulsion, the mean of x - p_j, fades to 0 at contact).
    Neighbours at d_obs or beyond, and coincident ones (no direction), add nothing.
    """
    others = np.asarray(others_ne_m, dtype=np.float64).reshape(-1, 2)
    P = np.vstack([np.asarray(own_ne_m, dtype=np.float64).reshape(1, 2), others])
    pn, pe = _repulsion_point(P, 0, float(d_obs_m))
    return (float(pn), float(pe))


def rpso_agent_step(
    own: MemberState,
    others: Sequence[MemberState],
    goal: SwarmGoal,
    memory: RpsoMemory,
    v_ref_prev_ne_mps: tuple[float, float],
    params: RpsoParams,
    rng: np.random.Generator,
) -> tuple[tuple[float, float], RpsoMemory]:
    """One member's RPSO step: (v_ref north, east in m/s, clamped to v_max; the new memory).

    ``others`` are the other members as last published (positions, and personal bests in
    ``best_*``); ``memory`` is this member's own personal best (its published ``best_*`` are not
    read). Draws ``rng.random((3, 2))``: r1, r2, r3 by north, east.
    """
    n = 1 + len(others)
    P = np.empty((n, 2))
    P_best = np.empty((n, 2))
    F_best = np.empty(n)
    P[0] = own.ne_m
    P_best[0] = memory.best_ne_m
    F_best[0] = memory.best_fitness
    for k, m in enumerate(others, start=1):
        P[k] = m.ne_m
        P_best[k] = (m.best_north_m, m.best_east_m)
        F_best[k] = m.best_fitness
    if not np.isfinite(P).all():
        raise ValueError("member positions must be finite")
    V_prev = np.zeros((n, 2))
    V_prev[0] = v_ref_prev_ne_mps
    if not np.isfinite(V_prev[0]).all():
        raise ValueError(f"v_ref_prev_ne_mps must be finite, got {v_ref_prev_ne_mps}")
    R = rng.random((1, N_TERMS, 2))
    v, pb, f = _agent_kernel(
        P, V_prev, P_best, F_best, float(goal.north_m), float(goal.east_m), _prm(params), R
    )
    return (float(v[0]), float(v[1])), RpsoMemory(float(pb[0]), float(pb[1]), float(f))


def rpso_swarm_step(
    P: ArrayLike,
    V_ref: ArrayLike,
    P_best: ArrayLike,
    F_best: ArrayLike,
    goal_ne: tuple[float, float],
    params: RpsoParams,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Every member's RPSO step at once: (V_ref_new (N, 2), P_best_new (N, 2), F_best_new (N,)).

    P (N, 2) positions north, east (m); V_ref (N, 2) the previous references (m/s); P_best (N, 2)
    and F_best (N,) the personal bests as published before the step (NaN rows: none yet). Each
    member sees the others' bests from before the step, as ``rpso_agent_step`` does over the mesh.
    Draws ``rng.random((N, 3, 2))``: member, r1/r2/r3, north/east.
    """
    P_a = np.ascontiguousarray(P, dtype=np.float64)
    n = P_a.shape[0] if P_a.ndim == 2 else -1
    V_a = np.ascontiguousarray(V_ref, dtype=np.float64)
    Pb_a = np.ascontiguousarray(P_best, dtype=np.float64)
    Fb_a = np.ascontiguousarray(F_best, dtype=np.float64)
    if P_a.shape != (n, 2) or V_a.shape != (n, 2) or Pb_a.shape != (n, 2) or Fb_a.shape != (n,):
        raise ValueError(
            f"expected P, V_ref, P_best of shape (N, 2) and F_best of shape (N,), got "
            f"{P_a.shape}, {V_a.shape}, {Pb_a.shape}, {Fb_a.shape}"
        )
    if not (np.isfinite(P_a).all() and np.isfinite(V_a).all()):
        raise ValueError("P and V_ref must be finite")
    R = rng.random((n, N_TERMS, 2))
    if n == 0:
        return np.empty((0, 2)), np.empty((0, 2)), np.empty(0)
    kernel = _swarm_kernel_parallel if n >= PARALLEL_MIN_MEMBERS else _swarm_kernel_serial
    return kernel(P_a, V_a, Pb_a, Fb_a, float(goal_ne[0]), float(goal_ne[1]), _prm(params), R)
