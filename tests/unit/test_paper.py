"""``airswarm paper`` end to end on shortened copies of the paper's six scenarios."""

from __future__ import annotations

import csv
import io
import json
import re

import numpy as np
import pytest

from airswarm.paper import (
    EXPERIMENTS,
    PAPER_SCENARIOS,
    PAPER_TABLE,
    SeedsError,
    parse_seeds,
    run_paper,
)


def test_the_paper_table_has_every_experiment_beside_the_papers_numbers(tmp_path):
    short = tmp_path / "scenarios"
    short.mkdir()
    for c, t in EXPERIMENTS:  # the paper's files, flown for 8 s
        text = (PAPER_SCENARIOS / f"{c}_{t}.toml").read_text()
        text = re.sub(r"(?m)^duration_s = .*$", "duration_s = 8.0", text, count=1)
        (short / f"{c}_{t}.toml").write_text(text)
    log = io.StringIO()
    table = run_paper(tmp_path / "out", jobs=2, log=log, folder=short)
    on_disk = json.loads((tmp_path / "out" / "paper_table.json").read_text())
    assert on_disk == table
    assert set(table) == {"formation", "boids", "rpso"}
    for c, tasks in PAPER_TABLE.items():
        assert set(table[c]) == set(tasks) == {"waypoint", "target"}
        for t, roles in tasks.items():
            assert set(roles) <= set(table[c][t]), (c, t)  # every role the paper reports
            run = tmp_path / "out" / f"{c}_{t}"
            metrics = json.loads((run / "metrics.json").read_text())
            assert metrics["controller"] == c and metrics["task"] == t
            assert metrics["duration_s"] == 8.0  # the shortened copy was flown, not the original
            for role, stats in table[c][t].items():
                # one seed: the table is that run's own figures, not numbers made up beside it
                assert stats == {**{k: metrics["errors_m"][role][k] for k in ("mean", "std")},
                                 "closest_approach_m": metrics["min_separation_m"]}, role  # fmt: skip
                if role == "swarm_centre":
                    continue  # a swarm figure, not a column of per-airship rows
                # and those are the mean and std of the airships' logged errors in that role
                errors = _logged_errors(run / "telemetry.csv", role.removesuffix("s"))
                assert stats["mean"] == pytest.approx(float(np.mean(errors)), rel=1e-4, abs=1e-4)
                assert stats["std"] == pytest.approx(float(np.std(errors)), rel=1e-3, abs=1e-3)
    md = (tmp_path / "out" / "paper_table.md").read_text()
    assert "| formation | waypoint | followers | 3 | 6dof |" in md
    assert "| 3.05 | 3.26 |" in md and "| 18.72 | 7.34 |" in md  # the paper's, beside ours
    assert (tmp_path / "out" / "rpso_target" / "telemetry.csv").is_file()
    assert "[6/6]" in log.getvalue()


def _logged_errors(path, role: str) -> list[float]:
    """error_m of every telemetry row of airships in ``role`` (empty cells are not errors)."""
    with path.open(encoding="utf-8") as f:
        return [
            float(r["error_m"]) for r in csv.DictReader(f) if r["role"] == role and r["error_m"]
        ]


def test_missing_scenarios_are_named(tmp_path):
    import pytest

    with pytest.raises(FileNotFoundError, match=r"formation_waypoint\.toml"):
        run_paper(tmp_path / "out", folder=tmp_path)


def test_several_seeds_give_the_means_and_the_range_and_beyond_is_tabled_apart(tmp_path):
    short, beyond = tmp_path / "scenarios", tmp_path / "beyond"
    short.mkdir()
    beyond.mkdir()
    for c, t in EXPERIMENTS:
        text = (PAPER_SCENARIOS / f"{c}_{t}.toml").read_text()
        (short / f"{c}_{t}.toml").write_text(
            re.sub(r"(?m)^duration_s = .*$", "duration_s = 1.0", text, count=1)
        )
    text = (PAPER_SCENARIOS.parent / "beyond" / "boids_waypoint_6dof.toml").read_text()
    (beyond / "boids_waypoint_6dof.toml").write_text(
        re.sub(r"(?m)^duration_s = .*$", "duration_s = 1.0", text, count=1)
    )
    log = io.StringIO()
    table = run_paper(tmp_path / "out", jobs=2, log=log, folder=short, seeds=(1, 2), beyond=beyond,
                      only=frozenset({"boids_waypoint", "boids_waypoint_6dof"}))  # fmt: skip
    assert set(table) == {"boids"} and set(table["boids"]) == {"waypoint"}
    out = tmp_path / "out"
    stats = table["boids"]["waypoint"]["swarm_centre"]
    runs = [
        json.loads((out / "boids_waypoint" / f"seed_{k}" / "metrics.json").read_text())
        for k in (1, 2)
    ]
    means = [m["errors_m"]["swarm_centre"]["mean"] for m in runs]
    assert stats["runs"] == 2 and stats["mean"] == sum(means) / 2
    assert (stats["mean_min"], stats["mean_max"]) == (min(means), max(means))
    far = json.loads((out / "beyond_table.json").read_text())
    assert far["boids_waypoint_6dof"]["model"] == "6dof"
    assert far["boids_waypoint_6dof"]["errors_m"]["swarm_centre"]["runs"] == 2
    md = (out / "paper_table.md").read_text()
    assert "seeds 1, 2" in md and "## Beyond the paper" in md
    assert "| boids_waypoint_6dof | boids | waypoint | swarm_centre | 4 | 6dof |" in md
    assert "[4/4]" in log.getvalue()  # one experiment and one beyond, at 2 seeds each
    with pytest.raises(FileNotFoundError, match="no experiment boids_nowhere"):
        run_paper(tmp_path / "out", folder=short, only=frozenset({"boids_nowhere"}))


@pytest.mark.parametrize("text", ["", "x", "3-1", "1,-2", "-1"])
def test_seeds_that_are_not_seeds_are_refused(text):
    with pytest.raises(SeedsError):
        parse_seeds(text)


def test_seeds_are_ranges_and_lists():
    assert parse_seeds("1-3,7,2") == (1, 2, 3, 7)
