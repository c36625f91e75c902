"""World and autopilot processes in lockstep over a real Zenoh mesh on loopback.

Children are started with subprocess and always killed at teardown, also when a test fails.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.ports import free_port, free_udp_range

ROOT = Path(__file__).resolve().parents[2]
SPEEDUP = 20.0
STARTUP_S = 150.0  # wall-clock guard on the processes' start (a loaded machine is slow to import)


class Live:
    """The processes of one live world, with the world's status lines collected as they come."""

    def __init__(self, n: int) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.procs: dict[str, subprocess.Popen] = {}
        self.status: list[dict] = []
        self._start(
            "world",
            "world",
            "--airships",
            str(n),
            "--listen",
            self.endpoint,
            "--speedup",
            str(SPEEDUP),
            "--wait-for-autopilots-s",  # lockstep from frame 0: a slow start costs no sim time
            str(STARTUP_S),
        )
        threading.Thread(target=self._read_world, daemon=True).start()
        api = free_udp_range(n)  # not PX4's fixed ports: other tests may fly beside this one
        for k in range(1, n + 1):
            self._start(f"ap{k}", "autopilot", "--sysid", str(k), "--connect", self.endpoint,
                        "--api-port", str(api + k - 1), "--gcs-port", "0")  # fmt: skip

    def _start(self, name: str, *args: str) -> None:
        self.procs[name] = subprocess.Popen(
            [sys.executable, "-m", "airswarm.live", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip

    def _read_world(self) -> None:
        for line in self.procs["world"].stdout:
            if line.startswith("{"):
                self.status.append(json.loads(line)["world"])

    def wait_for(self, predicate, timeout_s: float, what: str) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.status and predicate(self.status[-1]):
                return self.status[-1]
            time.sleep(0.1)
        last = self.status[-1] if self.status else None
        ended = {name: (p.returncode, p.stderr.read()[-1500:])
                 for name, p in self.procs.items() if p.poll() is not None}  # fmt: skip
        raise AssertionError(f"timed out waiting for {what}; last status {last}; "
                             f"processes that ended (exit code, stderr): {ended}")  # fmt: skip

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
        for p in self.procs.values():
            p.wait(timeout=10)


@pytest.fixture
def live():
    worlds: list[Live] = []

    def start(n: int) -> Live:
        worlds.append(Live(n))
        return worlds[-1]

    yield start
    for w in worlds:
        w.close()


@pytest.mark.live
def test_world_and_autopilots_step_in_lockstep_and_a_killed_autopilot_leaves_its_airship_drifting(
    live,
):
    w = live(2)
    first = w.wait_for(lambda s: not s["uncontrolled"] and s["answered"] > 20, STARTUP_S + 30.0,
                       "both autopilots answering")  # fmt: skip
    # held: airship 1 stays near where its HOLD began
    held_from = first["positions_ned_m"][0]
    later = w.wait_for(lambda s: s["t_s"] > first["t_s"] + 60.0, 30.0, "60 s of sim time")
    assert later["frame"] > first["frame"]
    assert abs(later["positions_ned_m"][0][1] - held_from[1]) < 30.0
    assert later["malformed"] == 0

    before = w.status[-1]
    w.procs["ap2"].send_signal(signal.SIGKILL)
    gone = w.wait_for(lambda s: s["uncontrolled"] == [2], 30.0, "the world to see autopilot 2 gone")
    assert gone["t_s"] - before["t_s"] < 60.0  # sim seconds (3 s of wall clock at 20x, unloaded)
    drift = w.wait_for(lambda s: s["t_s"] > gone["t_s"] + 60.0, 30.0, "60 s more of sim time")
    # the world kept stepping, and the uncontrolled airship drifts east with the 3 m/s wind
    assert drift["frame"] > gone["frame"]
    assert drift["positions_ned_m"][1][1] - gone["positions_ned_m"][1][1] > 60.0
    assert abs(drift["positions_ned_m"][0][1] - held_from[1]) < 30.0  # airship 1 is still held

    for name in ("world", "ap1"):
        w.procs[name].send_signal(signal.SIGTERM)
    assert w.procs["world"].wait(timeout=15) == 0
    assert w.procs["ap1"].wait(timeout=15) == 0
