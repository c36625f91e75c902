"""Benchmarks behind ``airswarm bench``: each prints ratios measured in one run, never pass/fail.

Every module exposes ``figures(quick) -> dict[str, float]``; ``run_all`` merges them.
"""

from __future__ import annotations

from typing import TextIO

from bench import boids, control, live, mesh, swarm_algorithms, world

BENCHMARKS = (world, control, live, swarm_algorithms, boids, mesh)


def run_all(quick: bool = False, log: TextIO | None = None) -> dict[str, float]:
    figures: dict[str, float] = {}
    for module in BENCHMARKS:
        if log is not None:
            log.write(f"bench: {module.__name__} ...\n")
            log.flush()
        figures.update(module.figures(quick=quick))
    return figures
