"""Controller cost and closed-loop batch speed.

* ``control_update_us``: wall time of one ``Autopilot.update`` (guidance, SMC, allocation) for a
  6-DOF airship flying a mission in moderate turbulence, the median over many calls.
* ``batch_rtf_closed_loop_7``: simulated seconds per wall-clock second of the batch host flying seven
  autopilot-controlled 6-DOF airships (the waypoint route, moderate turbulence, 100 Hz physics,
  10 Hz control, telemetry recorded), on one core.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import replace
from pathlib import Path

from airswarm.batch import run_scenario
from airswarm.scenario import AirshipSpec, load_scenario
from autopilot.core import Autopilot, FlightMode, Measurement
from autopilot.trim import load_trim_table
from sim_bridge.world import AirshipStart, World

ROUTE = Path(__file__).resolve().parents[1] / "scenarios" / "waypoint_route.toml"


def _fleet(n: int, duration_s: float):
    s = load_scenario(ROUTE)
    airships = tuple(
        AirshipSpec(
            k + 1,
            "member",
            AirshipStart((0.0, 60.0 * k, -150.0 - 10.0 * k), 0.0, 0.0),
            (),
            "mission",
        )
        for k in range(n)
    )
    return replace(s, airships=airships, duration_s=duration_s, name=f"bench-{n}")


def control_update_us(calls: int) -> float:
    scenario = _fleet(1, 1.0)
    world = World(scenario.world_config())
    ap = Autopilot(world.params, load_trim_table(world.params))
    ap.set_mission(scenario.mission)
    ap.set_mode(FlightMode.MISSION)
    samples = []
    for _ in range(calls):
        m = Measurement.from_sensors(world.sensors(0))
        t0 = time.perf_counter()
        out = ap.update(m, 0.1)
        samples.append(time.perf_counter() - t0)
        world.command(0, out.command.to_array())
        world.step(10)
    return statistics.median(samples) * 1e6


def batch_rtf(n: int, duration_s: float) -> float:
    scenario = _fleet(n, duration_s)
    run_scenario(replace(scenario, duration_s=2.0), progress=False)  # compile and load caches
    result = run_scenario(scenario, progress=False)
    return result.real_time_factor


def figures(quick: bool = False) -> dict[str, float]:
    return {
        "control_update_us": control_update_us(500 if quick else 3000),
        "batch_rtf_closed_loop_7": batch_rtf(7, 60.0 if quick else 300.0),
    }
