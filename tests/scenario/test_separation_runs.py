"""Every swarm controller keeps hull centres 15 m apart in the paper's runs, faults included.

The paper's six experiments (scenarios/paper/), each for its first two minutes, and the formation
fault run (scenarios/beyond/formation_waypoint_faults.toml: a radio cut, a thruster loss and the
leader killed at 200 s, after which it drifts uncontrolled among the others) to 260 s, through
the batch host as `airswarm run` flies them; the closest approach is metrics.json's
``min_separation_m``, from the logged positions (airswarm/report.py).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from airswarm.batch import run_scenario
from airswarm.report import compute_metrics
from airswarm.scenario import load_scenario
from swarm.separation import MIN_SEPARATION_M

ROOT = Path(__file__).resolve().parents[2]
RUNS = [
    *((f"paper/{c}_{t}.toml", 120.0) for c in ("formation", "boids", "rpso")
      for t in ("waypoint", "target")),
    ("beyond/formation_waypoint_faults.toml", 260.0),
]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize(("name", "duration_s"), RUNS, ids=[name for name, _ in RUNS])
def test_the_swarm_keeps_its_airships_15_m_apart(name, duration_s):
    scenario = replace(load_scenario(ROOT / "scenarios" / name), duration_s=duration_s)
    metrics = compute_metrics(run_scenario(scenario, progress=False))
    assert metrics["min_separation_m"] >= MIN_SEPARATION_M, (
        f"{name}: closest approach {metrics['min_separation_m']:.1f} m"
    )
