"""What MAVSDK-Python's own examples do, done here against a live airship (the examples are not
copied in; each test makes the same calls in the same order, through MAVSDK 4.x).

* examples/mission.py: three fly-through waypoints 23-42 m apart near PX4's SITL home at 25 m and
  10 m/s, return to launch after the mission; upload, wait for a global position and home, arm,
  start, and follow the progress to the end (then the example waits for a landing, which an
  airship's RETURN, hovering over home, does not make). The airship's home is PX4's, as a user
  of the example would set it with ``--home``.
* examples/geofence.py: fetch home, upload an inclusion square of 0.0002 deg around it together
  with the placeholder inclusion circle of radius 0 at 0,0 that the example sends as "no circle"
  (see the test for what MAVSDK 4.1 itself does with that circle).

The world runs 20 times faster than the wall clock; budgets are in sim time (GPS_RAW_INT's
time_usec, which counts the simulation's clock), wall-clock timeouts only guard."""

from __future__ import annotations

import asyncio
import math

import pytest
from live_px4 import first, live_airship, mavsdk_system

from autopilot.mavlink.geo import Home, geodetic_to_ned

pytestmark = [pytest.mark.live, pytest.mark.slow]  # the full set

SPEEDUP = 20.0
PX4_SITL_HOME = (47.397742, 8.545594, 488.0)  # PX4_HOME_LAT / _LON / _ALT of PX4's SITL
# examples/mission.py's waypoints (deg): 33 m north of home, then 42 m west, then 23 m south
MISSION_EXAMPLE_WAYPOINTS = (
    (47.398039859999997, 8.5455725400000002),
    (47.398036222362471, 8.5450146439425509),
    (47.397825620791885, 8.5450092830163271),
)
# The three legs take well under a minute at 10 m/s; the airship also descends 125 m (it starts
# 150 m up) and slows for the two tight corners (measured: done 58 s after the start, over home
# after 92 s; before the finish line, MAVSDK showed 2 of 3 for good).
MISSION_BUDGET_SIM_S = 240.0


def _home_arg() -> str:
    return ",".join(str(v) for v in PX4_SITL_HOME)


async def _sim_time_s(telemetry) -> float:
    gps = await first(telemetry.subscribe_raw_gps(), lambda g: True, "a GPS_RAW_INT")
    return gps.timestamp_us * 1e-6


def test_mavsdk_mission_example_flies_to_the_end_returns_and_lands(tmp_path):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission import MissionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    nan = float("nan")
    items = [
        MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=25.0, speed_m_s=10.0,
                    is_fly_through=True, gimbal_pitch_deg=nan, gimbal_yaw_deg=nan,
                    camera_action=MissionItem.CameraAction.NONE, loiter_time_s=nan,
                    camera_photo_interval_s=nan, acceptance_radius_m=nan, yaw_deg=nan,
                    camera_photo_distance_m=nan, vehicle_action=MissionItem.VehicleAction.NONE)
        for lat, lon in MISSION_EXAMPLE_WAYPOINTS
    ]  # fmt: skip

    async def run(api_port: int) -> str:
        async with mavsdk_system(api_port) as system:
            mission, telemetry = MissionAsync(system), TelemetryAsync(system)
            action = ActionAsync(system)
            await mission.set_return_to_launch_after_mission(True)
            await mission.upload_mission(MissionPlan(items))
            await first(telemetry.subscribe_health(),
                        lambda h: h.is_global_position_ok and h.is_home_position_ok,
                        "global position and home OK")  # fmt: skip
            await action.arm()
            start_s = await _sim_time_s(telemetry)
            await mission.start_mission()
            progress = []

            def done(p) -> bool:
                progress.append((p.current, p.total))
                return p.total == 3 and p.current == 3

            await first(mission.subscribe_mission_progress(), done, "mission progress 3 of 3",
                        timeout_s=1.5 * MISSION_BUDGET_SIM_S / SPEEDUP + 30.0)  # fmt: skip
            finished_s = await _sim_time_s(telemetry) - start_s
            assert finished_s < MISSION_BUDGET_SIM_S, (finished_s, progress)
            assert await mission.is_mission_finished()
            await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "RETURN_TO_LAUNCH",
                        "RETURN_TO_LAUNCH after the mission")  # fmt: skip
            # The example then waits until the vehicle has landed; an airship's RETURN hovers
            # over home instead (docs/autopilot.md), so here it is seen back over home.
            home = Home(*PX4_SITL_HOME)

            def over_home(p) -> bool:
                north, east, _ = geodetic_to_ned(p.latitude_deg, p.longitude_deg, 0.0, home)
                return math.hypot(north, east) < 20.0

            await first(telemetry.subscribe_position(), over_home, "the airship over home",
                        timeout_s=60.0)  # fmt: skip
            home_s = await _sim_time_s(telemetry) - start_s
            return f"mission done after {finished_s:.1f} s sim, over home after {home_s:.1f} s"

    with live_airship(tmp_path, SPEEDUP, "--home", _home_arg()) as airship:
        try:
            print(asyncio.run(asyncio.wait_for(run(airship.api_port), 300)))
        except BaseException:
            print(airship.logs())
            raise
        assert airship.alive()


def test_mavsdk_geofence_example_fence_is_taken_as_px4_takes_it(tmp_path):
    """The example's fence: its square around home through MAVSDK's Geofence plugin, then the
    square with the placeholder circle as the items go on the wire (through MissionRaw, since
    MAVSDK 4.1's Geofence plugin refuses a radius-0 circle itself with INVALID_ARGUMENT before
    sending anything: measured, no MISSION_COUNT reached the airship). As PX4 does, the upload is
    accepted, the circle is kept in the store but not enforced, and the airship says so."""
    from mavsdk.asyncio.plugins.geofence import GeofenceAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.geofence import FenceType, GeofenceData, Point, Polygon
    from mavsdk.plugins.mission_raw import MissionItem

    global_int, fence = 5, 1  # MAV_FRAME_GLOBAL_INT, MAV_MISSION_TYPE_FENCE
    vertex, circle = 5001, 5003  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX / CIRCLE_INCLUSION

    def item(seq: int, command: int, lat: float, lon: float, param1: float) -> MissionItem:
        return MissionItem(seq=seq, frame=global_int, command=command, current=int(seq == 0),
                           autocontinue=0, param1=param1, param2=0.0, param3=0.0, param4=0.0,
                           x=round(lat * 1e7), y=round(lon * 1e7), z=0.0, mission_type=fence)  # fmt: skip

    async def run(api_port: int) -> None:
        async with mavsdk_system(api_port) as system:
            geofence, telemetry = GeofenceAsync(system), TelemetryAsync(system)
            mission_raw = MissionRawAsync(system)
            home = await first(telemetry.subscribe_home(), lambda h: True, "the home position")
            lat, lon = home.latitude_deg, home.longitude_deg
            corners = [(lat - 0.0001, lon - 0.0001), (lat + 0.0001, lon - 0.0001),
                       (lat + 0.0001, lon + 0.0001), (lat - 0.0001, lon + 0.0001)]  # fmt: skip
            square = Polygon([Point(a, b) for a, b in corners], FenceType.INCLUSION)
            await geofence.upload_geofence(GeofenceData([square], []))  # raises if refused

            warning = asyncio.ensure_future(  # listening before the upload
                first(telemetry.subscribe_status_text(), lambda t: "Geofence invalid" in t.text,
                      "PX4's fence warning")
            )  # fmt: skip
            await asyncio.sleep(1.0)
            items = [item(k, vertex, a, b, 4.0) for k, (a, b) in enumerate(corners)]
            items.append(item(4, circle, 0.0, 0.0, 0.0))  # Circle(Point(0, 0), 0, INCLUSION)
            await mission_raw.upload_geofence(items)  # raises if refused
            assert (await warning).text == "Geofence invalid, doesn't contain Home position"
            back = await mission_raw.download_geofence()
            assert [(i.command, i.x, i.y, i.param1) for i in back] == [
                (i.command, i.x, i.y, i.param1) for i in items
            ]

    with live_airship(tmp_path, SPEEDUP, "--home", _home_arg()) as airship:
        try:
            asyncio.run(asyncio.wait_for(run(airship.api_port), 120))
        except BaseException:
            print(airship.logs())
            raise
        assert airship.alive()
