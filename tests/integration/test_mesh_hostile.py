"""A hostile peer on the world's endpoint: well-formed messages with absurd values, or on the wrong key.

The world and its autopilots run as processes (``python -m airswarm.live``) over a real Zenoh mesh on
loopback; the hostile peer is one more real Zenoh session, opened by the test, that joins the
world's endpoint on the default open mesh, as a buggy or compromised member would. Each test shows
that one such message, or a stream of them, is dropped and counted while the real stream goes on:
the world's pace and every autopilot's answers kept. Every process a test starts is killed when it
ends, also when it fails; the hostile session is closed with it.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from sim_bridge import lockstep
from swarm.mesh_config import peer_config_with_zenoh_timing

pytestmark = [pytest.mark.live, pytest.mark.slow]  # processes on real Zenoh: the full set

ROOT = Path(__file__).resolve().parents[2]
SPEEDUP = 10.0


def _free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Live:
    """A world and its autopilots as processes, with the world's status lines as they come
    (each stamped with the test's monotonic clock on arrival)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.procs: dict[str, subprocess.Popen] = {}
        self.status: list[tuple[float, dict]] = []
        self.start_world()
        for k in range(1, n + 1):
            self._start(f"ap{k}", "autopilot", "--sysid", str(k), "--connect", self.endpoint,
                        "--api-port", str(_free_port(socket.SOCK_DGRAM)), "--gcs-port", "0")  # fmt: skip

    def start_world(self) -> None:
        self._start("world", "world", "--airships", str(self.n), "--listen", self.endpoint,
                    "--speedup", str(SPEEDUP))  # fmt: skip
        threading.Thread(target=self._read_world, args=(self.procs["world"],), daemon=True).start()

    def _start(self, name: str, *args: str) -> None:
        self.procs[name] = subprocess.Popen(
            [sys.executable, "-m", "airswarm.live", *args], cwd=ROOT, stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip

    def _read_world(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            if line.startswith("{"):
                self.status.append((time.monotonic(), json.loads(line)["world"]))

    def wait_for(self, predicate, timeout_s: float, what: str) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.status and predicate(self.status[-1][1]):
                return self.status[-1][1]
            time.sleep(0.05)
        last = self.status[-1][1] if self.status else None
        raise AssertionError(f"timed out waiting for {what}; last status {last}")

    def pace(self, since_wall: float) -> float:
        """Sim seconds per wall second over the status lines since ``since_wall``."""
        rows = [(w, s["t_s"]) for w, s in self.status if w >= since_wall]
        (w0, t0), (w1, t1) = rows[0], rows[-1]
        return (t1 - t0) / (w1 - w0)

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
        for p in self.procs.values():
            p.wait(timeout=10)


@pytest.fixture
def live():
    started: list[Live] = []

    def start(n: int) -> Live:
        started.append(Live(n))
        return started[-1]

    yield start
    for w in started:
        w.close()


class Hostile:
    """An extra Zenoh peer on the world's endpoint, keeping the latest payload of each key heard."""

    def __init__(self, endpoint: str, listen_to: str) -> None:
        self._stack = zenoh.open(peer_config_with_zenoh_timing([], [endpoint]))
        self.session = self._stack.__enter__()
        self.latest: dict[str, bytes] = {}
        self._sub = self.session.declare_subscriber(listen_to, self._on)

    def _on(self, sample) -> None:
        self.latest[str(sample.key_expr)] = bytes(sample.payload.to_bytes())

    def wait_latest(self, key: str, timeout_s: float = 10.0) -> bytes:
        deadline = time.monotonic() + timeout_s
        while key not in self.latest:
            assert time.monotonic() < deadline, f"nothing heard on {key}"
            time.sleep(0.01)
        return self.latest[key]

    def close(self) -> None:
        self._sub.undeclare()
        self._stack.__exit__(None, None, None)


@pytest.fixture
def hostile():
    opened: list[Hostile] = []

    def open_(endpoint: str, listen_to: str) -> Hostile:
        opened.append(Hostile(endpoint, listen_to))
        return opened[-1]

    yield open_
    for h in opened:
        h.close()


def _answering(n: int):
    return lambda s: not s["uncontrolled"] and s["answered"] > 20 * n


def test_commands_for_one_airship_on_another_airships_key_are_not_flown(live, hostile):
    """The hostile peer answers every sensor frame of airship 2, at once, with full thrust tilted
    up, but publishes it on airship 1's actuator key. The world flies only what airship 2's own
    autopilot answers on its own key: airship 2 holds its height, and no real answer is late."""
    w = live(2)
    first = w.wait_for(_answering(2), 90.0, "both autopilots answering")
    peer = hostile(w.endpoint, lockstep.sensors_key("default", 2))
    forged_key = lockstep.actuators_key("default", 1)
    climb = [0.0, 0.0, *[30.0] * 4, *[math.pi / 2] * 4]  # elevator, rudder, 4 thrusts, 4 tilts up
    sent = 0
    started = time.monotonic()
    last_frame = None
    while time.monotonic() - started < 8.0:  # 80 s of sim time at 10x
        payload = peer.latest.get(lockstep.sensors_key("default", 2))
        if payload is not None:
            frame = lockstep.decode_sensors(payload).sensors.frame
            if frame != last_frame:
                peer.session.put(forged_key, lockstep.encode_actuators(2, frame, climb))
                last_frame, sent = frame, sent + 1
        time.sleep(0.002)
    stopped_t_s = w.status[-1][1]["t_s"]  # a status line lags up to 1 s: wait for a later one
    after = w.wait_for(lambda s: s["t_s"] > stopped_t_s + 2.0 * SPEEDUP, 30.0, "a status after")
    down0, down1 = first["positions_ned_m"][1][2], after["positions_ned_m"][1][2]
    print(f"forged {sent}, wrong_key {after['wrong_key']}, airship 2 height change "
          f"{down0 - down1:+.2f} m, timeouts {after['timeouts'] - first['timeouts']}")  # fmt: skip
    assert sent > 100
    assert after["wrong_key"] >= sent * 0.9  # (a few may still be on the way)
    assert abs(down1 - down0) < 5.0, (down0, down1)  # the issue saw 16-39 m of climb
    assert after["timeouts"] - first["timeouts"] < 10


def test_one_sensor_frame_from_the_future_stops_no_autopilot(live, hostile):
    """One copy of airship 1's sensor frame numbered 2^64-1, and one stamped 1e15 s: the autopilot
    drops both and answers every real frame; the world keeps its pace (the issue: 0.13-0.15x of 3x
    after one such frame, and the airship no longer answered)."""
    w = live(1)
    w.wait_for(_answering(1), 90.0, "the autopilot answering")
    peer = hostile(w.endpoint, lockstep.sensors_key("default", 1))
    real = bytearray(peer.wait_latest(lockstep.sensors_key("default", 1)))
    wall_before = time.monotonic()
    time.sleep(3.0)
    pace_before = w.pace(wall_before)
    before = w.status[-1][1]
    numbered = bytearray(real)
    struct.pack_into("<Q", numbered, 16, 2**64 - 1)  # magic 4, sysid 4, epoch 8, then the frame
    stamped = bytearray(real)
    struct.pack_into("<d", stamped, 24, 1.0e15)  # ... the frame 8, then t_s
    peer.session.put(lockstep.sensors_key("default", 1), bytes(numbered))
    peer.session.put(lockstep.sensors_key("default", 1), bytes(stamped))
    wall_after = time.monotonic()
    time.sleep(5.0)
    pace_after = w.pace(wall_after)
    after = w.status[-1][1]
    print(f"pace {pace_before:.2f}x before, {pace_after:.2f}x after; timeouts "
          f"{after['timeouts'] - before['timeouts']}, answered {after['answered'] - before['answered']}")  # fmt: skip
    assert pace_after > 0.7 * pace_before
    assert after["timeouts"] - before["timeouts"] <= 2  # at most the frames the forged ones took
    assert after["answered"] - before["answered"] > 0.5 * 5.0 * SPEEDUP * 10


def test_an_autopilot_follows_a_restarted_world_on_the_same_endpoint(live):
    """The world process is killed and another started on the same endpoint; its frames count from
    0 again under a new epoch, and the running autopilot answers them."""
    w = live(1)
    w.wait_for(_answering(1), 90.0, "the autopilot answering the first world")
    old = w.procs.pop("world")
    old.send_signal(signal.SIGKILL)
    old.wait(timeout=10)
    w.procs["old-world"] = old
    w.status.clear()
    restarted = time.monotonic()
    w.start_world()
    s = w.wait_for(lambda s: not s["uncontrolled"] and s["answered"] > 20, 60.0,
                   "the autopilot answering the restarted world")  # fmt: skip
    first_status = w.status[0][0]
    print(f"restarted world answered: {s['answered']} answers by sim {s['t_s']} s, "
          f"{time.monotonic() - restarted:.2f} s after the restart, timeouts {s['timeouts']}")  # fmt: skip
    later = w.wait_for(lambda x: x["t_s"] > s["t_s"] + 20.0, 30.0, "20 s more of sim time")
    assert later["timeouts"] - s["timeouts"] <= 1
    assert later["answered"] - s["answered"] >= 190
    assert first_status >= restarted
