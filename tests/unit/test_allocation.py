"""Allocation of the virtual wrench onto surfaces and tilting thrusters, saturation included."""

from __future__ import annotations

import math

import pytest

from autopilot.allocation import Allocator, VirtualCommand, surface_moment_per_rad
from sim_bridge.noamay import noamay_params, thrust_limit_n

P = noamay_params()
ALLOC = Allocator(P)
LEVEL = (0.0, 0.0, 0.0, 0.0)


def _settled(want, airspeed=0.0):
    """Allocate twice, the second time with the tilts already where the first commanded them."""
    first = ALLOC.allocate(want, airspeed, LEVEL, LEVEL)
    tilts = tuple(first.command.tilt_rad)
    return ALLOC.allocate(want, airspeed, tilts, tilts)


def test_pure_surge_is_four_equal_forward_thrusts():
    r = _settled(VirtualCommand(x_force_n=20.0))
    assert list(r.command.thrust_n) == pytest.approx([5.0] * 4)
    assert list(r.command.tilt_rad) == pytest.approx([0.0] * 4)
    assert r.achieved.x_force_n == pytest.approx(20.0)


def test_yaw_at_rest_comes_from_differential_thrust_with_the_right_sign():
    r = _settled(VirtualCommand(x_force_n=20.0, yaw_moment_nm=10.0))  # nose right
    t = r.command.thrust_n
    assert t[1] + t[3] > t[0] + t[2]  # left thrusters (2, 4) push harder
    assert r.achieved.yaw_moment_nm == pytest.approx(10.0, rel=1e-6)
    assert r.command.rudder_rad == 0.0  # no airspeed, no rudder authority


def test_at_speed_the_surfaces_take_the_moments_first_with_aircraft_signs():
    r = _settled(
        VirtualCommand(x_force_n=20.0, pitch_moment_nm=50.0, yaw_moment_nm=50.0), airspeed=8.0
    )
    assert r.command.elevator_rad < 0.0  # nose up needs trailing edge up
    assert r.command.rudder_rad < 0.0  # nose right needs trailing edge right
    per_rad = surface_moment_per_rad(P, 8.0)
    assert -r.command.elevator_rad * per_rad == pytest.approx(50.0)


def test_pitch_at_rest_uses_front_back_vertical_thrust():
    r = _settled(VirtualCommand(z_force_n=-10.0, pitch_moment_nm=20.0))  # up, nose up
    assert r.achieved.z_force_n == pytest.approx(-10.0, rel=1e-6)
    assert r.achieved.pitch_moment_nm == pytest.approx(20.0, rel=1e-6)
    t = r.command.thrust_n
    assert t[0] + t[3] > t[1] + t[2]  # the front pair lifts more


def test_saturation_keeps_the_vertical_reserve_and_yaw_before_surge():
    want = VirtualCommand(x_force_n=500.0, z_force_n=-60.0, yaw_moment_nm=30.0)
    r = _settled(want)
    limit = thrust_limit_n(P, 0.0)
    assert max(r.command.thrust_n) <= limit + 1e-9
    assert r.surge_limited and not r.yaw_limited
    assert -r.achieved.z_force_n >= 4 * ALLOC.vertical_reserve * limit - 1e-6  # the reserve is kept
    assert r.achieved.yaw_moment_nm == pytest.approx(30.0, rel=1e-6)


def test_vertical_demand_alone_gets_every_thruster():
    r = _settled(VirtualCommand(z_force_n=-4 * thrust_limit_n(P, 0.0)))
    assert r.achieved.z_force_n == pytest.approx(-4 * thrust_limit_n(P, 0.0), rel=1e-6)


def test_thrust_limit_falls_with_airspeed():
    r = _settled(VirtualCommand(x_force_n=1000.0), airspeed=15.0)
    assert max(r.command.thrust_n) == pytest.approx(thrust_limit_n(P, 15.0))


def test_a_thruster_never_pushes_the_wrong_way_while_it_tilts():
    # wanted: straight up; the thrusters still point forward
    r = ALLOC.allocate(VirtualCommand(z_force_n=-40.0), 0.0, LEVEL, LEVEL)
    assert list(r.command.tilt_rad) == pytest.approx([math.pi / 2] * 4)
    assert list(r.command.thrust_n) == pytest.approx([0.0] * 4, abs=1e-9)  # cos(90 deg) projection


def test_no_force_wanted_holds_the_tilt():
    previous = (0.3, -0.2, 0.1, 1.0)
    r = ALLOC.allocate(VirtualCommand(), 0.0, previous, previous)
    assert tuple(r.command.tilt_rad) == pytest.approx(previous)
    assert list(r.command.thrust_n) == pytest.approx([0.0] * 4)


def test_unreachable_directions_are_replaced_by_the_nearest_reachable_tilt():
    r = _settled(VirtualCommand(x_force_n=-20.0))  # straight backwards
    assert all(t <= P.tilt_max_rad + 1e-12 for t in r.command.tilt_rad)
    assert r.achieved.x_force_n <= 0.0
