"""Compile the world's kernels and compute the trim table once, before any live process needs them.

The world's physics are numba kernels, cached on disk (``cache=True``: beside their modules in
``__pycache__``, or in ``$NUMBA_CACHE_DIR``), and the trim table is cached under
``$AIRSWARM_CACHE`` (autopilot/trim.py). The live autopilots compile nothing: they run the same
kernels as plain Python (sim_bridge/jit.py), but they load the trim table, which takes thousands
of compiled model evaluations to compute. On a fresh machine nothing is cached yet, and a world and
N autopilots started together would each compute the same things at once, for minutes on two
cores. So the set-up script runs this once, and ``airswarm up`` runs it before it starts anything
whenever the stamp below is missing or stale:

    python -m airswarm.warmup [--if-cold] [--quiet]

It loads (or computes and caches) the trim table and flies a few frames of each kind of world the
world server flies (6-DOF and kinematic, one and 16 airships, serial and parallel drivers), which
compiles and caches every kernel it calls. The autopilot's kernels (SMC, allocation, guidance, the
swarm's entropy) are left to the batch host, which compiles them on its first run.
Then it writes the stamp, named after a fingerprint of the kernels' sources and of numba's
version: a change to either makes the stamp stale.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import importlib.metadata
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNEL_PACKAGES = ("sim_bridge", "autopilot", "swarm")  # every module with a numba kernel, and trim


def fingerprint() -> str:
    """A hash of what the compiled kernels depend on: their sources, Python's and numba's version."""
    h = hashlib.sha256()
    h.update(sys.version.encode())
    h.update(importlib.metadata.version("numba").encode())
    for package in KERNEL_PACKAGES:
        for path in sorted((ROOT / package).glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def stamp_path() -> Path:
    """Where the stamp lives: beside numba's own cache, so that clearing one clears the other."""
    explicit = os.environ.get("NUMBA_CACHE_DIR")
    base = Path(explicit) if explicit else ROOT / "sim_bridge" / "__pycache__"
    return base / f"airswarm-kernels-{fingerprint()}.ok"


def is_warm() -> bool:
    """True if the kernels were compiled for today's sources (and the trim table cached)."""
    stamp = stamp_path()
    try:
        trim_file = stamp.read_text(encoding="utf-8").strip()
    except OSError:
        return False
    return bool(trim_file) and Path(trim_file).exists()


def warm_up() -> float:
    """Compile (or load) every kernel the world server uses and the trim table the autopilots load;
    returns the seconds it took."""
    import numpy as np

    from autopilot.trim import cache_path, load_trim_table
    from sim_bridge.kinematic import CMD_AIRSPEED_MPS
    from sim_bridge.noamay import U_THRUST, noamay_params
    from sim_bridge.turbulence import TurbulenceSeverity, w20_for
    from sim_bridge.world import (
        PARALLEL_MIN_AIRSHIPS,
        AirshipModel,
        AirshipStart,
        World,
        WorldConfig,
    )

    started = time.monotonic()
    params = noamay_params()
    load_trim_table(params)
    for model in (AirshipModel.SIX_DOF, AirshipModel.KINEMATIC):
        for n in (1, PARALLEL_MIN_AIRSHIPS):
            starts = tuple(AirshipStart((0.0, 60.0 * k, -150.0), 0.0, 5.0) for k in range(n))
            world = World(WorldConfig(starts=starts, model=model, mean_wind_ned_mps=(0.0, 3.0, 0.0),
                                      w20_mps=w20_for(TurbulenceSeverity.LIGHT), seed=0))  # fmt: skip
            u = np.zeros(world.U_cmd.shape[1])  # cruise: four thrusts of 5 N, or 5 m/s airspeed
            if model is AirshipModel.SIX_DOF:
                u[U_THRUST] = 5.0
            else:
                u[CMD_AIRSPEED_MPS] = 5.0
            for frame in range(3):
                world.sensors(0)
                for i in range(n):
                    world.command(i, u)
                world.step(10 if frame else 1)
    stamp = stamp_path()
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        for old in stamp.parent.glob("airswarm-kernels-*.ok"):
            old.unlink(missing_ok=True)
        stamp.write_text(f"{cache_path(params)}\n", encoding="utf-8")
    except OSError as e:  # a read-only install: every start warms up again, which still works
        print(f"airswarm warmup: cannot write {stamp}: {e.strerror}", file=sys.stderr)
    return time.monotonic() - started


BATCH_SCENARIOS = ("waypoint_route.toml", "paper/boids_waypoint.toml", "paper/rpso_target.toml")


def batch_stamp_path() -> Path:
    return stamp_path().with_name(stamp_path().name.replace("kernels", "batch"))


def warm_up_batch() -> float:
    """Compile the batch host's own kernels too (the sliding-mode loop, allocation, guidance, the
    swarms' entropy and RPSO), by flying a second of a scenario of each kind: what the test suite
    and a first ``airswarm run`` would otherwise compile while they run."""
    from airswarm.batch import run_scenario
    from airswarm.scenario import load_scenario

    started = time.monotonic()
    for name in BATCH_SCENARIOS:
        scenario = load_scenario(ROOT / "scenarios" / name)
        run_scenario(replace(scenario, duration_s=1.0), progress=False)
    with contextlib.suppress(OSError):  # read-only: the next run warms up again, which works
        batch_stamp_path().write_text("batch\n", encoding="utf-8")
    return time.monotonic() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m airswarm.warmup", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--if-cold", action="store_true", help="do nothing if the stamp is current")
    parser.add_argument("--quiet", action="store_true", help="no line when done")
    parser.add_argument("--batch", action="store_true",
                        help="also the batch host's kernels (the autopilot's, compiled), as the "
                        "test suite and airswarm run use them")  # fmt: skip
    args = parser.parse_args(argv)
    if args.batch and not (args.if_cold and is_warm() and batch_stamp_path().exists()):
        if not args.quiet:
            print("airswarm: compiling the batch host's kernels once", file=sys.stderr, flush=True)
        if not is_warm():
            warm_up()
        took = warm_up_batch()
        if not args.quiet:
            print(f"airswarm: batch kernels ready in {took:.0f} s", file=sys.stderr, flush=True)
        return 0
    if args.if_cold and is_warm():
        return 0
    if not args.quiet:
        print("airswarm: compiling the airship's kernels once (a minute or two the first time on "
              "two cores; cached afterwards)", file=sys.stderr, flush=True)  # fmt: skip
    took = warm_up()
    if not args.quiet:
        print(f"airswarm: kernels ready in {took:.0f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
