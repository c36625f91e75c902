"""Geofence and rally points on a live airship, driven by pymavlink as a ground station would: the
fence and rally lists go up with the mission protocol, GF_ACTION with the parameter protocol, and the
breach comes back as a STATUSTEXT, a mode change in the heartbeat, FENCE_STATUS and SYS_STATUS."""

from __future__ import annotations

import math
import time

import pytest
from live_px4 import lat_lon_of, live_airship
from pymavlink import mavutil

pytestmark = pytest.mark.live  # real world and autopilot processes

M = mavutil.mavlink  # for constants only: messages are built by the connection (gcs.mav)
SPEEDUP = 20.0
GUARD_S = 30.0  # wall-clock guard of one wait


def _wait(gcs, kinds, predicate=lambda m: True, what="", timeout_s=GUARD_S):
    """The first message of one of ``kinds`` from airship 1 that satisfies ``predicate``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = gcs.recv_match(type=kinds, blocking=True, timeout=0.5)
        if msg is not None and msg.get_srcSystem() == 1 and predicate(msg):
            return msg
    raise AssertionError(f"no {what or kinds} within {timeout_s} s")


def _set_param(gcs, name: str, value: float) -> float:
    gcs.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    echo = _wait(gcs, "PARAM_VALUE", lambda m: m.param_id == name, f"PARAM_VALUE {name}")
    return echo.param_value


def _item(gcs, seq: int, command: int, north_m: float, east_m: float, z: float, params, kind: int):
    """A MISSION_ITEM_INT to airship 1 (built by the connection: MAVLink 2 once it has heard it)."""
    lat, lon = lat_lon_of(north_m, east_m)
    return gcs.mav.mission_item_int_encode(1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command,
                                           0, 1, *params, round(lat * 1e7), round(lon * 1e7), z,
                                           kind)  # fmt: skip


def _upload(gcs, items, kind: int) -> int:
    """Upload ``items`` to the store ``kind`` as the airship asks for them; the MISSION_ACK type."""
    gcs.mav.mission_count_send(1, 1, len(items), kind)
    while True:
        msg = _wait(gcs, ["MISSION_REQUEST_INT", "MISSION_ACK"], what="mission transfer")
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        gcs.mav.send(items[msg.seq])


def _position(gcs) -> tuple[float, float, float]:
    p = _wait(gcs, "LOCAL_POSITION_NED", what="a position")
    return p.x, p.y, p.z


def _quiet(gcs) -> None:
    """Stop the streams this test does not read: at 20 times the wall clock they would outrun a
    Python reader, and what it reads would lag behind the airship."""
    for msg_id in (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                   M.MAVLINK_MSG_ID_GPS_RAW_INT, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                   M.MAVLINK_MSG_ID_VFR_HUD, M.MAVLINK_MSG_ID_BATTERY_STATUS, M.MAVLINK_MSG_ID_WIND_COV,
                   M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, M.MAVLINK_MSG_ID_HOME_POSITION):  # fmt: skip
        gcs.mav.command_long_send(
            1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, -1, 0, 0, 0, 0, 0
        )


def _set_mode(gcs, main: int, sub: int) -> None:
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                              main, sub, 0, 0, 0, 0)  # fmt: skip
    ack = _wait(gcs, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE, "an ACK")
    assert ack.result == M.MAV_RESULT_ACCEPTED
    _wait(gcs, "HEARTBEAT", lambda m: _px4_mode(m) == (main, sub), f"PX4 mode {main}.{sub}")


def _px4_mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF


AUTO_LOITER, AUTO_MISSION, AUTO_RTL = (4, 3), (4, 4), (4, 5)


def test_breaches_take_the_fence_action_and_return_goes_to_the_rally_point(tmp_path):
    with live_airship(tmp_path, SPEEDUP) as airship:
        gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{airship.api_port}", source_system=255)
        try:
            assert gcs.wait_heartbeat(timeout=60) is not None, airship.logs()
            _quiet(gcs)
            assert _set_param(gcs, "GF_ACTION", 3) == 3  # return
            rally = (-300.0, 0.0)
            rally_item = _item(gcs, 0, M.MAV_CMD_NAV_RALLY_POINT, *rally, 140.0, (0, 0, 0, 0),
                               M.MAV_MISSION_TYPE_RALLY)  # fmt: skip
            assert _upload(gcs, [rally_item], M.MAV_MISSION_TYPE_RALLY) == M.MAV_MISSION_ACCEPTED

            # 1. an inclusion circle 800 m north: the airship, near home, is outside it at once
            circle = _item(gcs, 0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 800.0, 0.0, 0.0, (200, 0, 0, 0),
                           M.MAV_MISSION_TYPE_FENCE)  # fmt: skip
            assert _upload(gcs, [circle], M.MAV_MISSION_TYPE_FENCE) == M.MAV_MISSION_ACCEPTED
            text = _wait(gcs, "STATUSTEXT", lambda m: "Geofence" in m.text, "a geofence STATUSTEXT")
            assert text.text == "Geofence breach: outside the fence, returning"
            assert text.severity == M.MAV_SEVERITY_CRITICAL
            _wait(gcs, "HEARTBEAT", lambda m: _px4_mode(m) == AUTO_RTL, "the heartbeat in AUTO.RTL")
            fence = _wait(
                gcs, "FENCE_STATUS", lambda m: m.breach_status == 1, "a breached FENCE_STATUS"
            )
            assert (fence.breach_count, fence.breach_type) == (1, M.FENCE_BREACH_BOUNDARY)
            status = _wait(gcs, "SYS_STATUS", what="SYS_STATUS")
            assert status.onboard_control_sensors_present & M.MAV_SYS_STATUS_GEOFENCE
            assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_GEOFENCE
            # RETURN flies to the rally point (RTL_TYPE 1), not home
            n, e, _ = _position(gcs)
            start = math.hypot(n - rally[0], e - rally[1])
            _wait(gcs, "LOCAL_POSITION_NED", lambda p: math.hypot(p.x - rally[0], p.y - rally[1])
                  < start - 80.0, "80 m nearer the rally point")  # fmt: skip

            # 2. a mission that crosses an exclusion zone: the airship holds where it enters it
            assert _set_param(gcs, "GF_ACTION", 2) == 2  # hold
            _set_mode(gcs, *AUTO_LOITER)  # hold here first, so the zone is placed ahead of it
            n, e, _ = _position(gcs)
            square = [(n - 80.0, e - 150.0), (n - 80.0, e + 150.0), (n - 160.0, e + 150.0),
                      (n - 160.0, e - 150.0)]  # fmt: skip
            zone = [_item(gcs, k, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, *v, 0.0, (4, 0, 0, 0),
                          M.MAV_MISSION_TYPE_FENCE) for k, v in enumerate(square)]  # fmt: skip
            assert _upload(gcs, zone, M.MAV_MISSION_TYPE_FENCE) == M.MAV_MISSION_ACCEPTED
            waypoint = _item(gcs, 0, M.MAV_CMD_NAV_WAYPOINT, n - 350.0, e, 140.0, (0, 15, 0, 0),
                             M.MAV_MISSION_TYPE_MISSION)  # fmt: skip
            assert _upload(gcs, [waypoint], M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_ACCEPTED
            _set_mode(gcs, *AUTO_MISSION)
            text = _wait(gcs, "STATUSTEXT", lambda m: "Geofence" in m.text, "a geofence STATUSTEXT")
            assert text.text == "Geofence breach: in an exclusion zone, holding"
            _wait(gcs, "HEARTBEAT", lambda m: _px4_mode(m) == AUTO_LOITER, "AUTO.LOITER (hold)")
            breach_n, _, _ = _position(gcs)
            assert n - 160.0 < breach_n < n - 70.0  # held at the zone's edge, not at the waypoint
            fence = _wait(gcs, "FENCE_STATUS", what="FENCE_STATUS")
            assert (fence.breach_status, fence.breach_count) == (1, 2)
            assert airship.alive(), airship.logs()
        finally:
            gcs.close()
