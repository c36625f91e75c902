"""A ground station in a network namespace: pymavlink on some airships' API ports, as JSON lines.

Run as a script (``python mavlink_tap.py 1:14540 2:14541``, usually under ``ip netns exec``), it
listens where the airships send (``udpin:0.0.0.0:PORT``: loopback for PX4's SITL habit, and the
namespace's own addresses for airships elsewhere with ``--mavlink-host``) and
prints one JSON line per event, stamped with ``time.monotonic()`` (the same clock in every process
of the machine): the first HEARTBEAT of each airship, every STATUSTEXT, every change of
MISSION_CURRENT. It obeys JSON commands on stdin: ``{"cmd": "start", "sysid": K}`` sends
MAV_CMD_MISSION_START to airship K.

Imported, ``Tap`` starts it, collects its events and always kills it.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# --- the tap (runs in the child process) -------------------------------------------------------


def _tap_main(pairs: list[str]) -> int:
    from pymavlink import mavutil

    lock = threading.Lock()

    def emit(event: str, **fields) -> None:
        with lock:
            sys.stdout.write(json.dumps({"event": event, "t": time.monotonic(), **fields}) + "\n")
            sys.stdout.flush()

    outboxes: dict[int, queue.SimpleQueue] = {}

    def serve(sysid: int, port: int) -> None:
        # every interface: airships of this machine send to loopback, others to its address
        conn = mavutil.mavlink_connection(f"udpin:0.0.0.0:{port}", source_system=255)
        outbox = outboxes[sysid]
        heard = False
        current = None
        while True:
            while not outbox.empty():
                cmd = outbox.get()
                if cmd == "start":
                    conn.mav.command_long_send(
                        sysid, 1, mavutil.mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0
                    )
            msg = conn.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_srcSystem() != sysid:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT" and not heard:
                heard = True
                emit("heartbeat", sysid=sysid)
            elif kind == "STATUSTEXT":
                emit("text", sysid=sysid, text=msg.text)
            elif kind == "MISSION_CURRENT" and msg.seq != current:
                current = msg.seq
                emit("mission_current", sysid=sysid, seq=msg.seq)

    for pair in pairs:
        sysid, port = (int(v) for v in pair.split(":"))
        outboxes[sysid] = queue.SimpleQueue()
        threading.Thread(target=serve, args=(sysid, port), daemon=True).start()
    emit("ready")
    for line in sys.stdin:
        cmd = json.loads(line)
        outboxes[cmd["sysid"]].put(cmd["cmd"])
    return 0


# --- the test side -------------------------------------------------------------------------------


class Tap:
    """One tap process; ``close`` kills it (and is safe to call twice)."""

    def __init__(self, ports: dict[int, int], netns: str | None = None) -> None:
        self.events: list[dict] = []
        self._cond = threading.Condition()
        argv = [
            sys.executable,
            str(Path(__file__).resolve()),
            *(f"{k}:{p}" for k, p in ports.items()),
        ]
        if netns is not None:
            argv = ["ip", "netns", "exec", netns, *argv]  # ip execs the command: same pid
        self.proc = subprocess.Popen(
            argv, cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            if line.startswith("{"):
                with self._cond:
                    self.events.append(json.loads(line))
                    self._cond.notify_all()

    def wait_for(self, what: str, timeout_s: float, after: float = 0.0, **match) -> dict:
        """The first event named ``what`` stamped at or after ``after`` whose fields match.

        A ``text`` given in ``match`` matches any STATUSTEXT that contains it.
        """
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for ev in self.events:
                    if ev["event"] == what and ev["t"] >= after and _matches(ev, match):
                        return ev
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
            texts = [(e["sysid"], e["text"]) for e in self.events if e["event"] == "text"]
        raise AssertionError(
            f"no {what} {match} within {timeout_s} s; exit {self.proc.poll()}; "
            f"STATUSTEXTs so far {texts[-15:]}"
        )

    def send(self, **cmd) -> None:
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(timeout=10)
        finally:
            for f in (self.proc.stdin, self.proc.stdout):
                with contextlib.suppress(OSError):
                    f.close()


def _matches(ev: dict, match: dict) -> bool:
    for k, v in match.items():
        if k == "text":
            if v not in ev.get("text", ""):
                return False
        elif ev.get(k) != v:
            return False
    return True


if __name__ == "__main__":
    sys.exit(_tap_main(sys.argv[1:]))
