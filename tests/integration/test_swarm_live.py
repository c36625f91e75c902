"""The live swarm: `airswarm up` processes over a real Zenoh mesh, driven by real ground tools.

A mission is uploaded to one airship only, and every airship must hold it and fly it; the formation
leader is SIGKILLed mid-mission and the survivors must finish it under a new leader. Every process a
test starts is stopped when it ends, also when it fails.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

ROOT = Path(__file__).resolve().parents[2]
HOME = (-22.8184, -47.0647, 600.0)


def _plan(path: Path, points_ne_m: list[tuple[float, float]], alt_m: float = 150.0) -> Path:
    """A QGroundControl plan of waypoints at these north/east offsets from home (flat earth)."""
    import math

    lat0, lon0, _ = HOME
    items = []
    for k, (n, e) in enumerate(points_ne_m):
        lat = lat0 + math.degrees(n / 6_378_137.0)
        lon = lon0 + math.degrees(e / (6_378_137.0 * math.cos(math.radians(lat0))))
        items.append({"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": k + 1, "frame": 3,
                      "params": [0, 20.0, 0, None, lat, lon, alt_m], "Altitude": alt_m, "AltitudeMode": 1,
                      "AMSLAltAboveTerrain": None})  # fmt: skip
    plan = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "geoFence": {"circles": [], "polygons": [], "version": 2}, "rallyPoints": {"points": [], "version": 2},
            "mission": {"cruiseSpeed": 7.0, "hoverSpeed": 3.0, "firmwareType": 12, "vehicleType": 7,
                        "globalPlanAltitudeMode": 1, "plannedHomePosition": list(HOME), "version": 2,
                        "items": items}}  # fmt: skip
    path.write_text(json.dumps(plan), encoding="utf-8")
    return path


class Swarm:
    def __init__(self, proc: subprocess.Popen, lines: list[dict], base_port: int, state: Path):
        self.proc, self.lines, self.base_port, self.state = proc, lines, base_port, state

    def pid(self, sysid: int) -> int:
        return next(line["pid"] for line in self.lines if line["sysid"] == sysid)

    def port(self, sysid: int) -> int:
        return self.base_port + sysid - 1


@pytest.fixture
def swarm_up(tmp_path):
    started: list[subprocess.Popen] = []

    def start(n: int, controller: str, speedup: float = 10.0) -> Swarm:
        base = random.randrange(21000, 39000, 100)
        state = tmp_path / "state"
        p = subprocess.Popen(
            [sys.executable, "-m", "airswarm.cli", "up", "--airships", str(n), "--controller", controller,
             "--speedup", str(speedup), "--json", "--api-base-port", str(base), "--gcs-port", "0",
             "--tcp-base-port", "0", "--state-dir", str(state)],
            cwd=ROOT, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        started.append(p)
        lines = [json.loads(p.stdout.readline()) for _ in range(n)]
        return Swarm(p, lines, base, state)

    yield start
    for p in started:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _fly(swarm: Swarm, n: int, plan: Path, timeout_s: float) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gcs_scripts.fly_mission", "--airships", str(n), "--plan", str(plan),
         "--base-port", str(swarm.base_port), "--timeout-s", str(timeout_s), "--upload-to", "2"],
        cwd=ROOT, capture_output=True, text=True, timeout=timeout_s + 120,
    )  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["formation", "boids"])
def test_a_mission_uploaded_by_mavsdk_to_one_airship_is_flown_by_the_swarm(
    swarm_up, tmp_path, controller
):
    n = 3
    swarm = swarm_up(n, controller, speedup=10.0)
    plan = _plan(tmp_path / "route.plan", [(250.0, 0.0), (250.0, 250.0)])
    done = _fly(swarm, n, plan, timeout_s=150.0)
    out = done.stdout
    assert "every airship holds the 2-item mission" in out, out[-3000:]
    assert done.returncode == 0, out[-3000:]
    assert "mission finished on every airship" in out


def _statustexts_until(conn, predicate, timeout_s: float) -> tuple[str | None, list[str]]:
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
        if msg is None:
            continue
        seen.append(msg.text)
        if predicate(msg.text):
            return msg.text, seen
    return None, seen


def _mission_count(conn, target: int, want: int, timeout_s: float) -> int:
    """Ask for the mission count (as a GCS starting a download does) until it is ``want``."""
    count = -1
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and count != want:
        conn.mav.mission_request_list_send(target, 1, 0)
        msg = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=1)
        count = msg.count if msg is not None else count
    conn.mav.mission_ack_send(target, 1, 0, 0)  # end the download here
    return count


def _upload(conn, points_ne_m, target: int) -> None:
    """A MISSION_INT upload with pymavlink, answering the vehicle's MISSION_REQUEST_INTs."""
    import math

    lat0, lon0, _ = HOME
    conn.mav.mission_count_send(target, 1, len(points_ne_m), 0)
    for _ in range(len(points_ne_m)):
        req = conn.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=5)
        assert req is not None, "no MISSION_REQUEST_INT"
        n, e = points_ne_m[req.seq]
        lat = lat0 + math.degrees(n / 6_378_137.0)
        lon = lon0 + math.degrees(e / (6_378_137.0 * math.cos(math.radians(lat0))))
        frame = mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        conn.mav.mission_item_int_send(target, 1, req.seq, frame, 16, 0, 1, 0, 20.0, 0, math.nan,
                                       int(lat * 1e7), int(lon * 1e7), 150.0, 0)  # fmt: skip
    ack = conn.recv_match(type="MISSION_ACK", blocking=True, timeout=5)
    assert ack is not None and ack.type == 0


@pytest.mark.slow
def test_the_formation_leader_killed_mid_mission_the_next_takes_the_lead_and_the_rest_finish(
    swarm_up,
):
    swarm = swarm_up(3, "formation", speedup=10.0)
    conns = {}
    try:
        for k in (1, 2, 3):
            conns[k] = mavutil.mavlink_connection(
                f"udpin:127.0.0.1:{swarm.port(k)}", source_system=255
            )
            assert conns[k].wait_heartbeat(timeout=60) is not None
        _upload(conns[3], [(300.0, 0.0), (300.0, 300.0), (0.0, 300.0)], target=3)
        # replicated over the mesh within a few frames: airship 1 reports the 3 items as its own
        assert _mission_count(conns[1], 1, want=3, timeout_s=10) == 3, "airship 1 never got it"
        conns[1].mav.command_long_send(
            1, 1, mavutil.mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0
        )
        text, seen = _statustexts_until(conns[2], lambda t: "task started" in t, 20)
        assert text is not None, seen
        # let the formation fly the first leg, then kill the leader
        reached = conns[2].recv_match(type="MISSION_CURRENT", condition="MISSION_CURRENT.seq>=1",
                                      blocking=True, timeout=60)  # fmt: skip
        assert reached is not None, "the formation never reached its first item"
        os.kill(swarm.pid(1), signal.SIGKILL)
        killed = time.monotonic()
        text, seen = _statustexts_until(conns[2], lambda t: "leads" in t, 10)
        took_s = time.monotonic() - killed
        assert text is not None and "this airship leads" in text, seen
        assert took_s < 3.0, f"the successor took the lead after {took_s:.2f} s"
        print(f"successor took the lead {took_s * 1000:.0f} ms after the SIGKILL: {text}")
        finished = conns[3].recv_match(type="MISSION_CURRENT", condition="MISSION_CURRENT.seq>=3",
                                       blocking=True, timeout=120)  # fmt: skip
        assert finished is not None, "the survivors did not finish the mission"
    finally:
        for c in conns.values():
            c.close()
