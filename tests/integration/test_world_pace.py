"""The world server's pace: sim time at the speed-up, and time lost to a stall stays lost.

A world that fell behind (a slow frame, a machine busy for a moment) must not run faster than its
speed-up afterwards to make the time up: the autopilots and the ground stations see a steady clock,
as with PX4's lockstep SITL.
"""

from __future__ import annotations

import threading
import time

import zenoh

from sim_bridge.world import AirshipStart, World, WorldConfig
from sim_bridge.world_server import PACE_SLACK_S, WorldServer
from swarm.mesh_config import peer_config_with_zenoh_timing

SPEEDUP = 10.0


def test_a_stalled_world_keeps_its_pace_after_the_stall_instead_of_catching_up():
    world = World(WorldConfig(starts=(AirshipStart((0.0, 0.0, -100.0)),), seed=1))
    stall_s = 4 * PACE_SLACK_S
    frames_per_control = 10  # 100 Hz physics, 10 Hz control
    stall_at = 20 * frames_per_control  # 2 s of sim time, 0.2 s of wall time at 10x
    step = world.step

    def slow_step(n):
        if world.frame == stall_at:
            time.sleep(stall_s)  # one frame takes a whole second of wall time
        step(n)

    world.step = slow_step
    stamps: list[tuple[float, float]] = []  # (wall, sim) at each status
    with zenoh.open(peer_config_with_zenoh_timing([], [])) as session:
        server = WorldServer(world, session, "pace-test", SPEEDUP, status=lambda snap: stamps.append(
            (time.monotonic(), snap["t_s"])), status_every_s=0.05)  # fmt: skip
        runner = threading.Thread(target=server.run, kwargs={"max_frames": 80 * frames_per_control})
        wall0 = time.monotonic()
        runner.start()
        runner.join(timeout=30.0)
        wall = time.monotonic() - wall0
        server.stop()
    assert not runner.is_alive()
    assert server.stats.pace_resets == 1
    # 8 s of sim time at 10x is 0.8 s of wall time, plus the stall: never made up
    assert wall >= 0.8 + stall_s - 0.05, wall
    after = [(w, s) for w, s in stamps if s > 3.0]
    (w0, s0), (w1, s1) = after[0], after[-1]
    assert (s1 - s0) / (w1 - w0) < SPEEDUP * 1.1  # after the stall: the speed-up, no faster
