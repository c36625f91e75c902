"""RPSO: fitness, repulsion, the per-member step by hand, the personal and neighbourhood bests,
the speed clamp, the whole-swarm step against the per-member one, and a closed loop."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from swarm.entropy import hierarchic_social_entropy
from swarm.rpso import (
    DEFAULT_PARAMS,
    PARALLEL_MIN_MEMBERS,
    RpsoMemory,
    RpsoParams,
    fitness,
    repulsion_point,
    rpso_agent_step,
    rpso_swarm_step,
)
from swarm.types import MemberState, SwarmGoal

NAN = math.nan
UNCLAMPED = replace(DEFAULT_PARAMS, v_max_mps=100.0)  # hand cases below stay under 100 m/s


def _member(sysid, north, east, best=(NAN, NAN), best_fitness=NAN, v=(0.0, 0.0), t_s=0.0):
    return MemberState(
        sysid=sysid,
        t_s=t_s,
        p_ned_m=(north, east, -100.0),
        v_ned_mps=(v[0], v[1], 0.0),
        yaw_rad=0.0,
        best_north_m=best[0],
        best_east_m=best[1],
        best_fitness=best_fitness,
    )


# --------------------------------------------------------------------------------------------------
# Parameters and fitness


def test_default_params_are_valid_and_documented():
    p = RpsoParams()
    assert p == DEFAULT_PARAMS
    assert p.v_max_mps == 8.0
    assert 0.0 < p.a < 1.0


@pytest.mark.parametrize(
    ("name", "value"),
    [("a", 1.5), ("a", -0.1), ("b1", -1.0), ("b3", NAN), ("R_S_m", 0.0), ("R_d_m", math.inf),
     ("d_obs_m", -5.0), ("v_max_mps", 0.0), ("k_S", True)],
)  # fmt: skip
def test_params_out_of_bounds_are_refused_naming_the_field(name, value):
    with pytest.raises(ValueError, match=f"RpsoParams.{name}: "):
        RpsoParams(**{name: value})


def test_fitness_hand_values():
    # gamma_S = k_S exp(-S^2 / (2 R_S^2)), gamma_d = k_d exp(-d^2 / (2 R_d^2)), f = gamma_S^2 + gamma_d^2
    p = RpsoParams(k_S=2.0, k_d=3.0, R_S_m=10.0, R_d_m=20.0)
    assert fitness(0.0, 0.0, p) == pytest.approx(4.0 + 9.0)
    assert fitness(10.0, 20.0, p) == pytest.approx((4.0 + 9.0) * math.exp(-1.0))
    assert fitness(10.0, 40.0, p) == pytest.approx(4.0 * math.exp(-1.0) + 9.0 * math.exp(-4.0))
    assert fitness(0.0, 1e6, p) == pytest.approx(4.0)  # the distance term underflows to 0
    # closer and more compact is better
    assert fitness(5.0, 10.0, p) > fitness(5.0, 11.0, p) > fitness(6.0, 11.0, p)


# --------------------------------------------------------------------------------------------------
# Repulsion point


def test_repulsion_point_without_close_neighbours_is_the_own_position():
    assert repulsion_point((3.0, 4.0), np.empty((0, 2)), 30.0) == (3.0, 4.0)
    assert repulsion_point((3.0, 4.0), [[3.0, 34.0], [50.0, 4.0]], 30.0) == (3.0, 4.0)


def test_repulsion_point_of_one_neighbour_lies_d_obs_from_it():
    # neighbour 12 m east: the point is 18 m west of the member, 30 m from the neighbour
    p = repulsion_point((10.0, 0.0), [[10.0, 12.0]], 30.0)
    assert p == pytest.approx((10.0, -18.0))
    p = repulsion_point((0.0, 0.0), [[3.0, 4.0]], 30.0)  # r = 5, push 25 m along (-0.6, -0.8)
    assert p == pytest.approx((-15.0, -20.0))


def test_repulsion_points_of_neighbours_add_up_and_cancel_when_symmetric():
    assert repulsion_point((0.0, 0.0), [[0.0, 10.0], [0.0, -10.0]], 30.0) == pytest.approx((0, 0))
    p = repulsion_point((0.0, 0.0), [[10.0, 0.0], [0.0, 20.0]], 30.0)
    assert p == pytest.approx((-20.0, -10.0))


def test_a_coincident_neighbour_gives_no_direction():
    assert repulsion_point((1.0, 1.0), [[1.0, 1.0]], 30.0) == (1.0, 1.0)


def test_repulsion_acts_at_the_closest_approach_within_t_obs():
    # head-on, 50 m apart, closing at 10 m/s: in 3 s they are 20 m apart, so the push is
    # (30 - 20) m away from the neighbour; now (t_obs = 0) it is beyond d_obs and adds nothing
    args = ((0.0, 0.0), [[50.0, 0.0]], 30.0, (5.0, 0.0), [[-5.0, 0.0]])
    assert repulsion_point(*args, t_obs_s=3.0) == pytest.approx((-10.0, 0.0))
    assert repulsion_point(*args, t_obs_s=0.0) == (0.0, 0.0)
    # crossing: the neighbour 40 m ahead and 10 m east, both at 8 m/s opposite; closest approach
    # in 2.5 s, 10 m apart across the line: (30 - 10) m west
    p = repulsion_point((0.0, 0.0), [[40.0, 10.0]], 30.0, (8.0, 0.0), [[-8.0, 0.0]], 5.0)
    assert p == pytest.approx((0.0, -20.0))
    # opening: the present offset counts (the closest approach is now)
    p = repulsion_point((0.0, 0.0), [[20.0, 0.0]], 30.0, (-5.0, 0.0), [[5.0, 0.0]], 3.0)
    assert p == pytest.approx((-10.0, 0.0))


# --------------------------------------------------------------------------------------------------
# One member's step by hand


def test_agent_step_by_hand():
    # Two members, so Balch's S is their distance. Goal 200 m north of the member at the origin;
    # the other member 20 m north (inside d_obs = 30 m); the stored personal best 100 m north.
    #   now:      S = 20, d = 200 -> f_x  = exp(-(20/500)^2) + exp(-(200/400)^2)
    #   at p_pb:  S = 80, d = 100 -> f_pb = exp(-(80/500)^2) + exp(-(100/400)^2) > f_x: p_pb kept
    #   p_nb: the other's published best (10, 150) with fitness 1.95 > f_pb
    #   p_obs = x + (30 - 20) (x - p_other) / 20 = (-10, 0)
    p = replace(UNCLAMPED, R_S_m=500.0, R_d_m=400.0)  # the widths the hand values use
    own = _member(1, 0.0, 0.0)
    other = _member(2, 20.0, 0.0, best=(10.0, 150.0), best_fitness=1.95)
    goal = SwarmGoal(north_m=200.0, east_m=0.0)
    memory = RpsoMemory(best_north_m=100.0, best_east_m=0.0, best_fitness=0.1)  # stale fitness
    v_prev = (1.0, -2.0)
    v, mem = rpso_agent_step(own, [other], goal, memory, v_prev, p, np.random.default_rng(42))

    r = np.random.default_rng(42).random((3, 2))  # r1, r2, r3 by north, east
    f_x = math.exp(-((20 / 500) ** 2)) + math.exp(-((200 / 400) ** 2))
    f_pb = math.exp(-((80 / 500) ** 2)) + math.exp(-((100 / 400) ** 2))
    assert f_pb > f_x
    x, pb, nb, obs = map(np.array, ([0.0, 0.0], [100.0, 0.0], [10.0, 150.0], [-10.0, 0.0]))
    expected = (
        p.a * np.array(v_prev)
        + p.b1 * r[0] * (pb - x)
        + p.b2 * r[1] * (nb - x)
        + p.b3 * r[2] * (obs - x)
    )
    assert v == pytest.approx(tuple(expected), rel=1e-12)
    assert mem.best_ne_m == (100.0, 0.0)
    assert mem.best_fitness == pytest.approx(f_pb, rel=1e-12)  # re-evaluated, not the stale 0.1


def _step_alone(own_ne, memory, goal_ne=(200.0, 0.0), others=(), params=UNCLAMPED, seed=0):
    own = _member(1, *own_ne)
    return rpso_agent_step(
        own, list(others), SwarmGoal(*goal_ne), memory, (0.0, 0.0), params,
        np.random.default_rng(seed),
    )  # fmt: skip


def test_a_better_present_position_replaces_the_personal_best():
    _, mem = _step_alone((150.0, 0.0), RpsoMemory(100.0, 0.0, 1.0))
    assert mem.best_ne_m == (150.0, 0.0)
    assert mem.best_fitness == pytest.approx(fitness(0.0, 50.0, UNCLAMPED))


def test_a_worse_present_position_keeps_the_personal_best():
    _, mem = _step_alone((50.0, 0.0), RpsoMemory(100.0, 0.0, 1.0))
    assert mem.best_ne_m == (100.0, 0.0)
    assert mem.best_fitness == pytest.approx(fitness(0.0, 100.0, UNCLAMPED))


def test_the_personal_best_is_re_evaluated_in_the_moving_environment():
    # the stored fitness (9.9, from when the goal was elsewhere) is not trusted: re-evaluated at the
    # goal's present place the personal best is worse than the present position, which replaces it
    _, mem = _step_alone((50.0, 0.0), RpsoMemory(100.0, 0.0, 9.9), goal_ne=(0.0, 0.0))
    assert mem.best_ne_m == (50.0, 0.0)
    assert mem.best_fitness == pytest.approx(fitness(0.0, 50.0, UNCLAMPED))
    # the others moving changes S at the personal best: a member 5 m from it now, 95 m from us
    other = _member(2, 105.0, 0.0)
    _, mem = _step_alone((0.0, 0.0), RpsoMemory(100.0, 0.0, 0.0), others=[other])
    f_x = fitness(105.0, 200.0, UNCLAMPED)
    f_pb = fitness(5.0, 100.0, UNCLAMPED)
    assert f_pb > f_x and mem.best_ne_m == (100.0, 0.0)
    assert mem.best_fitness == pytest.approx(f_pb)


def test_the_personal_bests_move_with_a_moving_goal():
    # the goal walks (5, 0) m/s; the own best was stored 2 s ago at (100, 0): it is re-evaluated
    # at (110, 0), 90 m from the goal at (200, 0), and kept there (the present place is 200 m off)
    own = _member(1, 0.0, 0.0, t_s=12.0)
    goal = SwarmGoal(200.0, 0.0, v_north_mps=5.0)
    memory = RpsoMemory(100.0, 0.0, 1.0, t_s=10.0)
    rng = np.random.default_rng(0)
    _, mem = rpso_agent_step(own, [], goal, memory, (0.0, 0.0), UNCLAMPED, rng)
    assert mem.best_ne_m == pytest.approx((110.0, 0.0)) and mem.t_s == 12.0
    assert mem.best_fitness == pytest.approx(fitness(0.0, 90.0, UNCLAMPED))
    paper = replace(UNCLAMPED, pb_follow_goal=0.0)
    _, mem = rpso_agent_step(own, [], goal, memory, (0.0, 0.0), paper, rng)
    assert mem.best_ne_m == (100.0, 0.0)
    # a neighbour's best published 1 s ago is 5 m farther on now: the social pull aims there
    other = _member(2, 300.0, 300.0, best=(150.0, 0.0), best_fitness=1.99, t_s=11.0)
    social = replace(_social_only(), pb_follow_goal=1.0)
    v, _ = rpso_agent_step(own, [other], goal, RpsoMemory(), (0.0, 0.0), social,
                           np.random.default_rng(3))  # fmt: skip
    r2 = np.random.default_rng(3).random((3, 2))[1]
    assert v == pytest.approx((social.b2 * r2[0] * 155.0, 0.0), rel=1e-12)


def test_swarm_step_moves_the_bests_with_the_goal():
    P = np.array([[0.0, 0.0], [0.0, 50.0]])
    P_best = np.array([[100.0, 0.0], [NAN, NAN]])
    F_best = np.array([1.0, NAN])
    zeros = np.zeros((2, 2))
    _, Pb, _ = rpso_swarm_step(P, zeros, P_best, F_best, (200.0, 0.0), DEFAULT_PARAMS,
                               np.random.default_rng(0), goal_v_ne_mps=(5.0, 0.0), dt_s=2.0)  # fmt: skip
    assert Pb[0] == pytest.approx((110.0, 0.0))  # moved 10 m, still better than (0, 0)
    assert Pb[1] == pytest.approx((0.0, 50.0))  # none yet: the present position


def test_no_personal_best_yet_takes_the_present_position():
    _, mem = _step_alone((10.0, 20.0), RpsoMemory())
    assert mem.best_ne_m == (10.0, 20.0)
    assert mem.best_fitness == pytest.approx(fitness(0.0, math.hypot(190.0, 20.0), UNCLAMPED))


def _social_only(params=UNCLAMPED):
    return replace(params, a=0.0, b1=0.0, b3=0.0)


def test_neighbourhood_best_is_the_largest_published_fitness():
    p = _social_only()
    others = [
        _member(2, 100.0, 100.0, best=(10.0, 10.0), best_fitness=0.5),
        _member(3, 100.0, -100.0, best=(30.0, -40.0), best_fitness=1.99),
        _member(4, -100.0, 100.0, best=(-20.0, 0.0), best_fitness=1.2),
    ]
    v, _ = _step_alone((0.0, 0.0), RpsoMemory(), others=others, params=p, seed=3)
    r2 = np.random.default_rng(3).random((3, 2))[1]
    assert v == pytest.approx((p.b2 * r2[0] * 30.0, p.b2 * r2[1] * -40.0), rel=1e-12)


def test_own_personal_best_wins_when_no_neighbour_is_better():
    p = _social_only()
    others = [_member(2, 100.0, 100.0, best=(10.0, 10.0), best_fitness=1e-3)]
    v, mem = _step_alone((0.0, 0.0), RpsoMemory(), others=others, params=p)
    assert mem.best_ne_m == (0.0, 0.0)
    assert v == (0.0, 0.0)  # p_nb = p_pb = x


def test_neighbours_without_a_published_best_are_ignored():
    p = _social_only()
    others = [
        _member(2, 100.0, 100.0),  # nothing published
        _member(3, 100.0, -100.0, best=(30.0, -40.0), best_fitness=NAN),
        _member(4, -100.0, 100.0, best=(NAN, 5.0), best_fitness=1.99),
        _member(5, -100.0, -100.0, best=(NAN, NAN), best_fitness=1.99),
    ]
    v, _ = _step_alone((0.0, 0.0), RpsoMemory(), others=others, params=p)
    assert v == (0.0, 0.0)


def test_speed_is_clamped_to_v_max_keeping_the_direction():
    others = [_member(2, 20.0, 0.0, best=(500.0, 300.0), best_fitness=1.99)]
    memory = RpsoMemory(-200.0, 50.0, 0.0)
    free, _ = _step_alone((0.0, 0.0), memory, others=others, params=UNCLAMPED, seed=5)
    p8 = replace(UNCLAMPED, v_max_mps=8.0)
    v, _ = _step_alone((0.0, 0.0), memory, others=others, params=p8, seed=5)
    assert math.hypot(*free) > 8.0
    assert math.hypot(*v) == pytest.approx(8.0)
    assert np.array(v) == pytest.approx(8.0 * np.array(free) / math.hypot(*free))


def test_a_lone_member_needs_no_neighbours():
    v, mem = _step_alone((0.0, 0.0), RpsoMemory(), others=())
    assert mem.best_ne_m == (0.0, 0.0) and v == (0.0, 0.0)


# --------------------------------------------------------------------------------------------------
# The whole-swarm step is the per-member step for everyone


def _swarm_state(rng, n):
    P = rng.uniform(-80.0, 80.0, (n, 2))
    V = rng.uniform(-5.0, 5.0, (n, 2))
    P_best = P + rng.uniform(-30.0, 30.0, (n, 2))
    F_best = rng.uniform(0.5, 2.0, n)
    P_best[1] = NAN  # member 1 has no personal best yet
    F_best[1] = NAN
    return P, V, P_best, F_best


def _per_member(P, V, P_best, F_best, goal_ne, params, rng):
    n = len(P)
    # each member's velocity is its previous reference, as the swarm step takes it by default
    states = [_member(i + 1, *P[i], best=tuple(P_best[i]), best_fitness=F_best[i], v=tuple(V[i]))
              for i in range(n)]  # fmt: skip
    V_new, Pb_new, Fb_new = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for i in range(n):
        memory = RpsoMemory(P_best[i, 0], P_best[i, 1], F_best[i])
        others = states[:i] + states[i + 1 :]
        v, mem = rpso_agent_step(
            states[i], others, SwarmGoal(*goal_ne), memory, tuple(V[i]), params, rng
        )
        V_new[i], Pb_new[i], Fb_new[i] = v, mem.best_ne_m, mem.best_fitness
    return V_new, Pb_new, Fb_new


@pytest.mark.parametrize("n", [6, PARALLEL_MIN_MEMBERS + 8])
def test_swarm_step_equals_per_member_steps_with_the_same_random_numbers(n):
    rng0 = np.random.default_rng(17)
    P, V, P_best, F_best = _swarm_state(rng0, n)
    goal = (250.0, -60.0)
    for params in (DEFAULT_PARAMS, replace(DEFAULT_PARAMS, d_obs_m=60.0)):
        swarm = rpso_swarm_step(P, V, P_best, F_best, goal, params, np.random.default_rng(4))
        each = _per_member(P, V, P_best, F_best, goal, params, np.random.default_rng(4))
        for a, b in zip(swarm, each, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_swarm_step_draws_member_term_axis_numbers():
    P, V, P_best, F_best = _swarm_state(np.random.default_rng(1), 5)
    rng = np.random.default_rng(8)
    rpso_swarm_step(P, V, P_best, F_best, (0.0, 0.0), DEFAULT_PARAMS, rng)
    reference = np.random.default_rng(8)
    reference.random((5, 3, 2))
    assert rng.random() == reference.random()


def test_swarm_step_uses_balchs_entropy():
    # with no personal bests yet, each member's new one is its present position, whose fitness
    # is gamma_S^2 + gamma_d^2 with S Balch's entropy of the swarm as it is
    P = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 40.0]])
    nan2 = np.full((3, 2), NAN)
    _, _, F = rpso_swarm_step(P, np.zeros((3, 2)), nan2, np.full(3, NAN), (0, 0), DEFAULT_PARAMS,
                              np.random.default_rng(0))  # fmt: skip
    S = hierarchic_social_entropy(P)
    d = np.linalg.norm(P, axis=1)
    np.testing.assert_allclose(F, [fitness(S, di, DEFAULT_PARAMS) for di in d], rtol=1e-13)


def test_swarm_step_refuses_mismatched_or_non_finite_arrays():
    P = np.zeros((3, 2))
    ok = (P, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3))
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="shape"):
        rpso_swarm_step(P, np.zeros((2, 2)), ok[2], ok[3], (0, 0), DEFAULT_PARAMS, rng)
    with pytest.raises(ValueError, match="shape"):
        rpso_swarm_step(P, ok[1], ok[2], np.zeros(4), (0, 0), DEFAULT_PARAMS, rng)
    with pytest.raises(ValueError, match="finite"):
        rpso_swarm_step(np.full((3, 2), NAN), *ok[1:], (0, 0), DEFAULT_PARAMS, rng)


# --------------------------------------------------------------------------------------------------
# Closed loop: point masses with a first-order velocity lag


def _fly_point_masses(n, goal_ne, duration_s, seed, dt_s=0.1, tau_s=2.0):
    """Members start in a line abreast 30 m apart; each velocity follows v_ref with lag tau."""
    rng = np.random.default_rng(seed)
    P = np.column_stack([np.zeros(n), 30.0 * np.arange(n) - 15.0 * (n - 1)])
    P += rng.normal(0.0, 2.0, (n, 2))
    V = np.zeros((n, 2))
    V_ref = np.zeros((n, 2))
    P_best, F_best = np.full((n, 2), NAN), np.full(n, NAN)
    centre_err_m, min_sep_m = [], math.inf
    for _ in range(round(duration_s / dt_s)):
        V_ref, P_best, F_best = rpso_swarm_step(P, V_ref, P_best, F_best, goal_ne, DEFAULT_PARAMS, rng)  # fmt: skip
        V += (V_ref - V) * (dt_s / tau_s)
        P = P + V * dt_s
        D = np.linalg.norm(P[:, None] - P[None], axis=2)
        min_sep_m = min(min_sep_m, D[np.triu_indices(n, 1)].min())
        centre_err_m.append(float(np.linalg.norm(P.mean(axis=0) - goal_ne)))
    return np.array(centre_err_m), min_sep_m, P


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_five_members_reach_a_waypoint_300_m_away_without_collisions(seed):
    dt_s = 0.1
    goal = (300.0 * math.cos(0.3), 300.0 * math.sin(0.3))
    err, min_sep_m, P = _fly_point_masses(5, goal, 120.0, seed, dt_s=dt_s)
    reached = np.flatnonzero(err < 20.0)
    assert reached.size > 0, f"closest approach {err.min():.1f} m"
    assert (reached[0] + 1) * dt_s < 120.0
    assert err[-100:].max() < 20.0  # and it stays there
    assert min_sep_m > 3.0
    spread = np.linalg.norm(P - P.mean(axis=0), axis=1).max()
    assert spread < 50.0  # compact
