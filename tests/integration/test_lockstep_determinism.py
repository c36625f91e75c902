"""Lockstep determinism, as PX4's SIH promises it: the same scenario and seed flown by the batch
host (``airswarm run``) and by the live processes in lockstep give the same trajectories.

The live world writes every airship's truth at every control frame (``--trace``); the batch host
records the same truth at its samples. Both run the same airship stack (autopilot/stack.py), the
same world and the same seed; only the glue differs (Zenoh and processes against one loop), so the
trajectories must agree to float tolerance, for one airship flying a mission and for a formation
of three whose mission the scenario's ground station starts at the second control step
(``--ground-start``) and whose agents hear each other as the batch host's do (``--lockstep-swarm``).

The world waits for every autopilot before its first frame and for every answer (a long answer
timeout), so a loaded machine makes the run slower, never different. Every wait is on the trace's
sim time; the wall-clock limits are only safety nets. The processes are stopped at teardown, also
when a test fails.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from airswarm.batch import run_scenario
from airswarm.scenario import load_scenario
from tests.ports import free_port, free_udp_range

ROOT = Path(__file__).resolve().parents[2]
SPEEDUP = 20.0
SAFETY_S = 300.0  # wall-clock safety net of a whole run
TOLERANCE_M = 1e-6  # float tolerance on positions after a minute or more of closed-loop flight

pytestmark = [pytest.mark.live, pytest.mark.slow]

FORMATION = textwrap.dedent("""
    [scenario]
    name = "lockstep-formation"
    duration_s = 600.0
    model = "6dof"
    controller = "formation"
    task = "waypoint"
    seed = 7

    [wind]
    speed_mps = 3.0
    from_deg = 270.0
    turbulence = "moderate"

    [[airship]]
    north_m = 0.0
    east_m = 0.0
    alt_m = 150.0
    airspeed_mps = 6.0

    [[airship]]
    north_m = -26.0
    east_m = -15.0
    alt_m = 150.0
    airspeed_mps = 6.0

    [[airship]]
    north_m = -26.0
    east_m = 15.0
    alt_m = 150.0
    airspeed_mps = 6.0

    [[mission]]
    kind = "waypoint"
    north_m = 400.0
    east_m = 0.0
    acceptance_m = 20.0

    [[mission]]
    kind = "waypoint"
    north_m = 400.0
    east_m = 400.0
    acceptance_m = 20.0
""")


def _trace_rows(path: Path) -> np.ndarray:
    """The complete rows of the world's trace so far: (frame, t_s, sysid, north, east, down, ...)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return np.zeros((0, 13))
    lines = text.splitlines()[1:]
    if text and not text.endswith("\n"):
        lines = lines[:-1]  # a row the world is writing now
    if not lines:
        return np.zeros((0, 13))
    return np.array([[float(v) for v in line.split(",")] for line in lines])


@contextlib.contextmanager
def _live(tmp_path: Path, scenario: Path, n: int, *autopilot_args: str):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    trace = tmp_path / "trace.csv"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs: dict[str, subprocess.Popen] = {}

    def start(name: str, *args: str) -> None:
        out = (tmp_path / f"{name}.log").open("w", encoding="utf-8")
        procs[name] = subprocess.Popen([sys.executable, "-m", "airswarm.live", *args], cwd=ROOT,
                                       stdout=out, stderr=subprocess.STDOUT, env=env)  # fmt: skip
        out.close()

    try:
        start("world", "world", "--scenario", str(scenario), "--listen", endpoint,
              "--speedup", str(SPEEDUP), "--answer-timeout-s", "30", "--wait-for-autopilots-s", "120",
              "--trace", str(trace))  # fmt: skip
        api = free_udp_range(n)
        for k in range(1, n + 1):
            start(f"autopilot{k}", "autopilot", "--sysid", str(k), "--scenario", str(scenario),
                  "--connect", endpoint, "--api-port", str(api + k - 1), "--gcs-port", "0",
                  "--params-file", str(tmp_path / f"params{k}.json"),
                  *autopilot_args)  # fmt: skip
        yield trace, procs
    except BaseException:
        for name in procs:
            print(f"--- {name}\n" + (tmp_path / f"{name}.log").read_text(encoding="utf-8")[-3000:])
        raise
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        for p in procs.values():
            p.wait(timeout=30)


def _fly_live(tmp_path: Path, scenario: Path, n: int, until_s: float, *args: str) -> np.ndarray:
    with _live(tmp_path, scenario, n, *args) as (trace, procs):
        deadline = time.monotonic() + SAFETY_S
        while True:
            rows = _trace_rows(trace)
            if len(rows) and rows[-1, 1] >= until_s and np.sum(rows[:, 1] >= until_s) >= n:
                return rows
            dead = {name: p.returncode for name, p in procs.items() if p.poll() is not None}
            assert not dead, f"a process ended: {dead}"
            assert time.monotonic() < deadline, (
                f"the live run reached {rows[-1, 1] if len(rows) else 0} s of sim time"
            )
            time.sleep(0.2)


def _compare(result, rows: np.ndarray, until_s: float) -> float:
    """The largest distance between the batch and the live positions at the batch's samples."""
    worst = 0.0
    for i, sysid in enumerate(result.sysids):
        mine = rows[rows[:, 2] == sysid]
        live_t = mine[:, 1]
        for k, t in enumerate(result.t_s):
            if t > until_s:
                break
            j = np.flatnonzero(np.abs(live_t - t) < 1e-6)
            assert len(j) == 1, f"no live frame at {t} s for airship {sysid}"
            batch_p = np.array([result.data[c][k, i] for c in ("north_m", "east_m", "down_m")])
            d = float(np.linalg.norm(mine[j[0], 3:6] - batch_p))
            worst = max(worst, d)
    return worst


def test_one_airship_flies_the_same_mission_in_batch_and_live(tmp_path):
    path = ROOT / "scenarios" / "waypoint_route.toml"
    until_s = 60.0
    rows = _fly_live(tmp_path, path, 1, until_s)
    result = run_scenario(replace(load_scenario(path), duration_s=until_s), progress=False)
    worst = _compare(result, rows, until_s)
    north = result.data["north_m"][:, 0]
    print(f"\n[lockstep] one airship, {until_s:.0f} s: flew {north[-1] - north[0]:.1f} m north; "
          f"batch and live differ by {worst:.3g} m at most")  # fmt: skip
    assert north[-1] - north[0] > 100.0  # it flew its mission, not held
    assert worst <= TOLERANCE_M
    # and the comparison can tell: another turbulence seed flies another trajectory
    other = run_scenario(replace(load_scenario(path), duration_s=until_s), seed=result.seed + 1,
                         progress=False)  # fmt: skip
    assert _compare(other, rows, until_s) > 1e-3


def test_a_formation_of_three_flies_the_same_in_batch_and_live(tmp_path):
    path = tmp_path / "formation.toml"
    path.write_text(FORMATION, encoding="utf-8")
    until_s = 90.0
    rows = _fly_live(tmp_path, path, 3, until_s, "--controller", "formation", "--ground-start",
                     "--lockstep-swarm")  # fmt: skip
    result = run_scenario(replace(load_scenario(path), duration_s=until_s), progress=False)
    worst = _compare(result, rows, until_s)
    north = result.data["north_m"]
    print(f"\n[lockstep] formation of 3, {until_s:.0f} s: flew {north[-1, 0] - north[0, 0]:.1f} m "
          f"north; batch and live differ by {worst:.3g} m at most")  # fmt: skip
    assert np.all(north[-1] - north[0] > 100.0)  # all three flew the route
    assert worst <= TOLERANCE_M
