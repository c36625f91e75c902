"""Boids (swarm/boids.py): each rule against the paper's equation by hand, the goal member, the
output limits, the per-agent form against the vectorised one, the k-d tree against all pairs,
named degenerate cases, and closed loops of point-mass members.

Hand cases use `_hand`: every weight zero unless given, the paper's goal (weight 1, seen at any
range), no separation, no anticipation (the attraction on the present positions), and output
limits that do not bind (v_max 20 m/s, 10 rad per 1 s step, no slowing in turns), so the result is
the paper's weighted sum itself.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from swarm.boids import (
    DEFAULT_PARAMS,
    BoidsParams,
    boids_agent_velocity,
    boids_step,
    leg_goal,
    limit_velocity,
)
from swarm.types import MemberState, SwarmGoal

DT_HAND_S = 1.0
# Three members: 1 is 3 m from 0, 2 is 4 m from 0, and 1 and 2 are 5 m apart.
P3 = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
V3 = np.array([[1.0, 0.0], [0.0, 2.0], [3.0, 3.0]])


def _hand(**kw) -> BoidsParams:
    base = dict(
        delta=0.0,
        k_r=0.0,
        k_m=0.0,
        k_a=0.0,
        k_goal=1.0,
        goal_range_m=math.inf,
        d_lim_m=0.0,
        k_s=0.0,
        t_lead_s=0.0,
        v_max_mps=20.0,
        turn_rate_max_radps=10.0,
        turn_speed_floor=1.0,
        delta_dt_s=DT_HAND_S,
    )
    base.update(kw)
    return BoidsParams(**base)


def replace_params(**kw) -> BoidsParams:
    """The defaults with some fields changed."""
    return dataclasses.replace(DEFAULT_PARAMS, **kw)


# The output limits' turn limit at the rate of a host that flies the commands directly (the
# defaults leave the turn to the autopilot, so their limit never binds).
TURNING = replace_params(turn_rate_max_radps=0.12)


def _step(P, V, goal, params, heading=None):
    return boids_step(np.asarray(P, float), np.asarray(V, float), goal, params, DT_HAND_S, heading)


# --- each rule by hand (the paper's eqs. rep, mim, att and the weighted update) -------------------


def test_repulsion_is_the_mean_offset_from_the_neighbours_within_d_lim():
    # d_lim 4.5: E_0 = {0, 1, 2} (N' = 3), E_1 = {0, 1}, E_2 = {0, 2} (1 and 2 are 5 m apart)
    out = _step(P3, np.zeros((3, 2)), None, _hand(k_r=1.0, d_lim_m=4.5))
    expected = [
        ((0 - 3) + (0 - 0), (0 - 0) + (0 - 4)),  # sum over E_0 of p_0 - p_j ...
        (3.0 - 0.0, 0.0),
        (0.0, 4.0 - 0.0),
    ]
    expected[0] = (expected[0][0] / 2, expected[0][1] / 2)  # ... over N_0' - 1 = 2
    assert out == pytest.approx(np.array(expected))


def test_repulsion_counts_the_member_at_exactly_d_lim():
    out = _step(P3, np.zeros((3, 2)), None, _hand(k_r=1.0, d_lim_m=3.0))  # |p_0 - p_1| = 3
    assert out[0] == pytest.approx([-3.0, 0.0]) and out[1] == pytest.approx([3.0, 0.0])
    assert out[2] == pytest.approx([0.0, 0.0])


def test_mimicking_is_the_mean_velocity_of_the_others():
    out = _step(P3, V3, None, _hand(k_m=1.0))
    assert out == pytest.approx(np.array([[1.5, 2.5], [2.0, 1.5], [0.5, 1.0]]))


def test_attraction_is_the_others_centroid_minus_own_position():
    out = _step(P3, np.zeros((3, 2)), None, _hand(k_a=1.0))
    assert out == pytest.approx(np.array([[1.5, 2.0], [-3.0, 2.0], [1.5, -4.0]]))


def test_weighted_update_with_inertia():
    p = _hand(delta=0.5, k_r=0.5, k_m=0.8, k_a=0.3, d_lim_m=4.5)
    v_r = np.array([[-1.5, -2.0], [3.0, 0.0], [0.0, 4.0]])
    v_m = np.array([[1.5, 2.5], [2.0, 1.5], [0.5, 1.0]])
    v_a = np.array([[1.5, 2.0], [-3.0, 2.0], [1.5, -4.0]])
    expected = 0.5 * V3 + 0.5 * (0.5 * v_r + 0.8 * v_m + 0.3 * v_a)
    assert _step(P3, V3, None, p) == pytest.approx(expected)


# --- the goal as a fictional member -------------------------------------------------------------


def test_goal_is_a_weighted_member_in_attraction_and_mimicking():
    P = [[0.0, 0.0], [4.0, 0.0]]
    V = [[1.0, 0.0], [0.0, 1.0]]
    goal = SwarmGoal(10.0, 0.0, v_north_mps=1.0, v_east_mps=1.0)
    out = _step(P, V, goal, _hand(k_a=1.0, k_m=1.0, k_goal=2.0))
    # member 0: v_a = (p_1 + 2 g) / 3 - p_0, v_m = (v_1 + 2 v_g) / 3
    a0 = np.array([(4.0 + 20.0) / 3.0, 0.0])
    m0 = np.array([2.0 / 3.0, (1.0 + 2.0) / 3.0])
    a1 = np.array([(0.0 + 20.0) / 3.0 - 4.0, 0.0])
    m1 = np.array([(1.0 + 2.0) / 3.0, 2.0 / 3.0])
    assert out == pytest.approx(np.array([a0 + m0, a1 + m1]))


@pytest.mark.parametrize("n", [7, 25, 100])
def test_the_goal_keeps_its_share_of_a_flock_larger_than_the_papers(n):
    """A flock at rest, every member seeing every other, the goal ahead of them all: the centre is
    pulled toward it at the same rate for 25 or 100 members as for the paper's 7 (at a fixed
    weight, 100 members would give the goal a sixth of the share it has at 7)."""
    rng = np.random.default_rng(n)
    P = rng.uniform(-20.0, 20.0, size=(n, 2))
    V = np.zeros((n, 2))
    goal = SwarmGoal(60.0, 0.0)
    params = _hand(k_a=0.25, k_goal=20.0)
    pull_north = _step(P, V, goal, params)[:, 0].mean()
    share = 20.0 / (6 + 20.0)  # the goal's share of the means at 7 members
    centre_north = P[:, 0].mean()
    # the means: (sum of the others + w g) / (others + w) - p, averaged over the members
    assert pull_north == pytest.approx(0.25 * share * (60.0 - centre_north), rel=0.02)


def test_goal_does_not_repel():
    # a member on the waypoint, with repulsion reaching far: nothing pushes it off
    out = _step([[5.0, 5.0]], [[0.0, 0.0]], SwarmGoal(5.0, 5.0), _hand(k_r=1.0, d_lim_m=100.0))
    assert out == pytest.approx(np.zeros((1, 2)))


def test_single_member_flies_only_the_goal_term():
    goal = SwarmGoal(25.0, 5.0, v_north_mps=0.0, v_east_mps=2.0)
    p = _hand(delta=0.5, k_a=0.2, k_m=1.0, k_r=1.0, d_lim_m=50.0, k_goal=3.0)
    out = _step([[5.0, 5.0]], [[1.0, 0.0]], goal, p)
    # v = delta v_prev + (1 - delta) (k_a (g - p) + k_m v_g), whatever the goal's weight
    assert out[0] == pytest.approx(0.5 * np.array([1.0, 0.0]) + 0.5 * np.array([4.0, 2.0]))


def test_single_member_without_a_goal_coasts_down_by_delta():
    out = _step([[0.0, 0.0]], [[3.0, 4.0]], None, _hand(delta=0.8, k_a=1.0, k_m=1.0))
    assert out[0] == pytest.approx([2.4, 3.2])


def test_far_goal_is_seen_at_goal_range():
    far = SwarmGoal(1000.0, 0.0)
    out = _step([[0.0, 0.0]], [[0.0, 0.0]], far, _hand(k_a=0.05, goal_range_m=100.0))
    assert out[0] == pytest.approx([5.0, 0.0])  # k_a * 100 m, not k_a * 1000 m
    paper = _step([[0.0, 0.0]], [[0.0, 0.0]], far, _hand(k_a=0.05))
    assert paper[0] == pytest.approx([20.0, 0.0])  # 50 m/s asked, clamped to v_max


def test_moving_goal_is_matched_without_lag():
    # one member on a target moving at (1, 2) m/s, already at its speed: it stays on it
    goal = SwarmGoal(0.0, 0.0, v_north_mps=1.0, v_east_mps=2.0)
    out = boids_step(np.zeros((1, 2)), np.array([[1.0, 2.0]]), goal, DEFAULT_PARAMS, 0.1)
    assert out[0] == pytest.approx([1.0, 2.0])


def test_separation_pushes_close_members_apart_and_is_zero_beyond_d_sep():
    p = _hand(k_s=1.0, d_sep_m=15.0)
    out = _step([[0.0, 0.0], [5.0, 0.0], [0.0, 40.0]], np.zeros((3, 2)), None, p)
    assert out[0] == pytest.approx([-10.0, 0.0])  # (d_sep - d) along the offset
    assert out[1] == pytest.approx([10.0, 0.0])
    assert out[2] == pytest.approx([0.0, 0.0])


def test_separation_acts_on_the_closest_approach_within_t_sep():
    p = _hand(k_s=1.0, d_sep_m=20.0, t_sep_s=3.0)
    # head-on, 30 m apart, closing at 10 m/s: they would meet in 3 s; push apart along the line
    out = _step([[0.0, 0.0], [30.0, 0.0]], [[5.0, 0.0], [-5.0, 0.0]], None, p)
    assert out == pytest.approx(np.array([[-20.0, 0.0], [20.0, 0.0]]))
    # opening: no push, though they are as close
    out = _step([[0.0, 0.0], [30.0, 0.0]], [[-5.0, 0.0], [5.0, 0.0]], None, p)
    assert out == pytest.approx(np.zeros((2, 2)))
    # crossing 5 m apart in 2.5 s: (d_sep - 5 m) across the line of approach
    out = _step([[0.0, 0.0], [40.0, 5.0]], [[8.0, 0.0], [-8.0, 0.0]], None, p)
    assert out == pytest.approx(np.array([[0.0, -15.0], [0.0, 15.0]]))


def test_attraction_acts_on_the_positions_t_lead_ahead():
    # t_lead 2 s: member 0 at (0, 0) flying (1, 0) is seen at (2, 0), member 1 at (4, 0) flying
    # (0, 1) at (4, 2), the goal at (10, 0) moving (1, 1) at (12, 2) (weight 1, any range)
    P = [[0.0, 0.0], [4.0, 0.0]]
    V = [[1.0, 0.0], [0.0, 1.0]]
    goal = SwarmGoal(10.0, 0.0, v_north_mps=1.0, v_east_mps=1.0)
    out = _step(P, V, goal, _hand(k_a=1.0, t_lead_s=2.0))
    a0 = np.array([(4.0 + 12.0) / 2.0 - 2.0, (2.0 + 2.0) / 2.0 - 0.0])
    a1 = np.array([(2.0 + 12.0) / 2.0 - 4.0, (0.0 + 2.0) / 2.0 - 2.0])
    assert out == pytest.approx(np.array([a0, a1]))
    # a member on a target, flying its velocity: ahead, both are in the same place again
    on = _step(
        [[3.0, 3.0]], [[1.0, 2.0]], SwarmGoal(3.0, 3.0, 1.0, 2.0), _hand(k_a=1.0, t_lead_s=5.0)
    )
    assert on[0] == pytest.approx([0.0, 0.0])


def test_far_goal_ahead_is_seen_at_goal_range_from_own_position_ahead():
    # own position 3 s ahead is (6, 0); the goal 1000 m north is seen 100 m from there
    out = _step([[0.0, 0.0]], [[2.0, 0.0]], SwarmGoal(1000.0, 0.0),
                _hand(k_a=0.05, goal_range_m=100.0, t_lead_s=3.0))  # fmt: skip
    assert out[0] == pytest.approx([5.0, 0.0])


def test_separation_is_served_first_out_of_v_max():
    # members 5 m apart east-west, the goal (weight 1) far north: member 0's rules ask
    # R = k_a ((p_1 + g) / 2 - p_0) = (50, 3.75), the separation S = (d_sep - 5) (0, -1) = (0, -5)
    p = _hand(k_a=1.0, k_s=1.0, d_sep_m=10.0, v_max_mps=8.0)
    out = _step([[0.0, 0.0], [0.0, 5.0]], np.zeros((2, 2)), SwarmGoal(100.0, 2.5), p)
    # |lam R + S| = 8: 2514.0625 lam^2 - 37.5 lam - 39 = 0
    lam = (37.5 + math.sqrt(37.5**2 + 4.0 * 2514.0625 * 39.0)) / (2.0 * 2514.0625)
    assert out[0] == pytest.approx([50.0 * lam, 3.75 * lam - 5.0])
    assert math.hypot(*out[0]) == pytest.approx(8.0)  # (the plain sum cut to 8 m/s: (8.0, -0.2))
    # a separation alone beyond v_max is cut to v_max along itself
    alone = _step([[0.0, 0.0], [0.0, 1.0]], np.zeros((2, 2)), None,
                  _hand(k_s=1.0, d_sep_m=10.0, v_max_mps=8.0))  # fmt: skip
    assert alone == pytest.approx(np.array([[0.0, -8.0], [0.0, 8.0]]))


# --- the goal on a waypoint leg --------------------------------------------------------------------


def test_leg_goal_is_goal_range_ahead_of_the_centre_on_the_leg():
    p = 60.0  # m
    wp = SwarmGoal(300.0, 0.0, down_m=-150.0, radius_m=20.0)
    ahead = leg_goal(wp, (0.0, 0.0), (100.0, 20.0), p)  # projection 100 m along: the goal at 160
    assert (ahead.north_m, ahead.east_m) == pytest.approx((160.0, 0.0))
    assert (ahead.down_m, ahead.radius_m, ahead.v_north_mps) == (-150.0, 20.0, 0.0)
    assert leg_goal(wp, (0.0, 0.0), (250.0, -5.0), p) == wp  # within 60 m of it: the waypoint
    behind = leg_goal(wp, (0.0, 0.0), (-50.0, 0.0), p)  # behind the start: 60 m along
    assert (behind.north_m, behind.east_m) == pytest.approx((60.0, 0.0))
    slanted = leg_goal(SwarmGoal(300.0, 400.0), (0.0, 0.0), (0.0, 50.0), p)  # leg 3-4-5
    assert (slanted.north_m, slanted.east_m) == pytest.approx(((40 + 60) * 0.6, (40 + 60) * 0.8))


def test_leg_goal_degenerate_legs_give_the_goal():
    wp = SwarmGoal(300.0, 0.0)
    assert leg_goal(wp, (300.0, 0.0), (0.0, 0.0), 60.0) == wp  # zero-length leg
    assert leg_goal(wp, (0.0, 0.0), (0.0, 0.0), math.inf) == wp


# --- output limits --------------------------------------------------------------------------------


def test_speed_is_clamped_to_v_max_and_v_min():
    p = replace_params(v_min_mps=2.0)
    out = limit_velocity(np.array([[30.0, 0.0], [0.5, 0.0], [0.0, 0.0]]), np.zeros(3), p, 0.1)
    assert out[0] == pytest.approx([8.0, 0.0])
    assert out[1] == pytest.approx([2.0, 0.0])
    assert out[2] == pytest.approx([2.0, 0.0])  # no demand: v_min along the reference course


def test_course_turns_at_most_turn_rate_times_dt_and_slows_while_turning():
    dt = 0.1
    max_turn = TURNING.turn_rate_max_radps * dt  # 0.012 rad
    # demand due east, heading north: turn by the limit, keep a quarter of the speed
    out = limit_velocity(np.array([[0.0, 6.0]]), np.array([0.0]), TURNING, dt)[0]
    assert math.atan2(out[1], out[0]) == pytest.approx(max_turn)
    assert math.hypot(*out) == pytest.approx(6.0 * TURNING.turn_speed_floor)
    # 30 deg off: the projection of the demand on the new course
    want = math.radians(30.0)
    out = limit_velocity(np.array([[6 * math.cos(want), 6 * math.sin(want)]]), np.zeros(1),
                         TURNING, dt)[0]  # fmt: skip
    assert math.hypot(*out) == pytest.approx(6.0 * math.cos(want - max_turn))
    # within the limit: the demand itself
    small = np.array([[6 * math.cos(0.01), 6 * math.sin(0.01)]])
    assert limit_velocity(small, np.zeros(1), TURNING, dt) == pytest.approx(small)


def test_turn_limit_wraps_and_a_reversal_turns_right():
    dt, max_turn = 0.1, TURNING.turn_rate_max_radps * 0.1
    ref = np.array([3.0])  # near +pi: the demand at -3.1 is a short turn the positive way
    out = limit_velocity(np.array([[math.cos(-3.1), math.sin(-3.1)]]), ref, TURNING, dt)[0]
    assert math.atan2(out[1], out[0]) == pytest.approx(3.0 + max_turn)
    # a demand 0.2 rad past dead astern on the left turns right (one way for the whole flock) ...
    for past, sign in ((0.2, +1.0), (math.radians(40.0), -1.0)):  # ... but 40 deg past turns left
        want = -(math.pi - past)
        out = limit_velocity(np.array([[math.cos(want), math.sin(want)]]), np.zeros(1),
                             TURNING, dt)[0]  # fmt: skip
        assert math.atan2(out[1], out[0]) == pytest.approx(sign * max_turn)


def test_heading_is_the_turn_reference_and_nan_leaves_the_course_free():
    P, V = np.zeros((1, 2)), np.array([[8.0, 0.0]])  # flying north
    goal = SwarmGoal(0.0, 1000.0)  # due east
    p = dataclasses.replace(TURNING, delta=0.0, k_m=0.0, k_a=1.0, t_lead_s=0.0)
    dt = 0.1
    by_heading = boids_step(P, V, goal, p, dt, heading_rad=np.array([math.pi / 2]))
    assert math.atan2(by_heading[0, 1], by_heading[0, 0]) == pytest.approx(math.pi / 2)
    free = boids_step(P, V, goal, p, dt, heading_rad=np.array([math.nan]))
    assert free[0] == pytest.approx([0.0, 8.0], abs=1e-9)
    by_velocity = boids_step(P, V, goal, p, dt)
    assert math.atan2(by_velocity[0, 1], by_velocity[0, 0]) == pytest.approx(0.012)


def test_inertia_is_the_same_per_second_at_any_step():
    p = replace_params(k_r=0.0, k_a=0.0, k_m=0.0)
    assert p.delta_at(0.1) == p.delta
    assert p.delta_at(0.2) == pytest.approx(p.delta**2)
    V = np.array([[4.0, 3.0]])
    half = boids_step(np.zeros((1, 2)), V, None, p, 0.05)
    two_halves = boids_step(np.zeros((1, 2)), half, None, p, 0.05)
    assert two_halves == pytest.approx(boids_step(np.zeros((1, 2)), V, None, p, 0.1))


# --- per agent against the vectorised step ------------------------------------------------------


def _states(P, V, yaw=None):
    yaw = np.zeros(len(P)) if yaw is None else yaw
    return [
        MemberState(k + 1, 12.0, (P[k, 0], P[k, 1], -150.0), (V[k, 0], V[k, 1], 0.1), yaw[k])
        for k in range(len(P))
    ]


@pytest.mark.parametrize("d_view_m", [math.inf, 60.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agent_velocity_equals_row_zero_of_the_vectorised_step(seed, d_view_m):
    rng = np.random.default_rng(seed)
    n = 15
    P = rng.uniform(-80.0, 80.0, (n, 2))
    V = rng.uniform(-8.0, 8.0, (n, 2))
    goal = SwarmGoal(300.0, -40.0, 1.0, -0.5, a_north_mps2=0.1, a_east_mps2=0.05)
    p = replace_params(d_view_m=d_view_m)
    states = _states(P, V)
    for i in range(n):  # each member in turn as "own", its velocity as the previous command
        order = [i, *(j for j in range(n) if j != i)]
        row = boids_step(P[order], V[order], goal, p, 0.1)[0]
        others = [states[j] for j in order[1:]]
        got = boids_agent_velocity(states[i], others, goal, tuple(V[i]), p, 0.1)
        assert got == pytest.approx(tuple(row), rel=1e-9, abs=1e-9)


def test_agent_at_rest_turns_from_its_yaw():
    rng = np.random.default_rng(4)
    P = rng.uniform(-50.0, 50.0, (6, 2))
    V = rng.uniform(-5.0, 5.0, (6, 2))
    V[0] = 0.0
    yaw = rng.uniform(-math.pi, math.pi, 6)
    states = _states(P, V, yaw)
    goal = SwarmGoal(0.0, 500.0)
    heading = np.full(6, math.nan)
    heading[0] = yaw[0]
    row = boids_step(P, V, goal, DEFAULT_PARAMS, 0.1, heading)[0]
    got = boids_agent_velocity(states[0], states[1:], goal, (0.0, 0.0))
    assert got == pytest.approx(tuple(row), abs=1e-12)


def test_agent_predicts_from_its_measured_velocity_not_its_command():
    # own airship still flying (10, 0) toward one at rest 30 m ahead, though its last command
    # was to stop: the closest approach in 3 s is contact, head-on: the full d_sep push back
    own = MemberState(1, 0.0, (0.0, 0.0, -100.0), (10.0, 0.0, 0.0), 0.0)
    other = MemberState(2, 0.0, (30.0, 0.0, -100.0), (0.0, 0.0, 0.0), 0.0)
    p = _hand(k_s=1.0, d_sep_m=20.0, t_sep_s=3.0)
    got = boids_agent_velocity(own, [other], None, (0.0, 0.0), p, DT_HAND_S)
    assert got == pytest.approx((-20.0, 0.0))
    # the attraction too: 2 s ahead own is at (20, 0), on the other: nothing pulls
    p = _hand(k_a=1.0, t_lead_s=2.0)
    at_rest_other = MemberState(2, 0.0, (20.0, 0.0, -100.0), (0.0, 0.0, 0.0), 0.0)
    got = boids_agent_velocity(own, [at_rest_other], None, (0.0, 0.0), p, DT_HAND_S)
    assert got == pytest.approx((0.0, 0.0), abs=1e-12)


def test_agent_skips_itself_and_members_without_a_valid_state():
    P = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 20.0]])
    V = np.array([[2.0, 0.0], [1.0, 1.0], [0.0, 2.0]])
    states = _states(P, V)
    echo = states[0]  # own state heard back from the mesh
    no_fix = MemberState(9, 12.0, (math.nan, 0.0, -150.0), (0.0, 0.0, 0.0), 0.0)
    goal = SwarmGoal(100.0, 100.0)
    clean = boids_agent_velocity(states[0], states[1:], goal, (2.0, 0.0))
    noisy = boids_agent_velocity(states[0], [echo, *states[1:], no_fix], goal, (2.0, 0.0))
    assert noisy == clean


# --- the k-d tree against all pairs ---------------------------------------------------------------


def _served_first(r, s, v_max):
    """lambda r + s for the largest lambda in [0, 1] keeping it within v_max (by bisection), or s
    cut to v_max when s alone is longer."""
    if math.hypot(*(r + s)) <= v_max:
        return r + s
    if math.hypot(*s) >= v_max:
        return s * v_max / math.hypot(*s)
    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if math.hypot(*(mid * r + s)) <= v_max else (lo, mid)
    return lo * r + s


def _brute_force(P, V, goal, p: BoidsParams, dt_s, heading=None):
    """The same law over all N^2 pairs, no tree, no sum-minus-own."""
    n = len(P)
    D = P[:, None, :] - P[None, :, :]  # D[i, j] = p_i - p_j
    dist = np.hypot(D[..., 0], D[..., 1])
    others = ~np.eye(n, dtype=bool)
    near = (dist <= p.d_lim_m) & others
    count = near.sum(axis=1)
    v_r = np.zeros((n, 2))
    has = count > 0
    v_r[has] = (D * near[..., None]).sum(axis=1)[has] / count[has, None]
    # separation at each pair's closest approach within t_sep (offset D + t* dV)
    dV = V[:, None, :] - V[None, :, :]
    dv2 = (dV**2).sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_star = np.where(dv2 > 0, -(D * dV).sum(axis=-1) / dv2, 0.0)
    t_star = np.clip(t_star, 0.0, p.t_sep_s)
    A = D + t_star[..., None] * dV
    gap = np.hypot(A[..., 0], A[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = np.where((gap > 1e-9)[..., None], A / gap[..., None], D / dist[..., None])
    unit = np.where(((gap > 1e-9) | (dist > 1e-9))[..., None], unit, 0.0)
    push = np.where(((gap < p.d_sep_m) & others)[..., None], (p.d_sep_m - gap)[..., None] * unit, 0)
    v_s = push.sum(axis=1)
    view = (dist <= p.d_view_m) & others
    # the goal weighs k_goal, or k_goal per 6 others seen beyond the paper's 7 airships
    k_goal = p.k_goal if goal is not None else 0.0
    w = (np.maximum(1.0, view.sum(axis=1) / 6.0) * k_goal)[:, None]
    g = np.array(goal.ne_m) if goal is not None else np.zeros(2)
    v_g = np.array([goal.v_north_mps, goal.v_east_mps]) if goal is not None else np.zeros(2)
    # attraction on the positions t_lead ahead, the goal's at its own velocity
    Pa = P + p.t_lead_s * V
    off = g + p.t_lead_s * v_g - Pa
    scale = np.minimum(1.0, p.goal_range_m / np.maximum(np.hypot(off[:, 0], off[:, 1]), 1e-300))
    seen = Pa + off * scale[:, None]
    den = view.sum(axis=1) + w[:, 0]
    v_m = np.zeros((n, 2))
    v_a = np.zeros((n, 2))
    ok = den > 0
    v_m[ok] = ((V[None, :, :] * view[..., None]).sum(axis=1) + w * v_g)[ok] / den[ok, None]
    v_a[ok] = ((Pa[None, :, :] * view[..., None]).sum(axis=1) + w * seen)[ok] / den[ok, None] - Pa[
        ok
    ]
    d = p.delta_at(dt_s)
    R = p.k_r * v_r + p.k_m * v_m + p.k_a * v_a
    S = p.k_s * v_s
    v_des = d * V + (1 - d) * np.array(
        [_served_first(r, s_, p.v_max_mps) for r, s_ in zip(R, S, strict=True)]
    )
    if heading is None:
        moving = np.hypot(V[:, 0], V[:, 1]) > 1e-9
        heading = np.where(moving, np.arctan2(V[:, 1], V[:, 0]), np.nan)
    return limit_velocity(v_des, heading, p, dt_s)


@pytest.mark.parametrize(
    ("seed", "d_view_m", "with_goal"),
    [(0, math.inf, True), (1, 40.0, True), (2, math.inf, False), (3, 40.0, False)],
)
def test_tree_neighbours_equal_the_all_pairs_reference_for_200_members(seed, d_view_m, with_goal):
    rng = np.random.default_rng(seed)
    n = 200
    P = rng.uniform(0.0, 250.0, (n, 2))  # dense: about 6 neighbours within 25 m each
    P[10] = P[11]  # a coincident pair
    V = rng.uniform(-8.0, 8.0, (n, 2))
    goal = SwarmGoal(400.0, 125.0, v_north_mps=0.5) if with_goal else None
    p = replace_params(d_view_m=d_view_m)
    heading = rng.uniform(-math.pi, math.pi, n) if seed % 2 else None
    got = boids_step(P, V, goal, p, 0.1, heading)
    assert got == pytest.approx(_brute_force(P, V, goal, p, 0.1, heading), rel=1e-9, abs=1e-9)


# --- degenerate cases -----------------------------------------------------------------------------


def test_empty_flock():
    assert boids_step(np.zeros((0, 2)), np.zeros((0, 2)), SwarmGoal(1.0, 1.0)).shape == (0, 2)


@pytest.mark.parametrize("goal", [None, SwarmGoal(50.0, 50.0)])
def test_all_coincident_members_give_finite_commands(goal):
    P = np.full((6, 2), 5.0)
    V = np.random.default_rng(0).uniform(-3.0, 3.0, (6, 2))
    out = boids_step(P, V, goal, DEFAULT_PARAMS, 0.1)
    assert np.all(np.isfinite(out))
    at_rest = boids_step(P, np.zeros((6, 2)), goal, DEFAULT_PARAMS, 0.1)
    assert np.all(np.isfinite(at_rest))
    states = _states(P, V)
    assert all(math.isfinite(x) for x in boids_agent_velocity(states[0], states[1:], goal, (0, 0)))


def test_shape_mismatch_and_bad_step_are_refused():
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        boids_step(np.zeros((3, 2)), np.zeros((2, 2)), None)
    with pytest.raises(ValueError, match="dt_s"):
        boids_step(np.zeros((3, 2)), np.zeros((3, 2)), None, DEFAULT_PARAMS, 0.0)
    with pytest.raises(ValueError, match="heading_rad"):
        boids_step(np.zeros((3, 2)), np.zeros((3, 2)), None, DEFAULT_PARAMS, 0.1, np.zeros(2))


# --- parameters -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("delta", 1.5),
        ("delta", -0.1),
        ("k_r", -1.0),
        ("k_m", math.nan),
        ("k_a", math.inf),
        ("d_lim_m", -1.0),
        ("v_max_mps", 50.0),
        ("turn_rate_max_radps", 0.0),
        ("turn_speed_floor", 2.0),
    ],
)
def test_params_out_of_range_are_refused_naming_the_field(name, value):
    with pytest.raises(ValueError, match=f"BoidsParams.{name}"):
        BoidsParams(**{name: value})


def test_params_cross_checks_and_infinite_ranges():
    with pytest.raises(ValueError, match="v_min_mps"):
        BoidsParams(v_min_mps=9.0, v_max_mps=8.0)
    assert BoidsParams(d_view_m=math.inf, goal_range_m=math.inf).d_view_m == math.inf
    p = BoidsParams()
    assert (p.v_max_mps, p.v_min_mps, p.turn_rate_max_radps) == (8.0, 0.0, 10.0)


# --- closed loops: point-mass members (x += v dt at 10 Hz, heading = commanded course) -----------

DT_S = 0.1


def _grid(n: int, pitch_m: float, rng: np.random.Generator) -> np.ndarray:
    k = math.ceil(math.sqrt(n))
    P = np.array([[pitch_m * (i // k), pitch_m * (i % k)] for i in range(n)], dtype=float)
    return P - P.mean(axis=0) + rng.normal(0.0, 1.0, (n, 2))


def _fly(P, route=None, goal_fn=None, t_max_s=300.0, accept_m=20.0, step=boids_step):
    """Fly the flock; returns the finish time, the closest approach to each waypoint, and the
    trace of (t, min separation, nearest-neighbour distances, centre)."""
    n = len(P)
    V = np.zeros((n, 2))
    heading = np.zeros(n)
    t, wp = 0.0, 0
    closest = [math.inf] * (len(route) if route else 0)
    trace = []
    while t < t_max_s and (route is None or wp < len(route)):
        goal = SwarmGoal(*route[wp]) if route else goal_fn(t)
        V = step(P, V, goal, DEFAULT_PARAMS, DT_S, heading)
        speed = np.hypot(V[:, 0], V[:, 1])
        heading = np.where(speed > 1e-9, np.arctan2(V[:, 1], V[:, 0]), heading)
        P = P + V * DT_S
        t += DT_S
        centre = P.mean(axis=0)
        D = np.hypot(*(P[:, None, :] - P[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(D, np.inf)
        trace.append((t, D.min(), D.min(axis=1), centre))
        if route:
            d = math.dist(centre, route[wp])
            closest[wp] = min(closest[wp], d)
            if d < accept_m:
                wp += 1
    return t, wp, closest, trace


@pytest.mark.parametrize("n", [4, 5, 7])
def test_flock_flies_a_three_waypoint_route_compact_and_apart(n):
    route = [(300.0, 0.0), (300.0, 300.0), (600.0, 300.0)]  # 300 m legs, two 90 deg turns
    t, wp, closest, trace = _fly(_grid(n, 30.0, np.random.default_rng(n)), route)
    assert wp == len(route) and t < 200.0  # measured 129-131 s
    assert max(closest) < 20.0  # the centre came within the acceptance radius of each
    assert min(ms for _, ms, _, _ in trace) > 15.0  # measured 18.7-21.9 m
    settled = [nn for ts, _, nn, _ in trace if ts > 20.0]
    assert min(x.min() for x in settled) > 15.0 and max(x.max() for x in settled) < 40.0


def test_decentralised_agents_fly_the_same_as_the_batch_step():
    def per_agent(P, V, goal, params, dt_s, heading):
        states = [
            MemberState(k + 1, 0.0, (P[k, 0], P[k, 1], -100.0), (V[k, 0], V[k, 1], 0.0), heading[k])
            for k in range(len(P))
        ]
        return np.array(
            [
                boids_agent_velocity(
                    s, states[:k] + states[k + 1 :], goal, tuple(V[k]), params, dt_s
                )
                for k, s in enumerate(states)
            ]
        )

    P0 = _grid(5, 30.0, np.random.default_rng(7))
    route = [(200.0, 50.0)]
    _, _, _, batch = _fly(P0, route, t_max_s=20.0)
    _, _, _, agents = _fly(P0, route, t_max_s=20.0, step=per_agent)
    # at rest each agent turns from its yaw (here the heading), as the batch does with heading_rad
    assert len(agents) == len(batch)
    for (_, _, _, c_batch), (_, _, _, c_agent) in zip(batch, agents, strict=True):
        assert c_agent == pytest.approx(c_batch, abs=1e-6)


def test_crowded_start_spreads_out():
    P = np.random.default_rng(1).uniform(-2.0, 2.0, (5, 2))  # five airships within 4 m
    _, _, _, trace = _fly(P, goal_fn=lambda t: SwarmGoal(300.0, 0.0), t_max_s=40.0)
    assert all(np.isfinite(c).all() for *_, c in trace)
    assert min(ms for ts, ms, _, _ in trace if ts > 10.0) > 15.0  # measured 18.4 m


def test_flock_centre_follows_a_moving_target():
    def target(t: float) -> SwarmGoal:  # 1.5 m/s on a straight line
        return SwarmGoal(60.0 + 0.9 * t, 40.0 + 1.2 * t, v_north_mps=0.9, v_east_mps=1.2)

    _, _, _, trace = _fly(_grid(7, 30.0, np.random.default_rng(2)), goal_fn=target, t_max_s=240.0)
    errors = [math.dist(c, target(ts).ne_m) for ts, _, _, c in trace if ts > 120.0]
    assert max(errors) < 10.0  # measured 0.1 m
    assert min(ms for _, ms, _, _ in trace) > 10.0


def test_the_goal_velocity_is_mimicked_t_ff_ahead():
    # a goal with velocity v and acceleration a is mimicked as one of velocity v + t_ff a; the
    # anticipated goal position stays g + t_lead v
    rng = np.random.default_rng(7)
    P = rng.uniform(-40.0, 40.0, (5, 2))
    V = rng.uniform(-3.0, 3.0, (5, 2))
    p = replace_params(t_ff_s=6.0, t_lead_s=0.0)
    accelerating = SwarmGoal(10.0, 5.0, 2.0, 1.0, a_north_mps2=0.2, a_east_mps2=-0.1)
    fed_forward = SwarmGoal(10.0, 5.0, 2.0 + 1.2, 1.0 - 0.6)
    got = boids_step(P, V, accelerating, p, 0.1)
    assert got == pytest.approx(boids_step(P, V, fed_forward, p, 0.1), abs=1e-12)
    paper = replace_params(t_ff_s=0.0)
    plain = SwarmGoal(10.0, 5.0, 2.0, 1.0)
    got = boids_step(P, V, accelerating, paper, 0.1)
    assert got == pytest.approx(boids_step(P, V, plain, paper, 0.1), abs=1e-12)
