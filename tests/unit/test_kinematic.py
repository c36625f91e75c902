"""Pseudo-kinematic airship model against hand-derived values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge.kinematic import (
    CMD_AIRSPEED_MPS,
    CMD_VD_AIR_MPS,
    CMD_YAW_RATE_RADPS,
    COL_AIRSPEED_MPS,
    COL_DOWN_M,
    COL_EAST_M,
    COL_NORTH_M,
    COL_VD_AIR_MPS,
    COL_YAW_RAD,
    COL_YAW_RATE_RADPS,
    COMMAND_SIZE,
    DEFAULT_PARAMS,
    STATE_SIZE,
    KinematicCommand,
    KinematicParams,
    KinematicState,
    commands_to_array,
    ground_velocity_ned,
    ground_velocity_to_command,
    kinematic_step,
    states_from_array,
    states_to_array,
)

P = DEFAULT_PARAMS
NO_WIND = np.zeros(3)


def _state(u=0.0, yaw=0.0, r=0.0, vd=0.0, p=(0.0, 0.0, 0.0)) -> np.ndarray:
    return states_to_array(
        [KinematicState(p_ned_m=p, yaw_rad=yaw, airspeed_mps=u, yaw_rate_radps=r, vd_air_mps=vd)]
    )


def _command(u=0.0, r=0.0, vd=0.0) -> np.ndarray:
    return commands_to_array([KinematicCommand(u_cmd_mps=u, r_cmd_radps=r, vd_cmd_mps=vd)])


def _run(x, c, wind, t_end_s, dt_s=0.1, params=P):
    """States after t_end_s (a whole number of steps), and the whole history."""
    history = [x]
    for _ in range(round(t_end_s / dt_s)):
        x = kinematic_step(x, c, wind, dt_s, params)
        history.append(x)
    return x, np.stack(history)


# --- first-order responses ----------------------------------------------------------------------


def test_airspeed_reaches_63_percent_of_a_small_step_at_tau():
    # A 1 m/s step asks 1 / tau_u = 0.25 m/s^2, below a_max: the response is the pure lag.
    x, _ = _run(_state(u=5.0), _command(u=6.0), NO_WIND, P.tau_u_s)
    assert x[0, COL_AIRSPEED_MPS] == pytest.approx(5.0 + (1.0 - math.exp(-1.0)), abs=1e-12)


def test_yaw_rate_reaches_63_percent_of_a_step_at_tau():
    x, _ = _run(_state(u=3.0), _command(u=3.0, r=0.2), NO_WIND, P.tau_r_s)
    assert x[0, COL_YAW_RATE_RADPS] == pytest.approx(0.2 * (1.0 - math.exp(-1.0)), abs=1e-12)


def test_vertical_speed_reaches_63_percent_of_a_step_at_tau():
    x, _ = _run(_state(), _command(vd=-1.0), NO_WIND, P.tau_z_s)
    assert x[0, COL_VD_AIR_MPS] == pytest.approx(-(1.0 - math.exp(-1.0)), abs=1e-12)


def test_lags_are_exact_whatever_the_step():
    x0, c = _state(u=1.0, r=-0.1, vd=0.5), _command(u=12.0, r=0.25, vd=-1.5)
    one_big = kinematic_step(x0, c, NO_WIND, 12.0)
    many_small, _ = _run(x0, c, NO_WIND, 12.0, dt_s=0.01)
    cols = [COL_AIRSPEED_MPS, COL_YAW_RATE_RADPS, COL_VD_AIR_MPS, COL_DOWN_M]
    np.testing.assert_allclose(one_big[0, cols], many_small[0, cols], atol=1e-9)


def test_large_airspeed_step_ramps_at_a_max_then_lags():
    # 0 -> 15 m/s: ramp at a_max until the error is a_max * tau_u = 4.8 m/s, at
    # t_sat = (15 - 4.8) / 1.2 = 8.5 s, then u = 15 - 4.8 exp(-(t - 8.5) / tau_u).
    x, history = _run(_state(), _command(u=15.0), NO_WIND, 20.0)
    u = history[:, 0, COL_AIRSPEED_MPS]
    t = np.arange(len(u)) * 0.1
    ramp = t <= 8.5
    np.testing.assert_allclose(u[ramp], P.a_max_mps2 * t[ramp], atol=1e-12)
    expected_end = 15.0 - 4.8 * math.exp(-(20.0 - 8.5) / P.tau_u_s)
    assert x[0, COL_AIRSPEED_MPS] == pytest.approx(expected_end, abs=1e-12)


# --- limits ---------------------------------------------------------------------------------------


def test_limits_respected():
    # Commands far outside the envelope are clamped, rates are limited.
    _, up = _run(_state(), _command(u=40.0, r=3.0, vd=9.0), NO_WIND, 60.0)
    assert up[:, 0, COL_AIRSPEED_MPS].max() == pytest.approx(P.u_max_mps, abs=1e-4)
    assert up[:, 0, COL_AIRSPEED_MPS].max() <= P.u_max_mps
    assert np.abs(up[:, 0, COL_YAW_RATE_RADPS]).max() <= P.r_max_radps
    assert np.abs(up[:, 0, COL_VD_AIR_MPS]).max() <= P.vz_max_mps
    du = np.diff(up[:, 0, COL_AIRSPEED_MPS]) / 0.1
    assert du.max() <= P.a_max_mps2 + 1e-9

    _, down = _run(up[-1], _command(u=-5.0, r=-3.0, vd=-9.0), NO_WIND, 60.0)
    u = down[:, 0, COL_AIRSPEED_MPS]
    assert u.min() >= 0.0
    assert u[-1] == pytest.approx(0.0, abs=1e-3)
    assert (np.diff(u) / 0.1).min() >= -P.a_brake_mps2 - 1e-9
    assert down[:, 0, COL_YAW_RATE_RADPS].min() >= -P.r_max_radps
    assert down[:, 0, COL_VD_AIR_MPS].min() >= -P.vz_max_mps


def test_state_outside_the_envelope_is_brought_back():
    x = kinematic_step(_state(u=20.0, r=1.0, vd=-5.0), _command(u=20.0), NO_WIND, 0.0)
    assert x[0, COL_AIRSPEED_MPS] == P.u_max_mps
    # at the top speed the turn envelope allows 0.0386 x (16.9 - 15) = 0.0733 rad/s
    assert x[0, COL_YAW_RATE_RADPS] == pytest.approx(0.0386 * (16.9 - 15.0), rel=1e-12)
    assert x[0, COL_VD_AIR_MPS] == -P.vz_max_mps


def test_params_outside_their_bounds_are_refused():
    with pytest.raises(ValueError, match="tau_u_s"):
        KinematicParams(tau_u_s=0.0)
    with pytest.raises(ValueError, match="u_max_mps"):
        KinematicParams(u_max_mps=math.nan)


# --- kinematics -----------------------------------------------------------------------------------


def test_pure_wind_drift_at_zero_airspeed_equals_wind_times_t():
    wind = np.array([2.0, -1.5, 0.1])
    x0 = _state(yaw=1.0, p=(10.0, 20.0, -50.0))
    x, _ = _run(x0, _command(), wind, 30.0)
    np.testing.assert_allclose(x[0, :3], x0[0, :3] + wind * 30.0, atol=1e-9)
    assert x[0, COL_YAW_RAD] == pytest.approx(1.0)
    np.testing.assert_allclose(ground_velocity_ned(x, wind)[0], wind)


def test_constant_yaw_rate_flies_a_circle_of_radius_u_over_r():
    u, r = 5.0, 0.2  # radius 25 m, period 31.4 s
    yaw0 = 0.3
    period_s = 2 * math.pi / r
    x0 = _state(u=u, r=r, yaw=yaw0)
    x, history = _run(x0, _command(u=u, r=r), NO_WIND, period_s, dt_s=period_s / 300)
    radius_m = u / r
    # Positive r turns right (clockwise seen from above): the centre is to starboard.
    centre = radius_m * np.array([-math.sin(yaw0), math.cos(yaw0)])
    dist = np.hypot(*(history[:, 0, :2] - centre).T)
    np.testing.assert_allclose(dist, radius_m, rtol=0.01)
    assert np.abs(dist - radius_m).max() < 1e-6  # Simpson on the exact yaw: far below 1 %
    np.testing.assert_allclose(x[0, :3], x0[0, :3], atol=1e-6)  # back at the start


def test_climb_with_vertical_wind():
    # Down speed in the air plus the vertical wind: exact integral of the lag.
    x, _ = _run(_state(vd=0.0), _command(vd=-1.0), np.array([0.0, 0.0, 0.2]), 9.0)
    lag_integral = -1.0 * (9.0 - P.tau_z_s * (1.0 - math.exp(-9.0 / P.tau_z_s)))
    assert x[0, COL_DOWN_M] == pytest.approx(lag_integral + 0.2 * 9.0, abs=1e-9)


def test_step_does_not_mutate_its_inputs():
    x0, c, w = _state(u=2.0, r=0.1), _command(u=8.0, r=0.2, vd=1.0), np.array([[1.0, 1.0, 0.0]])
    copies = [a.copy() for a in (x0, c, w)]
    kinematic_step(x0, c, w, 1.0)
    for a, b in zip((x0, c, w), copies, strict=True):
        np.testing.assert_array_equal(a, b)


def test_yaw_is_wrapped():
    x, _ = _run(_state(u=0.0, r=0.3, yaw=3.0), _command(r=0.3), NO_WIND, 10.0)
    assert -math.pi <= x[0, COL_YAW_RAD] < math.pi
    assert x[0, COL_YAW_RAD] == pytest.approx(3.0 + 3.0 - 2.0 * math.pi)


# --- ground velocity -> command -------------------------------------------------------------------


def test_command_points_into_the_air_relative_velocity_in_a_crosswind():
    # Fly north over the ground at 5 m/s in a 3 m/s wind blowing towards the east:
    # air-relative velocity (5, -3), so the nose points atan2(-3, 5) = -30.96 deg (crab into
    # the wind) at sqrt(34) = 5.83 m/s.
    v_cmd = np.array([[5.0, 0.0, 0.0]])
    wind = np.array([0.0, 3.0, 0.0])
    heading = math.atan2(-3.0, 5.0)
    on_heading = ground_velocity_to_command(v_cmd, np.array([heading]), wind)
    assert on_heading[0, CMD_AIRSPEED_MPS] == pytest.approx(math.sqrt(34.0))
    assert on_heading[0, CMD_YAW_RATE_RADPS] == pytest.approx(0.0, abs=1e-12)

    # Nose still north: the heading error is -30.96 deg, r_cmd = k_psi * error, and the speed is
    # reduced by cos(error) to the projection of v_air on the nose, 5 m/s.
    nose_north = ground_velocity_to_command(v_cmd, np.array([0.0]), wind)
    assert nose_north[0, CMD_YAW_RATE_RADPS] == pytest.approx(0.2 * heading)
    assert nose_north[0, CMD_AIRSPEED_MPS] == pytest.approx(5.0)
    assert nose_north[0, CMD_VD_AIR_MPS] == 0.0


def test_command_does_not_push_while_the_nose_points_away():
    v_cmd = np.array([[-4.0, 0.0, 0.0]])  # south, nose north: error 180 deg
    cmd = ground_velocity_to_command(v_cmd, np.array([0.1]), NO_WIND)
    assert cmd[0, CMD_AIRSPEED_MPS] == 0.0
    assert abs(cmd[0, CMD_YAW_RATE_RADPS]) == pytest.approx(P.r_max_radps)


def test_command_points_into_the_wind_when_the_air_relative_velocity_is_tiny():
    wind = np.array([0.0, 3.0, 0.0])  # blowing towards the east, from the west
    cmd = ground_velocity_to_command(np.array([[0.0, 3.05, 0.0]]), np.array([0.0]), wind)
    # Nose north, into the wind is west: error -90 deg, k_psi * error = -0.314, clamped to r_max.
    assert cmd[0, CMD_YAW_RATE_RADPS] == -P.r_max_radps
    assert cmd[0, CMD_AIRSPEED_MPS] == pytest.approx(0.0, abs=1e-12)  # 0.05 * cos(90 deg)


def test_command_vertical_part_is_air_relative_and_clamped():
    cmd = ground_velocity_to_command(
        np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -9.0]]), np.zeros(2), np.array([0.0, 0.0, 0.4])
    )
    np.testing.assert_allclose(cmd[:, CMD_VD_AIR_MPS], [0.6, -P.vz_max_mps])


def test_command_and_step_fly_the_commanded_ground_velocity_in_a_crosswind():
    v_cmd = np.array([[5.0, 0.0, -0.5]])
    wind = np.array([[0.0, 3.0, 0.0]])
    x = _state(u=2.0, yaw=1.0)
    for _ in range(900):  # 90 s
        c = ground_velocity_to_command(v_cmd, x[:, COL_YAW_RAD], wind)
        x = kinematic_step(x, c, wind, 0.1)
    np.testing.assert_allclose(ground_velocity_ned(x, wind), v_cmd, atol=0.02)


# --- degenerate cases -----------------------------------------------------------------------------


def test_AllZeroCase():
    x0 = np.zeros((3, STATE_SIZE))
    x0[:, COL_YAW_RAD] = [0.0, 0.7, -2.0]
    cmd = ground_velocity_to_command(np.zeros((3, 3)), x0[:, COL_YAW_RAD], NO_WIND)
    np.testing.assert_array_equal(cmd, np.zeros((3, COMMAND_SIZE)))  # heading held, no push
    x = kinematic_step(x0, cmd, np.zeros((3, 3)), 0.1)
    np.testing.assert_allclose(x, x0, rtol=0.0, atol=1e-15)  # yaw re-wrapped: 1 ulp


def test_NoAirships():
    x = kinematic_step(np.zeros((0, STATE_SIZE)), np.zeros((0, COMMAND_SIZE)), NO_WIND, 0.1)
    assert x.shape == (0, STATE_SIZE)
    cmd = ground_velocity_to_command(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))
    assert cmd.shape == (0, COMMAND_SIZE)
    assert states_from_array(x) == []
    assert states_to_array([]).shape == (0, STATE_SIZE)


def test_OneAirship_matches_its_row_in_a_swarm():
    rng = np.random.default_rng(7)
    x = rng.normal(size=(5, STATE_SIZE))
    c = rng.normal(size=(5, COMMAND_SIZE)) * [5.0, 0.3, 1.0]
    w = rng.normal(size=(5, 3))
    swarm = kinematic_step(x, c, w, 0.5)
    alone = kinematic_step(x[2:3], c[2:3], w[2], 0.5)
    np.testing.assert_allclose(alone[0], swarm[2], atol=1e-15)


def test_typed_views_round_trip():
    s = KinematicState(
        p_ned_m=[1.0, 2.0, -3.0], yaw_rad=0.5, airspeed_mps=4.0, yaw_rate_radps=-0.1, vd_air_mps=0.2
    )
    (back,) = states_from_array(states_to_array([s]))
    np.testing.assert_array_equal(back.p_ned_m, [1.0, 2.0, -3.0])
    assert (back.yaw_rad, back.airspeed_mps, back.yaw_rate_radps, back.vd_air_mps) == (
        0.5,
        4.0,
        -0.1,
        0.2,
    )
    assert not back.p_ned_m.flags.writeable
    c = KinematicCommand(u_cmd_mps=3.0, r_cmd_radps=0.1, vd_cmd_mps=-0.2)
    assert KinematicCommand.from_row(c.to_row()) == c
    row = states_to_array([s])[0]
    assert row[COL_NORTH_M] == 1.0 and row[COL_EAST_M] == 2.0


def test_shape_errors_are_named():
    with pytest.raises(ValueError, match="states"):
        kinematic_step(np.zeros((2, 5)), np.zeros((2, 3)), NO_WIND, 0.1)
    with pytest.raises(ValueError, match="commands"):
        kinematic_step(np.zeros((2, STATE_SIZE)), np.zeros((3, 3)), NO_WIND, 0.1)
    with pytest.raises(ValueError, match="wind"):
        kinematic_step(np.zeros((2, STATE_SIZE)), np.zeros((2, 3)), np.zeros((3, 3)), 0.1)
    with pytest.raises(ValueError, match="dt_s"):
        kinematic_step(np.zeros((2, STATE_SIZE)), np.zeros((2, 3)), NO_WIND, -0.1)


def test_the_turn_envelope_is_the_6dof_airships():
    """r_lim(u) = min(0.3, 2.5 / u, 0.0386 (16.9 - u)) rad/s (the KinematicParams docstring derives
    it from steady turns of the 6-DOF model): 0.3 rad/s to 8.3 m/s, then the lateral acceleration,
    then the thrust left over at the top."""
    from sim_bridge.kinematic import yaw_rate_limit_radps

    u = np.array([0.0, 5.0, 8.0, 10.0, 12.2, 15.0, 17.0])
    expected = [0.3, 0.3, 0.3, 0.25, 0.0386 * 4.7, 0.0386 * 1.9, 0.0]
    np.testing.assert_allclose(yaw_rate_limit_radps(u), expected, rtol=1e-12)
    assert np.all(u * yaw_rate_limit_radps(u) <= P.a_lat_max_mps2 + 1e-12)
    # the model flies it: commanded to 15 m/s and the largest turn, the yaw rate settles there
    _, x = _run(_state(u=15.0), _command(u=15.0, r=3.0), NO_WIND, 30.0)
    assert x[-1, 0, COL_YAW_RATE_RADPS] == pytest.approx(0.0386 * 1.9, rel=1e-4)
