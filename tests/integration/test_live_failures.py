"""Failure injection on a live airship from MAVSDK 4.x's failure plugin, as on PX4's SITL.

Refused until SYS_FAILURE_EN is 1; then every thruster off takes the airship's airspeed away (it
drifts with the wind) and OK gives it back; one thruster off leaves it flying on three; what is
not emulated (a GPS failure) is UNSUPPORTED. The world runs 20 times faster than the wall clock;
every wait is on what telemetry shows, with a wall-clock guard. Both processes are stopped when
the test ends, also when it fails. The airspeeds measured are printed (run with ``-s``).
"""

from __future__ import annotations

import asyncio

import pytest
from live_px4 import first, lat_lon_of, live_airship, mavsdk_system

pytestmark = pytest.mark.live  # real world and autopilot processes

SPEEDUP = 20.0
CRUISE_MPS = 6.0  # GDN_CRUISE_SPD's default: a goto is flown at this airspeed
NO_THRUST_MPS = 1.0  # with no thrust the airship is carried by the wind, at about 0 airspeed


@pytest.mark.slow
def test_mavsdk_failure_plugin_stops_and_restarts_the_thrusters(tmp_path):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.failure import (
        FailureAsync,
        FailureError,
        FailureResult,
        FailureType,
        FailureUnit,
    )
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    motor = FailureUnit.SYSTEM_MOTOR

    async def run(api_port: int) -> dict[str, float]:
        async with mavsdk_system(api_port) as system:
            action, failure = ActionAsync(system), FailureAsync(system)
            param, telemetry = ParamAsync(system), TelemetryAsync(system)

            def airspeed():
                return telemetry.subscribe_fixedwing_metrics()

            with pytest.raises(FailureError) as refused:
                await failure.inject(motor, FailureType.OFF, 0)
            assert refused.value.result == FailureResult.DENIED  # SYS_FAILURE_EN is 0

            await param.set_param_float("SYS_FAILURE_EN", 1.0)
            with pytest.raises(FailureError) as unsupported:
                await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
            assert unsupported.value.result == FailureResult.UNSUPPORTED

            lat, lon = lat_lon_of(3000.0, 0.0)
            here = await first(telemetry.subscribe_position(), lambda p: True, "a position")
            await action.goto_location(lat, lon, here.absolute_altitude_m, 0.0)
            seen = {}
            cruising = await first(airspeed(), lambda f: f.airspeed_m_s > CRUISE_MPS - 1.5,
                                   "the goto's cruise airspeed")  # fmt: skip
            seen["cruise"] = cruising.airspeed_m_s

            await failure.inject(motor, FailureType.OFF, 0)
            drifting = await first(airspeed(), lambda f: f.airspeed_m_s < NO_THRUST_MPS,
                                   "the airspeed lost with every thruster off")  # fmt: skip
            seen["all off"] = drifting.airspeed_m_s

            await failure.inject(motor, FailureType.OK, 0)
            back = await first(airspeed(), lambda f: f.airspeed_m_s > CRUISE_MPS - 1.5,
                               "the cruise airspeed again after OK")  # fmt: skip
            seen["after ok"] = back.airspeed_m_s

            await failure.inject(motor, FailureType.OFF, 1)  # three thrusters fly on
            await asyncio.sleep(1.0)  # 20 s of sim time
            three = await first(airspeed(), lambda f: True, "an airspeed on three thrusters")
            seen["thruster 1 off"] = three.airspeed_m_s
            assert three.airspeed_m_s > CRUISE_MPS - 2.5, seen
            return seen

    with live_airship(tmp_path, SPEEDUP) as airship:
        try:
            seen = asyncio.run(run(airship.api_port))
        except BaseException:
            print(airship.logs())
            raise
    print("\n[live failures] airspeed (m/s): " + ", ".join(f"{k} {v:.1f}" for k, v in seen.items()))


SCENARIO_FAULTS = """\
[scenario]
name = "faults"
duration_s = 3600.0
controller = "autopilot"

[[airship]]
alt_m = 150.0

[[fault]]
kind = "thruster_off"
t_s = 120.0
sysid = 1
instance = 2
duration_s = 40.0

[[fault]]
kind = "kill"
t_s = 240.0
sysid = 1
"""


@pytest.mark.slow
def test_a_scenarios_faults_are_given_by_the_live_autopilot_on_sim_time(tmp_path):
    """The same [[fault]] table the batch host runs: the autopilot process fails its own thruster,
    clears it, and dies at the kill's sim time as if SIGKILLed."""
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    scenario = tmp_path / "faults.toml"
    scenario.write_text(SCENARIO_FAULTS, encoding="utf-8")

    async def run(api_port: int) -> list[tuple[float, str]]:
        async with mavsdk_system(api_port) as system:
            telemetry, texts = TelemetryAsync(system), []
            sim_s = [float("nan")]  # the airship's clock: ATTITUDE_QUATERNION's time_boot_ms

            async def clock():
                async for q in telemetry.subscribe_attitude_quaternion():
                    sim_s[0] = q.timestamp_us * 1e-6

            async def failures():
                async for status in telemetry.subscribe_status_text():
                    if "failure injection" in status.text:
                        texts.append((sim_s[0], status.text))
                        if "nothing failed" in status.text:
                            return

            ticking = asyncio.ensure_future(clock())
            try:
                await asyncio.wait_for(failures(), 60.0)
            finally:
                ticking.cancel()
            return texts

    with live_airship(tmp_path, SPEEDUP, "--scenario", str(scenario)) as airship:
        try:
            texts = asyncio.run(run(airship.api_port))
            autopilot = airship.procs[1]
            assert autopilot.wait(timeout=60) == -9  # the kill at 240 s of sim time
        except BaseException:
            print(airship.logs())
            raise
    assert [t for _, t in texts] == [
        "failure injection: thruster 2 off",
        "failure injection: nothing failed",
    ]
    (on_s, _), (off_s, _) = texts
    print(f"\n[live scenario faults] thruster 2 off from {on_s:.1f} to {off_s:.1f} s of sim time "
          "(120 to 160 asked); the autopilot died of its kill")  # fmt: skip
    # the sim time of the last attitude before each text: telemetry at 10 Hz of sim time
    assert on_s == pytest.approx(120.0, abs=0.5) and off_s == pytest.approx(160.0, abs=0.5)
