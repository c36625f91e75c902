"""Compile the airship's kernels once, before any live process needs them.

The world's physics and the autopilot's inner loop are numba kernels, cached on disk
(``cache=True``: beside their modules in ``__pycache__``, or in ``$NUMBA_CACHE_DIR``), and the
trim table is cached under ``$AIRSWARM_CACHE`` (autopilot/trim.py). On a fresh machine nothing is
cached yet, and a world and N autopilots started together would each compile the same kernels at
once, for minutes on two cores. So the set-up script runs this once, and ``airswarm up`` runs it
before it starts anything whenever the stamp below is missing or stale:

    python -m airswarm.warmup [--if-cold] [--quiet]

It flies a few frames of each kind of airship the live processes fly (6-DOF and kinematic, one
and 16 at a time, with the autopilot's sliding-mode and kinematic loops, the swarm agents' entropy),
which compiles and caches every kernel they call, and loads (or computes and caches) the trim table.
Then it writes the stamp, named after a fingerprint of the kernels' sources and of numba's
version: a change to either makes the stamp stale.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNEL_PACKAGES = ("sim_bridge", "autopilot", "swarm")  # every module with a numba kernel is here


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
    """Compile (or load) every kernel the live processes use; returns the seconds it took."""
    import numpy as np

    from autopilot.core import Autopilot, InnerLoop, Measurement
    from autopilot.trim import cache_path, load_trim_table
    from sim_bridge.noamay import noamay_params
    from sim_bridge.turbulence import TurbulenceSeverity, w20_for
    from sim_bridge.world import (
        PARALLEL_MIN_AIRSHIPS,
        AirshipModel,
        AirshipStart,
        World,
        WorldConfig,
    )
    from swarm.entropy import hierarchic_social_entropy

    started = time.monotonic()
    params = noamay_params()
    table = load_trim_table(params)
    for model, inner in (
        (AirshipModel.SIX_DOF, InnerLoop.SMC),
        (AirshipModel.KINEMATIC, InnerLoop.KINEMATIC),
    ):
        for n in (1, PARALLEL_MIN_AIRSHIPS):
            starts = tuple(AirshipStart((0.0, 60.0 * k, -150.0), 0.0, 5.0) for k in range(n))
            world = World(WorldConfig(starts=starts, model=model, mean_wind_ned_mps=(0.0, 3.0, 0.0),
                                      w20_mps=w20_for(TurbulenceSeverity.LIGHT), seed=0))  # fmt: skip
            autopilot = Autopilot(params, table, None, inner)
            for frame in range(3):
                out = autopilot.update(Measurement.from_sensors(world.sensors(0)), 0.1)
                if out.command is not None:
                    u = out.command.to_array()
                else:
                    u = np.asarray(out.kinematic_command, dtype=float)
                for i in range(n):
                    world.command(i, u)
                world.step(10 if frame else 1)
    hierarchic_social_entropy(np.random.default_rng(0).normal(size=(7, 3)) * 50.0)
    stamp = stamp_path()
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        for old in stamp.parent.glob("airswarm-kernels-*.ok"):
            old.unlink(missing_ok=True)
        stamp.write_text(f"{cache_path(params)}\n", encoding="utf-8")
    except OSError as e:  # a read-only install: every start warms up again, which still works
        print(f"airswarm warmup: cannot write {stamp}: {e.strerror}", file=sys.stderr)
    return time.monotonic() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m airswarm.warmup", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--if-cold", action="store_true", help="do nothing if the stamp is current")
    parser.add_argument("--quiet", action="store_true", help="no line when done")
    args = parser.parse_args(argv)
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
