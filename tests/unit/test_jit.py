"""The compile switch (sim_bridge/jit.py): which way a process goes, and that both ways agree.

The mode is one per process, decided when the first kernel module is imported, so every case runs
in a fresh interpreter of its own.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, sys
from sim_bridge import jit
if len(sys.argv) > 1:
    jit.prefer(sys.argv[1] == "compiled")
from autopilot.core import Autopilot
from sim_bridge.world import World
from swarm.agent import SwarmAgent
from swarm import rpso
from autopilot import smc
print(json.dumps({
    "compiled": jit.compiled(),
    "numba": "numba" in sys.modules,
    "scipy": sorted(m for m in sys.modules if m.split(".")[0] == "scipy"),
    "kernel_is_plain_function": type(smc._smc_step).__name__ == "function",
    "prange_is_range": jit.prange is range,
}))
"""


def _probe(env_value: str | None, *argv: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "AIRSWARM_JIT"}
    if env_value is not None:
        env["AIRSWARM_JIT"] = env_value
    r = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_plain_python_when_asked_imports_neither_numba_nor_scipy():
    got = _probe("0")
    assert got == {"compiled": False, "numba": False, "scipy": [], "kernel_is_plain_function": True,
                   "prange_is_range": True}  # fmt: skip


def test_the_entry_points_preference_counts_and_the_environment_overrides_it():
    assert _probe(None, "plain")["compiled"] is False  # as python -m airswarm.live autopilot
    assert _probe("1", "plain")["compiled"] is True  # the user's AIRSWARM_JIT=1 wins
    assert _probe("0", "compiled")["compiled"] is False
    compiled = _probe(None)  # nobody asked: compiled, as the batch host and the world
    assert compiled["compiled"] is True and compiled["numba"] is True
    assert compiled["kernel_is_plain_function"] is False


def test_a_bad_environment_value_is_refused_with_the_reason():
    env = dict(os.environ, AIRSWARM_JIT="maybe")
    r = subprocess.run([sys.executable, "-c", "import autopilot.smc"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode != 0
    assert (
        "AIRSWARM_JIT must be 1 (compile the kernels) or 0 (plain Python), got 'maybe'" in r.stderr
    )


def test_njit_refuses_an_option_numba_would_not_take_on_the_plain_path_too():
    from sim_bridge import jit

    with pytest.raises(TypeError, match="cahce"):
        jit.njit(cahce=True)


RUN = """
import sys
from dataclasses import replace
import numpy as np
from airswarm.batch import run_scenario
from airswarm.scenario import load_scenario
s = load_scenario(sys.argv[1])
r = run_scenario(replace(s, duration_s=float(sys.argv[2])), progress=False)
np.savez(sys.argv[3], **{k: v for k, v in r.data.items() if v.dtype.kind == "f"})
"""


def _batch(tmp_path: Path, scenario: str, duration_s: float, jit: str) -> dict[str, np.ndarray]:
    out = tmp_path / f"{Path(scenario).stem}-{jit}.npz"
    env = dict(os.environ, AIRSWARM_JIT=jit)
    r = subprocess.run([sys.executable, "-c", RUN, scenario, str(duration_s), str(out)], cwd=ROOT,
                       env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    with np.load(out) as data:
        return dict(data)


@pytest.mark.parametrize(
    ("scenario", "duration_s"),
    [
        ("scenarios/waypoint_route.toml", 10.0),  # 6-DOF world, SMC, allocation, mission guidance
        # the kinematic inner loop and the swarm layers (plain kinematic worlds are slow: full set)
        pytest.param("scenarios/paper/formation_waypoint.toml", 30.0, marks=pytest.mark.slow),
        pytest.param("scenarios/paper/boids_waypoint.toml", 30.0, marks=pytest.mark.slow),
        pytest.param("scenarios/paper/rpso_waypoint.toml", 30.0, marks=pytest.mark.slow),  # entropy
    ],
)
def test_the_batch_host_flies_the_same_compiled_and_as_plain_python(tmp_path, scenario, duration_s):
    """Every telemetry column of a closed-loop run, compiled and plain, to rounding. The kernels
    use no fastmath, so both paths do the same IEEE operations; what differs is the order of a
    few sums (numba's np.sum adds in a loop, numpy's pairwise) and the last bit of some libm
    calls. Measured: the whole 330 s waypoint route ends 2.5e-13 m apart, Boids bit-identical."""
    compiled = _batch(tmp_path, scenario, duration_s, "1")
    plain = _batch(tmp_path, scenario, duration_s, "0")
    assert compiled.keys() == plain.keys()
    for name, a in compiled.items():
        np.testing.assert_allclose(plain[name], a, rtol=1e-9, atol=1e-9, equal_nan=True,
                                   err_msg=f"{scenario}: {name}")  # fmt: skip
