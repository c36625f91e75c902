"""``airswarm paper``: the paper's six experiments in fast time, and its Table I / II beside ours.

Each experiment is a scenario in scenarios/paper/ (formation, Boids and RPSO, each on the
waypoint and the target task, with the paper's team sizes and models). They run in the batch host
(airswarm/batch.py with the swarm agents of airswarm/batch_swarm.py), one process per core; each
run's full outputs (telemetry, metrics, report, plots) go to ``DIR/<controller>_<task>/``, and the
table to ``DIR/paper_table.json`` (``{CONTROLLER: {TASK: {ROLE: {"mean", "std"}}}}``, metres) and
``DIR/paper_table.md``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path


def _paper_scenarios() -> Path:
    """scenarios/paper of the source tree this package runs from, else of the working folder (an
    installed package has no scenarios beside it; the container image works in its source tree)."""
    beside = Path(__file__).resolve().parent.parent / "scenarios" / "paper"
    return beside if beside.is_dir() else Path.cwd() / "scenarios" / "paper"


PAPER_SCENARIOS = _paper_scenarios()

# Table I (mean) and Table II (standard deviation) of the paper, metres (DESIGN.md).
PAPER_TABLE: dict[str, dict[str, dict[str, dict[str, float]]]] = {
    "formation": {
        "waypoint": {"followers": {"mean": 3.05, "std": 3.26}},
        "target": {
            "leader": {"mean": 21.30, "std": 3.75},
            "followers": {"mean": 16.66, "std": 3.78},
        },
    },
    "boids": {
        "waypoint": {"swarm_centre": {"mean": 2.95, "std": 1.03}},
        "target": {"swarm_centre": {"mean": 5.95, "std": 2.55}},
    },
    "rpso": {
        "waypoint": {"swarm_centre": {"mean": 22.05, "std": 12.31}},
        "target": {"swarm_centre": {"mean": 18.72, "std": 7.34}},
    },
}
EXPERIMENTS = tuple((c, t) for c, tasks in PAPER_TABLE.items() for t in tasks)


def scenario_path(controller: str, task: str, folder: Path = PAPER_SCENARIOS) -> Path:
    return folder / f"{controller}_{task}.toml"


def run_experiment(controller: str, task: str, out_dir: str, seed: int | None,
                   folder: Path = PAPER_SCENARIOS) -> dict:  # fmt: skip
    """One experiment, in this process; returns its metrics (as written to metrics.json)."""
    from airswarm.batch import run_scenario
    from airswarm.report import write_outputs
    from airswarm.scenario import load_scenario

    scenario = load_scenario(scenario_path(controller, task, folder))
    result = run_scenario(scenario, seed=seed, progress=False)
    metrics = write_outputs(result, Path(out_dir) / f"{controller}_{task}")
    metrics["wall_s"] = result.wall_s
    return metrics


def run_paper(out: Path, seed: int | None = None, jobs: int | None = None, log=sys.stderr,
              folder: Path = PAPER_SCENARIOS) -> dict:  # fmt: skip
    """Run every experiment (the scenarios in ``folder``), write the tables; returns ours."""
    out.mkdir(parents=True, exist_ok=True)
    missing = [scenario_path(c, t, folder) for c, t in EXPERIMENTS]
    missing = [str(p) for p in missing if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"the paper's scenarios are missing: {', '.join(missing)}")
    jobs = jobs or max(1, min(len(EXPERIMENTS), os.cpu_count() or 1))
    metrics: dict[tuple[str, str], dict] = {}
    wall0 = time.perf_counter()
    log.write(f"airswarm paper: {len(EXPERIMENTS)} experiments on {jobs} processes -> {out}/\n")
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {
            pool.submit(run_experiment, c, t, str(out), seed, folder): (c, t)
            for c, t in EXPERIMENTS
        }
        for done, future in enumerate(as_completed(futures), start=1):
            c, t = futures[future]
            m = future.result()
            metrics[(c, t)] = m
            figures = ", ".join(f"{role} {s['mean']:.2f} m" for role, s in m["errors_m"].items())
            log.write(f"  [{done}/{len(EXPERIMENTS)}] {c:9s} {t:8s} {m['airships']} airships, "
                      f"{m['duration_s']:.0f} s in {m['wall_s']:.0f} s: {figures}\n")  # fmt: skip
            log.flush()
    table = {c: {t: _ours(metrics[(c, t)], c, t) for t in PAPER_TABLE[c]} for c in PAPER_TABLE}
    (out / "paper_table.json").write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    (out / "paper_table.md").write_text(_markdown(table, metrics, seed), encoding="utf-8")
    log.write(f"airswarm paper: done in {time.perf_counter() - wall0:.0f} s\n")
    return table


def _ours(m: dict, controller: str, task: str) -> dict[str, dict[str, float]]:
    """The roles the paper reports for this experiment (and the leader where we have it)."""
    roles = [r for r in ("leader", "followers", "swarm_centre") if r in m["errors_m"]]
    if controller != "formation":
        roles = [r for r in roles if r == "swarm_centre"]
    return {r: {"mean": m["errors_m"][r]["mean"], "std": m["errors_m"][r]["std"]} for r in roles}


def _markdown(table: dict, metrics: dict, seed: int | None) -> str:
    lines = [
        "# The paper's experiments, flown by airswarm",
        "",
        "Errors in metres, Euclidean (DESIGN.md): a follower's distance to its formation slot, the",
        "formation leader's distance to the target (target task) or off its leg (waypoint task), the",
        "swarm centre's distance off the route or to the target (Boids, RPSO). Paper: Table I (mean)",
        "and Table II (std) of Artaxo et al. Ours: one run per experiment"
        + (f", seed {seed}." if seed is not None else ", each scenario's own seed."),
        "",
        "| controller | task | role | airships | model | ours mean | ours std | paper mean | paper std |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c, tasks in table.items():
        for t, roles in tasks.items():
            m = metrics[(c, t)]
            for role, ours in roles.items():
                paper = PAPER_TABLE[c][t].get(role)
                pm, ps = (f"{paper['mean']:.2f}", f"{paper['std']:.2f}") if paper else ("-", "-")
                lines.append(f"| {c} | {t} | {role} | {m['airships']} | {m['model']} | "
                             f"{ours['mean']:.2f} | {ours['std']:.2f} | {pm} | {ps} |")  # fmt: skip
    lines += ["", "## Runs", "", "| experiment | seed | duration [s] | wall [s] | min separation [m] | "
              "swarm entropy, Balch [m] |", "|---|---|---|---|---|---|"]  # fmt: skip
    for (c, t), m in sorted(metrics.items()):
        sep = m["min_separation_m"]
        ent = m.get("swarm_entropy_m")
        lines.append(f"| [{c}_{t}]({c}_{t}/report.md) | {m['seed']} | {m['duration_s']:.0f} | "
                     f"{m['wall_s']:.1f} | {'-' if sep is None else f'{sep:.1f}'} | "
                     f"{'-' if ent is None else f'{ent:.1f}'} |")  # fmt: skip
    lines += [
        "",
        "The swarm entropy is Balch's hierarchic social entropy (swarm/entropy.py, exact over the",
        "minimum spanning tree), the mean over the run, of the members flying the task; RPSO's",
        "fitness uses the same one.",
        "",
    ]
    return "\n".join(lines)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "paper", help="run the paper's six experiments and write its table beside ours"
    )
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--seed", type=int, default=None, help="one seed for every experiment")
    p.add_argument("--jobs", type=int, default=None, help="processes (default: one per core)")
    p.set_defaults(func=_cmd_paper)


def _cmd_paper(args) -> int:
    try:
        table = run_paper(Path(args.out), args.seed, args.jobs)
    except FileNotFoundError as e:
        print(f"airswarm paper: {e}", file=sys.stderr)
        return 2
    print(f"{'controller':10s} {'task':9s} {'role':13s} {'ours':>14s} {'paper':>14s}")
    for c, tasks in table.items():
        for t, roles in tasks.items():
            for role, ours in roles.items():
                paper = PAPER_TABLE[c][t].get(role)
                p = f"{paper['mean']:6.2f} / {paper['std']:5.2f}" if paper else "-"
                print(
                    f"{c:10s} {t:9s} {role:13s} {ours['mean']:6.2f} / {ours['std']:5.2f} {p:>14s}"
                )
    print(f"tables in {args.out}/paper_table.md and paper_table.json")
    return 0
