"""Flight modes: every change is safe in any state; refusals say why; disarmed means thrust off."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from autopilot.core import (
    Autopilot,
    CruiseSetpoint,
    FlightMode,
    FollowSetpoint,
    InnerLoop,
    Measurement,
    PositionSetpoint,
    TargetSetpoint,
    VelocitySetpoint,
)
from autopilot.mission import MissionCommand, MissionItem
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from sim_bridge.world import AirshipStart, World, WorldConfig

P = noamay_params()
TABLE = load_trim_table(P)
SETPOINTS = {
    FlightMode.HOLD: None,
    FlightMode.MISSION: None,
    FlightMode.GUIDED: PositionSetpoint(200.0, 100.0, -120.0),
    FlightMode.CRUISE: CruiseSetpoint(7.0, 1.0, -100.0),
    FlightMode.VELOCITY: VelocitySetpoint(2.0, -1.0),
    FlightMode.TARGET: TargetSetpoint(50.0, 50.0, 1.0, 0.0),
    FlightMode.FOLLOW: FollowSetpoint(100.0, 0.0, 0.0, 5.0, 0.0, 30.0, 0.5),
    FlightMode.RETURN: None,
    FlightMode.LAND: None,
}
MISSION = (
    MissionItem(MissionCommand.WAYPOINT, 300.0, 0.0),
    MissionItem(MissionCommand.LOITER_UNLIMITED, 300.0, 300.0),
)


def _world(wind=(0.0, 3.0, 0.0), w20=0.0, down=-100.0):
    return World(
        WorldConfig(
            starts=(AirshipStart((0.0, 0.0, down), 0.0, 3.0),),
            mean_wind_ned_mps=wind,
            w20_mps=w20,
            seed=3,
        )
    )


def _step(world, ap, dt=0.1):
    out = ap.update(Measurement.from_sensors(world.sensors(0)), dt)
    world.command(0, out.command.to_array())
    world.step(round(dt / world.dt_s))
    return out


def _finite(out):
    u = out.command.to_array()
    return np.all(np.isfinite(u)) and math.isfinite(out.reference.airspeed_mps)


def test_every_mode_change_from_every_mode_is_safe():
    world = _world(w20=15.4)
    ap = Autopilot(P, TABLE)
    ap.set_mission(MISSION)
    for a, b in itertools.permutations(SETPOINTS, 2):
        assert ap.set_mode(a, SETPOINTS[a])
        for _ in range(3):
            assert _finite(_step(world, ap))
        assert ap.set_mode(b, SETPOINTS[b]) or b is FlightMode.MISSION
        assert _finite(_step(world, ap))


def test_a_mode_without_its_setpoint_is_refused_and_nothing_changes():
    ap = Autopilot(P, TABLE)
    world = _world()
    _step(world, ap)
    for mode in (
        FlightMode.GUIDED,
        FlightMode.CRUISE,
        FlightMode.VELOCITY,
        FlightMode.TARGET,
        FlightMode.FOLLOW,
    ):
        assert not ap.set_mode(mode)
        assert ap.mode is FlightMode.HOLD
    out = _step(world, ap)
    assert all(e.kind == "refused" for e in out.events) and len(out.events) == 5


def test_mission_without_a_mission_is_refused():
    ap = Autopilot(P, TABLE)
    assert not ap.set_mode(FlightMode.MISSION)
    assert ap.mode is FlightMode.HOLD


def test_disarmed_means_no_thrust_in_any_mode():
    world = _world()
    ap = Autopilot(P, TABLE)
    ap.set_mission(MISSION)
    ap.disarm()
    for mode, sp in SETPOINTS.items():
        ap.set_mode(mode, sp)
        out = _step(world, ap)
        assert list(out.command.thrust_n) == [0.0] * 4


def test_kinematic_inner_loop_returns_kinematic_commands():
    ap = Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC)
    world = _world()
    out = ap.update(Measurement.from_sensors(world.sensors(0)), 0.1)
    assert out.command is None and len(out.kinematic_command) == 3


def test_hold_keeps_the_airship_where_the_mode_was_entered_in_still_air():
    world = _world(wind=(0.0, 0.0, 0.0))
    ap = Autopilot(P, TABLE)
    for _ in range(1200):
        out = _step(world, ap)
    assert out.status.distance_to_goal_m < 20.0


def test_land_descends_and_disarms_on_the_ground():
    world = _world(wind=(0.0, 0.0, 0.0), down=-15.0)
    ap = Autopilot(P, TABLE)
    ap.set_mode(FlightMode.LAND)
    kinds = []
    for _ in range(1200):
        kinds += [e.kind for e in _step(world, ap).events]
        if not ap.armed:
            break
    assert "landed" in kinds and not ap.armed
    assert -world.sensors(0).p_ned_m[2] < 1.0


def test_return_flies_home():
    world = World(WorldConfig(starts=(AirshipStart((300.0, 200.0, -100.0), 0.0, 3.0),), seed=1))
    ap = Autopilot(P, TABLE)
    ap.set_mode(FlightMode.RETURN)
    for _ in range(1500):
        out = _step(world, ap)
    assert out.status.distance_to_goal_m < 25.0


@pytest.mark.parametrize(("acceptance_m", "mean_cross_m"), [(15.0, 4.5), (3.0, 10.0)])
def test_fly_by_waypoints_are_turned_through_and_reached_in_a_crosswind(acceptance_m, mean_cross_m):
    """Two fly-by corners of 90 degrees flown by the kinematic airship in a 3 m/s crosswind: each
    is reached (inside its acceptance radius, or by passing its turn's midpoint when the turn's arc
    cannot pass that close) and the airship keeps near the route, never turning back to a corner.
    A tight radius keeps the arc tight too, and the airship then overshoots the next leg.
    (Measured: 3.5 m and 8.0 m; turning at the acceptance radius without the arc, 6.0 m and 8.7 m.)"""
    from sim_bridge.world import AirshipModel

    world = World(WorldConfig(starts=(AirshipStart((0.0, 0.0, -100.0), 0.0, 6.0),),
                              model=AirshipModel.KINEMATIC, mean_wind_ned_mps=(0.0, 3.0, 0.0)))  # fmt: skip
    ap = Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC)
    route = tuple(
        MissionItem(MissionCommand.WAYPOINT, n, e, acceptance_radius_m=acceptance_m)
        for n, e in ((300.0, 0.0), (300.0, 300.0), (600.0, 300.0))
    )
    ap.set_mission(route)
    ap.set_mode(FlightMode.MISSION)
    reached, cross = [], []
    for _ in range(2000):
        out = ap.update(Measurement.from_sensors(world.sensors(0)), 0.1)
        world.command(0, np.asarray(out.kinematic_command))
        world.step(10)
        reached += [e.seq for e in out.events if e.kind == "reached"]
        if math.isfinite(out.status.cross_track_m):
            cross.append(abs(out.status.cross_track_m))
        if ap.mode is not FlightMode.MISSION:
            break
    assert reached == [0, 1, 2]
    assert np.mean(cross) < mean_cross_m, np.mean(cross)


@pytest.mark.parametrize("seq", [-1, 5])
def test_set_current_item_out_of_range_is_refused(seq):
    ap = Autopilot(P, TABLE)
    ap.set_mission(MISSION)
    assert not ap.set_current_item(seq)


def test_the_documented_parameter_table_is_current():
    from pathlib import Path

    from autopilot.params import parameter_table_markdown

    doc = (Path(__file__).resolve().parents[2] / "docs" / "parameters.md").read_text()
    assert parameter_table_markdown() in doc, "regenerate with: python -m autopilot.params"


def test_a_return_item_ends_the_mission_reached_and_complete():
    """As PX4 reports it (MAVSDK's mission progress and is_mission_finished wait for it): the RTL
    item counts as reached, the mission as finished, and RETURN flies on."""
    world = _world()
    ap = Autopilot(P, TABLE)
    ap.set_mission(
        (
            MissionItem(MissionCommand.WAYPOINT, 0.0, 0.0),
            MissionItem(MissionCommand.RETURN_TO_LAUNCH),
        )
    )
    ap.set_mode(FlightMode.MISSION)
    events = []
    for _ in range(5):
        events += [(e.kind, e.seq) for e in _step(world, ap).events]
    assert ("reached", 1) in events and ("finished", 1) in events, events
    assert ap.mode is FlightMode.RETURN and ap.progress.finished
