"""``airswarm sites``: one fleet split over network namespaces, each a site with its own router.

What several machines do, on one (docs/sites.md has the layout, and how it maps onto three machines
and onto docker/compose.yaml):

* **A hub namespace** holds the world, a Zenoh router linked to it, and the ground station. Each
  **site** (A, B, C, ...) is a namespace joined to the hub by a veth of its own, site i at
  NET.i.2/24 and the hub at NET.i.1 on that veth; the hub routes IP between the sites (its own
  ``ip_forward`` only). Nothing of the host's network changes: every interface made lives in a
  namespace made here, and goes with it.
* **Each site runs a router** (``python -m airswarm.live router``) that dials the hub's router and
  every site router started before it, **and its airships** (a contiguous block of system ids,
  100 over 3 sites: 34, 33, 33), each autopilot a Zenoh client of its own site's router only
  (``--mode client``): one link per autopilot, the world's frames and the swarm's messages both.
  Between sites, one copy of each message crosses, router to router.
* **The ground station** (``gcs_scripts/fly_mission.py``, MAVSDK) runs in the hub, where every
  autopilot sends its MAVLink (``--mavlink-host``, the hub's address on its site's veth). It
  connects to the first airship of each site, uploads the plan to airship 1 only (the swarm
  replicates it), starts it there, and watches those airships to the end; every airship's own view
  (its swarm log) is read for the progress lines and the summary.

Every process and namespace is removed when the command ends, whatever ends it (the mission's
end, Ctrl-C, SIGTERM, a failure); if the command itself is SIGKILLed its processes end with it
(Linux's parent-death signal) and the next run deletes the namespaces a dead run left behind.
Network namespaces need root.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import math
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from airswarm.live import PARENT_PID_ENV, READY_EVENT, autopilot_argv
from airswarm.up import UpError, _answers_mavlink, stop_on_signals, stop_processes, warm_up

ROUTER_PORT = 7460  # `python -m airswarm.live router`'s default
WORLD_ENDPOINT = "tcp/127.0.0.1:7447"  # the world, reached by the hub's router only
API_BASE_PORT = 14540  # airship k's MAVLink goes to the hub's 14540 + k - 1 (MAVSDK's habit)
DEFAULT_NET = "10.79"  # site i at 10.79.i.2; other labs here use 10.77 and 10.78
NS_PREFIX = "asw"  # asw{pid}hub, asw{pid}s{i}: a dead run's namespaces are found by the pid
PROGRESS_S = 10.0  # wall seconds between two progress lines
JOINED_M = 20.0  # a follower this close to its slot counts as in formation
CLONE_NEWNET = 0x40000000  # linux/sched.h


class SitesError(UpError):
    """What keeps the sites from starting or flying, in one sentence."""


def split(airships: int, sites: int) -> list[range]:
    """Contiguous blocks of system ids, the first sites one larger when it does not divide."""
    size, extra = divmod(airships, sites)
    blocks, first = [], 1
    for i in range(sites):
        n = size + (1 if i < extra else 0)
        blocks.append(range(first, first + n))
        first += n
    return blocks


def site_name(i: int) -> str:
    """Site 1 is A, 2 is B, ... (then S27, S28, ...)."""
    return chr(ord("A") + i - 1) if i <= 26 else f"S{i}"


# --- the namespaces ---------------------------------------------------------------------------


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise SitesError(f"ip {' '.join(args)}: {r.stderr.strip()}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def delete_stale_namespaces() -> list[str]:
    """Delete the namespaces of runs of this command that died without cleaning up (SIGKILL)."""
    r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    gone = []
    for line in r.stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        m = re.fullmatch(rf"{NS_PREFIX}(\d+)(hub|s\d+)", name)
        if m and not _pid_alive(int(m.group(1))):
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
            gone.append(name)
    return gone


class Namespaces:
    """The hub and the sites, with their veths and routes; ``close`` deletes them all."""

    def __init__(self, sites: int, net: str = DEFAULT_NET) -> None:
        tag = f"{NS_PREFIX}{os.getpid()}"
        self.net = net
        self.hub = f"{tag}hub"
        self.sites = [f"{tag}s{i}" for i in range(1, sites + 1)]
        self.made: list[str] = []
        try:
            for ns in (self.hub, *self.sites):
                _ip("netns", "add", ns)
                self.made.append(ns)
                _ip("-n", ns, "link", "set", "lo", "up")
            for i, ns in enumerate(self.sites, start=1):
                site_if, hub_if = f"{tag}s{i}", f"{tag}h{i}"  # made inside the namespaces
                _ip("link", "add", site_if, "netns", ns, "type", "veth",
                    "peer", "name", hub_if, "netns", self.hub)  # fmt: skip
                _ip("-n", ns, "addr", "add", f"{self.site_addr(i)}/24", "dev", site_if)
                _ip("-n", self.hub, "addr", "add", f"{self.hub_addr(i)}/24", "dev", hub_if)
                _ip("-n", ns, "link", "set", site_if, "up")
                _ip("-n", self.hub, "link", "set", hub_if, "up")
                _ip("-n", ns, "route", "add", f"{net}.0.0/16", "via", self.hub_addr(i))
            r = subprocess.run(["ip", "netns", "exec", self.hub, "sysctl", "-qw",
                                "net.ipv4.ip_forward=1"], capture_output=True, text=True)  # fmt: skip
            if r.returncode != 0:
                raise SitesError(f"ip_forward in the hub namespace: {r.stderr.strip()}")
        except BaseException:
            self.close()
            raise

    def site_addr(self, i: int) -> str:
        return f"{self.net}.{i}.2"

    def hub_addr(self, i: int) -> str:
        """The hub's address on site i's veth."""
        return f"{self.net}.{i}.1"

    def close(self) -> None:
        for ns in reversed(self.made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self.made.clear()


def in_netns(name: str, fn, *args):
    """``fn(*args)`` on a thread that has entered the network namespace ``name``: setns changes the
    calling thread only, so the rest of this process stays where it is; sockets made there belong
    to that namespace."""
    out: dict = {}

    def body() -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        try:
            with open(f"/run/netns/{name}") as f:
                if libc.setns(f.fileno(), CLONE_NEWNET) != 0:
                    raise OSError(ctypes.get_errno(), f"setns into {name}")
            out["value"] = fn(*args)
        except BaseException as e:  # handed to the caller's thread
            out["error"] = e

    t = threading.Thread(target=body, name=f"in {name}")
    t.start()
    t.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


# --- the processes ----------------------------------------------------------------------------


@dataclass
class Proc:
    """One process in a namespace, its stdout and stderr in one log file."""

    name: str
    netns: str
    argv: list[str]
    log: Path
    sysid: int | None = None
    site: int | None = None
    proc: subprocess.Popen | None = None
    ready: dict | None = None
    _read_to: int = 0
    _lines: list[str] = field(default_factory=list)

    def start(self) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1", **{PARENT_PID_ENV: str(os.getpid())})
        with self.log.open("w") as out:  # ip execs the command: the pid is the process's own
            self.proc = subprocess.Popen(["ip", "netns", "exec", self.netns, *self.argv],
                                         stdout=out, stderr=subprocess.STDOUT, env=env)  # fmt: skip

    def new_lines(self) -> list[str]:
        """The complete lines written since the last call."""
        with self.log.open("rb") as f:
            f.seek(self._read_to)
            data = f.read()
        end = data.rfind(b"\n") + 1
        self._read_to += end
        return data[:end].decode("utf-8", "replace").splitlines()

    def look_for(self, text: str) -> str | None:
        self._lines += self.new_lines()
        return next((line for line in self._lines if text in line), None)

    def check_ready(self) -> bool:
        if self.ready is None:
            for line in self.new_lines():
                if line.startswith("{") and f'"{READY_EVENT}"' in line:
                    with contextlib.suppress(ValueError):
                        self.ready = json.loads(line)
        return self.ready is not None

    def ended(self) -> bool:
        return self.proc is not None and self.proc.poll() is not None

    def why(self) -> str:
        code = self.proc.returncode if self.proc else None
        status = "running" if code is None else f"exited with status {code}"
        if code is not None and code < 0:
            status = f"killed by {signal.Signals(-code).name}"
        text = self.log.read_text(encoding="utf-8", errors="replace").strip().splitlines()
        last = [line for line in text if line.strip() and not line.startswith('{"world"')]
        return f"{status}: {last[-1].strip()}" if last else status


def world_time(world: Proc) -> float | None:
    """The sim time of the world's last status line (one per wall second)."""
    with world.log.open("rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - 8192))
        tail = f.read().decode("utf-8", "replace").splitlines()
    for line in reversed(tail):
        if line.startswith('{"world"'):
            with contextlib.suppress(ValueError, KeyError, TypeError):
                return float(json.loads(line)["world"]["t_s"])
    return None


def last_row(path: Path) -> dict | None:
    """The last complete row of a swarm log (t_s, sysid, role, leader, mission_seq, ...)."""
    try:
        with path.open("rb") as f:
            header = f.readline().decode().strip().split(",")
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 2048))
            lines = f.read().decode("utf-8", "replace").split("\n")
    except FileNotFoundError:
        return None
    for line in reversed(lines[:-1]):  # the part after the last newline may be half written
        values = line.split(",")
        if len(values) == len(header) and values[0] != header[0]:
            return dict(zip(header, values, strict=True))
    return None


# --- the run ------------------------------------------------------------------------------------


class _Sites:
    def __init__(self, args) -> None:
        self.args = args
        self.stop = threading.Event()
        self.procs: list[Proc] = []
        self.ns: Namespaces | None = None
        self.state = Path(args.state_dir)
        self.blocks = split(args.airships, args.sites)

    def say(self, text: str) -> None:
        print(f"airswarm sites: {text}", flush=True)

    def run(self) -> int:
        a = self.args
        self._check()
        stop_on_signals(self.stop)
        try:
            warm_up(self.stop)
            if self.stop.is_set():
                return 0
            for stale in delete_stale_namespaces():
                self.say(f"deleted {stale}, left by a run that is gone")
            self.ns = Namespaces(a.sites, a.net)
            self._start_routers()
            if self.stop.is_set():
                return 0
            world = self._start_world()
            self._start_autopilots()
            started = time.monotonic()
            if not self._wait_ready(world):
                return 0 if self.stop.is_set() else 1
            answered = self._probe()
            self.say(f"{sum(answered.values())} of {a.airships} airships answered MAVLink from the "
                     f"hub, {time.monotonic() - started:.0f} s after their start")  # fmt: skip
            result = self._fly(world)
            summary = self._summary(world, answered, result)
            (self.state / "sites_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            self._print_summary(summary)
            return 0 if result == "finished" else 1
        finally:
            stop_processes([p.proc for p in self.procs if p.proc is not None])
            if self.ns is not None:
                self.ns.close()
                self.say("every process stopped, the namespaces deleted")

    # --- before anything starts -----------------------------------------------------------------
    def _check(self) -> None:
        a = self.args
        if not 1 <= a.sites <= 250 or a.airships < a.sites:
            raise SitesError(f"{a.airships} airships cannot fill {a.sites} sites (1 to 250 "
                             "sites, at least one airship each)")  # fmt: skip
        if a.airships > 255:
            raise SitesError("at most 255 airships (MAVLink system ids)")
        if not re.fullmatch(r"(\d{1,3})\.(\d{1,3})", a.net) or any(
            int(x) > 255 for x in a.net.split(".")
        ):
            raise SitesError(f"--net {a.net}: give the first two numbers of a /16, as 10.79")
        if not Path(a.plan).is_file():
            raise SitesError(f"no plan {a.plan}")
        if a.params is not None:
            from airswarm.params_file import ParamsFileError, load_params_file

            try:
                load_params_file(a.params)
            except ParamsFileError as e:
                raise SitesError(str(e)) from None
        if os.geteuid() != 0:
            raise SitesError("network namespaces need root (run it as root, or use airswarm up)")
        if shutil.which("ip") is None:
            raise SitesError("iproute2's `ip` is not installed")
        try:
            self.state.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise SitesError(
                f"the state directory {self.state} cannot be made: {e.strerror}"
            ) from None
        for old in (*self.state.glob("swarm_*.csv"), *self.state.glob("*.log")):
            old.unlink()

    # --- starting -------------------------------------------------------------------------------
    def _start(self, name: str, netns: str, argv: list[str], **kw) -> Proc:
        p = Proc(name, netns, [sys.executable, "-m", "airswarm.live", *argv],
                 self.state / f"{name.replace(' ', '_')}.log", **kw)  # fmt: skip
        p.start()
        self.procs.append(p)
        return p

    def _router_endpoint(self, i: int) -> str:
        return f"tcp/{self.ns.site_addr(i)}:{ROUTER_PORT}"

    def _start_routers(self) -> None:
        ns = self.ns
        hub = self._start("router hub", ns.hub, ["router", "--listen", f"tcp/0.0.0.0:{ROUTER_PORT}",
                                                  "--connect", WORLD_ENDPOINT])  # fmt: skip
        routers = [hub]
        for i, site in enumerate(ns.sites, start=1):
            dials = ["--connect", f"tcp/{ns.hub_addr(i)}:{ROUTER_PORT}"]
            dials += [a for j in range(1, i) for a in ("--connect", self._router_endpoint(j))]
            routers.append(self._start(f"router {site_name(i)}", site,
                                       ["router", "--listen", self._router_endpoint(i), *dials],
                                       site=i))  # fmt: skip
        deadline = time.monotonic() + 60.0
        for r in routers:
            while r.look_for("up: listening on") is None:
                if r.ended() or time.monotonic() > deadline:
                    raise SitesError(f"the {r.name} did not come up: {r.why()}")
                if self.stop.wait(0.1):
                    return
        self.say(f"routers up: the hub's and {', '.join(site_name(i) for i in range(1, len(ns.sites) + 1))}"
                 f" ({', '.join(self._router_endpoint(i) for i in range(1, len(ns.sites) + 1))})")  # fmt: skip

    def _start_world(self) -> Proc:
        a = self.args
        argv = ["world", "--airships", str(a.airships), "--listen", WORLD_ENDPOINT,
                "--speedup", str(a.speedup), "--wait-for-autopilots-s", str(a.ready_timeout_s)]  # fmt: skip
        if a.scenario:
            argv += ["--scenario", str(Path(a.scenario).absolute())]
        return self._start("world", self.ns.hub, argv)

    def _start_autopilots(self) -> None:
        a = self.args
        for i, block in enumerate(self.blocks, start=1):
            for k in block:
                options = autopilot_argv(
                    sysid=k, connect=self._router_endpoint(i), mode="client",
                    api_port=API_BASE_PORT + k - 1, gcs_port=0, mavlink_host=self.ns.hub_addr(i),
                    controller=a.controller, swarm_log=str((self.state / f"swarm_{k}.csv").absolute()),
                    scenario=str(Path(a.scenario).absolute()) if a.scenario else None,
                    tuned_params=str(Path(a.params).absolute()) if a.params else None,
                )  # fmt: skip
                self._start(f"airship {k}", self.ns.sites[i - 1], ["autopilot", *options],
                            sysid=k, site=i)  # fmt: skip
        layout = "; ".join(f"site {site_name(i)}: airships {b[0]}-{b[-1]} ({len(b)})"
                           for i, b in enumerate(self.blocks, start=1))  # fmt: skip
        self.say(f"world started in the hub; {layout}")

    def _autopilots(self) -> list[Proc]:
        return [p for p in self.procs if p.sysid is not None]

    def _parts(self) -> list[Proc]:
        return [p for p in self.procs if p.sysid is None]

    def _check_parts(self) -> None:
        for p in self._parts():
            if p.ended():
                raise SitesError(f"the {p.name} {p.why()}")

    def _wait_ready(self, world: Proc) -> bool:
        """Until every autopilot has answered its first frame (each says so on stdout)."""
        deadline = time.monotonic() + self.args.ready_timeout_s
        waiting = self._autopilots()
        next_line = time.monotonic() + PROGRESS_S
        while waiting:
            waiting = [p for p in waiting if not p.check_ready()]
            for p in waiting:
                if p.ended():
                    raise SitesError(f"{p.name}: its autopilot {p.why()} before it was up")
            self._check_parts()
            if time.monotonic() > deadline:
                raise SitesError(f"{len(waiting)} airships not flying within "
                                 f"{self.args.ready_timeout_s:g} s (first: {waiting[0].name})")  # fmt: skip
            if time.monotonic() > next_line and waiting:
                self.say(
                    f"{self.args.airships - len(waiting)} of {self.args.airships} airships flying"
                )
                next_line += PROGRESS_S
            if self.stop.wait(0.5):
                return False
        return True

    def _probe(self) -> dict[int, bool]:
        """Every airship asked over MAVLink from the hub, as the ground station sees it."""

        def ask() -> dict[int, bool]:
            got = {}
            for p in self._autopilots():
                got[p.sysid] = any(_answers_mavlink(p.ready, p.sysid) for _ in range(3))
            return got

        answered = in_netns(self.ns.hub, ask)
        silent = [k for k, ok in answered.items() if not ok]
        if silent:
            self.say(f"airships {silent} flying but silent over MAVLink")
        return answered

    # --- flying ---------------------------------------------------------------------------------
    def _fly(self, world: Proc) -> str:
        a = self.args
        watched = [b[0] for b in self.blocks]  # the first airship of each site; 1 takes the plan
        cmd = ["ip", "netns", "exec", self.ns.hub, sys.executable, "-m", "gcs_scripts.fly_mission",
               "--plan", str(Path(a.plan).absolute()), "--upload-to", "1", "--start-on", "1",
               "--timeout-s", str(a.timeout_s), "--base-port", str(API_BASE_PORT),
               *(x for k in watched for x in ("--airship", str(k)))]  # fmt: skip
        self.say(f"ground station in the hub, connected to airships {watched}; plan {a.plan}")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        ground = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True, errors="replace")  # fmt: skip
        log = self.state / "ground.log"
        self.procs.append(Proc("ground", self.ns.hub, cmd, log, proc=ground))
        threading.Thread(target=_show_ground, args=(ground.stdout, log), daemon=True).start()
        t0_wall, t0_sim = time.monotonic(), world_time(world)
        self.pace_from = (t0_wall, t0_sim)
        next_line = t0_wall + PROGRESS_S
        while ground.poll() is None:
            if self.stop.wait(0.5):
                return "stopped"
            if part := next((p for p in self._parts() if p.ended() and p.name != "ground"), None):
                self.say(f"the {part.name} {part.why()}; stopping")
                return "NOT finished"
            if time.monotonic() >= next_line:
                next_line += PROGRESS_S
                self.say(self._progress(world))
        self.pace_to = (time.monotonic(), world_time(world))
        return "finished" if ground.returncode == 0 else "NOT finished"

    def _rows(self) -> dict[int, dict]:
        return {k: r for k in range(1, self.args.airships + 1)
                if (r := last_row(self.state / f"swarm_{k}.csv")) is not None}  # fmt: skip

    def _progress(self, world: Proc) -> str:
        now, (w0, s0) = world_time(world), self.pace_from
        pace = (
            (now - s0) / (time.monotonic() - w0) if now is not None and s0 is not None else math.nan
        )
        rows, parts = self._rows(), []
        for i, block in enumerate(self.blocks, start=1):
            mine = [rows[k] for k in block if k in rows]
            items = sorted({int(r["mission_seq"]) for r in mine})
            errors = [float(r["error_m"]) for r in mine if r["role"] == "follower"]
            errors = [e for e in errors if not math.isnan(e)]
            err = (
                f", slot error median {statistics.median(errors):.0f} max {max(errors):.0f} m"
                if errors
                else ""
            )
            span = (
                f"item {items[0]}" + (f"-{items[-1]}" if len(items) > 1 else "")
                if items
                else "no item"
            )
            parts.append(f"{site_name(i)}: {len(mine)}/{len(block)} logging, {span}{err}")
        return f"sim {now or 0:.0f} s, pace {pace:.2f}; " + "; ".join(parts)

    def _summary(self, world: Proc, answered: dict[int, bool], result: str) -> dict:
        rows = self._rows()
        sites = {}
        for i, block in enumerate(self.blocks, start=1):
            followers = {k: float(rows[k]["error_m"]) for k in block
                         if k in rows and rows[k]["role"] == "follower"}  # fmt: skip
            sites[site_name(i)] = {
                "airships": [block[0], block[-1]],
                "answered": sum(answered.get(k, False) for k in block),
                "led_by": sorted({rows[k]["leader"] for k in block if k in rows}),
                "followers": len(followers),
                "followers_in_slot": sum(e < JOINED_M for e in followers.values()),
                "slot_error_m": {str(k): round(e, 2) for k, e in followers.items()},
            }
        w0, s0 = self.pace_from
        w1, s1 = getattr(self, "pace_to", (time.monotonic(), world_time(world)))
        pace = (s1 - s0) / (w1 - w0) if s0 is not None and s1 is not None and w1 > w0 else None
        return {"mission": result, "airships": self.args.airships, "sites": sites,
                "sim_s": s1, "flight_wall_s": round(w1 - w0, 1),
                "pace": round(pace, 3) if pace is not None else None}  # fmt: skip

    def _print_summary(self, s: dict) -> None:
        self.say(f"mission {s['mission']}; pace {s['pace']} sim s per wall s over "
                 f"{s['flight_wall_s']} s of flight")  # fmt: skip
        for name, site in s["sites"].items():
            a, b = site["airships"]
            self.say(f"site {name} (airships {a}-{b}): {site['answered']} answered, led by "
                     f"{','.join(site['led_by'])}, {site['followers_in_slot']} of {site['followers']} "
                     f"followers within {JOINED_M:g} m of their slots at the end")  # fmt: skip


def _show_ground(pipe, log: Path) -> None:
    """The ground script's own lines on the terminal, everything (MAVSDK's debug lines) in its log."""
    with log.open("w", encoding="utf-8") as out:
        for line in pipe:
            out.write(line)
            out.flush()
            if line.startswith("[gcs "):
                print(line, end="", flush=True)


def run_sites(args) -> int:
    try:
        return _Sites(args).run()
    except UpError as e:  # SitesError, and what it shares with up (compiling the kernels)
        print(f"airswarm sites: {e}", file=sys.stderr, flush=True)
        return 2


def add_parser(sub) -> None:
    p = sub.add_parser("sites", help="split the fleet over network namespaces, a router in each, "
                       "and fly one plan (root)")  # fmt: skip
    p.add_argument("scenario", nargs="?", default=None, help="scenario file (default: the embedded "
                   "world, N airships 60 m apart at 150 m)")  # fmt: skip
    p.add_argument("--airships", type=int, default=9, help="how many airships (default 9)")
    p.add_argument("--sites", type=int, default=3, help="how many sites (namespaces; default 3)")
    p.add_argument("--controller", choices=("formation", "boids", "rpso"), default="formation",
                   help="the swarm controller every airship runs (default formation)")  # fmt: skip
    p.add_argument("--plan", default="scenarios/paper_waypoints.plan", help="QGroundControl plan")
    p.add_argument("--speedup", type=float, default=1.0, help="sim seconds per wall second")
    p.add_argument("--params", default=None, metavar="FILE",
                   help="autopilot parameter file every airship flies (e.g. [autopilot] "
                   "SWM_STATE_HZ = 2.0 for a large fleet)")  # fmt: skip
    p.add_argument("--net", default=DEFAULT_NET, help=f"the private /16 the namespaces' addresses "
                   f"come from, its first two numbers (default {DEFAULT_NET})")  # fmt: skip
    p.add_argument("--state-dir", default="out/sites", help="every process's log, the swarm logs and "
                   "sites_summary.json (default out/sites)")  # fmt: skip
    p.add_argument("--ready-timeout-s", type=float, default=300.0,
                   help="wall seconds the fleet has to start flying (default 300)")  # fmt: skip
    p.add_argument("--timeout-s", type=float, default=1800.0,
                   help="wall-clock limit of the flight (default 1800)")  # fmt: skip
    p.set_defaults(func=run_sites)
