"""MAVSDK 4.x (the native binding) flies a live airship that identifies as PX4: the action plugin
(takeoff altitude, arm, takeoff, goto, return, land), watched in telemetry, and the mission_raw
plugin (upload, download, start, progress to the end, clear). Both fly the session's shared airship
(tests/integration/conftest.py), which runs 20 times faster than the wall clock and starts each test
in HOLD; every wait is on what telemetry shows, with a wall-clock timeout only as a guard."""

from __future__ import annotations

import asyncio
import math

import pytest
from live_px4 import START_HEIGHT_M, lat_lon_of, mavsdk_system, ne_of
from live_px4 import first as _first  # guards every wait with 30 s of wall time

pytestmark = pytest.mark.live  # real world and autopilot processes


async def _polled(getter, every_s: float = 0.05):
    """A stream of ``await getter()``, polled (for state MAVSDK keeps rather than streams)."""
    while True:
        yield await getter()
        await asyncio.sleep(every_s)


def test_mavsdk_actions_fly_the_airship(shared_airship):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async def run(api_port: int) -> None:
        async with mavsdk_system(api_port) as system:
            action, telemetry, param = (
                ActionAsync(system),
                TelemetryAsync(system),
                ParamAsync(system),
            )

            def position():
                return telemetry.subscribe_position()

            # the takeoff altitude is PX4's MIS_TAKEOFF_ALT, which is the autopilot's TKO_ALT
            assert await action.get_takeoff_altitude() == pytest.approx(50.0)
            rtl_alt_m = await param.get_param_float("RTL_ALT")  # both put back at the end: the
            # airship is shared with other tests
            start = await _first(position(), lambda p: True, "a position")
            takeoff_m = round(start.relative_altitude_m) + 15.0  # 15 m up from here
            await action.set_takeoff_altitude(takeoff_m)
            assert await action.get_takeoff_altitude() == pytest.approx(takeoff_m)
            assert await param.get_param_float("TKO_ALT") == pytest.approx(takeoff_m)
            await action.set_return_to_launch_altitude(140.0)  # RTL_RETURN_ALT is RTL_ALT
            assert await param.get_param_float("RTL_ALT") == pytest.approx(140.0)

            await action.arm()
            await action.takeoff()  # to MIS_TAKEOFF_ALT above home: 15 m up from here
            await _first(position(), lambda p: p.relative_altitude_m > start.relative_altitude_m + 8.0,
                         "a climb of 8 m after takeoff")  # fmt: skip

            target_lat, target_lon = lat_lon_of(400.0, 0.0)
            here = await _first(position(), lambda p: True, "a position")
            await action.goto_location(target_lat, target_lon, here.absolute_altitude_m, 0.0)

            def to_target(p):
                n, e = ne_of(p.latitude_deg, p.longitude_deg)
                return math.hypot(n - 400.0, e)

            before = to_target(here)
            await _first(position(), lambda p: to_target(p) < before - 100.0,
                         "100 m nearer the goto target")  # fmt: skip

            await action.return_to_launch()
            await _first(telemetry.subscribe_flight_mode(), lambda m: m.name == "RETURN_TO_LAUNCH",
                         "RETURN_TO_LAUNCH mode")  # fmt: skip
            away = await _first(position(), lambda p: True, "a position")
            from_home = math.hypot(*ne_of(away.latitude_deg, away.longitude_deg))
            await _first(position(), lambda p: math.hypot(*ne_of(p.latitude_deg, p.longitude_deg))
                         < from_home - 60.0, "60 m nearer home")  # fmt: skip

            await action.land()
            await _first(telemetry.subscribe_flight_mode(), lambda m: m.name == "LAND", "LAND mode")
            top = await _first(position(), lambda p: True, "a position")
            await _first(position(), lambda p: p.relative_altitude_m < top.relative_altitude_m - 3.0,
                         "a descent of 3 m while landing")  # fmt: skip
            await action.set_takeoff_altitude(50.0)
            await action.set_return_to_launch_altitude(rtl_alt_m)

    airship = shared_airship
    try:
        asyncio.run(asyncio.wait_for(run(airship.api_port), 150))
    except BaseException:
        print(airship.logs())
        raise
    assert airship.alive()


def test_mavsdk_mission_raw_upload_download_fly_to_the_end_and_clear(shared_airship):
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission_raw import MissionItem

    def waypoint(seq: int, north_m: float) -> MissionItem:
        lat, lon = lat_lon_of(north_m, 0.0)
        return MissionItem(seq=seq, frame=6, command=16, current=int(seq == 0), autocontinue=1,
                           param1=0.0, param2=15.0, param3=0.0, param4=0.0, x=round(lat * 1e7),
                           y=round(lon * 1e7), z=START_HEIGHT_M, mission_type=0)  # fmt: skip

    def fields(item: MissionItem) -> tuple:
        return (item.seq, item.frame, item.command, item.current, item.autocontinue, item.param1,
                item.param2, item.param3, item.param4, item.x, item.y, item.z, item.mission_type)  # fmt: skip

    async def run(api_port: int) -> None:
        async with mavsdk_system(api_port) as system:
            mission_raw, telemetry = MissionRawAsync(system), TelemetryAsync(system)
            items = [waypoint(0, 60.0), waypoint(1, 150.0)]
            await mission_raw.upload_mission(items)
            back = await mission_raw.download_mission()
            assert [fields(i) for i in back] == [fields(i) for i in items]

            await mission_raw.start_mission()
            await _first(telemetry.subscribe_flight_mode(), lambda m: m.name == "MISSION",
                         "MISSION mode")  # fmt: skip
            done = await _first(_polled(mission_raw.mission_progress), lambda p: p.current == 2,
                                "mission progress 2 of 2", 60.0)  # fmt: skip
            assert (done.current, done.total) == (2, 2)  # MISSION_ITEM_REACHED of the last item
            pos = await _first(telemetry.subscribe_position(), lambda p: True, "a position")
            north, _ = ne_of(pos.latitude_deg, pos.longitude_deg)
            assert north > 150.0 - 15.0 - 10.0  # at the last waypoint (15 m acceptance)

            await mission_raw.clear_mission()
            assert list(await mission_raw.download_mission()) == []

    airship = shared_airship
    try:
        asyncio.run(asyncio.wait_for(run(airship.api_port), 150))
    except BaseException:
        print(airship.logs())
        raise
    assert airship.alive()
