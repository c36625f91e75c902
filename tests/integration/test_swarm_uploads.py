"""The live swarm against its own members' bad timing: two uploads at once, a frozen leader.

Two ground stations upload two missions to two airships at once. Both uploads are ACCEPTED (each
airship takes its station's mission); the mesh then orders the two by (version, origin) and the
newer replaces the other everywhere. The station whose mission lost must be told on the airship it
uploaded to: a STATUSTEXT at warning severity naming the airship whose mission won. `airswarm up`
runs the world and the autopilots as processes over a real Zenoh
mesh; the stations are pymavlink connections on the airships' API ports.

The formation leader is frozen (SIGSTOP) while it flies to item 1, and resumed (SIGCONT) once its
successor has gone on to item 2: it must lead on from the swarm's item, and no airship may go back
an item because the lead changed hands (the issue saw the swarm go back in three of three runs).
Every process the test starts is stopped (and a stopped one continued) when it ends, also when it
fails.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mavlink_tap import Tap
from pymavlink import mavutil

pytestmark = [pytest.mark.live, pytest.mark.slow]  # fleets of up: the full set

ROOT = Path(__file__).resolve().parents[2]
HOME = (-22.8184, -47.0647, 600.0)
M = mavutil.mavlink


class Up:
    def __init__(self, base_port: int, pids: dict[int, int]) -> None:
        self.base_port, self.pids = base_port, pids


@pytest.fixture
def swarm(tmp_path, request):
    n = getattr(request, "param", 2)
    base = random.randrange(21000, 39000, 100)
    p = subprocess.Popen(
        [sys.executable, "-m", "airswarm.cli", "up", "--airships", str(n), "--controller", "formation",
         "--speedup", "10", "--json", "--api-base-port", str(base), "--gcs-port", "0",
         "--tcp-base-port", "0", "--state-dir", str(tmp_path / "state")],
        cwd=ROOT, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    up = Up(base, {})
    try:
        lines = [json.loads(p.stdout.readline()) for _ in range(n)]
        up.pids = {line["sysid"]: line["pid"] for line in lines}
        assert sorted(up.pids) == list(range(1, n + 1))
        yield up
    finally:
        for pid in up.pids.values():  # a child the test stopped must be able to stop
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGCONT)
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _items(points_ne_m: list[tuple[float, float]]) -> list:
    lat0, lon0, _ = HOME
    out = []
    for seq, (n, e) in enumerate(points_ne_m):
        lat = lat0 + math.degrees(n / 6_378_137.0)
        lon = lon0 + math.degrees(e / (6_378_137.0 * math.cos(math.radians(lat0))))
        out.append((seq, int(lat * 1e7), int(lon * 1e7)))
    return out


class Station:
    """A ground station on one airship's API port; every STATUSTEXT it hears is kept."""

    def __init__(self, sysid: int, port: int) -> None:
        self.sysid = sysid
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250 + sysid)
        self.texts: list[tuple[int, str]] = []
        assert self.conn.wait_heartbeat(timeout=90) is not None

    def recv(self, types: list[str], timeout_s: float):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None or msg.get_srcSystem() != self.sysid:
                continue
            if msg.get_type() == "STATUSTEXT":
                self.texts.append((msg.severity, msg.text))
            if msg.get_type() in types:
                return msg
        return None

    def upload(self, points_ne_m: list[tuple[float, float]]) -> int:
        """The mission protocol's upload; returns the MISSION_ACK type."""
        items = _items(points_ne_m)
        self.conn.mav.mission_count_send(self.sysid, 1, len(items), M.MAV_MISSION_TYPE_MISSION)
        while True:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 20.0)
            assert msg is not None, "the airship stopped asking for items"
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            seq, lat, lon = items[msg.seq]
            self.conn.mav.mission_item_int_send(
                self.sysid, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                int(seq == 0), 1, 0.0, 20.0, 0.0, math.nan, lat, lon, 150.0, M.MAV_MISSION_TYPE_MISSION,
            )  # fmt: skip

    def mission_count(self) -> int:
        for _ in range(10):
            self.conn.mav.mission_request_list_send(self.sysid, 1, M.MAV_MISSION_TYPE_MISSION)
            msg = self.recv(["MISSION_COUNT"], 1.0)
            if msg is not None:
                return msg.count
        raise AssertionError(f"airship {self.sysid} did not say how many items it holds")

    def close(self) -> None:
        self.conn.close()


def test_the_station_whose_upload_was_superseded_is_told_on_its_airship(swarm):
    stations = {k: Station(k, swarm.base_port + k - 1) for k in (1, 2)}
    try:
        missions = {
            1: [(200.0, 0.0), (200.0, 200.0)],
            2: [(0.0, 300.0), (300.0, 300.0), (300.0, 0.0)],
        }
        acks: dict[int, int] = {}
        threads = [threading.Thread(target=lambda k=k: acks.__setitem__(k, stations[k].upload(missions[k])))
                   for k in (1, 2)]  # fmt: skip
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        assert acks == {1: M.MAV_MISSION_ACCEPTED, 2: M.MAV_MISSION_ACCEPTED}
        deadline = time.monotonic() + 10.0
        told: dict[int, list[str]] = {}
        while time.monotonic() < deadline and not told:
            for k, st in stations.items():
                st.recv([], 0.2)
                told = {k: [t for sev, t in st.texts if "superseded" in t and sev == M.MAV_SEVERITY_WARNING]
                        for k, st in stations.items()}  # fmt: skip
                told = {k: v for k, v in told.items() if v}
        print(f"told: {told}")
        assert len(told) == 1, told  # exactly one station lost
        (loser,) = told
        winner = 3 - loser
        assert (
            f"swarm: upload superseded by airship {winner} ({len(missions[winner])} items)"
            in told[loser][0]
        )
        # the winner's mission is on both airships, downloadable from either
        counts = {k: st.mission_count() for k, st in stations.items()}
        print(f"loser airship {loser}, winner airship {winner}; items held {counts}")
        assert counts == {1: len(missions[winner]), 2: len(missions[winner])}
    finally:
        for st in stations.values():
            st.close()


@pytest.mark.parametrize("swarm", [3], indirect=True)
def test_a_frozen_leader_that_returns_leads_on_from_the_swarms_item(swarm):
    station = Station(1, swarm.base_port)
    try:
        route = [(150.0 * k, 0.0) for k in range(1, 6)]
        assert station.upload(route) == M.MAV_MISSION_ACCEPTED
    finally:
        station.close()
    tap = Tap({k: swarm.base_port + k - 1 for k in (1, 2, 3)})
    try:
        for k in (1, 2, 3):
            tap.wait_for("heartbeat", 60.0, sysid=k)
        tap.send(cmd="start", sysid=1)
        tap.wait_for("mission_current", 60.0, sysid=1, seq=1)  # leading, on its way to item 1
        os.kill(swarm.pids[1], signal.SIGSTOP)
        frozen = time.monotonic()
        ahead = tap.wait_for("mission_current", 120.0, after=frozen, sysid=2, seq=2)
        os.kill(swarm.pids[1], signal.SIGCONT)
        resumed = time.monotonic()
        print(f"froze airship 1 at item 1; airship 2 at item 2 after {ahead['t'] - frozen:.1f} s")
        back = tap.wait_for("mission_current", 30.0, after=resumed, sysid=1)
        time.sleep(5.0)  # the swarm flies on under airship 1 (wall time: what is watched is live)
        after = [e for e in tap.events if e["event"] == "mission_current" and e["t"] >= resumed]
        texts = [e["text"] for e in tap.events if e["event"] == "text" and e["t"] >= resumed]
        print(f"after SIGCONT: items reported {[(e['sysid'], e['seq']) for e in after]}, airship 1 "
              f"back on item {back['seq']} {back['t'] - resumed:.2f} s after; texts {texts}")  # fmt: skip
        assert back["seq"] >= 2
        assert all(e["seq"] >= 2 for e in after), after
        assert any("leading on from the swarm's item 2" in t for t in texts), texts
    finally:
        tap.close()
