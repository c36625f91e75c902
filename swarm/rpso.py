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

Departures from the paper, for airships that fly v_ref only seconds later (each measured on
scenarios/paper/rpso_*.toml; the figures are in `RpsoParams`):

* **The personal bests move with a moving goal** (``pb_follow_goal``; 0 is the paper). The
  paper re-evaluates a stored best in the present environment, but the best stays where it was
  stored. After a walking target every stored best falls behind, and the best member itself is
  pulled by nothing (its p_pb and p_nb are where it is): it stops, and the swarm only creeps after
  the target by crowding it on. Here each best is carried along with the goal's velocity for the
  time since it was stored (or published) before it is re-evaluated: kept in the goal's frame,
  which is the paper's "dynamic environment" moving as the swarm knows it moves. A waypoint does
  not move, so the waypoint task is the paper's.
* **The repulsion acts at the closest approach** (``t_obs_s``; 0 is the paper): each neighbour's
  offset in p_obs is taken where the pair will be closest within t_obs at the members' present
  velocities (as published; the own one measured), as Boids' separation does, so two airships
  closing in are pushed apart while they still can turn away.
* **On a waypoint leg the goal is ahead on the leg** (``leg_lookahead_m``; inf is the paper): the
  host gives the fitness the point ``leg_lookahead_m`` ahead of the swarm centre's projection on
  the leg (`swarm.boids.leg_goal`), the waypoint itself for the last stretch, so a swarm that
  strays from the leg scores better back on it.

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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_bridge.jit import njit, prange
from sim_bridge.param_schema import check_bounds, spec
from swarm.entropy import hse_kernel
from swarm.types import MemberState, SwarmGoal

PARALLEL_MIN_MEMBERS = 32  # below this a whole-swarm step runs serially (thread start-up)
N_TERMS = 3  # random factors per member and axis: r1 (cognitive), r2 (social), r3 (obstacle)

_jit = njit(cache=True)


@dataclass(frozen=True, slots=True)
class RpsoParams:
    """RPSO weights, fitness shape and limits (paper section "Robotic Particle Swarm Optimization").

    The paper gives no values. The weights were first tuned on point-mass swarms of 4-7 members
    with a 1-4 s velocity lag; the fitness widths, the repulsion horizon, the leg look-ahead and
    the goal-following of the bests on the paper's scenarios (scenarios/paper/rpso_waypoint.toml,
    4 airships, and rpso_target.toml, 7; pseudo-kinematic model flown through the autopilot's
    VELOCITY mode, 3 m/s wind, moderate turbulence), over seeds 5, 1, 2 (waypoint) and 9, 1, 2
    (target); the figures below are the mean swarm-centre error. With the step run at 10 Hz
    (0.1 s), the batch loop's control rate; ``a`` is per step, so another rate needs another ``a``
    (a^(dt / 0.1 s) keeps the same memory time). Mean swarm-centre error (std) and closest
    approach, measured with `airswarm run` (the paper: 22.05 (12.31) m and 18.72 (7.34) m):

    * the paper's law (R_S 500 m, t_obs 0, the waypoint as the goal, fixed bests): route
      23.3 (23.6) / 24.5 (21.1) / 12.7 (9.4) m, closest 2.0 m; target 35.9 (13.6) / 37.5 (17.5) /
      38.0 (15.6) m, closest 2.6 m.
    * these defaults: route 7.0 (5.1) / 7.0 (5.8) / 7.5 (5.9) m, closest 10.7 m; target
      20.7 (12.9) / 20.3 (10.4) / 18.8 (13.8) m, closest 10.6 m (from t = 30 s, after the 60 m
      start: 18.1 (8.9) / 18.2 (7.1) / 15.9 (9.2) m).

    * a = 0.9, b1 = 0.05, b2 = 0.2 1/s, b3 = 0.5 1/s: v_ref forgets in 0.1 s / (1 - a) = 1 s; with
      the mean r = 1/2 and the steady-state gain 1 / (1 - a) = 10, an offset e to the
      neighbourhood best asks for about 1.0 e m/s (the 8 m/s limit beyond 8 m), the cognitive pull
      a quarter of that, and a neighbour closer than d_obs about 2.5 (d_obs - r) m/s away from it.
      Far above what an airship follows, so v_ref is a jittering pursuit at the speed limit, which
      the airship smooths; lower gains with the bests moving (b2 = 0.1: 20-24 m on the target;
      a = 0.95, b1 = 0.025, b2 = 0.1, b3 = 0.25: 18-21 m) or without the cognitive term (b1 = 0:
      20-21 m) did no better than these (18-20 m).
    * d_obs = 30 m, t_obs_s = 6 s: a neighbour that will be closer than 30 m within 6 s pushes.
      The paper's present-distance repulsion let airships of both tasks come within 1-5 m of each
      other; with t_obs = 3-6 s the closest approach was 7.6-17 m over the runs (6 s: 10.3 m and
      more), at no cost in error. d_obs = 35 m did worse on the target (21-23 m).
    * R_S = 2000 m, R_d = 400 m, k_S = k_d = 1: R_d keeps the goal's gradient up to the waypoints
      300-500 m away (R_d = 100 m halved the target error but lost the waypoint swarm, 63 m).
      With R_S = 500 m the entropy outweighed the distance near the goal (a metre of S was worth
      two of d at d = 20 m, S = 60 m), so the best member was the one in the middle of the swarm,
      not the one nearest the target: target 22-24 m with R_S = 500, 19-21 m with 1000,
      18.6-19.0 m with 2000 (t_obs = 4 s). The entropy still ranks positions that are as near.
    * leg_lookahead_m = 20 m: on the route (t_obs 4 s, R_S 2000) the waypoint itself gave
      18-26 m, the goal 100 m ahead on the leg 17-19 m, 40 m ahead 11-12 m, 30 m ahead 8-9.5 m,
      20 m ahead 7.2-8.5 m, 15 m ahead 6.2-7.7 m with a closest approach of 5.8 m.
    * pb_follow_goal = 1: on the target (R_S 500, t_obs 0) 28.5 m against the paper's 37.0 m
      (seed 9).
    * v_max_mps = 8: the cruise speed asked for, within the SMC's tested 3..13 m/s (paper V-B).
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
        default=2000.0,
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
    t_obs_s: float = field(
        default=6.0,
        metadata=spec(0.0, 60.0, "s", "the repulsion acts at closest approaches this far ahead"),
    )
    leg_lookahead_m: float = field(
        default=20.0,
        metadata=spec(
            1.0, math.inf, "m", "on a waypoint leg the goal is this far ahead (inf: the waypoint)"
        ),
    )
    pb_follow_goal: float = field(
        default=1.0,
        metadata=spec(
            0.0, 1.0, "1", "share of the goal's motion the personal bests follow (0: the paper's)"
        ),
    )

    def __post_init__(self) -> None:
        check_bounds(self)  # leg_lookahead_m may be inf (its bound is; the others' are finite)


DEFAULT_PARAMS = RpsoParams()


@dataclass(frozen=True, slots=True)
class RpsoMemory:
    """What one member remembers between steps: its personal best (NaN: none yet)."""

    best_north_m: float = math.nan  # personal best position, north of home (m)
    best_east_m: float = math.nan  # personal best position, east of home (m)
    best_fitness: float = math.nan  # fitness at the personal best when last evaluated (-)
    t_s: float = math.nan  # sim time of the member state it was last updated with (s)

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
def _repulsion_point(P, V, i, d_obs, t_obs):
    """Own position plus, per member j that comes within d_obs in the next t_obs seconds,
    (d_obs - r_ij) along the unit vector j -> i, both at the pair's closest approach in that time
    at their present velocities V (t_obs = 0: the present positions)."""
    n0 = P[i, 0]
    e0 = P[i, 1]
    pn = n0
    pe = e0
    for j in range(P.shape[0]):
        if j == i:
            continue
        dn = n0 - P[j, 0]
        de = e0 - P[j, 1]
        if t_obs > 0.0:
            dvn = V[i, 0] - V[j, 0]
            dve = V[i, 1] - V[j, 1]
            dv2 = dvn * dvn + dve * dve
            if dv2 > 0.0:
                t = min(max(-(dn * dvn + de * dve) / dv2, 0.0), t_obs)
                dn += t * dvn
                de += t * dve
        r = math.sqrt(dn * dn + de * de)
        if 0.0 < r < d_obs:  # coincident members give no direction: the random terms part them
            w = (d_obs - r) / r
            pn += w * dn
            pe += w * de
    return pn, pe


@_jit
def _member_step(
    P, V, V_prev, P_best, F_best, i, goal_n, goal_e, S_now, prm, R, out_v, out_pb, out_f
):
    """One member's RPSO step (Algorithm rpso2d for member i); writes row i of the outputs.

    V (N, 2): the members' velocities (the repulsion's closest approaches); V_prev: the previous
    references. prm = (a, b1, b2, b3, k_S, k_d, R_S, R_d, d_obs, v_max, t_obs); R (3, 2) = r1,
    r2, r3 per axis.
    """
    a, b1, b2, b3, k_S, k_d, R_S, R_d, d_obs, v_max, t_obs = prm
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
    obn, obe = _repulsion_point(P, V, i, d_obs, t_obs)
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
def _agent_kernel(P, V, V_prev, P_best, F_best, goal_n, goal_e, prm, R):
    """Member 0's step; the outputs' other rows are unused."""
    n = P.shape[0]
    out_v = np.zeros((n, 2))
    out_pb = np.zeros((n, 2))
    out_f = np.zeros(n)
    S_now = hse_kernel(P)
    _member_step(
        P, V, V_prev, P_best, F_best, 0, goal_n, goal_e, S_now, prm, R[0], out_v, out_pb, out_f
    )
    return out_v[0].copy(), out_pb[0].copy(), out_f[0]


@_jit
def _swarm_kernel_serial(P, V, V_prev, P_best, F_best, goal_n, goal_e, prm, R):
    n = P.shape[0]
    out_v = np.empty((n, 2))
    out_pb = np.empty((n, 2))
    out_f = np.empty(n)
    S_now = hse_kernel(P)
    for i in range(n):
        _member_step(
            P, V, V_prev, P_best, F_best, i, goal_n, goal_e, S_now, prm, R[i], out_v, out_pb, out_f
        )
    return out_v, out_pb, out_f


@njit(cache=True, parallel=True)
def _swarm_kernel_parallel(P, V, V_prev, P_best, F_best, goal_n, goal_e, prm, R):
    n = P.shape[0]
    out_v = np.empty((n, 2))
    out_pb = np.empty((n, 2))
    out_f = np.empty(n)
    S_now = hse_kernel(P)
    for i in prange(n):
        _member_step(
            P, V, V_prev, P_best, F_best, i, goal_n, goal_e, S_now, prm, R[i], out_v, out_pb, out_f
        )
    return out_v, out_pb, out_f


def _prm(params: RpsoParams) -> tuple[float, ...]:
    p = params
    return (p.a, p.b1, p.b2, p.b3, p.k_S, p.k_d, p.R_S_m, p.R_d_m, p.d_obs_m, p.v_max_mps,
            p.t_obs_s)  # fmt: skip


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
    own_v_ne_mps: tuple[float, float] = (0.0, 0.0),
    others_v_ne_mps: ArrayLike | None = None,
    t_obs_s: float = 0.0,
) -> tuple[float, float]:
    """The p_obs of the RPSO velocity: a point to move toward, away from neighbours within d_obs.

    p_obs = x + sum over members j with 0 < r_j < d_obs of (d_obs - r_j) (x - p_j) / r_j, with r_j
    = ||x - p_j||. For one neighbour it is the nearest point at d_obs from it, on the line through
    both; several add up, so a member squeezed between two is pushed by both. The push grows as the
    gap closes (the paper's Boids repulsion, the mean of x - p_j, fades to 0 at contact).
    Neighbours at d_obs or beyond, and coincident ones (no direction), add nothing. With
    ``t_obs_s > 0`` each offset x - p_j is taken at the pair's closest approach within t_obs at
    the given velocities (zero if not given), so a neighbour closing in is pushed off before it
    is within d_obs (``t_obs_s = 0``: the present positions, the paper's).
    """
    others = np.asarray(others_ne_m, dtype=np.float64).reshape(-1, 2)
    P = np.vstack([np.asarray(own_ne_m, dtype=np.float64).reshape(1, 2), others])
    V = np.zeros_like(P)
    V[0] = own_v_ne_mps
    if others_v_ne_mps is not None:
        V[1:] = np.asarray(others_v_ne_mps, dtype=np.float64).reshape(-1, 2)
    pn, pe = _repulsion_point(P, V, 0, float(d_obs_m), float(t_obs_s))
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
    V = np.empty((n, 2))
    P_best = np.empty((n, 2))
    F_best = np.empty(n)
    P[0] = own.ne_m
    V[0] = own.v_ne_mps
    P_best[0] = memory.best_ne_m
    F_best[0] = memory.best_fitness
    for k, m in enumerate(others, start=1):
        P[k] = m.ne_m
        V[k] = m.v_ne_mps
        P_best[k] = (m.best_north_m, m.best_east_m)
        F_best[k] = m.best_fitness
    V[~np.isfinite(V)] = 0.0  # no velocity heard: the present positions
    if not np.isfinite(P).all():
        raise ValueError("member positions must be finite")
    V_prev = np.zeros((n, 2))
    V_prev[0] = v_ref_prev_ne_mps
    if not np.isfinite(V_prev[0]).all():
        raise ValueError(f"v_ref_prev_ne_mps must be finite, got {v_ref_prev_ne_mps}")
    follow_n = params.pb_follow_goal * float(goal.v_north_mps)
    follow_e = params.pb_follow_goal * float(goal.v_east_mps)
    if follow_n or follow_e:  # the bests move with the goal since they were stored (published)
        for k, t_k in enumerate([memory.t_s, *(m.t_s for m in others)]):
            if math.isfinite(t_k):
                P_best[k, 0] += follow_n * (own.t_s - t_k)
                P_best[k, 1] += follow_e * (own.t_s - t_k)
    R = rng.random((1, N_TERMS, 2))
    v, pb, f = _agent_kernel(
        P, V, V_prev, P_best, F_best, float(goal.north_m), float(goal.east_m), _prm(params), R
    )
    memory = RpsoMemory(float(pb[0]), float(pb[1]), float(f), float(own.t_s))
    return (float(v[0]), float(v[1])), memory


def rpso_swarm_step(
    P: ArrayLike,
    V_ref: ArrayLike,
    P_best: ArrayLike,
    F_best: ArrayLike,
    goal_ne: tuple[float, float],
    params: RpsoParams,
    rng: np.random.Generator,
    V: ArrayLike | None = None,
    goal_v_ne_mps: tuple[float, float] = (0.0, 0.0),
    dt_s: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Every member's RPSO step at once: (V_ref_new (N, 2), P_best_new (N, 2), F_best_new (N,)).

    P (N, 2) positions north, east (m); V_ref (N, 2) the previous references (m/s); P_best (N, 2)
    and F_best (N,) the personal bests as published before the step (NaN rows: none yet). Each
    member sees the others' bests from before the step, as ``rpso_agent_step`` does over the mesh.
    V (N, 2) the members' velocities for the repulsion's closest approaches (default: V_ref);
    the bests first move by ``pb_follow_goal * goal_v_ne_mps * dt_s``, the goal's motion since
    the last step. Draws ``rng.random((N, 3, 2))``: member, r1/r2/r3, north/east.
    """
    P_a = np.ascontiguousarray(P, dtype=np.float64)
    n = P_a.shape[0] if P_a.ndim == 2 else -1
    V_a = np.ascontiguousarray(V_ref, dtype=np.float64)
    Vm_a = V_a if V is None else np.ascontiguousarray(V, dtype=np.float64)
    Pb_a = np.array(P_best, dtype=np.float64)
    Fb_a = np.ascontiguousarray(F_best, dtype=np.float64)
    shapes_ok = P_a.shape == V_a.shape == Vm_a.shape == Pb_a.shape == (n, 2)
    if not shapes_ok or Fb_a.shape != (n,):
        raise ValueError(
            f"expected P, V_ref, V, P_best of shape (N, 2) and F_best of shape (N,), got "
            f"{P_a.shape}, {V_a.shape}, {Vm_a.shape}, {Pb_a.shape}, {Fb_a.shape}"
        )
    if not (np.isfinite(P_a).all() and np.isfinite(V_a).all() and np.isfinite(Vm_a).all()):
        raise ValueError("P, V_ref and V must be finite")
    Pb_a += params.pb_follow_goal * np.asarray(goal_v_ne_mps, dtype=np.float64) * dt_s
    R = rng.random((n, N_TERMS, 2))
    if n == 0:
        return np.empty((0, 2)), np.empty((0, 2)), np.empty(0)
    kernel = _swarm_kernel_parallel if n >= PARALLEL_MIN_MEMBERS else _swarm_kernel_serial
    goal_n, goal_e = float(goal_ne[0]), float(goal_ne[1])
    return kernel(P_a, Vm_a, V_a, Pb_a, Fb_a, goal_n, goal_e, _prm(params), R)
