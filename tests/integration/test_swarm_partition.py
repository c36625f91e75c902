"""A cut radio splits the swarm, not the airships from the world: real agents in two namespaces.

Namespace A holds airships 1 and 2, namespace B airships 3 and 4; a veth between A and B is the
radio, and only the swarm sessions use it (the autopilots' ``--swarm-listen``/``--swarm-connect``).
The world runs in a hub namespace, and every autopilot's lockstep link reaches it through its
namespace's own veth, which is never cut: the airships keep their sensors and actuators.

Cutting the radio mid-mission, each side must report the other side's members lost (STATUSTEXT on
MAVLink) within SWM_STALE plus a margin, and fly on as a swarm of its own, in formation, B under
its lowest id; restoring it, the sides must merge again under one leader. Every process and
namespace is removed at teardown, also when the test fails; without namespaces the test is skipped
with the reason. Detection and merge times are printed (run with ``-s``). How long the swarm
flies between the steps is waited for on the world's sim time (its status lines), so a loaded
machine slows the test down instead of failing it.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavlink_tap import Tap
from zenoh_helpers import (
    NetnsLab,
    WorldClock,
    logged_between,
    netns_unusable_reason,
    wait_logged,
)

from airswarm.up import stop_processes

ROOT = Path(__file__).resolve().parents[2]
SPEEDUP = 10.0
SIDES = {"A": (1, 2), "B": (3, 4)}
RADIO = {"A": "10.78.0.1", "B": "10.78.0.2"}  # the two ends of the radio veth
WORLD_PORT = 7447  # namespaces are private: fixed ports cannot meet another run's
SWARM_PORT = 7450  # airship k's radio listens on SWARM_PORT + k
SWM_STALE_S = 1.5  # the limit for noticing a lost member (SWM_STALE, swarm/agent.py)
LOSS_MARGIN_S = 1.5  # 2 shared cores: scheduling and the 1 s lease's keep-alive phase
MERGE_LIMIT_S = 10.0  # reconnect (1 s at most), handshake, gossip, liveliness: ~1 s; generous
SPACING_M = 30.0  # SWM_SPACING's default
TOGETHER_S = 40.0  # sim seconds the formation flies together before the cut
REFORM_S = 30.0  # sim seconds for the slots to re-form after the cut and after the merge
WINDOW_S = 40.0  # sim seconds over which each side's formation is checked
WAYPOINT_NE_M = (4000.0, 90.0)  # the scenario's one waypoint, north and east of home
SIM_GUARD_S = 60.0  # wall-clock guard of one wait on sim time (10x: 10 wall s at pace)

SCENARIO = """\
[scenario]
name = "partition"
duration_s = 3600.0
seed = 11

[wind]
speed_mps = 3.0
from_deg = 270.0
turbulence = "light"

[[mission]]
kind = "waypoint"
north_m = 4000.0
east_m = 90.0
alt_m = 150.0
"""


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")


class Partition:
    """The namespaces, the radio between A and B, and every process started in them."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[subprocess.Popen] = []
        self.taps: list[Tap] = []
        self.lab = NetnsLab(2)  # hub (the world) and spokes A, B, each on its own veth to the hub
        self.ns = {"A": self.lab.spokes[0], "B": self.lab.spokes[1]}
        tag = f"az{os.getpid()}"
        self.radio_if = {"A": f"{tag}ra", "B": f"{tag}rb"}
        try:
            _ip("link", "add", self.radio_if["A"], "netns", self.ns["A"], "type", "veth",
                "peer", "name", self.radio_if["B"], "netns", self.ns["B"])  # fmt: skip
            for side in SIDES:
                ns, dev = self.ns[side], self.radio_if[side]
                _ip("-n", ns, "addr", "add", f"{RADIO[side]}/24", "dev", dev)
                _ip("-n", ns, "link", "set", dev, "up")
        except BaseException:
            self.lab.close()
            raise

    def start(self, name: str, netns: str, *args: str) -> subprocess.Popen:
        log = (self.tmp / f"{name}.log").open("w")
        p = subprocess.Popen(
            ["ip", "netns", "exec", netns, sys.executable, "-m", "airswarm.live", *args],
            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip
        log.close()
        self.procs.append(p)
        return p

    def set_radio(self, up: bool) -> None:
        _ip("-n", self.ns["A"], "link", "set", self.radio_if["A"], "up" if up else "down")

    def close(self) -> None:
        try:
            for tap in self.taps:
                tap.close()
            stop_processes(self.procs, 10.0)
        finally:
            self.lab.close()  # deletes the namespaces, and with them every veth


@pytest.fixture
def partition(tmp_path):
    reason = netns_unusable_reason()
    if reason:
        pytest.skip(reason)
    lab = Partition(tmp_path)
    try:
        yield lab
    finally:
        lab.close()


@pytest.mark.live
@pytest.mark.netns
def test_a_cut_radio_splits_the_swarm_in_two_that_fly_on_and_merge_again(partition, tmp_path):
    scenario = tmp_path / "partition.toml"
    airships = "".join(
        f"[[airship]]\nnorth_m = 0.0\neast_m = {60.0 * (k - 1)}\nalt_m = 150.0\n"
        for k in range(1, 5)
    )
    scenario.write_text(SCENARIO + airships, encoding="utf-8")
    partition.start("world", partition.lab.hub, "world", "--airships", "4", "--listen",
                    f"tcp/0.0.0.0:{WORLD_PORT}", "--speedup", str(SPEEDUP), "--scenario", str(scenario))  # fmt: skip
    side_of = {k: side for side, ids in SIDES.items() for k in ids}
    seeds = {1: f"tcp/{RADIO['A']}:{SWARM_PORT + 1}", 3: f"tcp/{RADIO['B']}:{SWARM_PORT + 3}"}
    logs = {}
    for k, side in side_of.items():
        hub = NetnsLab.hub_addr(1 if side == "A" else 2)
        logs[k] = tmp_path / f"swarm_{k}.csv"
        radio = ["--swarm-listen", f"tcp/{RADIO[side]}:{SWARM_PORT + k}"]
        for seed_id, seed in seeds.items():  # one seed each side, dialled by the higher ids only
            if seed_id < k:  # (two peers dialling each other could hold duplicate links)
                radio += ["--swarm-connect", seed]
        partition.start(f"autopilot_{k}", partition.ns[side], "autopilot", "--sysid", str(k),
                        "--connect", f"tcp/{hub}:{WORLD_PORT}", "--controller", "formation",
                        "--scenario", str(scenario), "--api-port", str(14540 + k - 1), "--gcs-port", "0",
                        "--swarm-log", str(logs[k]), *radio)  # fmt: skip
    taps = {}
    for side, ids in SIDES.items():
        taps[side] = Tap({k: 14540 + k - 1 for k in ids}, netns=partition.ns[side])
        partition.taps.append(taps[side])
    tap = {k: taps[side_of[k]] for k in side_of}
    for k in side_of:
        tap[k].wait_for("heartbeat", 60, sysid=k)

    # the task starts on airship 1 and reaches every member over the radio
    tap[1].send(cmd="start", sysid=1)
    for k in (2, 3, 4):
        tap[k].wait_for("text", 30, sysid=k, text="task started by airship 1")
    world = WorldClock(tmp_path / "world.log")
    world.wait_until(world.now_s() + TOGETHER_S, SIM_GUARD_S, "the formation flying together")

    t_cut = time.monotonic()
    partition.set_radio(up=False)
    lost = {}
    for k, side in side_of.items():
        for other in (o for o in side_of if side_of[o] != side):
            ev = tap[k].wait_for("text", SWM_STALE_S + LOSS_MARGIN_S + 5, after=t_cut, sysid=k,
                                 text=f"lost airship {other}")  # fmt: skip
            lost[(k, other)] = ev["t"] - t_cut
    print(
        "\n[partition] lost-airship STATUSTEXT after the cut (s): "
        + ", ".join(f"{k} lost {o}: {dt:.2f}" for (k, o), dt in sorted(lost.items()))
    )
    assert max(lost.values()) < SWM_STALE_S + LOSS_MARGIN_S, lost
    lead = tap[3].wait_for("text", 5, after=t_cut, sysid=3, text="this airship leads")
    tap[4].wait_for("text", 5, after=t_cut, sysid=4, text="airship 3 leads")
    print(f"[partition] airship 3 took the lead of side B {lead['t'] - t_cut:.2f} s after the cut")

    t_split = world.now_s()  # the slots re-form for each side's members, then the window
    t0, t1 = t_split + REFORM_S, t_split + REFORM_S + WINDOW_S
    world.wait_until(t1, SIM_GUARD_S * 2, "the split swarm's window")
    wait_logged(logs.values(), t1, SIM_GUARD_S)
    split = {k: logged_between(logs[k], t0, t1) for k in logs}
    for k, leader in ((1, 1), (2, 1), (3, 3), (4, 3)):
        rows = split[k]
        assert rows, f"airship {k} logged nothing while the radio was cut"
        assert {r["leader"] for r in rows} == {str(leader)}, (k, {r["leader"] for r in rows})
        assert {r["role"] for r in rows} == {"leader" if k == leader else "follower"}

    # each side's leader flies on toward the mission's waypoint. Not straight for side B's: the
    # separation layer keeps airship 3 off where its lost side-A siblings may have stopped, drifting
    # with the wind (docs/swarm.md, "Separation"), which lies across its way north at first
    def to_go(row) -> float:
        return math.hypot(WAYPOINT_NE_M[0] - float(row["north_m"]),
                          WAYPOINT_NE_M[1] - float(row["east_m"]))  # fmt: skip

    north = {k: to_go(split[k][0]) - to_go(split[k][-1]) for k in (1, 3)}
    assert min(north.values()) > 30.0, f"a side's leader did not fly its mission on: {north}"
    errors = {k: [float(r["error_m"]) for r in split[k]] for k in (2, 4)}
    print(
        "[partition] while cut: leaders 1 and 3 flew "
        + ", ".join(f"{v:.0f} m" for v in north.values())
        + " closer to the waypoint; follower slot error (m) "
        + ", ".join(
            f"{k}: mean {sum(e) / len(e):.1f} max {max(e):.1f} last {e[-1]:.1f}"
            for k, e in errors.items()
        )
    )
    # in formation: each follower ends near its slot. Side B's within two spacings: its leader is
    # sliding round the ghosts (above), and the slot behind it can lie where they may be
    for k, e in errors.items():
        limit = SPACING_M if k == 2 else 2.0 * SPACING_M
        assert e[-1] < limit, f"airship {k} is {e[-1]:.1f} m off its slot"

    t_heal = time.monotonic()
    partition.set_radio(up=True)
    joined = {}
    for k, side in side_of.items():
        for other in (o for o in side_of if side_of[o] != side):
            ev = tap[k].wait_for("text", MERGE_LIMIT_S + 5, after=t_heal, sysid=k,
                                 text=f"airship {other} joined")  # fmt: skip
            joined[(k, other)] = ev["t"] - t_heal
    for k in (3, 4):
        ev = tap[k].wait_for(
            "text", MERGE_LIMIT_S + 5, after=t_heal, sysid=k, text="airship 1 leads"
        )
        joined[(k, "leader 1")] = ev["t"] - t_heal
    print(
        "[partition] after the radio came back (s): "
        + ", ".join(f"{k} <- {o}: {dt:.2f}" for (k, o), dt in sorted(joined.items(), key=str))
    )
    assert max(joined.values()) < MERGE_LIMIT_S, joined

    t_merged = world.now_s()
    t0, t1 = t_merged + REFORM_S / 2, t_merged + REFORM_S / 2 + WINDOW_S / 2
    wait_logged(logs.values(), t1, SIM_GUARD_S * 2)
    for k in logs:
        rows = logged_between(logs[k], t0, t1)
        assert rows and {r["leader"] for r in rows} == {"1"}, (k, {r["leader"] for r in rows})
        assert {r["role"] for r in rows} == {"leader" if k == 1 else "follower"}
