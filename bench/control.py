"""Controller cost and closed-loop batch speed.

* ``control_update_us``: wall time of one ``Autopilot.update`` (guidance, SMC, allocation) for a
  6-DOF airship flying a mission in moderate turbulence, the median over many calls.
* ``batch_rtf_closed_loop_7``: simulated seconds per wall-clock second of the batch host flying seven
  autopilot-controlled 6-DOF airships (the waypoint route, moderate turbulence, 100 Hz physics,
  10 Hz control, telemetry recorded), on one core.
* ``batch_cpu_rtf_closed_loop_7``: the same run's simulated seconds per second of the batch
  process's own CPU time. The batch host is one thread; the two figures side by side say whether
  a slow run waited for a core (wall well below CPU) or got its core and ran slower on it (both
  alike: other work on the same two cores shares their caches and memory bandwidth). Measured at
  load averages of 25 to 28: wall 56-59, CPU 59-60; so the spread of the wall figure from run to
  run (92 and 170 in two runs, 103-118, 45 at a load average above 100) is the machine's other
  work slowing the core, not the scheduler and not the run itself (cProfile: a fifth of the time
  in the compiled world, the rest in the autopilots' Python, guidance and telemetry recording).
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


def batch_rtf(n: int, duration_s: float) -> tuple[float, float]:
    """(sim s per wall s, sim s per CPU s of this process) of the batch host flying n airships."""
    scenario = _fleet(n, duration_s)
    run_scenario(replace(scenario, duration_s=2.0), progress=False)  # compile and load caches
    cpu0 = time.process_time()
    result = run_scenario(scenario, progress=False)
    cpu_s = time.process_time() - cpu0
    return result.real_time_factor, scenario.duration_s / cpu_s


def figures(quick: bool = False) -> dict[str, float]:
    wall_rtf, cpu_rtf = batch_rtf(7, 60.0 if quick else 300.0)
    return {
        "control_update_us": control_update_us(500 if quick else 3000),
        "batch_rtf_closed_loop_7": wall_rtf,
        "batch_cpu_rtf_closed_loop_7": cpu_rtf,
    }
