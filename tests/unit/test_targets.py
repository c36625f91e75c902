"""Ground moving targets against hand-derived motions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge.targets import (
    RandomWalk,
    Reverse,
    Stop,
    Straight,
    TargetPlan,
    TargetState,
    Turn,
    target_finished,
    target_init,
    target_step,
    worst_case_reversal_plan,
)


def _run(plan: TargetPlan, t_end_s: float, dt_s: float = 0.1, rng=None) -> list[TargetState]:
    """Every state from the start to t_end_s (a whole number of steps)."""
    states = [target_init(plan)]
    for _ in range(round(t_end_s / dt_s)):
        states.append(target_step(states[-1], plan, dt_s, rng))
    return states


def _unit(heading_deg: float) -> np.ndarray:
    h = math.radians(heading_deg)
    return np.array([math.cos(h), math.sin(h), 0.0])


def test_straight_leg_covers_speed_times_duration_minus_the_ramp():
    # From rest at a = 1 m/s^2 to V = 2 m/s: the ramp takes V / a = 2 s and loses
    # V^2 / (2 a) = 2 m, so 30 s cover 2 * 30 - 2 = 58 m, along 60 deg.
    plan = TargetPlan(legs=[Straight(30.0, 2.0, 60.0)], max_accel_mps2=1.0)
    states = _run(plan, 30.0)
    np.testing.assert_allclose(states[-1].p_ned_m, 58.0 * _unit(60.0), atol=1e-9)
    np.testing.assert_allclose(states[-1].v_ned_mps, 2.0 * _unit(60.0), atol=1e-12)
    # Mid-ramp at 1 s: half the speed.
    np.testing.assert_allclose(states[10].v_ned_mps, 1.0 * _unit(60.0), atol=1e-12)


def test_straight_leg_distance_does_not_depend_on_the_step():
    plan = TargetPlan(legs=[Straight(30.0, 2.0, 60.0), Stop(10.0)], start_ned_m=(5.0, -3.0, 0.0))
    # 0.7 s steps straddle the end of the straight leg at 30 s; the split keeps it exact.
    coarse = _run(plan, 39.9, dt_s=0.7)
    fine = _run(plan, 40.0, dt_s=0.01)
    # 58 m on the leg, then braking from 2 m/s at 1 m/s^2: 2 m more.
    expected = np.array([5.0, -3.0, 0.0]) + 60.0 * _unit(60.0)
    np.testing.assert_allclose(coarse[-1].p_ned_m, expected, atol=1e-9)
    np.testing.assert_allclose(fine[-1].p_ned_m, expected, atol=1e-9)


def test_turn_changes_the_heading_by_rate_times_duration():
    # 6 deg/s for 20 s from 30 deg: 150 deg. V * w = 2 * 0.105 = 0.21 m/s^2 < a: no lag.
    plan = TargetPlan(legs=[Turn(20.0, 2.0, 6.0), Stop(5.0)], start_heading_deg=30.0)
    states = _run(plan, 20.0)
    end = states[-1]
    assert end.leg_index == 1
    assert end.heading_rad == pytest.approx(math.radians(150.0), abs=1e-9)
    course = math.atan2(end.v_ned_mps[1], end.v_ned_mps[0])
    assert course == pytest.approx(math.radians(150.0), abs=1e-9)
    assert math.hypot(*end.v_ned_mps) == pytest.approx(2.0, abs=1e-12)


def test_full_turn_is_a_circle_of_radius_speed_over_rate():
    # Get to speed first, then 360 deg at 6 deg/s: radius 2 / (6 pi / 180) = 19.1 m.
    w_degps, speed = 6.0, 2.0
    plan = TargetPlan(legs=[Straight(5.0, speed, 0.0), Turn(60.0, speed, w_degps)])
    states = _run(plan, 65.0)
    arc = np.array([s.p_ned_m for s in states[50:]])
    radius_m = speed / math.radians(w_degps)
    centre = arc[0] + radius_m * np.array([0.0, 1.0, 0.0])  # clockwise: centre to the east
    dist = np.linalg.norm(arc - centre, axis=1)
    np.testing.assert_allclose(dist, radius_m, rtol=0.01)


def test_stop_means_zero_velocity():
    plan = TargetPlan(legs=[Straight(10.0, 3.0, 90.0), Stop(20.0)], max_accel_mps2=1.5)
    states = _run(plan, 30.0)
    # Braking from 3 m/s at 1.5 m/s^2 takes 2 s; afterwards the target stands still.
    stopped = states[120:]
    for s in stopped:
        np.testing.assert_array_equal(s.v_ned_mps, np.zeros(3))
        np.testing.assert_array_equal(s.p_ned_m, stopped[0].p_ned_m)
    assert stopped[-1].heading_rad == pytest.approx(math.pi / 2)
    # The straight leg covers 3 * 10 - 3^2 / (2 * 1.5) = 27 m, braking 3^2 / (2 * 1.5) = 3 m more.
    assert stopped[0].p_ned_m[1] == pytest.approx(27.0 + 3.0, abs=1e-9)


def test_reversal_flips_the_velocity_within_speed_over_accel():
    speed, accel, dt = 2.0, 1.0, 0.1
    plan = TargetPlan(
        legs=[Straight(20.0, speed, 90.0), Reverse(20.0, speed)], max_accel_mps2=accel
    )
    states = _run(plan, 40.0, dt_s=dt)
    east = np.array([s.v_ned_mps[1] for s in states])
    t = np.arange(len(states)) * dt
    i_rev = round(20.0 / dt)
    assert states[i_rev].leg_index == 1
    assert states[i_rev].heading_rad == pytest.approx(-math.pi / 2)  # now heading west
    # Not instantly: still moving east just before speed / accel ...
    assert east[t < 20.0 + speed / accel - dt - 1e-9][-1] > 0.0
    # ... and moving west from speed / accel (+ dt) on, at full speed after 2 speed / accel.
    assert np.all(east[t > 20.0 + speed / accel + dt - 1e-9] < 0.0)
    assert east[t >= 20.0 + 2.0 * speed / accel - 1e-9] == pytest.approx(-speed)
    assert states[i_rev].v_ned_mps[1] == pytest.approx(speed)


def test_worst_case_reversal_goes_downwind_then_into_the_wind():
    # Wind from the north: the target first heads south (tailwind for the airships behind it),
    # then reverses north, into the wind.
    plan = worst_case_reversal_plan(speed_mps=3.0, tailwind_from_deg=0.0, downwind_s=60.0)
    assert isinstance(plan.legs[0], Straight) and plan.legs[0].heading_deg == 180.0
    assert isinstance(plan.legs[1], Reverse)
    states = _run(plan, 200.0, dt_s=0.5)
    assert states[100].v_ned_mps[0] == pytest.approx(-3.0)  # 50 s: south
    assert states[140].v_ned_mps[0] == pytest.approx(3.0)  # 70 s: north, 6 s after the reversal
    assert abs(states[140].heading_rad) == pytest.approx(0.0, abs=1e-12)
    assert target_finished(states[-1], plan)
    np.testing.assert_array_equal(states[-1].v_ned_mps, np.zeros(3))  # stops after the plan


def test_random_walk_same_seed_same_path_different_seed_different_path():
    plan = TargetPlan(legs=[RandomWalk(200.0, 2.0, 0.5, 5.0)])

    def path(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        return np.array([s.p_ned_m for s in _run(plan, 200.0, dt_s=0.5, rng=rng)])

    a, b, c = path(42), path(42), path(43)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1.0


@pytest.mark.slow
def test_random_walk_mean_speed_over_a_long_run():
    plan = TargetPlan(legs=[RandomWalk(3000.0, 2.0, 0.5, 5.0, speed_tau_s=20.0)])
    rng = np.random.default_rng(1)
    states = _run(plan, 3000.0, dt_s=0.5, rng=rng)
    speed = np.array([math.hypot(*s.v_ned_mps) for s in states[100:]])
    # 3000 s are ~ 75 speed correlation times (2 tau each): the mean is within ~0.1 m/s of 2.
    assert speed.mean() == pytest.approx(2.0, abs=0.15)
    assert 0.3 < speed.std() < 0.7
    # and the heading does wander: it is not a straight line
    headings = np.array([s.heading_rad for s in states])
    assert np.ptp(np.unwrap(headings)) > math.pi


def test_random_walk_without_rng_is_refused():
    plan = TargetPlan(legs=[RandomWalk(10.0, 1.0, 0.1, 1.0)])
    with pytest.raises(ValueError, match="rng"):
        target_step(target_init(plan), plan, 0.1)


def test_repeat_loops():
    # North 10 s, south 10 s, at 1 m/s and 1 m/s^2. From rest the first leg covers 9.5 m; each
    # reversal (2 s, from +1 to -1 m/s) covers 0 m, then 8 m: 1.5 m, 9.5 m, 1.5 m, ...
    plan = TargetPlan(legs=[Straight(10.0, 1.0, 0.0), Straight(10.0, 1.0, 180.0)], repeat=True)
    states = _run(plan, 60.0)
    north = [s.p_ned_m[0] for s in states]
    assert north[100] == pytest.approx(9.5)
    assert north[200] == pytest.approx(1.5)
    assert north[300] == pytest.approx(9.5)
    assert north[400] == pytest.approx(1.5)
    assert [states[i].leg_index for i in (50, 150, 250, 350, 450, 550)] == [0, 1, 0, 1, 0, 1]
    assert not target_finished(states[-1], plan)


def test_without_repeat_the_target_stops_after_the_last_leg():
    plan = TargetPlan(legs=[Straight(10.0, 1.0, 0.0)])
    states = _run(plan, 20.0)
    assert target_finished(states[-1], plan)
    assert states[-1].leg_index == 1
    np.testing.assert_array_equal(states[-1].v_ned_mps, np.zeros(3))
    # 10 - 1^2 / 2 = 9.5 m on the leg (ramp up), 1^2 / 2 = 0.5 m braking after it.
    assert states[-1].p_ned_m[0] == pytest.approx(9.5 + 0.5)


def test_target_stays_on_the_ground_plane():
    plan = TargetPlan(legs=[Turn(30.0, 2.0, 10.0), Reverse(10.0, 1.0)], start_ned_m=(1.0, 2.0, 0.0))
    for s in _run(plan, 40.0):
        assert s.p_ned_m[2] == 0.0 and s.v_ned_mps[2] == 0.0


def test_step_is_pure():
    plan = TargetPlan(legs=[Straight(10.0, 1.0, 45.0)])
    s0 = target_step(target_init(plan), plan, 1.0)
    p0, v0 = s0.p_ned_m.copy(), s0.v_ned_mps.copy()
    a, b = target_step(s0, plan, 0.5), target_step(s0, plan, 0.5)
    np.testing.assert_array_equal(a.p_ned_m, b.p_ned_m)
    np.testing.assert_array_equal(s0.p_ned_m, p0)
    np.testing.assert_array_equal(s0.v_ned_mps, v0)
    assert not s0.p_ned_m.flags.writeable


def test_ZeroStep_changes_nothing():
    plan = TargetPlan(legs=[Straight(10.0, 1.0, 45.0)])
    s0 = target_step(target_init(plan), plan, 1.0)
    s1 = target_step(s0, plan, 0.0)
    np.testing.assert_array_equal(s1.p_ned_m, s0.p_ned_m)
    assert (s1.leg_index, s1.t_in_leg_s) == (s0.leg_index, s0.t_in_leg_s)


def test_bad_plans_are_refused():
    with pytest.raises(ValueError, match="leg"):
        TargetPlan(legs=[])
    with pytest.raises(ValueError, match="duration_s"):
        Stop(0.0)
    with pytest.raises(ValueError, match="speed_mps"):
        Straight(1.0, -1.0, 0.0)
    with pytest.raises(ValueError, match="max_accel_mps2"):
        TargetPlan(legs=[Stop(1.0)], max_accel_mps2=0.0)
    with pytest.raises(TypeError):
        TargetPlan(legs=["north"])
