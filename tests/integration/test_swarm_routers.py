"""Beyond one machine: airships in three network namespaces fly as one swarm through Zenoh routers.

Spokes A, B and C of a ``NetnsLab`` are three machines, each with its own address (10.77.X.2); the
hub namespace routes IP between them (its own ``ip_forward`` only) and runs the world. Each spoke
runs ``python -m airswarm.live router`` on its own address, the routers dial each other (B dials A,
C dials A and B), and the spoke's airship runs ``--swarm-mode client`` with its own router as the
only ``--swarm-connect``: every swarm message between machines goes router to router. The world
link of each autopilot reaches the hub over the spoke's veth, as in test_swarm_partition.py, and so
does its MAVLink: one ground station in the hub (a pymavlink tap) talks to all three airships, each
sending to the hub's address with ``--mavlink-host``, as a QGroundControl on its own machine would.

The task is started over MAVLink on airship 3 (in C); every member must report it started, all
must agree on leader 1 and the followers reach their slots, and nobody may report a lost member.
Then airship 1's autopilot (the leader, in A) is SIGKILLed: the others must notice it across the
routers (its router sees the socket close at once; the issue's nominal 0.1 s, with a margin for two
loaded cores), airship 2 must take the lead within 3 s and the survivors fly on in formation. The
measured times are printed (run with ``-s``). Every process and namespace is removed at teardown,
also when the test fails; without namespaces the test is skipped with the reason.

The fast tests at the top check the options ``--swarm-mode`` builds and the router command itself.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavlink_tap import Tap
from zenoh_helpers import (
    Agent,
    NetnsLab,
    WorldClock,
    free_port,
    log_rows,
    logged_between,
    netns_unusable_reason,
    wait_logged,
)

from airswarm.live import autopilot_mesh_options, build_parser
from airswarm.up import stop_processes
from swarm.mesh_config import (
    DEFAULT_LEASE_S,
    ZENOH_DEFAULT_LEASE_S,
    MeshConfigError,
    MeshMode,
    MeshOptions,
    build_config,
)

ROOT = Path(__file__).resolve().parents[2]
SPEEDUP = 10.0
AIRSHIPS = (1, 2, 3)  # airship k flies from spoke k: A, B, C
WORLD_PORT = 7447  # namespaces are private: fixed ports cannot meet another run's
ROUTER_PORT = 7460
KILL_NOMINAL_S = 0.1  # the limit for noticing a killed agent
KILL_MARGIN_S = 0.4  # 2 shared cores running 11 processes: scheduling, the agent's next frame
TAKEOVER_LIMIT_S = 3.0  # the limit for a successor to take the lead
FORM_LIMIT_S = 40.0  # wall time for the followers to reach their slots (400 s of sim time)
SPACING_M = 30.0  # SWM_SPACING's default
FORMED_S = 30.0  # sim seconds the formation is checked once formed
REFORM_S = 30.0  # sim seconds for the survivors' slots to re-form after the kill
WINDOW_S = 40.0  # sim seconds over which the survivors are checked
SIM_GUARD_S = 60.0  # wall-clock guard of one wait on sim time (10x: 10 wall s at pace)
ALIVE_KEY = "airswarm/default/swarm/alive"

SCENARIO = """\
[scenario]
name = "routers"
duration_s = 3600.0
seed = 13

[wind]
speed_mps = 3.0
from_deg = 270.0
turbulence = "light"

[[mission]]
kind = "waypoint"
north_m = 4000.0
east_m = 60.0
alt_m = 150.0
"""


# --- the options and the router command (fast) ------------------------------------------------


def _autopilot(*argv: str):
    return build_parser().parse_args(["autopilot", "--sysid", "2", "--controller", "formation",
                                      "--connect", "tcp/10.77.2.1:7447", *argv])  # fmt: skip


def test_swarm_mode_client_makes_the_radio_a_client_of_its_routers():
    args = _autopilot("--swarm-mode", "client", "--swarm-connect", "tcp/10.77.2.2:7460",
                      "--swarm-connect", "tcp/10.77.1.2:7460")  # fmt: skip
    world, radio = autopilot_mesh_options(args)
    assert world.mode is MeshMode.PEER and world.connect == ("tcp/10.77.2.1:7447",)
    assert world.lease_s == ZENOH_DEFAULT_LEASE_S  # the world link is the airship's own wiring
    assert radio.mode is MeshMode.CLIENT
    assert radio.listen == ()  # a client accepts nothing: it reaches the swarm via its router
    assert radio.connect == ("tcp/10.77.2.2:7460", "tcp/10.77.1.2:7460")
    assert radio.lease_s == DEFAULT_LEASE_S
    build_config(radio)  # every key known to this Zenoh
    _, radio = autopilot_mesh_options(_autopilot("--swarm-connect", "tcp/10.78.0.1:7451"))
    assert radio.mode is MeshMode.PEER  # peer stays the default, as before
    assert radio.listen == ("tcp/127.0.0.1:0",)


@pytest.mark.parametrize(
    "argv",
    [
        ("--swarm-mode", "client"),  # no router to dial
        ("--swarm-mode", "client", "--swarm-listen", "tcp/0.0.0.0:7451"),
        ("--swarm-mode", "client", "--swarm-connect", "tcp/10.77.1.2:7460",
         "--swarm-listen", "tcp/0.0.0.0:7451"),
    ],
    ids=["no-connect", "listen-only", "listen-and-connect"],
)  # fmt: skip
def test_swarm_mode_client_refuses_what_a_client_cannot_do(argv):
    with pytest.raises(MeshConfigError, match="--swarm-mode client"):
        autopilot_mesh_options(_autopilot(*argv))


def test_swarm_mode_client_on_the_command_line_exits_2_with_the_reason():
    r = subprocess.run([sys.executable, "-m", "airswarm.live", "autopilot", "--sysid", "1",
                        "--controller", "formation", "--swarm-mode", "client"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert "--swarm-mode client" in r.stderr and "Traceback" not in r.stderr


def test_router_options_from_the_command_line():
    args = build_parser().parse_args(["router", "--listen", "tcp/0.0.0.0:7460", "--listen",
                                      "tcp/[::]:7460", "--connect", "tcp/10.0.0.2:7460"])  # fmt: skip
    assert args.listen == ["tcp/0.0.0.0:7460", "tcp/[::]:7460"]
    assert args.connect == ["tcp/10.0.0.2:7460"]
    assert build_parser().parse_args(["router"]).listen is None  # router_main's default


def _router(*argv: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "airswarm.live", "router", *argv], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip


@pytest.mark.parametrize("endpoint", ["nonsense", "tcp/192.0.2.1:7460", "tcp/127.0.0.1:port"])
def test_router_with_a_bad_endpoint_exits_2_with_the_reason(endpoint):
    p = _router("--listen", endpoint)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2, (out, err)
    assert err.startswith("airswarm: ") and "Traceback" not in err, err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_router_says_it_is_up_routes_and_stops_cleanly_on_a_signal(sig):
    import zenoh

    port = free_port()
    p = _router("--listen", f"tcp/127.0.0.1:{port}")
    try:
        line = p.stdout.readline()
        assert "airswarm router" in line and f"up: listening on tcp/127.0.0.1:{port}" in line, line
        clients = [
            zenoh.open(build_config(MeshOptions(MeshMode.CLIENT, (), (f"tcp/127.0.0.1:{port}",))))
            for _ in range(2)
        ]
        got = []
        sub = clients[1].declare_subscriber("airswarm/test/**", lambda s: got.append(s))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:  # one client to the other via the router
            clients[0].put("airswarm/test/x", "hello")
            time.sleep(0.1)
        assert got, "nothing crossed the router"
        sub.undeclare()
        for c in clients:
            c.close()
        p.send_signal(sig)
        out, err = p.communicate(timeout=20)
        assert p.returncode == 0, (out, err)
        assert "stopped" in out and "Traceback" not in err, (out, err)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()


# --- three machines, three routers, one swarm (namespaces) ------------------------------------


class RouterLab:
    """The namespaces, the routers, the world, the autopilots, the taps; all removed at close."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen] = {}
        self.taps: list[Tap] = []
        self.agents: list[Agent] = []
        self.lab = NetnsLab(len(AIRSHIPS))
        try:
            self.lab.route_between_spokes()
        except BaseException:
            self.lab.close()
            raise

    def router_endpoint(self, k: int) -> str:
        return f"tcp/{self.lab.spoke_addr(k)}:{ROUTER_PORT}"

    def start(self, name: str, netns: str, *args: str) -> subprocess.Popen:
        log = (self.tmp / f"{name}.log").open("w")
        p = subprocess.Popen(
            ["ip", "netns", "exec", netns, sys.executable, "-m", "airswarm.live", *args],
            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip
        log.close()
        self.procs[name] = p
        return p

    def wait_line(self, name: str, text: str, timeout_s: float) -> str:
        path, deadline = self.tmp / f"{name}.log", time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in path.read_text(encoding="utf-8").splitlines():
                if text in line:
                    return line
            if self.procs[name].poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError(f"{name}: no {text!r} within {timeout_s} s: {self.log(name)}")

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(encoding="utf-8")[-3000:]

    def close(self) -> None:
        try:
            for tap in self.taps:
                tap.close()
            for agent in self.agents:
                agent.close()
            stop_processes(list(self.procs.values()), 10.0)
        finally:
            self.lab.close()  # deletes the namespaces, and with them every veth and route


@pytest.fixture
def routers(tmp_path):
    reason = netns_unusable_reason()
    if reason:
        pytest.skip(reason)
    lab = RouterLab(tmp_path)
    try:
        yield lab
    finally:
        lab.close()


def _texts(tap: Tap, sysid: int, contains: str, after: float = 0.0) -> list[str]:
    return [e["text"] for e in list(tap.events) if e["event"] == "text" and e["sysid"] == sysid
            and contains in e["text"] and e["t"] >= after]  # fmt: skip


@pytest.mark.live
@pytest.mark.netns
def test_three_machines_joined_by_routers_fly_as_one_swarm_and_survive_the_leader(
    routers, tmp_path
):
    t_begin = time.monotonic()
    lab = routers.lab
    ns = {k: lab.spokes[k - 1] for k in AIRSHIPS}
    for k in AIRSHIPS:  # each machine's router, dialling the routers started before it
        dials = [a for j in AIRSHIPS if j < k for a in ("--connect", routers.router_endpoint(j))]
        routers.start(f"router_{k}", ns[k], "router", "--listen", routers.router_endpoint(k),
                      *dials)  # fmt: skip
    for k in AIRSHIPS:
        routers.wait_line(f"router_{k}", "up: listening on", 30)

    scenario = tmp_path / "routers.toml"
    scenario.write_text(SCENARIO + "".join(
        f"[[airship]]\nnorth_m = 0.0\neast_m = {60.0 * (k - 1)}\nalt_m = 150.0\n" for k in AIRSHIPS
    ), encoding="utf-8")  # fmt: skip
    routers.start("world", lab.hub, "world", "--airships", str(len(AIRSHIPS)), "--listen",
                  f"tcp/0.0.0.0:{WORLD_PORT}", "--speedup", str(SPEEDUP), "--scenario", str(scenario))  # fmt: skip
    logs = {k: tmp_path / f"swarm_{k}.csv" for k in AIRSHIPS}
    for k in AIRSHIPS:
        routers.start(f"autopilot_{k}", ns[k], "autopilot", "--sysid", str(k),
                      "--connect", f"tcp/{lab.hub_addr(k)}:{WORLD_PORT}", "--controller", "formation",
                      "--scenario", str(scenario), "--api-port", str(14540 + k - 1), "--gcs-port", "0",
                      "--mavlink-host", lab.hub_addr(k), "--swarm-log", str(logs[k]),
                      "--swarm-mode", "client", "--swarm-connect", routers.router_endpoint(k))  # fmt: skip
    # a plain Zenoh client of router B, watching the members' liveliness: the mesh's own times
    watcher = Agent("watcher", MeshOptions(MeshMode.CLIENT, (), (routers.router_endpoint(2),)),
                    watch=f"{ALIVE_KEY}/**", netns=ns[2])  # fmt: skip
    routers.agents.append(watcher)
    ground = Tap({k: 14540 + k - 1 for k in AIRSHIPS}, netns=lab.hub)  # the ground's machine
    routers.taps.append(ground)
    tap = dict.fromkeys(AIRSHIPS, ground)
    for k in AIRSHIPS:
        tap[k].wait_for("heartbeat", 60, sysid=k)
    for k in AIRSHIPS:  # every member's token crossed the routers
        watcher.wait_for("alive", 20, key=f"{ALIVE_KEY}/{k}")
    t_up = time.monotonic()

    # the task starts on airship 3 (in C) and reaches A and B through the routers
    tap[3].send(cmd="start", sysid=3)
    started = {3: tap[3].wait_for("text", 30, after=t_up, sysid=3, text="mission started")}
    for k in (1, 2):
        started[k] = tap[k].wait_for("text", 30, after=t_up, sysid=k,
                                     text="task started by airship 3")  # fmt: skip
    t_start = min(ev["t"] for ev in started.values())
    print(
        f"\n[routers] up in {t_up - t_begin:.1f} s; task started on 3, reported by "
        + ", ".join(f"{k} +{ev['t'] - t_start:.2f} s" for k, ev in sorted(started.items()))
    )

    # one leader (1), the followers in their slots
    deadline = time.monotonic() + FORM_LIMIT_S
    while True:
        rows = {k: log_rows(logs[k]) for k in AIRSHIPS}
        last = {k: r[-1] for k, r in rows.items() if r}
        formed = len(last) == len(AIRSHIPS) and all(r["leader"] == "1" for r in last.values())
        formed = formed and all(float(last[k]["error_m"]) < SPACING_M for k in (2, 3))
        if formed or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    t_formed = time.monotonic()
    assert formed, f"no formation under leader 1 within {FORM_LIMIT_S} s: {last}"
    world = WorldClock(tmp_path / "world.log")
    t0 = world.now_s()
    wait_logged(logs.values(), t0 + FORMED_S, SIM_GUARD_S)
    window = {k: logged_between(logs[k], t0, t0 + FORMED_S) for k in AIRSHIPS}
    for k in AIRSHIPS:
        assert window[k], f"airship {k} logged nothing in formation"
        assert {r["leader"] for r in window[k]} == {"1"}, (k, {r["leader"] for r in window[k]})
        assert {r["role"] for r in window[k]} == {"leader" if k == 1 else "follower"}
    errors = {k: [float(r["error_m"]) for r in window[k]] for k in (2, 3)}
    print(
        f"[routers] formation under leader 1 {t_formed - t_start:.1f} s after the start; then "
        "follower slot error (m) "
        + ", ".join(f"{k}: max {max(e):.1f} last {e[-1]:.1f}" for k, e in errors.items())
    )
    for k, e in errors.items():
        assert max(e) < SPACING_M, f"airship {k} left its slot: {max(e):.1f} m"
    for k in AIRSHIPS:
        assert not _texts(tap[k], k, "lost airship"), (k, _texts(tap[k], k, "lost airship"))

    # the leader's autopilot (in A) dies: B and C hear of it through the routers
    mark = watcher.mark()
    t_kill = time.monotonic()
    os.kill(routers.procs["autopilot_1"].pid, signal.SIGKILL)  # ip netns exec execs: same pid
    limit = KILL_NOMINAL_S + KILL_MARGIN_S
    lost = {
        k: tap[k].wait_for("text", limit + 5, after=t_kill, sysid=k, text="lost airship 1")["t"]
        - t_kill
        for k in (2, 3)
    }
    gone = watcher.wait_for("gone", limit + 5, since=mark, key=f"{ALIVE_KEY}/1")["t"] - t_kill
    lead = {
        2: tap[2].wait_for("text", TAKEOVER_LIMIT_S + 5, after=t_kill, sysid=2,
                           text="this airship leads"),
        3: tap[3].wait_for("text", TAKEOVER_LIMIT_S + 5, after=t_kill, sysid=3,
                           text="airship 2 leads"),
    }  # fmt: skip
    took = {k: ev["t"] - t_kill for k, ev in lead.items()}
    print(
        f"[routers] SIGKILL of airship 1: its token gone at router B's client after {gone:.3f} s; "
        + ", ".join(f"airship {k} reported it lost after {dt:.3f} s" for k, dt in lost.items())
        + "; airship 2 leads after "
        + ", ".join(f"{dt:.3f} s (seen by {k})" for k, dt in took.items())
    )
    assert max(lost.values()) < limit, f"killed leader noticed after {lost} s (limit {limit} s)"
    assert max(took.values()) < TAKEOVER_LIMIT_S, took

    # the survivors fly on in formation under airship 2
    t_lead = world.now_s()  # the slots re-form for the survivors, then the window
    t0, t1 = t_lead + REFORM_S, t_lead + REFORM_S + WINDOW_S
    wait_logged([logs[2], logs[3]], t1, SIM_GUARD_S * 2)
    after = {k: logged_between(logs[k], t0, t1) for k in (2, 3)}
    for k in (2, 3):
        assert after[k], f"airship {k} logged nothing after the kill"
        assert {r["leader"] for r in after[k]} == {"2"}, (k, {r["leader"] for r in after[k]})
        assert {r["role"] for r in after[k]} == {"leader" if k == 2 else "follower"}
    north = float(after[2][-1]["north_m"]) - float(after[2][0]["north_m"])
    e3 = [float(r["error_m"]) for r in after[3]]
    print(
        f"[routers] survivors: leader 2 flew {north:.0f} m north in {WINDOW_S:.0f} s of sim time; "
        f"airship 3's slot error "
        f"max {max(e3):.1f} last {e3[-1]:.1f} m; test wall time {time.monotonic() - t_begin:.1f} s"
    )
    assert north > 100.0, f"the new leader did not fly the mission on: {north:.0f} m"
    assert e3[-1] < SPACING_M, f"airship 3 is {e3[-1]:.1f} m off its slot"
    for k in (2, 3):  # nobody but the killed leader was ever lost
        assert _texts(tap[k], k, "lost airship") == ["swarm: lost airship 1"], _texts(
            tap[k], k, "lost airship"
        )
    for k in ("router_1", "router_2", "router_3", "world", "autopilot_2", "autopilot_3"):
        assert routers.procs[k].poll() is None, f"{k} died: {routers.log(k)}"
