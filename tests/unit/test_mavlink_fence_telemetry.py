"""A breach as a ground station sees it: FENCE_STATUS while a fence is enabled, and SYS_STATUS's
geofence bit present and enabled with a fence, unhealthy while breached."""

from __future__ import annotations

from autopilot.core import Autopilot, InnerLoop, Measurement
from autopilot.geofence import FenceCircle
from autopilot.mavlink.geo import Home
from autopilot.mavlink.messages import mavlink
from autopilot.mavlink.telemetry import CONDITIONAL_RATES_HZ, TelemetryBuilder, TelemetrySchedule
from autopilot.params import AutopilotParams
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params

P = noamay_params()
TABLE = load_trim_table(P)
GEOFENCE = mavlink.MAV_SYS_STATUS_GEOFENCE


def at(north, east, down=-150.0, t=0.0):
    return Measurement(t_s=t, p_ned_m=(north, east, down), v_ned_mps=(0.0, 0.0, 0.0), roll_rad=0.0,
                       pitch_rad=0.0, yaw_rad=0.0, w_frd_radps=(0.0, 0.0, 0.0),
                       v_air_frd_mps=(3.0, 0.0, 0.0), wind_ned_mps=(0.0, 0.0, 0.0),
                       tilt_rad=(0.0,) * 4)  # fmt: skip


def roundtrip(msg):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    (back,) = mavlink.MAVLink(None).parse_buffer(msg.pack(mav))
    return back


def builder():
    return TelemetryBuilder(Home(), mavlink.MAV_AUTOPILOT_PX4, lambda mode, armed: (129, 0))


def test_no_fence_no_fence_status_and_no_geofence_bit():
    ap = Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC)
    m = at(0.0, 0.0)
    ap.update(m, 0.1)
    assert builder().build(mavlink.MAVLINK_MSG_ID_FENCE_STATUS, m, ap) is None
    status = roundtrip(builder().sys_status(m, ap))
    assert not status.onboard_control_sensors_present & GEOFENCE


def test_a_breach_shows_in_fence_status_and_sys_status():
    ap = Autopilot(P, TABLE, AutopilotParams.from_values({"GF_ACTION": 1}), InnerLoop.KINEMATIC)
    ap.set_geofence((FenceCircle(True, 0, (0.0, 0.0), 100.0),))
    inside = at(10.0, 0.0)
    ap.update(inside, 0.1)
    fence = roundtrip(builder().build(mavlink.MAVLINK_MSG_ID_FENCE_STATUS, inside, ap))
    assert (fence.breach_status, fence.breach_count, fence.breach_type) == (
        0,
        0,
        mavlink.FENCE_BREACH_NONE,
    )
    status = roundtrip(builder().sys_status(inside, ap))
    assert status.onboard_control_sensors_present & GEOFENCE
    assert status.onboard_control_sensors_enabled & GEOFENCE
    assert status.onboard_control_sensors_health & GEOFENCE
    outside = at(150.0, 0.0, t=12.5)
    ap.update(outside, 0.1)
    fence = roundtrip(builder().build(mavlink.MAVLINK_MSG_ID_FENCE_STATUS, outside, ap))
    assert (fence.breach_status, fence.breach_count, fence.breach_type, fence.breach_time) == (
        1,
        1,
        mavlink.FENCE_BREACH_BOUNDARY,
        12500,
    )
    assert fence.breach_mitigation == mavlink.FENCE_MITIGATE_NONE
    status = roundtrip(builder().sys_status(outside, ap))
    assert status.onboard_control_sensors_present & GEOFENCE
    assert not status.onboard_control_sensors_health & GEOFENCE


def test_height_limit_is_a_maxalt_breach():
    params = AutopilotParams.from_values({"GF_MAX_VER_DIST": 100.0, "GF_ACTION": 1})
    ap = Autopilot(P, TABLE, params, InnerLoop.KINEMATIC)
    high = at(0.0, 0.0, down=-150.0)
    ap.update(high, 0.1)
    fence = roundtrip(builder().build(mavlink.MAVLINK_MSG_ID_FENCE_STATUS, high, ap))
    assert fence.breach_type == mavlink.FENCE_BREACH_MAXALT


def test_fence_status_is_scheduled_at_1_hz_and_can_be_restored_to_it():
    schedule = TelemetrySchedule()
    msg_id = mavlink.MAVLINK_MSG_ID_FENCE_STATUS
    assert CONDITIONAL_RATES_HZ[msg_id] == 1.0 and schedule.intervals_s[msg_id] == 1.0
    schedule.set_interval(msg_id, 200_000)
    schedule.set_interval(msg_id, 0)  # 0: back to the default
    assert schedule.intervals_s[msg_id] == 1.0
