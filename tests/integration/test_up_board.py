"""The live table's data path: an endpoint's TCP server port streams its telemetry to the table's
reader, which fills its row (mode, position, mission, battery, link) from what a ground station
would see; no request is sent to the airship."""

from __future__ import annotations

import itertools
import threading
import time

from airswarm.board import Row, TcpTelemetry, render
from autopilot.core import Autopilot, FlightMode, Measurement
from autopilot.mavlink.endpoint import MavlinkEndpoint
from autopilot.mission import MissionCommand, MissionItem
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params

P = noamay_params()


def test_a_row_fills_from_the_airships_tcp_telemetry():
    endpoint = MavlinkEndpoint(2, api_port=0, gcs_port=None, tcp_port=0)
    autopilot = Autopilot(P, load_trim_table(P))
    autopilot.set_mission((MissionItem(MissionCommand.WAYPOINT, 500.0, 0.0, -150.0),
                           MissionItem(MissionCommand.WAYPOINT, 900.0, 0.0, -150.0)))  # fmt: skip
    autopilot.set_mode(FlightMode.MISSION)
    row, stop = Row(2), threading.Event()
    reader = TcpTelemetry(row, ("127.0.0.1", endpoint.tcp.port), stop).start()
    try:
        deadline = time.monotonic() + 60.0  # a wall-clock safety net: a loaded machine is slower
        for k in itertools.count():  # frames until the row is full (a few seconds of sim time)
            assert time.monotonic() < deadline, f"the row after {k * 0.1:.1f} s of sim time: {row}"
            m = Measurement(k * 0.1, (10.0, 20.0, -150.0), (3.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                            (0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 4)  # fmt: skip
            autopilot.update(m, 0.1)
            endpoint.poll(m.t_s, autopilot, m.p_ned_m)
            endpoint.send_telemetry(m, autopilot)
            time.sleep(0.005)
            if row.mode and row.lat_deg is not None and row.mission_total and row.battery_pct:
                break
        cells = render([row], time.monotonic())[1].split()
    finally:
        stop.set()
        reader.thread.join(5.0)
        endpoint.close()
    assert cells[:2] == ["2", "AUTO.MISSION"]
    assert float(cells[4]) == 150.0  # metres above home
    assert cells[6] == "1/2" and cells[7].endswith("%") and cells[-1] == "ok"
