"""The sliding-mode inner loop: gain scheduling by the nearest trim point, surfaces, closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.smc import DT_MAX_S, InnerLoopMeasurement, InnerLoopReference, SlidingModeController
from autopilot.trim import load_trim_table
from sim_bridge.dynamics import X_P, X_Q, X_V, X_W, actuator_step, rest_state, rk4_step_into
from sim_bridge.frames import quat_to_dcm, quat_to_euler
from sim_bridge.noamay import noamay_params

P = noamay_params()
TABLE = load_trim_table(P)


def _meas(x):
    R = quat_to_dcm(x[X_Q : X_Q + 4])
    roll, pitch, _ = quat_to_euler(x[X_Q : X_Q + 4])
    v_ned = R @ x[X_V : X_V + 3]
    return InnerLoopMeasurement(
        tuple(x[X_V : X_V + 3]), tuple(x[X_W : X_W + 3]), roll, pitch, x[X_P + 2], v_ned[2]
    )


@pytest.mark.parametrize("k", [0, 1, 37, 72, 73])
def test_the_trim_point_nearest_the_reference_airspeed_selects_the_gains(k):
    smc = SlidingModeController(TABLE, P)
    v = float(TABLE.airspeeds_mps[k])
    smc.virtual_command(_meas(rest_state((0, 0, -100))), InnerLoopReference(v, 0.0, -100.0), 0.1)
    assert smc.state.trim_index == k
    # just either side of the midpoint to the next trim airspeed
    if k < 73:
        mid = 0.5 * (TABLE.airspeeds_mps[k] + TABLE.airspeeds_mps[k + 1])
        smc.virtual_command(_meas(rest_state()), InnerLoopReference(mid - 1e-6, 0.0, 0.0), 0.1)
        assert smc.state.trim_index == k
        smc.virtual_command(_meas(rest_state()), InnerLoopReference(mid + 1e-6, 0.0, 0.0), 0.1)
        assert smc.state.trim_index == k + 1


def test_outside_the_trim_range_the_end_points_are_used():
    smc = SlidingModeController(TABLE, P)
    smc.virtual_command(_meas(rest_state()), InnerLoopReference(0.0, 0.0, 0.0), 0.1)
    assert smc.state.trim_index == 0
    smc.virtual_command(_meas(rest_state()), InnerLoopReference(40.0, 0.0, 0.0), 0.1)
    assert smc.state.trim_index == len(TABLE) - 1


def test_surfaces_point_the_right_way():
    """Too slow asks for forward force, too low for upward force, yawing left for a right moment."""
    smc = SlidingModeController(TABLE, P)
    x = rest_state((0.0, 0.0, -90.0))  # 10 m below the reference
    x[X_V] = 4.0
    x[X_W + 2] = -0.1
    w = smc.virtual_command(_meas(x), InnerLoopReference(8.0, 0.0, -100.0), 0.1)
    assert w.x_force_n > 0.0 and w.z_force_n < 0.0 and w.yaw_moment_nm > 0.0


def test_dt_is_clamped_and_nan_dt_is_safe():
    smc = SlidingModeController(TABLE, P)
    for dt in (0.0, -1.0, math.nan, 1e9):
        w = smc.virtual_command(_meas(rest_state()), InnerLoopReference(5.0, 0.1, -10.0), dt)
        assert all(
            math.isfinite(v) for v in (w.x_force_n, w.z_force_n, w.pitch_moment_nm, w.yaw_moment_nm)
        )
    assert DT_MAX_S <= 0.5


def _fly(ref, seconds, x0, dt_control=0.1):
    smc = SlidingModeController(TABLE, P)
    x = x0.copy()
    a = np.zeros(10)
    work = np.empty((5, 13))
    out = []
    for _ in range(round(seconds / dt_control)):
        r = smc.update(_meas(x), ref, dt_control, tuple(a[6:10]))
        cmd = r.command.to_array()
        for _ in range(round(dt_control / 0.01)):
            a = actuator_step(a, cmd, 0.01, P)
            rk4_step_into(x, a, np.zeros(3), 0.01, P, work)
        out.append(x.copy())
    return np.array(out)


def test_still_air_airspeed_step_is_tracked_and_height_held():
    x0 = rest_state((0.0, 0.0, -100.0))
    x0[X_V] = 5.0
    traj = _fly(InnerLoopReference(9.0, 0.0, -100.0), 90.0, x0)
    u_end = traj[-100:, X_V]
    assert np.mean(u_end) == pytest.approx(9.0, abs=0.15)
    assert np.abs(traj[:, X_P + 2] + 100.0).max() < 2.0


def test_still_air_yaw_rate_is_tracked():
    x0 = rest_state((0.0, 0.0, -100.0))
    x0[X_V] = 6.0
    traj = _fly(InnerLoopReference(6.0, 0.1, -100.0), 60.0, x0)
    assert np.mean(traj[-100:, X_W + 2]) == pytest.approx(0.1, abs=0.01)


def test_still_air_height_step_is_climbed_at_the_limited_rate():
    x0 = rest_state((0.0, 0.0, -100.0))
    traj = _fly(InnerLoopReference(0.0, 0.0, -130.0), 120.0, x0)
    assert traj[-1, X_P + 2] == pytest.approx(-130.0, abs=1.5)


def test_the_lean_command_is_the_update_s_command_and_the_state_round_trips():
    a, b = SlidingModeController(TABLE, P), SlidingModeController(TABLE, P)
    rng = np.random.default_rng(2)
    tilt = (0.0, 0.0, 0.0, 0.0)
    for _ in range(200):
        x = rest_state((0.0, 0.0, -100.0 + rng.normal(0.0, 3.0)))
        x[X_V : X_V + 3] = rng.normal([6.0, 0.0, 0.0], [3.0, 0.5, 0.5])
        x[X_W : X_W + 3] = rng.normal(0.0, 0.05, 3)
        m = _meas(x)
        ref = InnerLoopReference(abs(rng.normal(6.0, 3.0)), rng.normal(0.0, 0.1), -100.0)
        full = a.update(m, ref, 0.1, tilt)
        lean = b.command(m.v_air_frd_mps, m.w_frd_radps, m.roll_rad, m.pitch_rad, m.down_m,
                         m.v_down_mps, ref, 0.1, tilt)  # fmt: skip
        np.testing.assert_array_equal(lean.to_array(), full.command.to_array())
        assert a.state == b.state
        tilt = tuple(0.8 * full.command.tilt_rad)
    assert a.state.trim_index >= 0
    b.state = a.state  # a record written back reads back the same
    assert b.state == a.state
    b.reset()
    assert b.state.int_u == 0.0 and b.state.trim_index == -1


def test_a_nan_airspeed_reference_is_refused():
    smc = SlidingModeController(TABLE, P)
    with pytest.raises(ValueError, match="NaN"):
        smc.virtual_command(_meas(rest_state()), InnerLoopReference(math.nan, 0.0, 0.0), 0.1)
