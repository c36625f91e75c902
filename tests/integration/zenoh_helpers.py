"""Helpers for the Zenoh mesh tests: a mesh agent process, its driver, and a network-namespace lab.

Run as a script, this file is the agent: it opens one session from ``MeshOptions`` given as JSON
(built by ``swarm.mesh_config.build_config``, the project's own code path), optionally holds a
liveliness token, subscribes to a key and watches liveliness tokens, prints one JSON line per event
(with ``time.monotonic()``, which all processes of the machine share) and obeys JSON commands on
stdin. It is started with subprocess (fork + exec before any session exists), never forked.

Imported, it gives the test side: ``Agent`` (start, read events, send commands, always kill) and
``NetnsLab`` (a hub namespace and spokes joined by veth pairs, deleted again at teardown).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:  # the agent runs as a script from this directory
    sys.path.insert(0, str(ROOT))

from swarm.mesh_config import (  # noqa: E402
    MeshOptions,
    MeshSecurity,
    SwarmAccessPolicy,
    TlsFiles,
    UserPassword,
)
from tests.ports import free_port  # noqa: E402, F401  (the tests import it from here too)

# --- options across a process boundary -------------------------------------------------------


def options_to_json(options: MeshOptions) -> str:
    return json.dumps(dataclasses.asdict(options))


def options_from_json(text: str) -> MeshOptions:
    d = json.loads(text)
    sec = d.pop("security")
    if sec is not None:
        creds, tls, access = sec["credentials"], sec["tls"], sec["access"]
        sec = MeshSecurity(
            credentials=UserPassword(**creds) if creds else None,
            dictionary_file=sec["dictionary_file"],
            tls=TlsFiles(**tls) if tls else None,
            access=SwarmAccessPolicy(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in access.items()}
            )
            if access
            else None,
        )
    return MeshOptions(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}, security=sec
    )


# --- the agent (runs in the child process) --------------------------------------------------


def _agent_main(spec: dict) -> int:
    import zenoh

    from swarm.mesh_config import build_config

    lock = threading.Lock()

    def emit(event: str, **fields) -> None:
        line = json.dumps({"event": event, "t": time.monotonic(), **fields})
        with lock:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()

    options = options_from_json(spec["options"])
    try:
        session = zenoh.open(build_config(options))
    except Exception as e:  # the refusal is what some tests wait for
        emit("open_failed", error=str(e))
        return 3
    with session:
        keep = []  # every token and subscriber stays referenced, or it is undeclared at once
        if spec.get("watch"):

            def on_live(s) -> None:
                alive = s.kind == zenoh.SampleKind.PUT
                emit("alive" if alive else "gone", key=str(s.key_expr))

            keep.append(
                session.liveliness().declare_subscriber(spec["watch"], on_live, history=True)
            )
        if spec.get("subscribe"):

            def on_sample(s) -> None:
                emit("sample", key=str(s.key_expr), payload=s.payload.to_string())

            keep.append(session.declare_subscriber(spec["subscribe"], on_sample))
        if spec.get("token"):
            keep.append(session.liveliness().declare_token(spec["token"]))
        emit("ready", zid=str(session.info.zid()))
        for line in sys.stdin:
            cmd = json.loads(line)
            if cmd["cmd"] == "put":
                session.put(cmd["key"], cmd["payload"])
            elif cmd["cmd"] == "token":
                keep.append(session.liveliness().declare_token(cmd["key"]))
            elif cmd["cmd"] == "quit":
                break
            emit("done", cmd=cmd["cmd"])
    return 0


# --- the test side ---------------------------------------------------------------------------


class Agent:
    """One agent process; ``close`` kills it (and is safe to call twice)."""

    def __init__(
        self,
        name: str,
        options: MeshOptions,
        *,
        token: str | None = None,
        subscribe: str | None = None,
        watch: str | None = None,
        netns: str | None = None,
    ) -> None:
        self.name = name
        self.events: list[dict] = []
        self._cond = threading.Condition()
        spec = {
            "options": options_to_json(options),
            "token": token,
            "subscribe": subscribe,
            "watch": watch,
        }
        argv = [sys.executable, str(Path(__file__).resolve()), json.dumps(spec)]
        if netns is not None:
            argv = ["ip", "netns", "exec", netns, *argv]  # ip execs the command: same pid
        self.proc = subprocess.Popen(
            argv,
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(ROOT)},
        )
        self._stderr: queue.SimpleQueue[str] = queue.SimpleQueue()
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._read_stderr, daemon=True).start()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def _read(self) -> None:
        for line in self.proc.stdout:
            if line.startswith("{"):
                with self._cond:
                    self.events.append(json.loads(line))
                    self._cond.notify_all()

    def _read_stderr(self) -> None:
        for line in self.proc.stderr:
            self._stderr.put(line)

    def stderr_tail(self) -> str:
        lines = []
        while not self._stderr.empty():
            lines.append(self._stderr.get())
        return "".join(lines[-30:])

    def wait_for(self, what: str, timeout_s: float, since: int = 0, **match) -> dict:
        """The first event (from index ``since``) named ``what`` whose fields equal ``match``."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for ev in self.events[since:]:
                    if ev["event"] == what and all(ev.get(k) == v for k, v in match.items()):
                        return ev
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
        raise AssertionError(
            f"{self.name}: no {what} {match} within {timeout_s} s; events {self.events[-10:]}; "
            f"exit {self.proc.poll()}; stderr {self.stderr_tail()}"
        )

    def find(self, what: str, since: int = 0, **match) -> list[dict]:
        with self._cond:
            return [
                ev
                for ev in self.events[since:]
                if ev["event"] == what and all(ev.get(k) == v for k, v in match.items())
            ]

    def mark(self) -> int:
        with self._cond:
            return len(self.events)

    def send(self, **cmd) -> None:
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(timeout=10)  # raises, and so reports, a child that will not die
        finally:
            for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
                with contextlib.suppress(OSError):
                    f.close()


def netns_unusable_reason() -> str | None:
    """Why namespace tests cannot run here, or None."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "iproute2 (`ip`) not installed"
    probe = f"aswprobe{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f"`ip netns add` fails: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def log_rows(path: Path, start: int = 0) -> list[dict]:
    """A swarm log's complete rows from row ``start`` (the agent flushes once a second)."""
    with path.open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return rows[start:-1]  # the last line may be half written


def logged_between(path: Path, t0_s: float, t1_s: float = math.inf) -> list[dict]:
    """A swarm log's complete rows whose sim time ``t_s`` lies in [t0_s, t1_s]."""
    return [r for r in log_rows(path) if t0_s <= float(r["t_s"]) <= t1_s]


def wait_logged(paths, t_s: float, timeout_s: float) -> None:
    """Until every swarm log holds a complete row at sim time ``t_s`` or later (the agents flush
    once a wall second); ``timeout_s`` of wall time is only a guard."""
    deadline = time.monotonic() + timeout_s
    while True:
        last = {}
        for path in paths:
            rows = log_rows(path) if path.exists() else []
            last[path.name] = float(rows[-1]["t_s"]) if rows else None
        if all(v is not None and v >= t_s for v in last.values()):
            return
        if time.monotonic() > deadline:
            raise AssertionError(
                f"swarm logs not at {t_s} s of sim time within {timeout_s} s: {last}"
            )
        time.sleep(0.2)


class WorldClock:
    """The sim time a world process reports: its stdout, in a log file, carries one JSON status
    line (``{"world": {"t_s": ...}}``) per wall second. Tests wait on it, so a loaded machine makes
    them slower instead of failing them; the wall-clock timeouts are only guards."""

    def __init__(self, log_path: Path) -> None:
        self.path = log_path

    def last_s(self) -> float | None:
        """The sim time of the last status line, or None before the first."""
        last = None
        try:
            text = self.path.read_text(encoding="utf-8", errors="replace")
        except FileNotFoundError:
            return None
        for line in text.splitlines():
            if line.startswith('{"world"'):
                with contextlib.suppress(ValueError, KeyError, TypeError):
                    last = float(json.loads(line)["world"]["t_s"])
        return last

    def now_s(self, timeout_s: float = 15.0) -> float:
        """The sim time of the first status line printed after this call: at least the sim time
        at the call (the last line already printed may be one status period old)."""
        before = self.last_s()
        return self.wait_until(-math.inf if before is None else math.nextafter(before, math.inf),
                               timeout_s, "a new world status line")  # fmt: skip

    def wait_until(self, t_s: float, timeout_s: float, what: str = "") -> float:
        """Until the world's sim time reaches ``t_s``; the time it reads then."""
        deadline = time.monotonic() + timeout_s
        while True:
            now = self.last_s()
            if now is not None and now >= t_s:
                return now
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"{what or 'sim time'}: the world at {now} s, not {t_s:.1f} s, after {timeout_s} s "
                    f"of wall time; log tail {self.path.read_text(errors='replace')[-1500:]!r}"
                )
            time.sleep(0.1)


class NetnsLab:
    """A hub namespace and spokes, spoke X at 10.77.X.2/24, the hub at 10.77.X.1 on its veth.

    ``route_between_spokes`` turns the hub into an IP router, as between machines on a network.

    Names carry the pid, so parallel runs do not meet; ``close`` deletes every namespace made,
    which also removes their veth pairs.
    """

    def __init__(self, spokes: int) -> None:
        tag = f"az{os.getpid()}"
        self.hub = f"{tag}hub"
        self.spokes = [f"{tag}n{i}" for i in range(1, spokes + 1)]
        self.made: list[str] = []
        try:
            for ns in (self.hub, *self.spokes):
                self._ip("netns", "add", ns)
                self.made.append(ns)
                self._ip("-n", ns, "link", "set", "lo", "up")
            for i, ns in enumerate(self.spokes, start=1):
                spoke_if, hub_if = self.spoke_if(i), f"{tag}h{i}"
                self._ip(
                    "link",
                    "add",
                    spoke_if,
                    "netns",
                    ns,
                    "type",
                    "veth",
                    "peer",
                    "name",
                    hub_if,
                    "netns",
                    self.hub,
                )
                self._ip("-n", ns, "addr", "add", f"10.77.{i}.2/24", "dev", spoke_if)
                self._ip("-n", self.hub, "addr", "add", f"10.77.{i}.1/24", "dev", hub_if)
                self._ip("-n", ns, "link", "set", spoke_if, "up")
                self._ip("-n", self.hub, "link", "set", hub_if, "up")
        except BaseException:
            self.close()
            raise

    def spoke_if(self, i: int) -> str:
        return f"az{os.getpid()}s{i}"

    @staticmethod
    def hub_addr(i: int) -> str:
        return f"10.77.{i}.1"

    @staticmethod
    def spoke_addr(i: int) -> str:
        return f"10.77.{i}.2"

    def route_between_spokes(self) -> None:
        """Make the hub an IP router, so each spoke reaches every other spoke's address.

        Only the namespaces of this lab change (the hub's own ``ip_forward``, a route in each
        spoke); the host's interfaces and sysctls are never touched.
        """
        r = subprocess.run(["ip", "netns", "exec", self.hub, "sysctl", "-qw",
                            "net.ipv4.ip_forward=1"], capture_output=True, text=True)  # fmt: skip
        if r.returncode != 0:
            raise RuntimeError(f"ip_forward in {self.hub}: {r.stderr.strip()}")
        for i, ns in enumerate(self.spokes, start=1):
            self._ip("-n", ns, "route", "add", "10.77.0.0/16", "via", self.hub_addr(i))

    def set_link(self, i: int, up: bool) -> None:
        self._ip("-n", self.spokes[i - 1], "link", "set", self.spoke_if(i), "up" if up else "down")

    @staticmethod
    def _ip(*args: str) -> None:
        r = subprocess.run(["ip", *args], capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")

    def close(self) -> None:
        for ns in reversed(self.made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self.made.clear()


if __name__ == "__main__":
    sys.exit(_agent_main(json.loads(sys.argv[1])))
