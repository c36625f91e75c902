"""Trim table and linear models against hand-derived values, the nonlinear model and the cache."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot import trim
from autopilot.trim import (
    COMBINATION_TO_THRUST,
    DEFAULT_TRIM_AIRSPEEDS_MPS,
    THRUST_TO_COMBINATION,
    TrimTable,
    cache_path,
    clear_trim_memo,
    coupling_norm,
    default_cache_dir,
    euler_state_derivative,
    euler_to_state13,
    load_trim_table,
    trim_table_key,
)
from sim_bridge.dynamics import X_Q, X_V, X_W, rk4_step, state_derivative
from sim_bridge.frames import quat_to_euler
from sim_bridge.noamay import (
    NoamayDesign,
    noamay_params,
    predicted_pendulum_periods_s,
    predicted_terminal_airspeed_mps,
)

P = noamay_params()
P_HEAVY = noamay_params(NoamayDesign(static_heaviness_kg=1.0))
NO_WIND = np.zeros(3)


@pytest.fixture(scope="module")
def neutral_table(neutral_trim_table) -> TrimTable:
    """Computed for real, once per session (tests/conftest.py)."""
    assert neutral_trim_table.params_key == trim_table_key(P)
    return neutral_trim_table


@pytest.fixture(scope="module")
def heavy_table(heavy_trim_table) -> TrimTable:
    assert heavy_trim_table.params_key == trim_table_key(P_HEAVY)
    return heavy_trim_table


def _drag_n(p, airspeed_mps: float) -> float:
    return 0.5 * p.rho_air_kgpm3 * airspeed_mps**2 * p.s_ref_m2 * p.cx0


# ----------------------------------------------------------------------------------- the trim grid


def test_grid_is_the_papers_74_airspeeds_from_0p3_to_15(neutral_table):
    v = neutral_table.airspeeds_mps
    assert len(neutral_table) == 74 and v.shape == (74,)
    assert v[0] == 0.3 and v[-1] == 15.0
    assert np.all(np.diff(v) > 0.0)
    np.testing.assert_array_equal(v, DEFAULT_TRIM_AIRSPEEDS_MPS)
    assert [pt.airspeed_mps for pt in neutral_table.points] == list(v)


@pytest.mark.parametrize("which", ["neutral", "heavy"])
def test_every_trim_has_tiny_residual_accelerations(which, request):
    table = request.getfixturevalue(f"{which}_table")
    p = P if which == "neutral" else P_HEAVY
    for pt in table.points:
        assert pt.residual < 1e-8
        # independently: the nonlinear model at the trim state and actuators
        x_dot = state_derivative(0.0, pt.state_vector(), pt.actuator_vector(), NO_WIND, p)
        assert np.linalg.norm(x_dot[X_V : X_W + 3]) < 1e-8
        assert pt.theta_rad == pt.alpha_rad
        # level: the velocity over ground is horizontal
        assert abs(x_dot[-1]) < 1e-9 * max(1.0, pt.airspeed_mps)


def test_neutral_trim_is_zero_incidence_with_thrust_equal_to_drag(neutral_table):
    for pt in neutral_table.points:
        assert abs(pt.alpha_rad) < 1e-9
        assert abs(pt.elevator_rad) < 1e-9
        assert abs(pt.tilt_rad) < 1e-9
        assert pt.thrust_total_n == pytest.approx(_drag_n(P, pt.airspeed_mps), rel=1e-6)
        assert predicted_terminal_airspeed_mps(P, pt.thrust_total_n) == pytest.approx(
            pt.airspeed_mps, rel=1e-6
        )


def test_heavy_trim_is_non_trivial(heavy_table):
    heavy_n = (P_HEAVY.mass_kg - P_HEAVY.displaced_mass_kg) * P_HEAVY.g_mps2
    assert heavy_n == pytest.approx(9.80665)
    slow, fast = heavy_table.points[0], heavy_table.points[-1]
    # At 0.3 m/s the air carries almost nothing: the thrust tilts up and holds the excess weight.
    assert math.degrees(slow.tilt_rad) > 85.0
    assert slow.thrust_total_n * math.sin(slow.tilt_rad) == pytest.approx(heavy_n, rel=1e-2)
    # At 15 m/s the hull and fins lift it, nose up, elevator trailing edge up, thrust level.
    assert fast.alpha_rad > math.radians(0.2)
    assert fast.elevator_rad < 0.0
    assert abs(fast.tilt_rad) < math.radians(0.1)
    assert fast.thrust_total_n > _drag_n(P_HEAVY, 15.0)  # induced drag of the lift
    for pt in heavy_table.points:
        assert pt.alpha_rad > 0.0 or pt.tilt_rad > math.radians(1.0)
        assert pt.residual < 1e-8


@pytest.mark.parametrize("airspeed_mps", [0.3, 5.0, 15.0])
def test_heavy_trim_holds_in_the_nonlinear_model_for_20_s(heavy_table, airspeed_mps):
    # Open-loop stable at every trim point (see test_open_loop_modes_are_stable), so 20 s is fine.
    pt = heavy_table.nearest(airspeed_mps)
    x = pt.state_vector(p_ned_m=(0.0, 0.0, -100.0))
    u = pt.actuator_vector()
    for k in range(2000):
        x = rk4_step(k * 0.01, x, u, NO_WIND, 0.01, P_HEAVY)
        if k % 100 == 99:
            airspeed = np.linalg.norm(x[X_V : X_V + 3])
            _, pitch, _ = quat_to_euler(x[X_Q : X_Q + 4])
            assert airspeed == pytest.approx(pt.airspeed_mps, rel=0.01)
            assert abs(pitch - pt.theta_rad) < math.radians(0.5)


# ----------------------------------------------------------------------------------- linearisation


def test_thrust_combinations_invert_exactly():
    np.testing.assert_allclose(THRUST_TO_COMBINATION @ COMBINATION_TO_THRUST, np.eye(4), atol=0)
    # a unit delta_cd (right minus left) is +1/4 N on 1 and 3, -1/4 N on 2 and 4
    np.testing.assert_array_equal(COMBINATION_TO_THRUST[:, 2], [0.25, -0.25, 0.25, -0.25])
    assert not COMBINATION_TO_THRUST.flags.writeable


def test_euler_attitude_rates_match_the_quaternion_rate():
    rng = np.random.default_rng(7)
    for _ in range(5):
        x12 = np.concatenate(
            (rng.normal(0, 3, 3), rng.normal(0, 0.3, 3), rng.uniform(-1, 1, 3), rng.normal(0, 9, 3))
        )
        u = np.concatenate(([0.1, -0.1], rng.uniform(0, 10, 4), rng.uniform(-1, 1, 4)))
        x13 = euler_to_state13(x12)
        q_dot = state_derivative(0.0, x13, u, NO_WIND, P)[X_Q : X_Q + 4]
        h = 1e-6
        e_plus = np.array(quat_to_euler(x13[X_Q : X_Q + 4] + h * q_dot))
        e_minus = np.array(quat_to_euler(x13[X_Q : X_Q + 4] - h * q_dot))
        euler_rates = euler_state_derivative(x12, u, NO_WIND, P)[6:9]
        np.testing.assert_allclose(euler_rates, (e_plus - e_minus) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("airspeed_mps", [0.3, 5.0, 15.0])
def test_axial_drag_derivative_matches_the_hand_value(neutral_table, airspeed_mps):
    pt = neutral_table.nearest(airspeed_mps)
    dX_du = -P.rho_air_kgpm3 * P.s_ref_m2 * P.cx0 * pt.airspeed_mps  # d/du of -1/2 rho S cx0 |u| u
    # At zero incidence and zero rates, only X depends on u; the mass matrix spreads it.
    assert pt.A_long[0, 0] == pytest.approx(P.M_inv[0, 0] * dX_du, rel=1e-4)
    assert pt.A_long[2, 0] == pytest.approx(P.M_inv[4, 0] * dX_du, rel=1e-4)


@pytest.mark.parametrize("airspeed_mps", [0.3, 5.0, 15.0])
def test_total_thrust_acts_along_x_through_the_cv_height(neutral_table, airspeed_mps):
    pt = neutral_table.nearest(airspeed_mps)
    assert abs(pt.tilt_rad) < 1e-9
    assert pt.B_long[0, 1] == pytest.approx(P.M_inv[0, 0], rel=1e-6)
    assert pt.B_long[2, 1] == pytest.approx(P.M_inv[4, 0], rel=1e-6)  # only through M's coupling


@pytest.mark.parametrize("which", ["neutral", "heavy"])
def test_attitude_kinematics_entries(which, request):
    for pt in request.getfixturevalue(f"{which}_table").points:
        assert pt.A_long[3, 2] == pytest.approx(1.0, abs=1e-9)  # dtheta_dot/dq
        assert pt.A_lat[3, 1] == pytest.approx(1.0, abs=1e-9)  # dphi_dot/dp
        assert pt.A_lat[3, 2] == pytest.approx(math.tan(pt.theta_rad), abs=1e-9)  # dphi_dot/dr


def test_rudder_effect_scales_with_dynamic_pressure(neutral_table):
    slow, fast = neutral_table.points[0], neutral_table.points[-1]
    ratio = (slow.airspeed_mps / fast.airspeed_mps) ** 2
    rudder_slow, rudder_fast = slow.B_lat[:, 0], fast.B_lat[:, 0]
    assert np.linalg.norm(rudder_slow) == pytest.approx(
        ratio * np.linalg.norm(rudder_fast), rel=0.05
    )
    for i in range(3):  # v, p, r rows; the phi row is zero
        assert rudder_slow[i] == pytest.approx(ratio * rudder_fast[i], rel=0.05)
    assert rudder_slow[3] == 0.0 and rudder_fast[3] == 0.0


def test_control_signs_follow_the_conventions(neutral_table):
    fast = neutral_table.points[-1]
    assert fast.B_long[2, 0] < 0.0  # elevator trailing edge down: nose down
    assert fast.B_lat[2, 0] < 0.0  # rudder trailing edge left: nose left
    assert fast.B_lat[2, 1] < 0.0  # right thrust more than left: nose left
    assert fast.B_long[2, 2] == pytest.approx(0.0, abs=1e-9)  # level front/back thrust: no pitch


def test_pendulum_stiffness_matches_the_predicted_periods(neutral_table):
    roll_s, pitch_s = predicted_pendulum_periods_s(P)
    slow = neutral_table.points[0]
    assert slow.A_long[2, 3] < 0.0 and slow.A_lat[1, 3] < 0.0  # restoring
    assert -slow.A_long[2, 3] == pytest.approx((2 * math.pi / pitch_s) ** 2, rel=0.02)
    assert -slow.A_lat[1, 3] == pytest.approx((2 * math.pi / roll_s) ** 2, rel=0.02)
    # and the lightly damped pitch and roll pairs of the 4x4 models sit at those frequencies
    pitch_pair = slow.eigenvalues_long()[np.abs(slow.eigenvalues_long().imag) > 0.1]
    roll_pair = slow.eigenvalues_lat()[np.abs(slow.eigenvalues_lat().imag) > 0.1]
    assert np.abs(pitch_pair) == pytest.approx([2 * math.pi / pitch_s] * 2, rel=0.03)
    assert np.abs(roll_pair) == pytest.approx([2 * math.pi / roll_s] * 2, rel=0.03)


@pytest.mark.parametrize("which", ["neutral", "heavy"])
def test_open_loop_modes_are_stable(which, request):
    for pt in request.getfixturevalue(f"{which}_table").points:
        assert pt.eigenvalues_long().real.max() < 0.0
        assert pt.eigenvalues_lat().real.max() < 0.0


@pytest.mark.parametrize("airspeed_mps", [0.3, 5.0, 15.0])
def test_dropped_cross_coupling_is_negligible(neutral_table, heavy_table, airspeed_mps):
    assert coupling_norm(P, neutral_table.nearest(airspeed_mps)) < 1e-9
    assert coupling_norm(P_HEAVY, heavy_table.nearest(airspeed_mps)) < 1e-9


def test_trim_point_arrays_are_read_only(neutral_table):
    pt = neutral_table.points[10]
    for a in (pt.A_lat, pt.B_lat, pt.A_long, pt.B_long, neutral_table.airspeeds_mps):
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        pt.alpha_rad = 1.0  # type: ignore[misc]


# ------------------------------------------------------------------------------- trimMinimization


def test_nearest_index_of_each_trim_airspeed_is_itself(neutral_table):
    for i, v in enumerate(neutral_table.airspeeds_mps):
        assert neutral_table.nearest_index(v) == i
        assert neutral_table.nearest(v) is neutral_table.points[i]


def test_nearest_index_tie_goes_to_the_lower_index(neutral_table):
    v = neutral_table.airspeeds_mps
    ties = 0
    for i in range(len(v) - 1):
        mid = 0.5 * (v[i] + v[i + 1])
        if abs(mid - v[i]) == abs(v[i + 1] - mid):  # an exact tie in floating point
            assert neutral_table.nearest_index(mid) == i
            ties += 1
    assert ties > 10
    # A grid of exactly representable airspeeds: every midpoint is an exact tie.
    grid = np.array([0.5, 1.0, 1.5, 2.0])
    small = TrimTable(
        points=tuple(dataclasses.replace(neutral_table.points[0], airspeed_mps=s) for s in grid),
        airspeeds_mps=grid,
        params_key="test",
    )
    assert [small.nearest_index(m) for m in (0.75, 1.25, 1.75)] == [0, 1, 2]
    assert [small.nearest_index(m) for m in (0.76, 1.24, 1.76)] == [1, 1, 3]


@pytest.mark.parametrize("airspeed_ref", [0.0, 0.29, -3.0, -math.inf])
def test_nearest_index_below_the_range_is_0(neutral_table, airspeed_ref):
    assert neutral_table.nearest_index(airspeed_ref) == 0


@pytest.mark.parametrize("airspeed_ref", [15.01, 40.0, 1e300, math.inf])
def test_nearest_index_above_the_range_is_73(neutral_table, airspeed_ref):
    assert neutral_table.nearest_index(airspeed_ref) == 73


def test_nearest_index_of_nan_raises(neutral_table):
    with pytest.raises(ValueError, match="NaN"):
        neutral_table.nearest_index(math.nan)


# ------------------------------------------------------------------------------------------- cache


@pytest.fixture
def fresh_memo():
    clear_trim_memo()
    yield
    clear_trim_memo()


def _counting(monkeypatch, table: TrimTable) -> list:
    calls = []

    def fake_compute(params, airspeeds_mps=DEFAULT_TRIM_AIRSPEEDS_MPS):
        calls.append(params)
        return table

    monkeypatch.setattr(trim, "compute_trim_table", fake_compute)
    return calls


def _no_compute(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("recomputed although the cache was valid")

    monkeypatch.setattr(trim, "compute_trim_table", refuse)


def test_cache_round_trip_does_not_recompute(neutral_table, tmp_path, monkeypatch, fresh_memo):
    first = load_trim_table(P, cache_dir=tmp_path)  # computed for real
    assert first == neutral_table  # the computation is deterministic
    assert cache_path(P, tmp_path).is_file()
    assert [f.name for f in tmp_path.iterdir()] == [cache_path(P, tmp_path).name]  # no temp left
    _no_compute(monkeypatch)
    assert load_trim_table(P, cache_dir=tmp_path) is first  # the in-process memo
    clear_trim_memo()
    from_disk = load_trim_table(P, cache_dir=tmp_path)  # the file
    assert from_disk is not first and from_disk == first
    assert from_disk.params_key == trim_table_key(P)
    assert not from_disk.points[5].A_long.flags.writeable


def test_changed_params_change_the_key_and_recompute(
    neutral_table, tmp_path, monkeypatch, fresh_memo
):
    assert trim_table_key(noamay_params()) == trim_table_key(P)  # deterministic
    changed = P._replace(motor_tau_s=P.motor_tau_s * 1.01)  # a field the trim does not even use
    assert trim_table_key(changed) != trim_table_key(P)
    assert trim_table_key(P_HEAVY) != trim_table_key(P)
    assert trim_table_key(P, DEFAULT_TRIM_AIRSPEEDS_MPS[:-1]) != trim_table_key(P)
    calls = _counting(monkeypatch, neutral_table)
    load_trim_table(P, cache_dir=tmp_path)
    load_trim_table(changed, cache_dir=tmp_path)
    assert len(calls) == 2 and calls[1] is changed
    assert cache_path(changed, tmp_path) != cache_path(P, tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_corrupt_cache_file_is_recomputed(neutral_table, tmp_path, monkeypatch, fresh_memo):
    path = cache_path(P, tmp_path)
    path.write_bytes(b"PK\x03\x04 this is not a trim table")
    calls = _counting(monkeypatch, neutral_table)
    assert load_trim_table(P, cache_dir=tmp_path) is neutral_table
    assert len(calls) == 1
    # ... and the file was rewritten, whole
    clear_trim_memo()
    _no_compute(monkeypatch)
    assert load_trim_table(P, cache_dir=tmp_path) == neutral_table


def test_truncated_cache_file_is_recomputed(neutral_table, tmp_path, monkeypatch, fresh_memo):
    _counting(monkeypatch, neutral_table)
    load_trim_table(P, cache_dir=tmp_path)
    path = cache_path(P, tmp_path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    clear_trim_memo()
    calls = _counting(monkeypatch, neutral_table)
    assert load_trim_table(P, cache_dir=tmp_path) == neutral_table
    assert len(calls) == 1


def test_cache_file_of_other_params_is_not_trusted(
    neutral_table, heavy_table, tmp_path, monkeypatch, fresh_memo
):
    _counting(monkeypatch, heavy_table)
    load_trim_table(P_HEAVY, cache_dir=tmp_path)
    cache_path(P_HEAVY, tmp_path).rename(cache_path(P, tmp_path))  # a heavy table under P's name
    clear_trim_memo()
    calls = _counting(monkeypatch, neutral_table)
    assert load_trim_table(P, cache_dir=tmp_path) is neutral_table
    assert len(calls) == 1


def test_default_cache_dir_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("AIRSWARM_CACHE", str(tmp_path / "explicit"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "explicit"
    monkeypatch.delenv("AIRSWARM_CACHE")
    assert default_cache_dir() == tmp_path / "xdg" / "airswarm"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "airswarm"
