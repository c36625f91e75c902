"""Waypoint acceptance that never circles: a fly-through waypoint is reached inside its acceptance
radius or by crossing the line through it perpendicular to its leg (as ArduPlane and PX4
fixed-wing do), and the airship slows before a corner whose arc is tighter than it turns on at
cruise. Hand cases of the pure functions, then closed loops on the 6-DOF airship under the SMC.

The closed loops fly the shape of MAVSDK-Python's mission example (fly-through waypoints a few
tens of metres apart at 10 m/s, MAVSDK's 3 m acceptance radius for them): before the finish line,
the 135 degree corner in calm air and the 90 degree legs in a crosswind circled their last
waypoint for the whole budget, and a waypoint 18 m behind the airship was circled for ever."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from autopilot import guidance as gd
from autopilot.core import Autopilot, FlightMode, Measurement
from autopilot.mission import MissionCommand, MissionItem, MissionProgress, mission_step
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from sim_bridge.world import AirshipStart, World, WorldConfig

P = noamay_params()
TABLE = load_trim_table(P)
MAVSDK_FLY_THROUGH_ACCEPTANCE_M = 3.0  # MAVSDK's Mission plugin sends this for a fly-through item
CRUISE_MPS = 10.0  # the speed of MAVSDK-Python's examples/mission.py


# --- the pure parts ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("own", "passed"),
    [((99.0, 0.0), False), ((100.0, 0.0), True), ((101.0, -500.0), True), ((-50.0, 3.0), False)],
)
def test_finish_line_is_the_perpendicular_through_the_waypoint(own, passed):
    assert gd.passed_finish_line(own, (0.0, 0.0), (100.0, 0.0)) is passed


def test_finish_line_of_an_eastbound_leg_and_of_a_zero_length_leg():
    assert gd.passed_finish_line((-40.0, 50.1), (0.0, 0.0), (0.0, 50.0))
    assert not gd.passed_finish_line((-40.0, 49.9), (0.0, 0.0), (0.0, 50.0))
    assert not gd.passed_finish_line((5.0, 5.0), (1.0, 1.0), (1.0, 1.0))  # no leg, no line


def test_a_passed_waypoint_is_reached_but_a_passed_loiter_needs_its_radius():
    items = (
        MissionItem(MissionCommand.WAYPOINT, 100.0, 0.0, acceptance_radius_m=3.0),
        MissionItem(MissionCommand.LOITER_TIME, 200.0, 0.0, hold_s=5.0),
    )
    progress = MissionProgress.start(items, 6.0)
    progress, events = mission_step(items, progress, 40.0, 0.1, passed=False)
    assert progress.current == 0 and events == []
    progress, events = mission_step(items, progress, 40.0, 0.1, passed=True)
    assert progress.current == 1 and [e.kind for e in events] == ["reached", "current"]
    progress, events = mission_step(items, progress, 40.0, 0.1, passed=True)
    assert progress.current == 1 and events == []  # 40 m out of a 20 m hover circle


def test_approach_speed_is_the_braking_curve_to_the_corner_speed():
    # sqrt(2^2 + 2 * 0.8 * 30) = sqrt(52) = 7.21 m/s
    assert gd.approach_speed_mps(30.0, 2.0, 10.0, 0.8) == pytest.approx(math.sqrt(52.0))
    assert gd.approach_speed_mps(-5.0, 2.0, 10.0, 0.8) == pytest.approx(2.0)  # inside the turn
    assert gd.approach_speed_mps(500.0, 2.0, 10.0, 0.8) == 10.0  # far out: cruise


def test_corner_speed_turns_on_the_arc_and_a_short_leg_clips_the_arc():
    rate = 0.15  # rad/s
    # 90 degrees onto a 30 m leg: the arc may use half of it, 15 m, so its radius is 15 m
    arc = gd.fly_by_arc(
        (0.0, 0.0), (100.0, 0.0), (100.0, 30.0), CRUISE_MPS, rate, 100.0, CRUISE_MPS
    )
    assert arc.lead_m == pytest.approx(15.0) and arc.radius_m == pytest.approx(15.0)
    assert gd.corner_speed_mps(arc, rate, CRUISE_MPS) == pytest.approx(2.25)  # 15 m * 0.15 rad/s
    long = gd.fly_by_arc((0.0, 0.0), (500.0, 0.0), (500.0, 500.0), 6.0, rate, 100.0, 6.0)
    assert gd.corner_speed_mps(long, rate, 6.0) == pytest.approx(6.0)  # 40 m radius: cruise


# --- closed loops on the 6-DOF airship ----------------------------------------------------------


def _fly_route(route, wind_ned_mps=(0.0, 0.0, 0.0), t_max_s=300.0, acceptance_m=3.0):
    """Fly fly-through waypoints from (0, 0), nose north at 7 m/s, cruise 10 m/s; return the
    reached events' (seq, t_s, distance to the waypoint), the time flown and the track."""
    world = World(WorldConfig(starts=(AirshipStart((0.0, 0.0, -100.0), 0.0, 7.0),),
                              mean_wind_ned_mps=wind_ned_mps, w20_mps=0.0, seed=3))  # fmt: skip
    ap = Autopilot(P, TABLE)
    items = (
        MissionItem(MissionCommand.CHANGE_SPEED, speed_mps=CRUISE_MPS),
        *(
            MissionItem(MissionCommand.WAYPOINT, n, e, acceptance_radius_m=acceptance_m)
            for n, e in route
        ),
    )
    ap.set_mission(items)
    assert ap.set_mode(FlightMode.MISSION)
    t_s, reached, track = 0.0, [], []
    while t_s < t_max_s and ap.mode is FlightMode.MISSION:
        m = Measurement.from_sensors(world.sensors(0))
        out = ap.update(m, 0.1)
        world.command(0, out.command.to_array())
        world.step(round(0.1 / world.dt_s))
        t_s += 0.1
        track.append((m.p_ned_m[0], m.p_ned_m[1]))
        for e in out.events:
            if e.kind == "reached":
                n, e_m = items[e.seq].north_m, items[e.seq].east_m
                reached.append((e.seq, t_s, math.hypot(n - m.p_ned_m[0], e_m - m.p_ned_m[1])))
    return reached, t_s, np.array(track)


def _off_route_m(track: np.ndarray, route) -> np.ndarray:
    """Each track point's distance to the polyline from (0, 0) through the route."""
    points = [np.zeros(2)] + [np.array(p) for p in route]
    off = np.full(len(track), np.inf)
    for a, b in itertools.pairwise(points):
        ab = b - a
        u = np.clip((track - a) @ ab / (ab @ ab), 0.0, 1.0)
        off = np.minimum(off, np.hypot(*(track - (a + u[:, None] * ab)).T))
    return off


def test_tight_90_degree_legs_in_a_crosswind_are_all_reached():
    """Two 90 degree corners 30 m apart, 3 m/s across the first leg: every waypoint reached in
    order and the mission done within 90 s (measured: 43 s, at most 26 m off the route; before the
    finish line the last waypoint was circled for the 600 s budget)."""
    route = [(100.0, 0.0), (100.0, 30.0), (70.0, 30.0)]
    reached, t_s, track = _fly_route(route, wind_ned_mps=(0.0, 3.0, 0.0))
    assert [seq for seq, _, _ in reached] == [1, 2, 3], reached
    assert t_s < 90.0
    assert _off_route_m(track, route).max() < 40.0


def test_tight_135_degree_corner_is_slowed_for_and_flown_close():
    """A 135 degree corner onto a 30 m leg in calm air: the airship slows to the arc's speed, keeps
    within 15 m of the route (measured 7.0 m; 2.1 m mean) and finishes within 90 s (measured 38 s;
    at cruise through the corner it went 35 m off the route and circled the last waypoint)."""
    side = 30.0 * math.cos(math.radians(45.0))
    route = [(100.0, 0.0), (100.0 - side, side), (100.0 - side, side + 60.0)]
    reached, t_s, track = _fly_route(route)
    assert [seq for seq, _, _ in reached] == [1, 2, 3], reached
    assert t_s < 90.0
    off = _off_route_m(track, route)
    assert off.max() < 15.0 and off.mean() < 4.0, (off.max(), off.mean())


def test_a_waypoint_behind_the_airship_is_turned_back_to_and_reached():
    """A waypoint 18 m behind and to the right, inside the airship's turn at speed, with a 3 m
    acceptance radius: reached within 60 s, going by it (measured: 14 s, 13 m off as it crossed the
    finish line; before, circled for ever)."""
    reached, _, _ = _fly_route([(-15.0, 10.0)], t_max_s=120.0)
    assert [seq for seq, _, _ in reached] == [1], reached
    _, when_s, distance_m = reached[0]
    assert when_s < 60.0
    assert distance_m < 20.0  # going by, not from the far side of a 40 m circle
