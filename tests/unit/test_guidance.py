"""Layer-2 guidance (paper V-A): hand-derived values, then closed loops on the kinematic model.

The closed loops fly `sim_bridge.kinematic.kinematic_step`, the project's unicycle in the air mass
with first-order airspeed and yaw-rate responses (the paper's kinematic model), so the guidance
is tested against the airship's lags and limits, not an ideal integrator.
"""

from __future__ import annotations

import cmath
import math
import re

import numpy as np
import pytest

from autopilot.guidance import (
    DEFAULT_GAINS,
    DEFAULT_HOVER_GAINS,
    DEFAULT_LIMITS,
    FormationSlot,
    GuidanceLimits,
    GuidanceReference,
    HoverGains,
    PlanarPose,
    SfkcErrors,
    SfkcGains,
    SlotVelocityEstimator,
    TargetPhase,
    along_track_m,
    behind_speed_factor,
    closed_loop_matrix,
    course_over_ground_rad,
    cross_track_error_m,
    feedforward_airspeed_mps,
    fly_by_arc,
    fly_by_passed,
    fly_by_reference,
    fly_by_turn_distance_m,
    follow_slot,
    follower_lookahead_m,
    ground_velocity_reference,
    heading_for_course_rad,
    hover_reference,
    is_stable,
    nose_into_wind_error_rad,
    pursuit_reference,
    sfkc_command,
    sfkc_errors,
    slot_position,
    target_phase,
    target_reference,
    waypoint_reference,
)
from sim_bridge.frames import wrap_pi
from sim_bridge.kinematic import (
    COL_AIRSPEED_MPS,
    COL_EAST_M,
    COL_NORTH_M,
    COL_YAW_RAD,
    STATE_SIZE,
    KinematicParams,
    kinematic_step,
)

G = DEFAULT_GAINS
gd_along = along_track_m
LIM = DEFAULT_LIMITS
DT_S = 0.1  # control step of the closed loops (s)


# --- helpers ------------------------------------------------------------------------------------


def _hand_eigenvalues(k_rho: float, k_zeta: float, k_eps: float) -> list[complex]:
    """-k_rho and the roots of s^2 + (k_zeta - k_rho) s - k_rho k_eps (quadratic formula)."""
    b, c = k_zeta - k_rho, -k_rho * k_eps
    root = cmath.sqrt(b * b - 4.0 * c)
    return [complex(-k_rho), (-b + root) / 2.0, (-b - root) / 2.0]


def _sorted(values) -> list[complex]:
    return sorted((complex(v) for v in values), key=lambda z: (round(z.real, 9), z.imag))


def _airship(north_m: float, east_m: float, yaw_rad: float, airspeed_mps: float) -> np.ndarray:
    x = np.zeros((1, STATE_SIZE))
    x[0, COL_NORTH_M], x[0, COL_EAST_M] = north_m, east_m
    x[0, COL_YAW_RAD], x[0, COL_AIRSPEED_MPS] = yaw_rad, airspeed_mps
    return x


def _fly(x: np.ndarray, ref: GuidanceReference, wind_ne_mps=(0.0, 0.0)) -> np.ndarray:
    """One control step of the kinematic airship under a guidance reference (altitude held)."""
    command = np.array([[ref.airspeed_mps, ref.yaw_rate_radps, 0.0]])
    return kinematic_step(x, command, np.array([wind_ne_mps[0], wind_ne_mps[1], 0.0]), DT_S)


def _ne(x: np.ndarray) -> tuple[float, float]:
    return float(x[0, COL_NORTH_M]), float(x[0, COL_EAST_M])


def _yaw(x: np.ndarray) -> float:
    return float(x[0, COL_YAW_RAD])


# --- gains and the closed-loop matrix (eq. modCinCarro) -----------------------------------------


def test_closed_loop_matrix_is_the_papers():
    A = closed_loop_matrix(SfkcGains(0.2, 0.7, -0.3, 1.0))
    expected = [[-0.2, 0.0, 0.0], [0.0, -(0.7 - 0.2), 0.3], [0.0, -0.2, 0.0]]
    np.testing.assert_allclose(A, expected, rtol=0, atol=1e-15)


def test_default_gains_eigenvalues_are_the_hand_derived_ones():
    # s^2 + 0.25 s + 0.01 = (s + 0.05)(s + 0.2), and -k_rho = -0.1.
    hand = _hand_eigenvalues(G.k_rho_per_s, G.k_zeta_per_s, G.k_eps_per_s)
    np.testing.assert_allclose(_sorted(hand), [-0.2, -0.1, -0.05], atol=1e-12)
    numeric = np.linalg.eigvals(closed_loop_matrix(G))
    np.testing.assert_allclose(_sorted(numeric), _sorted(hand), atol=1e-12)
    assert is_stable(G)


def test_characteristic_polynomial_of_the_closed_loop():
    # (s + k_rho)(s^2 + (k_zeta - k_rho) s - k_rho k_eps), expanded by hand.
    kr, kz, ke = 0.1, 0.35, -0.1
    expected = [1.0, kz, kr * (kz - kr) - kr * ke, -kr * kr * ke]
    np.testing.assert_allclose(np.poly(closed_loop_matrix(SfkcGains(kr, kz, ke))), expected)


_RNG = np.random.default_rng(20240607)
_STABLE_SAMPLE = [
    (float(kr), float(kr + dz), float(-ke))
    for kr, dz, ke in zip(
        _RNG.uniform(0.005, 3.0, 24),
        _RNG.uniform(1e-3, 5.0, 24),
        _RNG.uniform(1e-3, 5.0, 24),
        strict=True,
    )
]


@pytest.mark.parametrize(("k_rho", "k_zeta", "k_eps"), _STABLE_SAMPLE)
def test_every_gain_set_meeting_the_conditions_is_stable(k_rho, k_zeta, k_eps):
    gains = SfkcGains(k_rho, k_zeta, k_eps)
    assert is_stable(gains)
    numeric = np.linalg.eigvals(closed_loop_matrix(gains))
    np.testing.assert_allclose(
        _sorted(numeric), _sorted(_hand_eigenvalues(k_rho, k_zeta, k_eps)), atol=1e-9
    )


@pytest.mark.parametrize(
    ("k_rho", "k_zeta", "k_eps", "condition"),
    [
        (0.0, 0.35, -0.1, "k_rho > 0"),
        (-0.1, 0.35, -0.1, "k_rho > 0"),
        (0.1, 0.35, 0.0, "k_eps < 0"),
        (0.1, 0.35, 0.05, "k_eps < 0"),
        (0.1, 0.1, -0.1, "k_zeta > k_rho"),
        (0.1, 0.05, -0.1, "k_zeta > k_rho"),
    ],
)
def test_each_violated_stability_condition_raises(k_rho, k_zeta, k_eps, condition):
    with pytest.raises(ValueError, match=re.escape(condition)):
        SfkcGains(k_rho, k_zeta, k_eps)
    # ...and it is a real violation: the hand-derived spectrum leaves the open left half-plane.
    assert max(z.real for z in _hand_eigenvalues(k_rho, k_zeta, k_eps)) >= 0.0


def test_schema_bounds_are_checked():
    with pytest.raises(ValueError, match="k_ff"):
        SfkcGains(k_ff=-1.0)
    with pytest.raises(ValueError, match="k_zeta_per_s"):
        SfkcGains(k_zeta_per_s=math.inf)
    with pytest.raises(ValueError, match="airspeed_min_mps"):
        GuidanceLimits(airspeed_min_mps=5.0, airspeed_max_mps=4.0)
    with pytest.raises(ValueError, match="v_outside_max_mps"):
        HoverGains(v_inside_max_mps=3.0, v_outside_max_mps=2.0)


# --- SFKC errors (eqs. rho, delta, epsilon) and command -----------------------------------------


def test_goal_straight_ahead_has_zero_zeta_and_eps():
    e = sfkc_errors((0.0, 0.0), 0.0, (100.0, 0.0), 0.0)
    assert e == pytest.approx(SfkcErrors(100.0, 0.0, 0.0))
    # Ahead on a 30 deg heading.
    yaw = math.radians(30.0)
    e = sfkc_errors((10.0, -5.0), yaw, (10.0 + 50 * math.cos(yaw), -5.0 + 50 * math.sin(yaw)), yaw)
    assert (e.rho_m, e.zeta_rad, e.eps_rad) == pytest.approx((50.0, 0.0, 0.0), abs=1e-12)


def test_goal_to_the_right_has_zeta_plus_half_pi():
    e = sfkc_errors((0.0, 0.0), 0.0, (0.0, 50.0), 0.0)  # due east of a north-pointing nose
    assert e.zeta_rad == pytest.approx(math.pi / 2)
    assert e.eps_rad == pytest.approx(-math.pi / 2)  # goal heading north, bearing east
    assert sfkc_errors((0.0, 0.0), 0.0, (0.0, -50.0), 0.0).zeta_rad == pytest.approx(-math.pi / 2)


def test_goal_heading_along_the_bearing_has_zero_eps():
    e = sfkc_errors((0.0, 0.0), 0.3, (0.0, 50.0), math.pi / 2)
    assert e.eps_rad == pytest.approx(0.0, abs=1e-12)
    assert e.zeta_rad == pytest.approx(math.pi / 2 - 0.3)


def test_rho_d_and_zeta_d_are_subtracted():
    e = sfkc_errors((0.0, 0.0), 0.0, (30.0, 0.0), 0.0, rho_d_m=20.0)
    assert e.rho_m == pytest.approx(10.0)
    assert sfkc_errors((0.0, 0.0), 0.0, (5.0, 0.0), 0.0, rho_d_m=20.0).rho_m == pytest.approx(-15.0)
    # A line formation: the leader abeam to the right (zeta_d = 90 deg), both heading north.
    e = sfkc_errors((0.0, 0.0), 0.0, (0.0, 50.0), 0.0, zeta_d_rad=math.pi / 2)
    assert (e.zeta_rad, e.eps_rad) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_angles_are_wrapped():
    yaw = math.radians(170.0)
    bearing = math.radians(-170.0)
    e = sfkc_errors((0.0, 0.0), yaw, (50 * math.cos(bearing), 50 * math.sin(bearing)), yaw)
    assert e.zeta_rad == pytest.approx(math.radians(20.0))
    assert e.eps_rad == pytest.approx(math.radians(-20.0))


def test_zeta_plus_eps_is_the_heading_error():
    rng = np.random.default_rng(3)
    for _ in range(200):
        own, goal = rng.uniform(-100, 100, 2), rng.uniform(-100, 100, 2)
        yaw, goal_yaw, zeta_d = rng.uniform(-4, 4, 3)
        e = sfkc_errors(tuple(own), yaw, tuple(goal), goal_yaw, 10.0, zeta_d)
        assert -math.pi <= e.zeta_rad < math.pi and -math.pi <= e.eps_rad < math.pi
        assert wrap_pi(e.zeta_rad + e.eps_rad - (goal_yaw - yaw)) == pytest.approx(0.0, abs=1e-9)


def test_paper_leader_formulation_is_zero_on_the_slot():
    # eqs. rho, delta, epsilon with the leader as goal vanish on y_ref flown at the leader's yaw.
    leader, psi_j = (120.0, -40.0), math.radians(35.0)
    for zeta_d in (0.0, math.radians(30.0), math.radians(-45.0)):
        own = slot_position(leader, psi_j, 25.0, zeta_d)
        e = sfkc_errors(own, psi_j, leader, psi_j, 25.0, zeta_d)
        assert (e.rho_m, e.zeta_rad, e.eps_rad) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_sfkc_command_is_the_papers_law_ahead_and_saturates():
    ref = sfkc_command(SfkcErrors(30.0, 0.2, -0.1), G, v_ff_mps=4.0)
    assert ref.airspeed_mps == pytest.approx(G.k_rho_per_s * 30.0 + G.k_ff * 4.0)
    assert ref.yaw_rate_radps == pytest.approx(G.k_zeta_per_s * 0.2 + G.k_eps_per_s * -0.1)
    big = sfkc_command(SfkcErrors(500.0, 1.2, 0.0), G)
    assert big == GuidanceReference(LIM.airspeed_max_mps, LIM.yaw_rate_max_radps)
    floor = GuidanceLimits(airspeed_min_mps=3.0)
    assert sfkc_command(SfkcErrors(1.0, 0.0, 0.0), G, 0.0, floor).airspeed_mps == 3.0


def test_behind_speed_factor_is_one_ahead_and_falls_to_zero_astern():
    assert behind_speed_factor(0.0) == 1.0
    assert behind_speed_factor(math.pi / 2 - 1e-9) == 1.0
    assert behind_speed_factor(math.pi / 2 + 1e-9) == pytest.approx(1.0, abs=1e-8)  # continuous
    assert behind_speed_factor(math.radians(120.0)) == pytest.approx(0.5)
    assert behind_speed_factor(-math.pi) == pytest.approx(0.0, abs=1e-15)


def test_goal_behind_stops_and_turns():
    e = sfkc_errors((0.0, 0.0), 0.0, (-50.0, 0.0), 0.0)  # dead astern
    assert abs(e.zeta_rad) == pytest.approx(math.pi)
    ref = sfkc_command(e, G, v_ff_mps=5.0)
    assert ref.airspeed_mps == pytest.approx(0.0, abs=1e-12)
    assert abs(ref.yaw_rate_radps) == LIM.yaw_rate_max_radps
    e = sfkc_errors((0.0, 0.0), 0.0, (-50.0 * math.cos(math.radians(60)), 43.30127), 0.0)
    ref = sfkc_command(e, G)  # 120 deg to the right: half the law's speed, turning right
    assert ref.airspeed_mps == pytest.approx(0.5 * G.k_rho_per_s * 50.0, rel=1e-5)
    assert ref.yaw_rate_radps > 0.0


def test_all_zero_case_own_at_goal():
    e = sfkc_errors((10.0, 20.0), 0.4, (10.0, 20.0), 0.4)
    assert (e.rho_m, e.zeta_rad, e.eps_rad) == (0.0, 0.0, 0.0)
    assert sfkc_command(e, G) == GuidanceReference(0.0, 0.0)
    # On the goal with the wrong heading: no NaN, the law turns the nose to the goal heading.
    e = sfkc_errors((10.0, 20.0), 0.0, (10.0, 20.0), 0.5)
    assert (e.zeta_rad, e.eps_rad) == pytest.approx((0.5, 0.0))
    ref = sfkc_command(e, G)
    assert ref.airspeed_mps == 0.0 and ref.yaw_rate_radps == pytest.approx(G.k_zeta_per_s * 0.5)


@pytest.mark.parametrize(
    ("rho0", "zeta0", "eps0"),
    [(50.0, 1.0, -0.5), (50.0, -1.2, 1.0), (20.0, 0.5, 1.5), (100.0, 0.0, 2.0), (80.0, 1.5, -1.5)],
)
def test_polar_model_modcarro_converges_under_the_law(rho0, zeta0, eps0):
    """eq. modCarro, nonlinear, integrated by Euler with the paper's law (no saturation)."""
    rho, zeta, eps = rho0, zeta0, eps0
    dt = 0.01
    for _ in range(int(150.0 / dt)):
        u = G.k_rho_per_s * rho
        r = G.k_zeta_per_s * zeta + G.k_eps_per_s * eps
        rho, zeta, eps = (
            rho - dt * math.cos(zeta) * u,
            zeta + dt * (math.sin(zeta) / rho * u - r),
            eps - dt * math.sin(zeta) / rho * u,
        )
        assert abs(zeta) < math.pi / 2  # the goal stays ahead (Siegwart's condition holds)
    assert rho < 1e-3 * rho0
    assert abs(zeta) < 0.01 and abs(eps) < 0.01


@pytest.mark.parametrize(
    "start", [(-100.0, 0.0, 0.0), (-100.0, 0.0, math.pi), (0.0, 80.0, 0.0), (50.0, 50.0, 2.5)]
)
def test_cartesian_unicycle_reaches_the_goal_with_saturated_commands(start):
    """The full chain sfkc_errors -> sfkc_command (limits, goal-behind taper) on an ideal unicycle."""
    n, e, yaw = start
    dt = 0.05
    for _ in range(int(300.0 / dt)):
        ref = sfkc_command(sfkc_errors((n, e), yaw, (0.0, 0.0), 0.0), G)
        assert 0.0 <= ref.airspeed_mps <= LIM.airspeed_max_mps
        n += dt * ref.airspeed_mps * math.cos(yaw)
        e += dt * ref.airspeed_mps * math.sin(yaw)
        yaw += dt * ref.yaw_rate_radps
    assert math.hypot(n, e) < 1.0
    assert abs(wrap_pi(yaw)) < math.radians(5.0)


# --- formation: slot, feed-forward, follower ----------------------------------------------------


def test_slot_zeta_d_zero_is_straight_behind():
    assert slot_position((100.0, 50.0), 0.0, 20.0, 0.0) == pytest.approx((80.0, 50.0))
    assert slot_position((100.0, 50.0), math.pi / 2, 20.0, 0.0) == pytest.approx((100.0, 30.0))


def test_v_formation_slots_sit_left_and_right_behind_the_leader():
    leader, psi_j, rho_d, half = (0.0, 0.0), math.radians(60.0), 30.0, math.radians(30.0)
    left = slot_position(leader, psi_j, rho_d, +half)
    right = slot_position(leader, psi_j, rho_d, -half)
    ahead = (math.cos(psi_j), math.sin(psi_j))
    track_start = (-ahead[0], -ahead[1])  # the leader's track, passing through it
    for slot in (left, right):
        assert math.dist(slot, leader) == pytest.approx(rho_d)
        assert along_track_m(slot, track_start, leader) == pytest.approx(
            1.0 - rho_d * math.cos(half)
        )
    assert cross_track_error_m(left, track_start, leader) == pytest.approx(-rho_d * math.sin(half))
    assert cross_track_error_m(right, track_start, leader) == pytest.approx(rho_d * math.sin(half))


def test_slot_velocity_estimator_differences_and_filters():
    est = SlotVelocityEstimator()
    est, v = est.update((0.0, 0.0), 0.1)
    assert v == 0.0 and not est.seeded  # one sample: no velocity yet
    est, v = est.update((0.6, 0.8), 0.1)  # seeded by the raw difference: (6, 8) m/s
    assert v == pytest.approx(10.0) and est.v_ne_mps == pytest.approx((6.0, 8.0))
    same, v_same = est.update((5.0, 5.0), 0.0)  # a duplicate frame changes nothing
    assert same is est and v_same == pytest.approx(10.0)
    with pytest.raises(ValueError, match="dt_s"):
        est.update((0.0, 0.0), -0.1)
    # The slot stops: the filter decays as exp(-t / tau), exactly.
    for _ in range(20):
        est, v = est.update((0.6, 0.8), 0.1)
    assert v == pytest.approx(10.0 * math.exp(-2.0 / est.time_constant_s))
    # tau = 0 is the paper's raw V_tref.
    raw = SlotVelocityEstimator(time_constant_s=0.0)
    raw, _ = raw.update((0.0, 0.0), 0.5)
    raw, _ = raw.update((1.0, 0.0), 0.5)
    raw, v = raw.update((1.0, 3.0), 0.5)
    assert v == pytest.approx(6.0)


def test_slot_velocity_filter_cuts_position_noise():
    rng = np.random.default_rng(11)
    est_f, est_r = SlotVelocityEstimator(), SlotVelocityEstimator(time_constant_s=0.0)
    filtered, raw = [], []
    for k in range(3000):
        slot = (6.0 * k * DT_S + rng.normal(0, 0.05), rng.normal(0, 0.05))  # 5 cm jitter
        est_f, v_f = est_f.update(slot, DT_S)
        est_r, v_r = est_r.update(slot, DT_S)
        if k > 200:
            filtered.append(v_f)
            raw.append(v_r)
    assert np.mean(filtered) == pytest.approx(6.0, abs=0.05)
    assert np.std(filtered) < 0.1 * np.std(raw)  # about 1/30 measured


def test_feedforward_airspeed_is_relative_to_the_air():
    assert feedforward_airspeed_mps((6.0, 0.0), (0.0, 0.0)) == pytest.approx(6.0)
    assert feedforward_airspeed_mps((6.0, 0.0), (-3.0, 0.0)) == pytest.approx(9.0)  # headwind
    assert feedforward_airspeed_mps((6.0, 0.0), (0.0, 3.0)) == pytest.approx(math.hypot(6, 3))


def test_follower_inside_its_hover_radius_matches_the_leader():
    leader = PlanarPose(100.0, 0.0, 0.2)
    slot = FormationSlot(20.0, 0.0)
    sn, se = slot_position(leader.ne_m, leader.yaw_rad, 20.0, 0.0)
    own = PlanarPose(sn + 0.3, se - 0.5, 0.1)  # 0.58 m off the slot, 0.1 rad off the heading
    ref = follow_slot(own, leader, slot, 6.0, G, LIM, hover_radius_m=1.0)
    assert ref.airspeed_mps == pytest.approx(G.k_ff * 6.0)
    assert ref.yaw_rate_radps == pytest.approx(G.k_zeta_per_s * 0.1)
    # On the slot exactly (an AllZeroCase): the same, no NaN.
    on = follow_slot(PlanarPose(sn, se, 0.2), leader, slot, 6.0, G, LIM, 1.0)
    assert on == pytest.approx(GuidanceReference(6.0, 0.0))


def test_follower_blend_is_continuous_at_the_hover_edges():
    leader, slot = PlanarPose(0.0, 0.0, 0.0), FormationSlot(20.0, 0.0)
    sn, se = slot_position(leader.ne_m, 0.0, 20.0, 0.0)

    def ref_at(d_east: float) -> GuidanceReference:
        return follow_slot(PlanarPose(sn - 0.3, se + d_east, 0.05), leader, slot, 6.0, G, LIM, 1.0)

    for d in (math.sqrt(1.0 - 0.09), math.sqrt(4.0 - 0.09)):  # at distance R and 2 R
        lo, hi = ref_at(d - 1e-7), ref_at(d + 1e-7)
        assert lo.airspeed_mps == pytest.approx(hi.airspeed_mps, abs=1e-5)
        assert lo.yaw_rate_radps == pytest.approx(hi.yaw_rate_radps, abs=1e-5)


def test_follower_lookahead_grows_with_speed():
    assert follower_lookahead_m(0.0) == 20.0
    assert follower_lookahead_m(6.0) == pytest.approx(60.0)


V_SLOT = FormationSlot(20.0, math.radians(30.0))  # a V slot: 20 m behind, 30 deg to the left


def _fly_follower(use_ff: bool, start, wind=(0.0, 0.0), slot=V_SLOT, t_s=120.0) -> np.ndarray:
    """Distance to the slot (m) at each step, the leader flying north at 6 m/s over the ground."""
    x = _airship(*start)
    est = SlotVelocityEstimator()
    errors = []
    for k in range(round(t_s / DT_S)):
        leader = PlanarPose(6.0 * k * DT_S, 0.0, 0.0)
        slot_ne = slot_position(leader.ne_m, leader.yaw_rad, slot.rho_d_m, slot.zeta_d_rad)
        est, _ = est.update(slot_ne, DT_S)
        v_ff = feedforward_airspeed_mps(est.v_ne_mps, wind) if use_ff else 0.0
        own = PlanarPose(*_ne(x), _yaw(x))
        errors.append(math.dist(own.ne_m, slot_ne))
        x = _fly(x, follow_slot(own, leader, slot, v_ff, G, LIM, 1.0), wind)
    return np.array(errors)


@pytest.mark.parametrize(
    "start", [(-60.0, 40.0, 0.5, 6.0), (40.0, -30.0, 3.0, 6.0), (-100.0, -20.0, 0.0, 0.0)]
)
def test_follower_converges_to_its_slot_and_feedforward_helps(start):
    with_ff = _fly_follower(True, start)
    without = _fly_follower(False, start)
    last_20_s = slice(-200, None)
    assert with_ff[last_20_s].max() < 2.0  # within 2 m of the slot in 120 s
    assert np.mean(with_ff[last_20_s]) < 0.1 * np.mean(without[last_20_s])
    # Without the feed-forward the steady lag is v / k_rho = 60 m.
    assert np.mean(without[last_20_s]) == pytest.approx(6.0 / G.k_rho_per_s, rel=0.1)
    first_within_5_m = np.flatnonzero(with_ff < 5.0)[0]
    assert first_within_5_m * DT_S < 60.0


def test_follower_in_a_headwind_keeps_its_slot_with_the_airspeed_feedforward():
    errors = _fly_follower(True, (-60.0, 40.0, 0.5, 6.0), wind=(-3.0, 0.0))
    assert errors[-200:].max() < 2.0


# --- hover --------------------------------------------------------------------------------------


def test_nose_into_wind_error_hand_cases():
    wind_from_west = (0.0, 3.0)  # blows toward the east
    assert nose_into_wind_error_rad(-math.pi / 2, wind_from_west) == pytest.approx(0.0)
    assert nose_into_wind_error_rad(0.0, wind_from_west) == pytest.approx(math.pi / 2)
    assert abs(nose_into_wind_error_rad(math.pi / 2, wind_from_west)) == pytest.approx(math.pi)
    assert math.isnan(nose_into_wind_error_rad(0.0, (0.0, 0.0)))


def test_hover_at_the_centre_faces_the_wind_at_wind_speed():
    wind = (0.0, 3.0)
    ref = hover_reference((0.0, 0.0), -math.pi / 2, (0.0, 0.0), 20.0, wind)
    assert ref == pytest.approx(GuidanceReference(3.0, 0.0))
    ref = hover_reference((0.0, 0.0), 0.0, (0.0, 0.0), 20.0, wind)  # nose 90 deg off: turn first
    assert ref.airspeed_mps == pytest.approx(0.0, abs=1e-12)
    assert DEFAULT_HOVER_GAINS.k_psi_per_s * math.pi / 2 > LIM.yaw_rate_max_radps
    assert ref.yaw_rate_radps == -LIM.yaw_rate_max_radps  # turning left, saturated


def test_hover_in_calm_air_at_the_centre_is_all_zero():
    assert hover_reference((5.0, 5.0), 1.0, (5.0, 5.0), 20.0, (0.0, 0.0)) == GuidanceReference(
        0.0, 0.0
    )


def test_hover_ground_speed_is_limited_inside_and_grows_outside():
    # Calm air, nose at the centre: the airspeed is the ground speed asked.
    inside = hover_reference((-19.0, 0.0), 0.0, (0.0, 0.0), 20.0, (0.0, 0.0))
    assert inside.airspeed_mps == pytest.approx(DEFAULT_HOVER_GAINS.v_inside_max_mps)
    far = hover_reference((-100.0, 0.0), 0.0, (0.0, 0.0), 20.0, (0.0, 0.0))
    assert far.airspeed_mps == pytest.approx(DEFAULT_HOVER_GAINS.v_outside_max_mps)
    mid = hover_reference((-30.0, 0.0), 0.0, (0.0, 0.0), 20.0, (0.0, 0.0))  # half-way ramp
    assert mid.airspeed_mps == pytest.approx(0.5 * (1.5 + 4.0))


def _fly_hover(start, wind, gust_sigma_mps: float, t_s: float = 600.0, seed: int = 5):
    """(distance to the centre, |nose off the mean wind| in degrees) per step."""
    rng = np.random.default_rng(seed)
    x = _airship(*start)
    gust = np.zeros(2)
    a = math.exp(-DT_S / 10.0)  # 10 s correlation time of the gusts (Ornstein-Uhlenbeck)
    dist, nose = [], []
    for _ in range(round(t_s / DT_S)):
        gust = a * gust + gust_sigma_mps * math.sqrt(1.0 - a * a) * rng.standard_normal(2)
        w = (wind[0] + gust[0], wind[1] + gust[1])
        dist.append(math.hypot(*_ne(x)))
        nose.append(abs(math.degrees(nose_into_wind_error_rad(_yaw(x), wind))) if any(wind) else 0)
        x = _fly(x, hover_reference(_ne(x), _yaw(x), (0.0, 0.0), 20.0, w), w)
    return np.array(dist), np.array(nose)


@pytest.mark.parametrize("wind", [(0.0, 3.0), (3.0, 0.0), (-2.12, 2.12)])
@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0, 0.0), (15.0, -10.0, 2.0, 3.0)])
def test_hover_in_a_3_mps_wind_stays_inside_nose_into_wind(wind, start):
    dist, nose = _fly_hover(start, wind, gust_sigma_mps=0.5)
    settled = slice(int(60.0 / DT_S), None)
    assert np.mean(dist[settled] < 20.0) > 0.95
    assert np.mean(nose[settled] < 30.0) > 0.95


@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0, 0.0), (15.0, -10.0, 2.0, 3.0), (-5, 8, 1, 1)])
def test_hover_in_calm_air_stays_inside_the_radius(start):
    dist, _ = _fly_hover(start, (0.0, 0.0), gust_sigma_mps=0.0)
    assert dist.max() < 20.0


# --- waypoint path following --------------------------------------------------------------------


def test_cross_and_along_track_sign_conventions():
    north_leg = ((0.0, 0.0), (100.0, 0.0))
    assert cross_track_error_m((50.0, 10.0), *north_leg) == pytest.approx(10.0)  # east = right
    assert cross_track_error_m((50.0, -10.0), *north_leg) == pytest.approx(-10.0)
    assert along_track_m((50.0, 10.0), *north_leg) == pytest.approx(50.0)
    assert along_track_m((-20.0, 3.0), *north_leg) == pytest.approx(-20.0)
    assert along_track_m((130.0, 3.0), *north_leg) == pytest.approx(130.0)
    east_leg = ((0.0, 0.0), (0.0, 100.0))
    assert cross_track_error_m((-10.0, 50.0), *east_leg) == pytest.approx(10.0)  # south = right
    sw_leg = ((0.0, 0.0), (-100.0, -100.0))  # heading south-west: right is north-west
    assert cross_track_error_m((0.0, -10.0), *sw_leg) == pytest.approx(10.0 / math.sqrt(2))
    degenerate = ((5.0, 5.0), (5.0, 5.0))
    assert cross_track_error_m((9.0, 9.0), *degenerate) == 0.0
    assert along_track_m((9.0, 9.0), *degenerate) == 0.0


def test_waypoint_on_track_and_aligned_flies_the_leg_speed():
    ref = waypoint_reference((50.0, 0.0), 0.0, (0.0, 0.0), (500.0, 0.0), 6.0, 60.0)
    assert ref == pytest.approx(GuidanceReference(6.0, 0.0))


def test_waypoint_ramp_down_and_past_the_end():
    leg = ((0.0, 0.0), (500.0, 0.0))
    ramped = waypoint_reference((470.0, 0.0), 0.0, *leg, 6.0, 60.0, ramp_down_m=60.0)
    assert ramped.airspeed_mps == pytest.approx(3.0)  # 30 m left of 60 m
    past = waypoint_reference((520.0, 0.0), 0.0, *leg, 6.0, 60.0)  # the end is astern
    assert past.airspeed_mps == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="lookahead_m"):
        waypoint_reference((0.0, 0.0), 0.0, *leg, 6.0, 0.0)


def _fly_leg(start, wind=(0.0, 0.0), tell_wind=True, leg=((0.0, 0.0), (500.0, 0.0))):
    x = _airship(*start)
    xte, along = [], []
    while along_track_m(_ne(x), *leg) < 450.0 and len(xte) < 3000:
        xte.append(cross_track_error_m(_ne(x), *leg))
        along.append(along_track_m(_ne(x), *leg))
        ref = waypoint_reference(
            _ne(x), _yaw(x), *leg, 6.0, 60.0, G, LIM, wind_ne_mps=wind if tell_wind else (0, 0)
        )
        x = _fly(x, ref, wind)
    return np.array(xte), np.array(along)


@pytest.mark.parametrize(
    "start", [(0.0, 30.0, 0.0, 6.0), (0.0, -30.0, 0.5, 0.0), (0.0, 30.0, math.pi / 2, 6.0)]
)
def test_waypoint_leg_with_30_m_offset_converges_below_1_m(start):
    xte, along = _fly_leg(start)
    tail = along > 300.0
    assert tail.any()
    assert np.abs(xte[tail]).max() < 1.0
    assert (math.copysign(1.0, start[1]) * xte).min() > -2.0  # overshoots the track < 2 m


def test_waypoint_in_a_crosswind_converges_when_told_the_wind():
    xte, along = _fly_leg((0.0, 30.0, 0.0, 6.0), wind=(0.0, 3.0))
    assert np.abs(xte[along > 300.0]).max() < 1.0
    # Steering the yaw instead of the course leaves the crab offset, about L tan(asin(w/u)).
    xte_yaw, along_yaw = _fly_leg((0.0, 30.0, 0.0, 6.0), wind=(0.0, 3.0), tell_wind=False)
    assert np.abs(xte_yaw[along_yaw > 300.0]).min() > 10.0


def test_course_over_ground():
    assert course_over_ground_rad(0.3, 6.0, (0.0, 0.0)) == pytest.approx(0.3)
    assert course_over_ground_rad(0.0, 3.0, (0.0, 3.0)) == pytest.approx(math.pi / 4)
    assert course_over_ground_rad(0.7, 0.0, (0.0, 0.0)) == 0.7  # no ground speed: the yaw


def test_wind_triangle_hand_cases():
    # calm air: the nose along the course, at the airspeed asked
    assert heading_for_course_rad(0.4, 6.0, (0.0, 0.0)) == pytest.approx((0.4, 6.0))
    # north at 5 m/s in 3 m/s blowing east: nose asin(3/5) = 36.87 deg left, 4 m/s over ground
    assert heading_for_course_rad(0.0, 5.0, (0.0, 3.0)) == pytest.approx((-math.asin(0.6), 5.0))
    # a 6 m/s headwind against 5 m/s: raised to 6 + 2 = 8 m/s for 2 m/s over the ground
    assert heading_for_course_rad(0.0, 5.0, (-6.0, 0.0), 2.0, 13.0) == pytest.approx((0.0, 8.0))
    # a crosswind stronger than the cap: nose square into it, at the cap
    heading, u = heading_for_course_rad(0.0, 5.0, (0.0, 9.0), 2.0, 8.0)
    assert (heading, u) == pytest.approx((-math.pi / 2, 8.0))


def test_waypoint_in_a_crosswind_crabs_from_the_wind_triangle_on_track():
    # on track, nose at the crab angle: no yaw rate asked, the airspeed unchanged
    crab = -math.asin(3.0 / 6.0)
    ref = waypoint_reference((50.0, 0.0), crab, (0.0, 0.0), (500.0, 0.0), 6.0, 60.0,
                             wind_ne_mps=(0.0, 3.0))  # fmt: skip
    assert ref == pytest.approx(GuidanceReference(6.0, 0.0), abs=1e-12)


def test_waypoint_against_a_headwind_keeps_the_least_ground_speed():
    leg = ((0.0, 0.0), (500.0, 0.0))
    ref = waypoint_reference((50.0, 0.0), 0.0, *leg, 6.0, 60.0, wind_ne_mps=(-7.0, 0.0),
                             min_ground_speed_mps=2.0)  # fmt: skip
    assert ref.airspeed_mps == pytest.approx(9.0)


def test_lookahead_grows_with_the_ground_speed():
    # 30 m right of track at 6 m/s: with 15 m and 3 s the look-ahead is 18 m, atan(30 / 18)
    leg = ((0.0, 0.0), (500.0, 0.0))
    free = SfkcGains(k_zeta_per_s=0.5, k_eps_per_s=-1e-9)  # r = zeta / 2 (unsaturated below)
    wide = GuidanceLimits(yaw_rate_max_radps=1.0)
    ref = waypoint_reference((50.0, 30.0), 0.0, *leg, 6.0, 15.0, free, wide, lookahead_s=3.0)
    assert ref.yaw_rate_radps == pytest.approx(-0.5 * math.atan2(30.0, 18.0), rel=1e-6)


def test_fly_by_arc_is_tangent_to_both_legs_and_passes_inside_the_acceptance_radius():
    start, corner, end = (0.0, 0.0), (200.0, 0.0), (200.0, 200.0)  # north, then a right turn east
    arc = fly_by_arc(start, corner, end, 8.0, 0.15, 15.0, 6.0)
    assert arc.direction == 1.0
    t1 = (corner[0] - arc.lead_m, corner[1])  # where the arc leaves the first leg
    t2 = (corner[0], corner[1] + arc.lead_m)  # and joins the next
    assert math.dist(arc.centre_ne_m, t1) == pytest.approx(arc.radius_m)
    assert math.dist(arc.centre_ne_m, t2) == pytest.approx(arc.radius_m)
    miss = math.dist(arc.centre_ne_m, corner) - arc.radius_m
    assert 0.0 < miss <= 15.0 + 1e-9
    # the radius the course turns on at 0.15 rad/s in a 2 m/s tail wind, g^2 / (u r), capped
    lead = fly_by_turn_distance_m(math.pi / 2, 8.0, 0.15, 15.0, airspeed_mps=6.0)
    assert lead == pytest.approx(arc.lead_m)
    assert lead == pytest.approx(min(8.0**2 / (6.0 * 0.15), 15.0 / (math.sqrt(2) - 1)))
    # a reversal and a straight continuation get no arc
    assert fly_by_arc(start, corner, (0.0, 0.0), 8.0, 0.15, 15.0) is None
    assert fly_by_arc(start, corner, (400.0, 0.0), 8.0, 0.15, 15.0) is None
    # the midpoint of the arc: passed on the next leg's side of the bisector
    assert not fly_by_passed((190.0, 5.0), arc) and fly_by_passed((195.0, 12.0), arc)


def test_fly_by_turn_rolls_out_on_the_next_leg_without_overshoot():
    start, corner, end = (0.0, 0.0), (300.0, 0.0), (300.0, 300.0)  # north, then east
    arc = fly_by_arc(start, corner, end, 6.0, 0.15, 15.0, 6.0)
    # the kinematic airship's 2.5 s yaw-rate lag needs D / g > 2.5 (k_zeta - k_eps) / k_zeta = 3 s
    # (waypoint_reference): the autopilot's values for it, 5 s and k_zeta = 0.5
    gains, look_s = SfkcGains(k_zeta_per_s=0.5), 5.0
    x = _airship(150.0, 0.0, 0.0, 6.0)
    phase, cross_next = "leg", []
    while gd_along(_ne(x), corner, end) < 250.0 and len(cross_next) < 3000:
        own = _ne(x)
        if phase == "leg" and gd_along(own, start, corner) >= 300.0 - arc.lead_m:
            phase = "arc"
        ref = fly_by_reference(own, _yaw(x), arc, 6.0, 15.0, gains, lookahead_s=look_s)
        if phase == "arc" and ref is None:
            phase = "next"
        if phase != "arc":
            leg = (start, corner) if phase == "leg" else (corner, end)
            ref = waypoint_reference(own, _yaw(x), *leg, 6.0, 15.0, gains, lookahead_s=look_s)
        if phase != "leg":
            cross_next.append(cross_track_error_m(own, corner, end))
        x = _fly(x, ref)
    assert phase == "next"
    assert max(abs(c) for c in cross_next[-100:]) < 2.5  # on the next leg
    # from the arc's start, lead_m to the right of the next leg's line, the airship closes on it
    # and crosses it by less than 5 m (3.7 m with this lag; turning at the waypoint instead, 15 m
    # from it, overshoots by 22 m)
    assert cross_next[0] == pytest.approx(arc.lead_m, abs=1.0)
    assert min(cross_next) > -5.0


def test_velocity_nose_faces_the_wind_while_the_air_speed_needed_is_small():
    wind = (0.0, 3.0)  # from the west
    into = math.atan2(-wind[1], -wind[0])  # the wind's eye: west, -90 deg

    unbound = GuidanceLimits(yaw_rate_max_radps=1.0)  # k_psi * pi fits: the error is not clipped

    def heading_error(yaw, v, below):  # the heading asked less the yaw, from the yaw rate asked
        ref = ground_velocity_reference(yaw, v, wind, limits=unbound, nose_wind_below_mps=below)
        return ref.yaw_rate_radps / DEFAULT_HOVER_GAINS.k_psi_per_s

    # drifting with the wind (no air speed needed): the nose is asked into the wind's eye
    assert heading_error(0.0, wind, 3.0) == pytest.approx(wrap_pi(into - 0.0))
    # 0.5 m/s of air velocity north: 1/6 of the way from the wind's eye toward it...
    slow = (0.5, 3.0)
    h = (1.0 - 0.5 / 3.0) * np.array([0.0, -1.0]) + (0.5 / 3.0) * np.array([1.0, 0.0])
    assert heading_error(into, slow, 3.0) == pytest.approx(math.atan2(h[1], h[0]) - into)
    # ...which without the rule is straight north, 90 deg off the wind
    assert heading_error(into, slow, 0.0) == pytest.approx(math.pi / 2)
    # from the threshold up the nose goes along the air velocity, as without the rule
    for v in [(3.0, 3.0), (0.0, -1.0), (6.0, 0.0)]:
        assert heading_error(0.3, v, 3.0) == pytest.approx(heading_error(0.3, v, 0.0))


@pytest.mark.parametrize("below, drift_range_m", [(3.0, (11.0, 13.0)), (0.0, (20.0, 40.0))])
def test_a_velocity_stop_downwind_drifts_the_speed_lag_with_the_nose_in_the_wind(
    below, drift_range_m
):
    # an airship keeping pace with something moving downwind at the wind's speed, a little air
    # velocity across it (0.5 m/s north), is told to stop. With the nose near the wind's eye it
    # only has to build the wind's speed as air speed: the first-order speed response (tau_u, below
    # a_max * tau_u) leaves it drifting w * tau_u = 3 * 4 = 12 m. With the nose along the little
    # air velocity, 90 deg off the wind, it first turns, drifting with the wind at 3 m/s meanwhile.
    tau_u = KinematicParams().tau_u_s
    wind = (0.0, 3.0)
    x = _airship(0.0, 0.0, 0.0, 0.5)

    def step(x, v):
        ref = ground_velocity_reference(_yaw(x), v, wind, limits=LIM, nose_wind_below_mps=below)
        return _fly(x, ref, wind)

    for _ in range(round(60.0 / DT_S)):
        x = step(x, (0.5, 3.0))
    stop_east = _ne(x)[1]
    east = []
    for _ in range(round(60.0 / DT_S)):
        x = step(x, (0.0, 0.0))
        east.append(_ne(x)[1])
    drift = max(east) - stop_east
    assert drift_range_m[0] < drift < drift_range_m[1]  # measured 11.9 m and 25.7 m
    if below:
        assert drift == pytest.approx(3.0 * tau_u, rel=0.05)


def test_a_turn_nearly_astern_goes_on_the_way_it_began():
    wind = (0.0, 0.0)
    # the ground velocity asked is 170 deg to the right of the nose: the shortest way is right...
    v = (math.cos(math.radians(170.0)), math.sin(math.radians(170.0)))
    assert ground_velocity_reference(0.0, v, wind).yaw_rate_radps > 0.0
    # ...but an airship already turning left keeps turning left, and one turning right, right
    assert ground_velocity_reference(0.0, v, wind, turning_radps=-0.2).yaw_rate_radps < 0.0
    assert ground_velocity_reference(0.0, v, wind, turning_radps=0.2).yaw_rate_radps > 0.0
    # well ahead of the beam the shortest way is kept whatever the turn
    ahead = (math.cos(math.radians(100.0)), math.sin(math.radians(100.0)))
    assert ground_velocity_reference(0.0, ahead, wind, turning_radps=-0.2).yaw_rate_radps > 0.0


def test_hover_in_a_light_wind_drifts_back_nose_into_the_wind():
    # 8 m upwind of the centre in a 0.5 m/s wind: the field asks 1.6 m/s downwind, faster than the
    # wind; the hover asks no more than the wind allows with the nose kept into it
    gains = HoverGains(k_pos_per_s=0.2, max_nose_off_wind_rad=math.radians(10.0))
    wind = (0.0, 0.5)  # from the west
    ref = hover_reference((0.0, -8.0), -math.pi / 2, (0.0, 0.0), 20.0, wind, gains)
    assert ref.yaw_rate_radps == pytest.approx(0.0, abs=1e-12)  # the nose stays west
    assert ref.airspeed_mps == pytest.approx(DEFAULT_HOVER_GAINS.heading_min_airspeed_mps)


# --- target tracking: walk-stop-walk ------------------------------------------------------------


@pytest.mark.parametrize(
    ("previous", "distance_m", "expected"),
    [
        (TargetPhase.WALK, 21.0, TargetPhase.WALK),
        (TargetPhase.WALK, 20.0, TargetPhase.STOP),
        (TargetPhase.WALK, 5.0, TargetPhase.STOP),
        (TargetPhase.STOP, 24.9, TargetPhase.STOP),  # inside the hysteresis band: kept
        (TargetPhase.STOP, 25.0, TargetPhase.STOP),
        (TargetPhase.STOP, 25.1, TargetPhase.WALK),
        (TargetPhase.WALK, 24.9, TargetPhase.WALK),
    ],
)
def test_target_phase_switches_with_hysteresis(previous, distance_m, expected):
    assert target_phase(previous, distance_m, 20.0, 1.25) is expected


def test_target_walk_aligned_flies_the_track_airspeed():
    for wind in ((0.0, 0.0), (-3.0, 0.0)):  # calm, and a headwind along the line of sight
        ref, phase = target_reference(
            (0.0, 0.0),
            0.0,
            (100.0, 0.0),
            (0.0, 0.0),
            wind,
            20.0,
            8.0,
            previous_phase=TargetPhase.WALK,
        )
        assert phase is TargetPhase.WALK
        assert ref == pytest.approx(GuidanceReference(8.0, 0.0))


def test_target_stop_is_the_hover_over_the_target():
    args = ((0.0, 0.0), 0.3, (10.0, 5.0), (1.0, 0.0), (0.0, 3.0), 20.0, 8.0)
    ref, phase = target_reference(*args, previous_phase=TargetPhase.WALK)
    assert phase is TargetPhase.STOP
    assert ref == hover_reference((0.0, 0.0), 0.3, (10.0, 5.0), 20.0, (0.0, 3.0))


def test_target_goal_heading_follows_a_receding_target_but_not_an_oncoming_one():
    own, target = (0.0, 0.0), (100.0, 0.0)  # target due north, the nose on it

    def yaw_rate(v_ne) -> float:
        ref, _ = target_reference(
            own, 0.0, target, v_ne, (0.0, 0.0), 20.0, 8.0, previous_phase=TargetPhase.WALK
        )
        return ref.yaw_rate_radps

    assert yaw_rate((3.0, 0.0)) == pytest.approx(0.0)  # receding along the line of sight
    assert yaw_rate((-3.0, 0.0)) == pytest.approx(0.0)  # oncoming: pure pursuit
    assert yaw_rate((0.0, 0.1)) == pytest.approx(0.0, abs=1e-3)  # too slow to count (cos ~ 0)
    # Receding 45 deg to the right: goal heading 45 deg * cos(45 deg) right of the bearing, so
    # eps > 0 and, with k_eps < 0, the airship swings left first to come in behind the target.
    off = math.radians(45.0)
    expected = G.k_eps_per_s * off * math.cos(off)
    assert yaw_rate((3.0 * math.cos(off), 3.0 * math.sin(off))) == pytest.approx(expected)


def test_walk_stop_walk_follows_a_moving_target():
    x = _airship(-150.0, -100.0, 0.0, 0.0)
    target, v_target, wind = [0.0, 0.0], (0.0, 3.0), (3.0, 0.0)
    phase = TargetPhase.WALK
    dist, stop = [], []
    for _ in range(int(400.0 / DT_S)):
        ref, phase = target_reference(
            _ne(x), _yaw(x), tuple(target), v_target, wind, 20.0, 8.0, previous_phase=phase
        )
        dist.append(math.dist(_ne(x), target))
        stop.append(phase is TargetPhase.STOP)
        x = _fly(x, ref, wind)
        target[0] += v_target[0] * DT_S
        target[1] += v_target[1] * DT_S
    dist_a, stop_a = np.array(dist), np.array(stop)
    acquired = np.flatnonzero(stop_a)[0]
    assert acquired * DT_S < 60.0
    switches = np.count_nonzero(stop_a[acquired + 1 :] != stop_a[acquired:-1])
    assert switches >= 6  # it walks, stops, walks again...
    assert dist_a[acquired:].max() < 20.0 * 1.25 + 10.0  # ...and never loses the target
    assert 0.3 < stop_a[acquired:].mean() < 0.95


# --- target tracking: the velocity-matching walk (pursuit_reference) ----------------------------

K_POS = 0.1  # 1/s, closing speed per metre beyond the limit (GDN_TGT_KPOS's default)
WALK = 6.0  # m/s, the most closing speed (GDN_TGT_SPD's default)


def _pursuit(own, yaw, target, v_t=(0.0, 0.0), wind=(0.0, 0.0), limits=LIM, phase=TargetPhase.WALK):
    return pursuit_reference(
        own, yaw, target, v_t, wind, 20.0, K_POS, WALK, limits, previous_phase=phase
    )


def test_pursuit_closes_on_a_target_dead_ahead_at_most_at_the_walk_airspeed():
    """Nose on a target at rest in calm air: no turn, and the ground speed asked is k_pos times the
    distance beyond the limit (1 m/s at 30 m, 0.05 m/s at 20.5 m), at most the walk airspeed."""
    for distance_m, expected_mps in ((300.0, WALK), (80.0, WALK), (30.0, 1.0), (20.5, 0.05)):
        ref, phase = _pursuit((0.0, 0.0), 0.0, (distance_m, 0.0))
        assert phase is TargetPhase.WALK
        assert ref.airspeed_mps == pytest.approx(expected_mps)
        assert ref.yaw_rate_radps == pytest.approx(0.0, abs=1e-12)


def test_pursuit_keeps_pace_with_a_receding_target_and_flies_the_headwind():
    """A target drawing away at 2 m/s along the nose is followed at its speed plus the closing speed;
    into a 3 m/s headwind the airspeed is 3 m/s more for the same ground speed."""
    ref, _ = _pursuit((0.0, 0.0), 0.0, (300.0, 0.0), v_t=(2.0, 0.0))
    assert ref.airspeed_mps == pytest.approx(WALK + 2.0)
    ref, _ = _pursuit((0.0, 0.0), 0.0, (300.0, 0.0), v_t=(2.0, 0.0), wind=(-3.0, 0.0))
    assert ref.airspeed_mps == pytest.approx(WALK + 2.0 + 3.0)


def test_pursuit_target_dead_astern_turns_on_the_spot():
    """An airship does not fly backwards: a target behind asks no airspeed along the nose (the
    needed air velocity points astern) and the full yaw rate to come round."""
    for v_t in ((0.0, 0.0), (-2.0, 0.0)):  # at rest, and drawing away astern
        ref, phase = _pursuit((0.0, 0.0), 0.0, (-200.0, 0.0), v_t=v_t)
        assert phase is TargetPhase.WALK
        assert ref.airspeed_mps == 0.0
        assert abs(ref.yaw_rate_radps) == pytest.approx(LIM.yaw_rate_max_radps)


def test_pursuit_turns_toward_a_target_abeam():
    right, _ = _pursuit((0.0, 0.0), 0.0, (0.0, 200.0))  # due east of a north-pointing nose
    left, _ = _pursuit((0.0, 0.0), 0.0, (0.0, -200.0))
    assert right.yaw_rate_radps > 0.0 > left.yaw_rate_radps
    assert right.yaw_rate_radps == pytest.approx(-left.yaw_rate_radps)


def test_pursuit_walk_faces_the_wind_like_velocity_mode_when_little_air_speed_is_needed():
    """A target walking downwind at the wind's speed, 30 m off: the walk needs almost no air speed,
    and with the VELOCITY mode's nose rule (GDN_VEL_NOSE) the nose is asked into the wind's eye,
    where the airship can brake when the target stops; without it the nose follows the little air
    velocity wherever it points (here north, off the west wind by 90 deg)."""
    wind = (0.0, 3.0)  # from the west
    args = ((0.0, 0.0), 0.0, (0.0, 30.0), wind, wind, 20.0, K_POS, WALK, LIM)
    into, _ = pursuit_reference(*args, previous_phase=TargetPhase.WALK, nose_wind_below_mps=3.0)
    plain, _ = pursuit_reference(*args, previous_phase=TargetPhase.WALK)
    same = ground_velocity_reference(0.0, (0.0, 4.0), wind, limits=LIM, nose_wind_below_mps=3.0)
    assert into == same  # the walk is the velocity mode's flight of the same ground velocity
    # the closing part (1 m/s east) is the only air velocity: the nose is asked 1/3 of the way
    # from the wind's eye (west) toward east, i.e. still west, a left turn from north
    assert into.yaw_rate_radps < 0.0
    assert plain.yaw_rate_radps > 0.0  # toward the air velocity, east


def test_pursuit_with_a_back_off_keeps_the_limit_as_a_standoff():
    """GDN_TGT_BACK > 0: inside the limit the airship flies the velocity law away from the target
    (at most the back-off speed) instead of hovering over it; outside, the law is unchanged; the
    phase is still reported. At 0 the STOP phase hovers over the target, as before."""
    wind = (0.0, 3.0)
    for own, v_t in (((0.0, 0.0), (0.0, 0.0)), ((0.0, 0.0), (-1.0, 0.5))):
        target = (10.0, 0.0)  # 10 m north, inside the 20 m limit: 1 m/s away at k_pos 0.1
        ref, phase = pursuit_reference(own, 0.0, target, v_t, wind, 20.0, K_POS, WALK, LIM,
                                       previous_phase=TargetPhase.WALK, back_off_mps=0.5)  # fmt: skip
        assert phase is TargetPhase.STOP
        away = (v_t[0] - 0.5, v_t[1])  # clamped to the 0.5 m/s back-off, straight away (south)
        assert ref == ground_velocity_reference(0.0, away, wind, limits=LIM)
        hover, _ = pursuit_reference(own, 0.0, target, v_t, wind, 20.0, K_POS, WALK, LIM,
                                     previous_phase=TargetPhase.WALK)  # fmt: skip
        assert hover == hover_reference(own, 0.0, target, 20.0, wind, limits=LIM)
    far = ((0.0, 0.0), 0.0, (60.0, 0.0), (1.0, 0.0), wind, 20.0, K_POS, WALK, LIM)
    assert pursuit_reference(*far, previous_phase=TargetPhase.WALK, back_off_mps=0.5) == \
        pursuit_reference(*far, previous_phase=TargetPhase.WALK)  # fmt: skip


def test_pursuit_references_stay_within_the_limits():
    """Whatever the geometry, target speed and wind: 0 <= airspeed <= its ceiling, |r| <= its limit
    (a fast target upwind asks for more than the 13 m/s ceiling, and a lower ceiling holds too)."""
    rng = np.random.default_rng(17)
    for limits in (LIM, GuidanceLimits(airspeed_min_mps=3.0, airspeed_max_mps=8.0)):
        for _ in range(300):
            own = tuple(rng.uniform(-300.0, 300.0, 2))
            target = tuple(rng.uniform(-300.0, 300.0, 2))
            v_t, wind = tuple(rng.uniform(-10.0, 10.0, 2)), tuple(rng.uniform(-4.0, 4.0, 2))
            phase = TargetPhase.WALK if rng.random() < 0.5 else TargetPhase.STOP
            ref, _ = _pursuit(own, rng.uniform(-math.pi, math.pi), target, v_t, wind, limits, phase)
            assert limits.airspeed_min_mps <= ref.airspeed_mps <= limits.airspeed_max_mps
            assert abs(ref.yaw_rate_radps) <= limits.yaw_rate_max_radps
    fast, _ = _pursuit((0.0, 0.0), 0.0, (300.0, 0.0), v_t=(10.0, 0.0), wind=(-3.0, 0.0))
    assert fast.airspeed_mps == LIM.airspeed_max_mps


def test_pursuit_stops_inside_the_limit_with_hysteresis():
    """Inside the limit the airship hovers over the target (radius = the limit); between the limit
    and 1.25 times it, the phase it had is kept."""
    own, yaw, target, wind = (0.0, 0.0), 0.3, (10.0, 5.0), (0.0, 3.0)
    ref, phase = _pursuit(own, yaw, target, v_t=(1.0, 0.0), wind=wind)
    assert phase is TargetPhase.STOP
    assert ref == hover_reference(own, yaw, target, 20.0, wind, DEFAULT_HOVER_GAINS, LIM)
    _, stays = _pursuit(own, yaw, (22.0, 0.0), phase=TargetPhase.STOP)
    _, walks = _pursuit(own, yaw, (22.0, 0.0), phase=TargetPhase.WALK)
    assert stays is TargetPhase.STOP and walks is TargetPhase.WALK


def _fly_pursuit(start, v_target, wind, t_s):
    """The kinematic airship under pursuit_reference: (distances, positions, in STOP) per step."""
    x = _airship(*start)
    target, phase = [0.0, 0.0], TargetPhase.WALK
    dist, pos, stop = [], [], []
    for _ in range(int(t_s / DT_S)):
        ref, phase = pursuit_reference(
            _ne(x), _yaw(x), tuple(target), v_target, wind, 20.0, K_POS, WALK, previous_phase=phase
        )
        dist.append(math.dist(_ne(x), target))
        pos.append(_ne(x))
        stop.append(phase is TargetPhase.STOP)
        x = _fly(x, ref, wind)
        target[0] += v_target[0] * DT_S
        target[1] += v_target[1] * DT_S
    return np.array(dist), np.array(pos), np.array(stop)


def test_pursuit_closes_on_a_stationary_target_in_a_crosswind():
    """From 316 m away, the nose pointing away, in a 3 m/s crosswind: within the limit in 72 s
    (measured), then held inside it and brought to the target by the hover."""
    dist, _, stop = _fly_pursuit((-300.0, 100.0, math.pi, 0.0), (0.0, 0.0), (0.0, 3.0), 180.0)
    acquired = np.flatnonzero(stop)[0]
    assert acquired * DT_S < 90.0
    assert dist[acquired:].max() <= 20.0 + 0.5
    assert dist[-1] < 5.0


@pytest.mark.parametrize(
    ("v_target", "wind"),
    [((0.0, 3.0), (3.0, 0.0)), ((2.0, 2.0), (0.0, -3.0)), ((-3.0, 0.0), (-3.0, 0.0))],
)
def test_pursuit_matches_a_moving_targets_velocity_at_steady_state(v_target, wind):
    """A target moving at about 3 m/s across, against or with the wind: over the last 100 s of 250
    the airship's mean ground velocity is the target's (measured within 0.012 m/s; the paper's
    constant-airspeed walk is up to 0.3 m/s off over the same runs of 400 s), and it never falls
    back more than 10 m beyond the STOP -> WALK distance of 25 m (measured: 4.5 m)."""
    dist, pos, stop = _fly_pursuit((-150.0, -100.0, 0.0, 0.0), v_target, wind, 250.0)
    acquired = np.flatnonzero(stop)[0]
    assert acquired * DT_S < 60.0
    v_mean = (pos[-1] - pos[-int(100.0 / DT_S)]) / 100.0
    np.testing.assert_allclose(v_mean, v_target, atol=0.1)
    assert dist[acquired:].max() < 20.0 * 1.25 + 10.0
