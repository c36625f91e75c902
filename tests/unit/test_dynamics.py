"""The 6-DOF model against physics: equilibria, small oscillations, force balances, conservation."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from sim_bridge.dynamics import (
    N_STATE,
    X_P,
    X_Q,
    X_V,
    X_W,
    actuator_step,
    actuator_step_into,
    clamp_command,
    dcm_rows,
    propulsion_wrench,
    rest_state,
    rk4_step_into,
    state_derivative,
)
from sim_bridge.frames import euler_to_quat, quat_to_dcm, quat_to_euler
from sim_bridge.noamay import (
    NoamayDesign,
    noamay_params,
    predicted_pendulum_periods_s,
    predicted_terminal_airspeed_mps,
    without_aerodynamics,
    without_gravity,
)

P = noamay_params()
DT = 0.01


@numba.njit(cache=True)
def _fly(x0, u, wind_ned, dt, n, p, every):
    """Integrate n steps; return the states every `every` steps."""
    x = x0.copy()
    work = np.empty((5, x.shape[0]))
    out = np.empty((n // every + 1, x.shape[0]))
    out[0] = x
    k = 1
    for i in range(1, n + 1):
        rk4_step_into(x, u, wind_ned, dt, p, work)
        if i % every == 0:
            out[k] = x
            k += 1
    return out


def _zero_crossing_period(t, y):
    up = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    # linear interpolation of each upward crossing
    times = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    return float(np.diff(times).mean())


NO_WIND = np.zeros(3)
NO_INPUT = np.zeros(10)


def test_rest_with_neutral_buoyancy_and_no_wind_stays_put():
    x0 = rest_state((0.0, 0.0, -100.0))
    traj = _fly(x0, NO_INPUT, NO_WIND, DT, 60000, P, 1000)  # 600 s
    assert np.abs(traj[:, X_P : X_P + 3] - x0[X_P : X_P + 3]).max() < 1e-9
    assert np.abs(traj[:, X_V : X_W + 3]).max() < 1e-12


def test_drifting_with_the_air_is_an_equilibrium():
    wind = np.array([1.0, 3.0, 0.0])
    x0 = rest_state((0.0, 0.0, -100.0), yaw_rad=0.7)
    x0[X_V : X_V + 3] = quat_to_dcm(x0[X_Q : X_Q + 4]).T @ wind
    traj = _fly(x0, NO_INPUT, wind, DT, 10000, P, 100)
    t = 100.0
    np.testing.assert_allclose(traj[-1, X_P : X_P + 3], x0[X_P : X_P + 3] + wind * t, atol=1e-6)
    np.testing.assert_allclose(traj[-1, X_W : X_W + 3], 0.0, atol=1e-10)


@pytest.mark.parametrize(("axis", "label"), [(0, "roll"), (1, "pitch")])
def test_attitude_offset_comes_back_with_the_predicted_period(axis, label):
    """CG below CV: a pendulum; the full model (with its weak aero damping at rest) and the ideal one."""
    predicted = predicted_pendulum_periods_s(P)[axis]
    angles = [0.0, 0.0, 0.0]
    angles[axis] = math.radians(5.0)
    x0 = rest_state((0.0, 0.0, -100.0))
    x0[X_Q : X_Q + 4] = euler_to_quat(angles[0], angles[1], 0.0)
    n = int(8 * predicted / DT)
    for params in (without_aerodynamics(P), P):
        traj = _fly(x0, NO_INPUT, NO_WIND, DT, n, params, 1)
        t = np.arange(traj.shape[0]) * DT
        attitude = np.array([quat_to_euler(q)[axis] for q in traj[:, X_Q : X_Q + 4]])
        assert _zero_crossing_period(t, attitude) == pytest.approx(predicted, rel=0.01), label
        assert np.abs(attitude).max() <= math.radians(5.0) + 1e-9  # never grows
    # with aerodynamics the oscillation is damped
    assert np.abs(attitude[-int(predicted / DT) :]).max() < math.radians(5.0)


@pytest.mark.parametrize("total_thrust_n", [10.0, 30.0, 60.0, 120.0])
def test_steady_thrust_gives_the_terminal_airspeed_of_thrust_equals_drag(total_thrust_n):
    u = np.zeros(10)
    u[2:6] = total_thrust_n / 4.0
    x0 = rest_state((0.0, 0.0, -100.0))
    traj = _fly(x0, u, NO_WIND, DT, 60000, P, 1000)
    expected = predicted_terminal_airspeed_mps(P, total_thrust_n)
    assert traj[-1, X_V] == pytest.approx(expected, rel=1e-3)
    assert abs(traj[-1, X_V + 1]) < 1e-9 and abs(traj[-1, X_V + 2]) < 1e-6


def test_heavy_airship_starts_to_sink_at_the_rate_its_virtual_mass_predicts():
    heavy = noamay_params(NoamayDesign(static_heaviness_kg=2.0))
    x0 = rest_state((0.0, 0.0, -100.0))
    a_down = state_derivative(0.0, x0, NO_INPUT, NO_WIND, heavy)[X_V + 2]
    # M v_dot = F with F = (0, 0, 2 g) and moment 0 at rest: solve the full 6x6 (CG offset couples q).
    f = np.array([0.0, 0.0, 2.0 * heavy.g_mps2, 0.0, 0.0, 0.0])
    expected = np.linalg.solve(heavy.M_rb + heavy.M_a, f)[2]
    assert a_down == pytest.approx(expected, rel=1e-12)
    # and by hand: heave is not coupled to pitch at rest, so 2 g / (m + k2 m_displaced)
    assert expected == pytest.approx(
        2.0 * heavy.g_mps2 / (heavy.mass_kg + heavy.M_a[2, 2]), rel=1e-12
    )


def _kinetic_energy(x, M):
    nu = x[X_V : X_W + 3]
    return 0.5 * nu @ M @ nu


def _impulses(x, M):
    R = quat_to_dcm(x[X_Q : X_Q + 4])
    p = M @ x[X_V : X_W + 3]
    linear = R @ p[:3]
    angular = R @ p[3:] + np.cross(x[X_P : X_P + 3], linear)
    return linear, angular


def test_without_drag_and_gravity_energy_and_momentum_are_conserved():
    """Kirchhoff's equations for a body in an ideal fluid: KE, linear and angular impulse are invariants."""
    ideal = without_gravity(without_aerodynamics(P))
    M = ideal.M_rb + ideal.M_a
    x0 = rest_state((10.0, -5.0, -100.0), yaw_rad=0.3)
    x0[X_V : X_W + 3] = [2.0, 0.5, -0.3, 0.2, -0.1, 0.3]  # tumbling and sliding
    traj = _fly(x0, NO_INPUT, NO_WIND, DT, 12000, ideal, 100)
    e0 = _kinetic_energy(x0, M)
    l0, a0 = _impulses(x0, M)
    for x in traj:
        assert _kinetic_energy(x, M) == pytest.approx(e0, rel=1e-7)
        linear, angular = _impulses(x, M)
        np.testing.assert_allclose(linear, l0, atol=1e-6 * np.linalg.norm(l0))
        np.testing.assert_allclose(angular, a0, atol=1e-6 * np.linalg.norm(a0) + 1e-6)
    # the motion was not trivial
    assert np.ptp(traj[:, X_W]) > 0.05


def test_quaternion_norm_stays_one():
    u = np.zeros(10)
    u[2:6] = [12.0, 3.0, 12.0, 3.0]  # strong yaw moment: a tight turn
    u[1] = math.radians(20.0)
    x0 = rest_state((0.0, 0.0, -100.0))
    traj = _fly(x0, u, np.array([0.0, 4.0, 0.0]), DT, 30000, P, 50)
    norms = np.linalg.norm(traj[:, X_Q : X_Q + 4], axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-12)


def test_quaternion_derivative_matches_body_rates():
    x = rest_state()
    x[X_Q : X_Q + 4] = euler_to_quat(0.2, -0.1, 1.0)
    x[X_W : X_W + 3] = [0.1, 0.2, -0.3]
    q_dot = state_derivative(0.0, x, NO_INPUT, NO_WIND, P)[X_Q : X_Q + 4]
    q = x[X_Q : X_Q + 4]
    w, v = q[0], q[1:]
    omega = x[X_W : X_W + 3]
    expected = 0.5 * np.concatenate([[-v @ omega], w * omega + np.cross(v, omega)])
    np.testing.assert_allclose(q_dot, expected, atol=1e-15)


class TestActuatorSigns:
    """Each control's moment has the sign the conventions (docs/conventions.md) promise."""

    def test_cross_differential_thrust_right_more_than_left_yaws_nose_left(self):
        u = np.zeros(10)
        u[2:6] = [5.0, 0.0, 5.0, 0.0]  # thrusters 1 and 3 are on the right
        _, moment = propulsion_wrench(u, (0.0, 0.0, 0.0), P)
        assert moment[2] < 0.0 and abs(moment[0]) < 1e-12

    def test_front_back_difference_with_thrust_vectored_up_pitches(self):
        u = np.zeros(10)
        u[2:6] = [5.0, 0.0, 0.0, 5.0]  # front pair only
        u[6:10] = math.pi / 2  # all thrust up
        force, moment = propulsion_wrench(u, (0.0, 0.0, 0.0), P)
        assert force[2] == pytest.approx(-10.0) and moment[1] > 0.0  # nose up

    @pytest.mark.parametrize(("index", "axis", "sign"), [(0, 1, -1.0), (1, 2, -1.0)])
    def test_positive_elevator_pitches_nose_down_and_positive_rudder_yaws_nose_left(
        self, index, axis, sign
    ):
        x = rest_state()
        x[X_V] = 8.0
        u = np.zeros(10)
        base = state_derivative(0.0, x, u, NO_WIND, P)
        u[index] = math.radians(10.0)
        deflected = state_derivative(0.0, x, u, NO_WIND, P)
        assert sign * (deflected[X_W + axis] - base[X_W + axis]) > 0.0


class TestActuatorDynamics:
    def test_motor_reaches_63_percent_at_its_time_constant(self):
        a = np.zeros(10)
        cmd = np.zeros(10)
        cmd[2:6] = 10.0
        for _ in range(round(P.motor_tau_s / DT)):
            a = actuator_step(a, cmd, DT, P)
        np.testing.assert_allclose(a[2:6], 10.0 * (1 - math.exp(-1)), rtol=1e-9)

    def test_tilt_and_surfaces_are_rate_limited(self):
        a = np.zeros(10)
        cmd = np.zeros(10)
        cmd[0] = cmd[1] = math.radians(20.0)
        cmd[6:10] = math.radians(90.0)
        a = actuator_step(a, cmd, 0.1, P)
        np.testing.assert_allclose(a[6:10], P.tilt_rate_radps * 0.1)
        np.testing.assert_allclose(a[:2], P.surface_rate_radps * 0.1)

    def test_commands_saturate_and_nan_means_neutral(self):
        cmd = np.array([1.0, -1.0, 99.0, -5.0, math.nan, 7.0, 9.0, -9.0, math.nan, 0.5])  # fmt: skip
        c = clamp_command(cmd, P)
        assert c[0] == P.surface_max_rad and c[1] == -P.surface_max_rad
        assert c[2] == P.thrust_max_n and c[3] == -5.0 and c[4] == 0.0 and c[5] == 7.0
        assert c[6] == P.tilt_max_rad and c[7] == P.tilt_min_rad and c[8] == 0.0 and c[9] == 0.5


def test_propeller_thrust_falls_with_inflow_to_zero_at_its_pitch_speed():
    u = np.zeros(10)
    u[2:6] = P.thrust_max_n
    static, _ = propulsion_wrench(u, (0.0, 0.0, 0.0), P)
    half, _ = propulsion_wrench(u, (0.5 * P.prop_zero_thrust_mps, 0.0, 0.0), P)
    none, _ = propulsion_wrench(u, (P.prop_zero_thrust_mps, 0.0, 0.0), P)
    assert static[0] == pytest.approx(4 * P.thrust_max_n)
    assert half[0] == pytest.approx(2 * P.thrust_max_n)
    assert none[0] == pytest.approx(0.0)
    # a thruster tilted straight up sees no forward inflow
    u[6:10] = math.pi / 2
    up, _ = propulsion_wrench(u, (0.5 * P.prop_zero_thrust_mps, 0.0, 0.0), P)
    assert up[2] == pytest.approx(-4 * P.thrust_max_n)


def test_state_vector_layout():
    assert N_STATE == 13 and (X_V, X_W, X_Q, X_P) == (0, 3, 6, 10)


def test_dcm_rows_are_quat_to_dcm_without_the_array():
    rng = np.random.default_rng(4)
    for _ in range(50):
        q = euler_to_quat(*rng.uniform(-math.pi, math.pi, 3))
        np.testing.assert_array_equal(np.array(dcm_rows(q)), quat_to_dcm(q))


def test_actuator_step_in_place_equals_actuator_step():
    rng = np.random.default_rng(5)
    u = rng.normal(0.0, 1.0, 10)
    for _ in range(50):
        cmd = rng.normal(0.0, 40.0, 10)
        cmd[rng.integers(10)] = math.nan  # a NaN command is neutral in both
        expected = actuator_step(u, cmd, 0.01, P)
        actuator_step_into(u, cmd, 0.01, P)
        np.testing.assert_array_equal(u, expected)
