"""Ground stations drive a live airship (PX4 to them) at a 20x speed-up: MAVSDK 4.x's offboard plugin
(a velocity setpoint stream, OFFBOARD, the stream's loss and the failsafe to HOLD), its follow_me
plugin (a walking target approached and tracked), and a pymavlink mission upload whose replies are
slower than the upload timeout is in sim time. The session's shared airship (tests/integration/
conftest.py) serves the three tests in turn; each starts in HOLD from what telemetry shows. Waits are
on what telemetry shows, each with a wall-clock guard; the measured numbers are printed (pytest -s
shows them)."""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from live_px4 import first, lat_lon_of, mavsdk_system, ne_of

pytestmark = pytest.mark.live  # real world and autopilot processes


@pytest.fixture
def airship(shared_airship):
    """The session's shared live airship (tests/integration/conftest.py), in HOLD."""
    return shared_airship


def _run(airship, coroutine_fn, guard_s: float = 90.0) -> None:
    assert airship.alive(), airship.logs()
    try:
        asyncio.run(asyncio.wait_for(coroutine_fn(airship.api_port), guard_s))
    except BaseException:
        print(airship.logs())
        raise
    assert airship.alive()


def test_a_slow_ground_station_uploads_a_mission_at_20x_because_the_timeouts_are_wall_time(airship):
    from pymavlink import mavutil

    M = mavutil.mavlink
    reply_after_s = 1.2  # wall: under the 1.5 s timeout, 24 s of sim time at 20x

    def sim_s(gcs) -> float:
        msg = gcs.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        return msg.time_boot_ms / 1000.0

    def wait_quietly(gcs, seconds: float) -> list:
        """What the airship says about the upload while the ground station keeps it waiting."""
        said, deadline = [], time.monotonic() + seconds
        while time.monotonic() < deadline:
            msg = gcs.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True,
                                 timeout=max(0.01, deadline - time.monotonic()))  # fmt: skip
            if msg is not None:
                said.append(msg)
        return said

    def item(seq: int) -> None:
        lat, lon = lat_lon_of(100.0 * (seq + 1), 0.0)
        gcs.mav.mission_item_int_send(1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                                      0, 1, 0, 15, 0, math.nan, round(lat * 1e7), round(lon * 1e7), 150.0,
                                      M.MAV_MISSION_TYPE_MISSION)  # fmt: skip

    assert airship.alive(), airship.logs()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{airship.api_port}", source_system=255)
    try:
        assert gcs.wait_heartbeat(timeout=60) is not None
        gcs.mav.mission_count_send(1, 1, 3, M.MAV_MISSION_TYPE_MISSION)
        speedups = []
        for seq in range(3):
            request = gcs.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=5)
            assert request is not None and request.seq == seq
            before = sim_s(gcs)
            said = wait_quietly(gcs, reply_after_s)
            speedups.append((sim_s(gcs) - before) / reply_after_s)
            assert said == [], [str(m) for m in said]  # no re-request, no cancel
            item(seq)
        ack = gcs.recv_match(type="MISSION_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
        # the sim ran far past where a sim-time upload would have been cancelled (6 x 1.5 s) in at
        # least one of the three waits (one suffices; a loaded machine slows some of them)
        print(f"slow upload: sim ran {min(speedups):.1f}x to {max(speedups):.1f}x the wall clock")
        assert max(speedups) * reply_after_s > 9.0, speedups

        # and a GCS that does not answer is asked again after 1.5 s of wall time
        gcs.mav.mission_count_send(1, 1, 1, M.MAV_MISSION_TYPE_MISSION)
        request = gcs.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=5)
        asked = time.monotonic()
        again = gcs.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=5)
        retry_s = time.monotonic() - asked
        print(f"slow upload: asked again after {retry_s:.2f} s (wall)")
        assert again is not None and again.seq == 0 and 1.3 < retry_s < 2.5
        item(0)
        ack = gcs.recv_match(type="MISSION_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
    except BaseException:
        print(airship.logs())
        raise
    finally:
        gcs.close()
    assert airship.alive()


def test_mavsdk_offboard_velocity_flies_that_way_and_losing_the_stream_fails_safe_to_hold(airship):
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.offboard import VelocityNedYaw

    async def run(api_port: int) -> None:
        async with mavsdk_system(api_port) as system:
            telemetry, offboard = TelemetryAsync(system), OffboardAsync(system)
            texts: list[str] = []

            async def collect() -> None:
                async for status in telemetry.subscribe_status_text():
                    texts.append(status.text)

            collector = asyncio.create_task(collect())
            start = await first(telemetry.subscribe_position(), lambda p: True, "a position")
            north0, east0 = ne_of(start.latitude_deg, start.longitude_deg)

            await offboard.set_velocity_ned(VelocityNedYaw(0.0, 4.0, 0.0, 0.0))  # 4 m/s east
            await offboard.start()  # DO_SET_MODE OFFBOARD, accepted: the stream is live
            await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "OFFBOARD",
                        "OFFBOARD in the heartbeat")  # fmt: skip
            moved = await first(telemetry.subscribe_position(),
                                lambda p: ne_of(p.latitude_deg, p.longitude_deg)[1] - east0 > 100.0,
                                "100 m east", 30.0)  # fmt: skip
            north, east = ne_of(moved.latitude_deg, moved.longitude_deg)
            assert abs(north - north0) < 0.5 * (east - east0), (north - north0, east - east0)
            v = await first(telemetry.subscribe_velocity_ned(), lambda v: True, "a velocity")
            print(f"offboard: 100 m east, {north - north0:+.1f} m north; v_ned "
                  f"({v.north_m_s:.2f}, {v.east_m_s:.2f}) m/s")  # fmt: skip
            assert v.east_m_s == pytest.approx(4.0, abs=1.5)
            height = moved.relative_altitude_m
            assert height == pytest.approx(start.relative_altitude_m, abs=5.0)  # vz = 0 holds it

            offboard.destroy()  # the stream stops; the airship is still in OFFBOARD
            stopped = time.monotonic()
            await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "HOLD",
                        "HOLD after the stream stopped", 10.0)  # fmt: skip
            lost_after_s = time.monotonic() - stopped
            print(f"offboard: HOLD {lost_after_s:.2f} s (wall) after the stream stopped")
            assert 0.8 < lost_after_s < 3.0  # COM_OF_LOSS_T = 1 s of wall time
            deadline = time.monotonic() + 5.0
            while not any("Offboard signal lost" in t for t in texts):
                assert time.monotonic() < deadline, texts
                await asyncio.sleep(0.05)
            collector.cancel()

    _run(airship, run)


def test_mavsdk_follow_me_approaches_a_walking_target_and_tracks_it(airship):
    from mavsdk.asyncio.plugins.follow_me import FollowMeAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.follow_me import TargetLocation

    speed_mps = 2.0  # the target walks north at this speed (sim time), then stops

    async def run(api_port: int) -> None:
        async with mavsdk_system(api_port) as system:
            telemetry, follow_me = TelemetryAsync(system), FollowMeAsync(system)
            sim = {"t_s": math.nan, "ne": (math.nan, math.nan)}

            async def watch_time() -> None:  # GPS_RAW_INT.time_usec is the sim time
                async for gps in telemetry.subscribe_raw_gps():
                    sim["t_s"] = gps.timestamp_us * 1e-6

            async def watch_position() -> None:
                async for p in telemetry.subscribe_position():
                    sim["ne"] = ne_of(p.latitude_deg, p.longitude_deg)

            watchers = [asyncio.create_task(watch_time()), asyncio.create_task(watch_position())]
            while math.isnan(sim["t_s"]) or math.isnan(sim["ne"][0]):
                await asyncio.sleep(0.05)
            n0, e0 = sim["ne"]
            t0 = sim["t_s"]
            walk_s, stop_s = 90.0, 30.0

            def target_at(t_s: float) -> tuple[float, float, float]:
                """(north, east, v_north) of the target: 150 m north-east, walking north."""
                walked = min(max(t_s - t0, 0.0), walk_s)
                v = speed_mps if t_s - t0 < walk_s else 0.0
                return n0 + 150.0 + speed_mps * walked, e0 + 150.0, v

            def distance() -> float:
                n, e, _ = target_at(sim["t_s"])
                return math.hypot(sim["ne"][0] - n, sim["ne"][1] - e)

            await follow_me.start()  # AUTO.FOLLOW_TARGET; MAVSDK sends targets once it shows
            await first(telemetry.subscribe_flight_mode(), lambda m: m.name == "FOLLOW_ME",
                        "FOLLOW_ME in the heartbeat")  # fmt: skip
            while not await follow_me.is_active():
                await asyncio.sleep(0.05)
            first_distance, wall0 = distance(), time.monotonic()
            closest_walking, worst_tracking, track_from = math.inf, 0.0, math.nan
            while sim["t_s"] - t0 < walk_s + stop_s:
                n, e, v = target_at(sim["t_s"])
                lat, lon = lat_lon_of(n, e)
                await follow_me.set_target_location(TargetLocation(lat, lon, 600.0, v, 0.0, 0.0))
                d, since_s = distance(), sim["t_s"] - t0
                if since_s < walk_s:
                    closest_walking = min(closest_walking, d)
                    if math.isnan(track_from) and d < 40.0:
                        track_from = since_s  # approached; 20 s on, it must keep up
                    elif since_s > track_from + 20.0:
                        worst_tracking = max(worst_tracking, d)
                await asyncio.sleep(0.05)
            final, wall_s = distance(), time.monotonic() - wall0
            for w in watchers:
                w.cancel()
            print(f"follow me: {first_distance:.0f} m at the start, within 40 m after "
                  f"{track_from:.0f} s (sim), worst {worst_tracking:.1f} m from 20 s on while it walked, "
                  f"{final:.1f} m after it stopped for {stop_s:.0f} s; {walk_s + stop_s:.0f} s of "
                  f"sim time in {wall_s:.1f} s of wall time")  # fmt: skip
            assert first_distance > 150.0
            assert track_from < walk_s - 30.0, (closest_walking, track_from)
            assert 0.0 < worst_tracking < 30.0  # walk-stop-walk keeps up with a 2 m/s target
            assert final < 30.0  # hovering over the stopped target (GDN_TGT_LIMIT 20 m)

    _run(airship, run)
