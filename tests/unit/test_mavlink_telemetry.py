"""Telemetry messages: every one builds, packs, decodes and says what the measurement says."""

from __future__ import annotations

import math

import pytest

from autopilot.core import Autopilot, Measurement
from autopilot.mavlink.geo import Home
from autopilot.mavlink.messages import mavlink
from autopilot.mavlink.telemetry import DEFAULT_RATES_HZ, TelemetryBuilder, TelemetrySchedule
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from sim_bridge.world import AirshipStart, World, WorldConfig

P = noamay_params()


def _fixture():
    w = World(
        WorldConfig(
            starts=(AirshipStart((100.0, -50.0, -120.0), 0.5, 5.0),),
            mean_wind_ned_mps=(0.0, 3.0, 0.0),
        )
    )
    w.step(50)
    ap = Autopilot(P, load_trim_table(P))
    m = Measurement.from_sensors(w.sensors(0))
    ap.update(m, 0.1)
    return m, ap


def _roundtrip(msg):
    mav = mavlink.MAVLink(None, srcSystem=3, srcComponent=1)
    data = msg.pack(mav)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    (back,) = parser.parse_buffer(data)
    return back


@pytest.mark.parametrize(
    "msg_id", sorted(DEFAULT_RATES_HZ), ids=lambda i: mavlink.mavlink_map[i].msgname
)
def test_every_stream_builds_packs_and_decodes(msg_id):
    m, ap = _fixture()
    builder = TelemetryBuilder(
        Home(),
        mavlink.MAV_AUTOPILOT_PX4,
        lambda mode, armed: (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0),
    )
    back = _roundtrip(builder.build(msg_id, m, ap))
    assert back.get_msgId() == msg_id


def test_heartbeat_is_an_airship_from_component_1_and_positions_are_consistent():
    m, ap = _fixture()
    builder = TelemetryBuilder(Home(), mavlink.MAV_AUTOPILOT_PX4, lambda mode, armed: (129, 0))
    hb = _roundtrip(builder.heartbeat(m, ap))
    assert hb.type == mavlink.MAV_TYPE_AIRSHIP and hb.get_srcComponent() == 1
    gp = _roundtrip(builder.global_position_int(m, ap))
    assert gp.relative_alt == pytest.approx(-m.p_ned_m[2] * 1000, abs=1)
    assert gp.alt == pytest.approx((600.0 - m.p_ned_m[2]) * 1000, abs=1)
    # 100 m north of home is about 100 / 110574 deg of latitude at -22.8 deg
    assert (gp.lat / 1e7 - Home().lat_deg) * 110_700 == pytest.approx(m.p_ned_m[0], rel=5e-3)
    att = _roundtrip(builder.attitude(m, ap))
    assert att.yaw == pytest.approx(m.yaw_rad, abs=1e-6)
    hud = _roundtrip(builder.vfr_hud(m, ap))
    assert hud.airspeed == pytest.approx(m.airspeed_mps, abs=1e-5)


def test_schedule_follows_rates_and_set_message_interval():
    s = TelemetrySchedule()
    counts: dict[int, int] = {}
    for k in range(100):  # 10 s at 10 Hz
        for msg_id in s.due(k * 0.1):
            counts[msg_id] = counts.get(msg_id, 0) + 1
    assert counts[mavlink.MAVLINK_MSG_ID_HEARTBEAT] == 10
    assert counts[mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == 100
    s.set_interval(mavlink.MAVLINK_MSG_ID_HEARTBEAT, -1)
    assert mavlink.MAVLINK_MSG_ID_HEARTBEAT not in s.due(100.0)
    s.set_interval(mavlink.MAVLINK_MSG_ID_HEARTBEAT, 0)
    assert mavlink.MAVLINK_MSG_ID_HEARTBEAT in s.due(101.0)
    s.set_interval(mavlink.MAVLINK_MSG_ID_ATTITUDE, 500_000)
    assert math.isclose(s.intervals_s[mavlink.MAVLINK_MSG_ID_ATTITUDE], 0.5)


def test_autopilot_version_claims_only_what_the_airship_does():
    m, ap = _fixture()
    builder = TelemetryBuilder(Home(), mavlink.MAV_AUTOPILOT_PX4, lambda mode, armed: (0, 0))
    v = _roundtrip(builder.build(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, m, ap))
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_FTP  # read-only: ftp_protocol.py
    assert not v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_TERRAIN
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT


def test_battery_is_drawn_by_thrust_by_momentum_theory():
    from dataclasses import replace

    from autopilot.mavlink.telemetry import Battery

    m, _ = _fixture()
    b = Battery()
    b.update(replace(m, t_s=0.0, thrust_n=(7.5,) * 4))
    b.update(replace(m, t_s=3600.0, thrust_n=(7.5,) * 4))
    # 4 x 7.5^1.5 / (sqrt(2 x 1.145 x 0.2827) x 0.55) + 25 W = 4 x 20.540 / 0.44253 + 25 = 210.64 W
    assert b.power_w == pytest.approx(210.64, rel=1e-3)
    assert b.CAPACITY_WH - b.energy_wh == pytest.approx(210.64, rel=1e-3)
    assert 0.0 < b.remaining < 1.0 and 42.0 < b.voltage_v < 50.4
