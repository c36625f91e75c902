"""Live figures: processes and sockets, measured from outside as a ground station would.

* ``command_rtt_ms``: COMMAND_LONG to COMMAND_ACK round trip on an airship's API port (median).
* ``autopilot_cpu_pct_realtime``: CPU time per autopilot process over wall time, at real time, in
  percent of one core (mean over three airships).
* ``max_airships_realtime``: the largest fleet (of 5, 10, 15, 20, 25) whose sim clock, read from
  GLOBAL_POSITION_INT.time_boot_ms, keeps at least 95 % of the wall clock (full runs only).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pymavlink import mavutil

ROOT = Path(__file__).resolve().parents[1]
TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def _free_udp_base(n: int) -> int:
    for base in range(30000, 60000, 101):
        socks = []
        try:
            for k in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind(("127.0.0.1", base + k))
                socks.append(s)
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free port range")


class Fleet:
    """``airswarm up`` with n airships, and the pids it reports; always stopped."""

    def __init__(self, n: int, state_dir: str) -> None:
        self.base = _free_udp_base(n)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "airswarm.cli", "up", "--airships", str(n), "--json", "--api-base-port",
             str(self.base), "--gcs-port", "0", "--tcp-base-port", "0", "--state-dir", state_dir],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        self.pids = [json.loads(self.proc.stdout.readline())["pid"] for _ in range(n)]

    def link(self, sysid: int = 1):
        c = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{self.base + sysid - 1}", source_system=250
        )
        if c.wait_heartbeat(timeout=60) is None:
            raise RuntimeError("no heartbeat from the fleet")
        return c

    def close(self) -> None:
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S  # utime + stime


def _sim_rate(link, wall_s: float) -> float:
    """Sim seconds per wall second over wall_s, from the airship's own time_boot_ms."""
    first = link.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=10)
    t0 = time.monotonic()
    last = first
    while time.monotonic() - t0 < wall_s:
        msg = link.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        if msg is not None:
            last = msg
    return (last.time_boot_ms - first.time_boot_ms) / 1000.0 / (time.monotonic() - t0)


def figures(quick: bool = False) -> dict[str, float]:
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as state:
        fleet = Fleet(3, state)
        try:
            link = fleet.link(1)
            link.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=10)  # running
            rtts = []
            for _ in range(20 if quick else 100):
                t0 = time.perf_counter()
                link.mav.command_long_send(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0)
                if link.recv_match(type="COMMAND_ACK", blocking=True, timeout=2) is not None:
                    rtts.append(time.perf_counter() - t0)
            out["command_rtt_ms"] = statistics.median(rtts) * 1000.0
            cpu0 = [_cpu_s(p) for p in fleet.pids]
            wall = 3.0 if quick else 10.0
            time.sleep(wall)
            out["autopilot_cpu_pct_realtime"] = 100.0 * statistics.mean(
                (_cpu_s(p) - c) / wall for p, c in zip(fleet.pids, cpu0, strict=True)
            )
            link.close()
        finally:
            fleet.close()
        if not quick:
            kept = 0
            for n in (5, 10, 15, 20, 25):
                fleet = Fleet(n, state)
                try:
                    link = fleet.link(1)
                    rate = _sim_rate(link, 10.0)
                    link.close()
                finally:
                    fleet.close()
                if rate < 0.95:
                    break
                kept = n
            out["max_airships_realtime"] = float(kept)
    return out
