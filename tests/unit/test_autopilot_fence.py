"""The autopilot enforces its geofence (GF_ACTION, once per breach) and RETURN flies to a rally point
(RTL_TYPE); measurements are placed by hand, so every position is known exactly."""

from __future__ import annotations

import pytest

from autopilot.core import Autopilot, FlightMode, InnerLoop, Measurement, PositionSetpoint
from autopilot.geofence import BreachKind, FenceAction, FenceCircle, FencePolygon, RallyPoint
from autopilot.mission import MissionCommand, MissionItem
from autopilot.params import AutopilotParams
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params

P = noamay_params()
TABLE = load_trim_table(P)
NO_GO = FenceCircle(False, 0, (0.0, 0.0), 50.0)  # an exclusion circle around home
BOX = FencePolygon(True, 0, ((-100.0, -100.0), (-100.0, 100.0), (100.0, 100.0), (100.0, -100.0)))


def at(north, east, down=-150.0, t=0.0):
    return Measurement(t_s=t, p_ned_m=(north, east, down), v_ned_mps=(0.0, 0.0, 0.0), roll_rad=0.0,
                       pitch_rad=0.0, yaw_rad=0.0, w_frd_radps=(0.0, 0.0, 0.0),
                       v_air_frd_mps=(3.0, 0.0, 0.0), wind_ned_mps=(0.0, 0.0, 0.0),
                       tilt_rad=(0.0,) * 4)  # fmt: skip


def autopilot(**params) -> Autopilot:
    return Autopilot(P, TABLE, AutopilotParams.from_values(params), InnerLoop.KINEMATIC)


def fence_events(out):
    return [e.text for e in out.events if e.kind == "fence"]


@pytest.mark.parametrize(
    ("action", "mode", "word"),
    [
        (FenceAction.HOLD, FlightMode.HOLD, "holding"),
        (FenceAction.RETURN, FlightMode.RETURN, "returning"),
        (FenceAction.LAND, FlightMode.LAND, "landing"),
    ],
)
def test_a_breach_takes_the_fence_action_and_says_so(action, mode, word):
    ap = autopilot(GF_ACTION=int(action))
    ap.set_mode(FlightMode.GUIDED, PositionSetpoint(500.0, 0.0))
    ap.update(at(-60.0, 0.0), 0.1)
    ap.set_geofence((NO_GO,))
    out = ap.update(at(-40.0, 0.0, t=0.1), 0.1)  # 40 m from home: inside the exclusion circle
    assert fence_events(out) == [f"Geofence breach: in an exclusion zone, {word}"]
    assert ap.mode is mode
    assert ap.fence_status.breach.kind is BreachKind.EXCLUSION
    assert (ap.fence_status.breach_count, ap.fence_status.last_breach_t_s) == (1, 0.1)


def test_the_action_is_taken_once_per_breach():
    ap = autopilot(GF_ACTION=int(FenceAction.RETURN))
    ap.set_geofence((BOX,))
    ap.update(at(0.0, 0.0), 0.1)
    out = ap.update(at(150.0, 0.0, t=0.1), 0.1)
    assert ap.mode is FlightMode.RETURN and fence_events(out) == [
        "Geofence breach: outside the fence, returning"
    ]
    ap.set_mode(FlightMode.HOLD)  # the ground station takes over while still outside
    out = ap.update(at(160.0, 0.0, t=0.2), 0.1)
    assert ap.mode is FlightMode.HOLD and fence_events(out) == []
    assert ap.fence_status.breach_count == 1
    out = ap.update(at(90.0, 0.0, t=0.3), 0.1)  # back inside
    assert [e.text for e in out.events if e.kind == "fence_ok"] == ["Geofence: back inside"]
    assert ap.fence_status.breach is None
    out = ap.update(at(101.0, 0.0, t=0.4), 0.1)  # a new breach acts again
    assert ap.mode is FlightMode.RETURN and ap.fence_status.breach_count == 2


def test_warning_and_none_change_no_mode():
    ap = autopilot(GF_ACTION=int(FenceAction.WARNING))
    ap.set_geofence((BOX,))
    out = ap.update(at(0.0, 300.0), 0.1)
    assert (
        fence_events(out) == ["Geofence breach: outside the fence"] and ap.mode is FlightMode.HOLD
    )
    quiet = autopilot(GF_ACTION=int(FenceAction.NONE))
    quiet.set_geofence((BOX,))
    out = quiet.update(at(0.0, 300.0), 0.1)
    assert fence_events(out) == [] and quiet.fence_status.breach.kind is BreachKind.INCLUSION


def test_disarmed_or_already_landing_only_reports():
    ap = autopilot(GF_ACTION=int(FenceAction.RETURN))
    ap.disarm()
    ap.set_geofence((BOX,))
    out = ap.update(at(0.0, 300.0, down=0.0), 0.1)
    assert (
        fence_events(out) == ["Geofence breach: outside the fence"] and ap.mode is FlightMode.HOLD
    )
    landing = autopilot(GF_ACTION=int(FenceAction.RETURN))
    landing.set_mode(FlightMode.LAND)
    landing.set_geofence((BOX,))
    landing.update(at(0.0, 300.0), 0.1)
    assert landing.mode is FlightMode.LAND


def test_limits_around_home_from_the_parameters():
    ap = autopilot(GF_ACTION=int(FenceAction.HOLD), GF_MAX_VER_DIST=120.0)
    assert ap.fence_enabled and not ap.geofence
    ap.set_mode(FlightMode.GUIDED, PositionSetpoint(0.0, 0.0, -200.0))
    ap.update(at(0.0, 0.0, down=-110.0), 0.1)
    assert ap.fence_status.breach is None
    ap.update(at(0.0, 0.0, down=-125.0, t=0.1), 0.1)
    assert ap.mode is FlightMode.HOLD and ap.fence_status.breach.kind is BreachKind.MAX_HEIGHT
    far = autopilot(GF_MAX_HOR_DIST=1000.0)
    far.update(at(800.0, 700.0), 0.1)  # 1063 m from home
    assert far.fence_status.breach.kind is BreachKind.MAX_DISTANCE


def test_a_new_fence_is_judged_afresh():
    ap = autopilot(GF_ACTION=int(FenceAction.RETURN))
    ap.set_geofence((BOX,))
    ap.update(at(0.0, 300.0), 0.1)
    ap.set_mode(FlightMode.HOLD)
    ap.set_geofence((FenceCircle(True, 0, (0.0, 0.0), 200.0),))  # still outside the new one
    ap.update(at(0.0, 300.0, t=0.1), 0.1)
    assert ap.mode is FlightMode.RETURN and ap.fence_status.breach_count == 2
    ap.set_geofence(())
    ap.update(at(0.0, 300.0, t=0.2), 0.1)
    assert not ap.fence_enabled and ap.fence_status.breach is None


# --- RETURN to a rally point ------------------------------------------------------------------------


def test_return_flies_to_the_nearest_rally_point_then_takes_its_height():
    ap = autopilot()  # RTL_TYPE 1: the nearest rally point
    ap.set_rally_points((RallyPoint(600.0, 0.0, -70.0), RallyPoint(0.0, -400.0, -90.0)))
    ap.set_mode(FlightMode.RETURN)
    out = ap.update(at(100.0, -300.0), 0.1)
    assert out.status.goal_ne_m == (0.0, -400.0)
    assert out.reference.down_m == -ap.params["RTL_ALT"]  # on the way: the return height
    out = ap.update(at(5.0, -395.0, t=0.1), 0.1)  # inside the hover radius
    assert out.reference.down_m == -90.0
    out = ap.update(at(40.0, -360.0, t=0.2), 0.1)  # drifted out again: keeps the point's height
    assert out.reference.down_m == -90.0


def test_rtl_type_0_returns_home_when_home_is_nearer():
    ap = autopilot(RTL_TYPE=0)
    ap.set_rally_points((RallyPoint(0.0, -400.0, -90.0),))
    ap.set_mode(FlightMode.RETURN)
    assert ap.update(at(50.0, 50.0), 0.1).status.goal_ne_m == (0.0, 0.0)
    ap.set_mode(FlightMode.HOLD)
    ap.set_mode(FlightMode.RETURN)
    assert ap.update(at(0.0, -350.0, t=0.1), 0.1).status.goal_ne_m == (0.0, -400.0)


def test_without_rally_points_return_goes_home_and_new_ones_redirect_it():
    ap = autopilot()
    ap.set_mode(FlightMode.RETURN)
    assert ap.update(at(300.0, 0.0), 0.1).status.goal_ne_m == (0.0, 0.0)
    ap.set_rally_points((RallyPoint(400.0, 0.0, -50.0),))
    assert ap.update(at(300.0, 0.0, t=0.1), 0.1).status.goal_ne_m == (400.0, 0.0)


def test_a_mission_return_item_uses_the_rally_point():
    ap = autopilot()
    ap.set_rally_points((RallyPoint(-200.0, 0.0, -50.0),))
    ap.set_mission((MissionItem(MissionCommand.RETURN_TO_LAUNCH),))
    ap.set_mode(FlightMode.MISSION)
    out = ap.update(at(0.0, 10.0), 0.1)
    assert ap.mode is FlightMode.RETURN and out.status.goal_ne_m == (-200.0, 0.0)
