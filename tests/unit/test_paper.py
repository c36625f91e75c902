"""``airswarm paper`` end to end on shortened copies of the paper's six scenarios."""

from __future__ import annotations

import io
import json
import re

from airswarm.paper import EXPERIMENTS, PAPER_SCENARIOS, PAPER_TABLE, run_paper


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
            for stats in table[c][t].values():
                assert set(stats) == {"mean", "std"} and stats["mean"] >= 0.0
    md = (tmp_path / "out" / "paper_table.md").read_text()
    assert "| formation | waypoint | followers | 3 | 6dof |" in md
    assert "| 3.05 | 3.26 |" in md and "| 18.72 | 7.34 |" in md  # the paper's, beside ours
    assert (tmp_path / "out" / "rpso_target" / "telemetry.csv").is_file()
    assert "[6/6]" in log.getvalue()


def test_missing_scenarios_are_named(tmp_path):
    import pytest

    with pytest.raises(FileNotFoundError, match=r"formation_waypoint\.toml"):
        run_paper(tmp_path / "out", folder=tmp_path)
