"""``airswarm sites``: six airships over three network namespaces, a router in each, fly one plan.

The command a user runs (airswarm/sites.py; docs/sites.md): a hub namespace with the world, its
router and the ground station, and sites A, B, C with two airships each, every autopilot a Zenoh
client of its own site's router. The ground station (gcs_scripts/fly_mission.py, MAVSDK) uploads
the paper's plan (scenarios/paper_waypoints.plan: two loiters, two legs) to airship 1 only,
starts it there and watches airships 1, 3 and 5 (one a site) to the end.

What must hold, each from its own evidence:

* the layout is the one asked for: while the swarm flies, every TCP link in a site is one of its
  own airships' to its own router, or that router's to the hub's router or another site's router
  (``ss`` in each namespace); the world listens on the hub's loopback, so no airship can reach it
  but through the routers;
* the mission flies to its end: the ground script says it finished on airships 1, 3 and 5;
* the airships of all three sites followed: every airship's own log (swarm/mesh.py) shows leader 1
  throughout the flight and the plan flown past its last item; every follower joined its slot,
  and each site's followers kept within 20 m of their slots on average from their joins, the
  bound the live formation tests hold (test_swarm_live.py; the slot spacing is 30 m; a moment's
  error at a turn can be several times that, the outer slots swinging wide);
* nothing is left: the command's namespaces are gone and its processes stopped.

The world runs at 8 times the wall clock; the ground script waits on the airships' own mission
progress, so a loaded machine makes the test slower, not wrong (the timeouts are guards).
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from zenoh_helpers import netns_unusable_reason

pytestmark = [pytest.mark.live, pytest.mark.netns]

ROOT = Path(__file__).resolve().parents[2]
SITES, PER_SITE = 3, 2
AIRSHIPS = SITES * PER_SITE
# Six autopilots at 8x need 480 control steps a wall second from two cores, beside four routers
# and three MAVSDK servers; much faster and the world flies on without late answers, and the error
# measures the machine (test_swarm_live.py flies its seven at 5x for the same reason).
SPEEDUP = 8.0
NET = "10.79"
ROUTER_PORT = 7460
JOIN_M = 15.0  # a follower has joined once it first comes this close to its slot
SLOT_LIMIT_M = 20.0  # as test_up_reliability's main job: below the 30 m slot spacing
PLAN = ROOT / "scenarios" / "paper_waypoints.plan"  # the command's default: 4 items, loiters
PLAN_ITEMS = len(json.loads(PLAN.read_text())["mission"]["items"])
GUARD_S = 400.0  # wall-clock guard of the whole command (about a minute on two idle cores)


def _namespaces() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def _links(netns: str) -> list[tuple[str, str]]:
    """The established TCP links seen in a namespace, (local, peer) as ADDR:PORT."""
    out = subprocess.run(["ip", "netns", "exec", netns, "ss", "-tnH", "state", "established"],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    return [tuple(line.split()[-2:]) for line in out.splitlines() if line.strip()]


def _rows(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def sites_run(tmp_path):
    reason = netns_unusable_reason()
    if reason:
        pytest.skip(reason)
    state = tmp_path / "state"
    p = subprocess.Popen(
        [sys.executable, "-m", "airswarm.cli", "sites", "--airships", str(AIRSHIPS), "--sites",
         str(SITES), "--speedup", str(SPEEDUP), "--net", NET, "--state-dir", str(state),
         "--timeout-s", str(GUARD_S)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        yield p, state
    finally:
        if p.poll() is None:
            p.terminate()  # the command stops its processes and deletes its namespaces
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        p.stdout.close()
        for ns in _namespaces():  # what a failed command might have left
            if ns.startswith(f"asw{p.pid}"):
                subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_six_airships_over_three_sites_fly_one_plan_through_their_routers(sites_run):
    p, state = sites_run
    t_begin = time.monotonic()
    tag = f"asw{p.pid}"
    out, links = [], {}
    for line in p.stdout:  # the command's own lines; the links are read once the swarm flies
        out.append(line)
        if "mission started on airship 1" in line:
            links = {i: _links(f"{tag}s{i}") for i in range(1, SITES + 1)}
            assert {f"{tag}hub", *(f"{tag}s{i}" for i in range(1, SITES + 1))} <= _namespaces()
    p.wait(timeout=60)
    text = "".join(out)
    print(f"\n[sites] wall {time.monotonic() - t_begin:.0f} s\n" + "".join(
        line for line in out if line.startswith("airswarm sites:") or "finished" in line))  # fmt: skip
    assert p.returncode == 0, text[-4000:]
    assert "mission finished on every airship" in text, text[-3000:]

    # the layout: a site's links are its airships' to its router, and its router's to the others
    assert links, "the mission never started:\n" + text[-3000:]
    routers = {f"{NET}.{i}.2:{ROUTER_PORT}" for i in range(1, SITES + 1)}
    for i, seen in links.items():
        own = f"{NET}.{i}.2:{ROUTER_PORT}"
        others = (routers - {own}) | {f"{NET}.{i}.1:{ROUTER_PORT}"}  # the other sites', the hub's
        clients = [(a, b) for a, b in seen if b == own and a.startswith(f"{NET}.{i}.2:")]
        strays = [(a, b) for a, b in seen if own not in (a, b) and b not in others]
        assert len(clients) == PER_SITE, (i, seen)  # one link per autopilot, to its own router
        assert not strays, (i, strays)
        assert not any(":7447" in a + b for a, b in seen), (i, seen)  # no direct world link

    # every site followed leader 1, and its followers kept their slots
    summary = json.loads((state / "sites_summary.json").read_text())
    assert summary["mission"] == "finished"
    for name, site in summary["sites"].items():
        assert site["answered"] == PER_SITE, (name, site)
    report, by_site = [], {i: [] for i in range(1, SITES + 1)}
    for k in range(1, AIRSHIPS + 1):
        flown = [r for r in _rows(state / f"swarm_{k}.csv") if r["role"] in ("leader", "follower")]
        # the flight, not the teardown after it; the summary's sim time is the world's last
        # status line, which comes once a wall second (8 s of sim time here): the last item may
        # be passed after it, so that is judged on every row
        rows = [r for r in flown if float(r["t_s"]) <= summary["sim_s"]]
        assert rows, f"airship {k} never flew in the swarm"
        assert {r["leader"] for r in rows} == {"1"}, (k, {r["leader"] for r in rows})
        assert {r["role"] for r in rows} == {"leader" if k == 1 else "follower"}
        assert max(int(r["mission_seq"]) for r in flown) == PLAN_ITEMS, k  # past its last item
        if k == 1:
            continue
        errors = [float(r["error_m"]) for r in rows if not math.isnan(float(r["error_m"]))]
        joined = next((j for j, e in enumerate(errors) if e < JOIN_M), None)
        assert joined is not None, f"airship {k} never came within {JOIN_M:g} m of its slot"
        after = errors[joined:]
        by_site[(k - 1) // PER_SITE + 1] += after
        report.append(f"{k}: mean {sum(after) / len(after):.1f} max {max(after):.1f}")
    means = {i: sum(e) / len(e) for i, e in by_site.items()}
    print("[sites] followers' slot error from their join, m: " + "; ".join(report) + "; by site "
          + ", ".join(f"{'ABC'[i - 1]} {m:.1f}" for i, m in means.items()))  # fmt: skip
    for i, mean in means.items():
        assert mean < SLOT_LIMIT_M, f"site {'ABC'[i - 1]}'s followers {mean:.1f} m off their slots"

    # nothing left behind
    assert not {ns for ns in _namespaces() if ns.startswith(tag)}, _namespaces()
    assert "every process stopped, the namespaces deleted" in text
