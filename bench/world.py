"""World real-time factor: simulated seconds per wall-clock second, 6-DOF model at 100 Hz.

The world flies N airships in moderate Dryden turbulence with a 3 m/s mean wind, open loop at
cruise thrust; the first call compiles (and caches) the kernels and is not timed.
"""

from __future__ import annotations

import time

import numpy as np

from sim_bridge.world import AirshipModel, AirshipStart, World, WorldConfig

PHYSICS_RATE_HZ = 100.0
CONTROL_RATE_HZ = 10.0  # the world is stepped in chunks of 10 frames, as the batch loop does


def _world(n: int) -> World:
    starts = tuple(
        AirshipStart(p_ned_m=(60.0 * i, 0.0, -100.0), airspeed_mps=5.0) for i in range(n)
    )
    w = World(WorldConfig(starts=starts, model=AirshipModel.SIX_DOF, dt_s=1.0 / PHYSICS_RATE_HZ,
                          mean_wind_ned_mps=(0.0, 3.0, 0.0), w20_mps=15.4, seed=1))  # fmt: skip
    cmd = np.zeros(10)
    cmd[2:6] = 4.0
    for i in range(n):
        w.command(i, cmd)
    return w


def real_time_factor(n: int, sim_s: float) -> float:
    w = _world(n)
    chunk = round(PHYSICS_RATE_HZ / CONTROL_RATE_HZ)
    w.step(chunk)  # compile or load the cached kernels
    steps = round(sim_s * CONTROL_RATE_HZ)
    t0 = time.perf_counter()
    for _ in range(steps):
        w.step(chunk)
    wall = time.perf_counter() - t0
    return steps * chunk / PHYSICS_RATE_HZ / wall


def figures(quick: bool = False) -> dict[str, float]:
    scale = 0.25 if quick else 1.0
    return {
        "world_rtf_6dof_7": real_time_factor(7, 600.0 * scale),
        "world_rtf_6dof_100": real_time_factor(100, 60.0 * scale),
    }
