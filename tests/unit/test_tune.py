"""Parameter files (--params of run, paper and up) and ``airswarm tune``."""

from __future__ import annotations

import json
import math
import re
from dataclasses import fields

import pytest

from airswarm import cli
from airswarm.paper import PAPER_SCENARIOS, run_paper
from airswarm.params_file import ParamsFileError, load_params_file, write_params_file
from airswarm.tune import Candidate, Space, cell_objective, optimise
from autopilot.guidance import DEFAULT_GAINS, FOLLOWER_GAINS_SMC
from autopilot.params import PARAM_DEFS, AutopilotParams
from swarm.agent import AgentConfig, SwarmController
from swarm.boids import DEFAULT_PARAMS as BOIDS
from swarm.rpso import DEFAULT_PARAMS as RPSO

BOIDS_TARGET = PAPER_SCENARIOS / "boids_target.toml"


def test_the_controllers_gain_parameters_default_to_the_gains_flown_without_them():
    p = AutopilotParams.defaults()
    assert p.boids_params() == BOIDS and p.rpso_params() == RPSO
    assert p.follower_gains(True) == FOLLOWER_GAINS_SMC
    assert p.follower_gains(False) == DEFAULT_GAINS
    config = AgentConfig.from_params(SwarmController.BOIDS, p)
    assert config.boids == BOIDS and config.rpso == RPSO
    # and a parameter set reaches the record the agent flies, the others left as they were
    q = AutopilotParams.from_values({"BOID_K_A": 0.5, "RPSO_B2": 0.3})
    assert q.boids_params().k_a == 0.5 and q.rpso_params().b2 == 0.3
    assert [getattr(q.boids_params(), f.name) for f in fields(BOIDS) if f.name != "k_a"] == [
        getattr(BOIDS, f.name) for f in fields(BOIDS) if f.name != "k_a"
    ]


def test_a_parameter_file_round_trips(tmp_path):
    values = {"BOID_K_A": 0.1 + 0.2, "RPSO_R_S": 12345.678901234567, "FOL_SMC_KEPS": -0.25}
    path = tmp_path / "p.toml"
    write_params_file(path, values, about={"seeds": [1, 2], "objective": 3.5}, comment="a\nb")
    assert load_params_file(path) == tuple(values.items())  # every bit of every float


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("[autopilot\nBOID_K_A = 1", "not valid TOML"),
        ("[autopilot]\nBOID_K_Z = 1", "BOID_K_Z: unknown parameter"),
        ("[autopilot]\nBOID_K_A = 50", "BOID_K_A: 50 is outside [0.01, 2] 1/s"),
        ("[autopilot]\nBOID_K_A = 'fast'", "BOID_K_A: expected a number"),
        # each in range, together against the SFKC's stability condition k_zeta > k_rho
        ("[autopilot]\nFOL_SMC_KRHO = 0.5\nFOL_SMC_KZETA = 0.4", "k_zeta > k_rho"),
        ("[tune]\nseeds = [1]", "no [autopilot] table"),
        ("[autopilot]\n[gains]\nx = 1", "unknown table 'gains'"),
    ],
)
def test_a_broken_or_unknown_or_out_of_range_file_is_refused_with_one_line(
    tmp_path, capsys, text, reason
):
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(ParamsFileError, match=re.escape(reason)):
        load_params_file(path)
    # each command that takes --params says so in one line and exits 2, before it flies anything
    scenario = str(BOIDS_TARGET)
    for argv in (["run", scenario, "--out", str(tmp_path / "r")],
                 ["paper", "--out", str(tmp_path / "p")], ["up"]):  # fmt: skip
        assert cli.main([*argv, "--params", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and reason in err and str(path) in err, err
    assert not (tmp_path / "r").exists()


def test_a_missing_file_and_an_unknown_name_to_tune_are_one_line_and_exit_2(tmp_path, capsys):
    with pytest.raises(ParamsFileError, match="cannot read"):
        load_params_file(tmp_path / "none.toml")
    argv = ["tune", str(BOIDS_TARGET), "--out", str(tmp_path / "t")]
    assert cli.main([*argv, "--params", "BOID_K_A,NOPE"]) == 2
    assert capsys.readouterr().err == (
        "airswarm tune: unknown parameter 'NOPE' (see docs/parameters.md)\n"
    )
    assert cli.main([*argv, "--params", "GF_ACTION"]) == 2  # a choice, not a gain
    assert "cannot be tuned" in capsys.readouterr().err


def test_the_optimiser_finds_the_minimum_of_a_known_function():
    # a bowl whose minimum (BOID_K_A = 0.9, BOID_T_LEAD = 21 s) is far from the start (the
    # defaults 0.25, 6 s): CMA-ES must walk there, with the objective it is told alone
    space = Space.of(["BOID_K_A", "BOID_T_LEAD"])

    def bowl(cands: list[Candidate], done) -> None:
        for c in cands:
            c.objective = (c.values["BOID_K_A"] - 0.9) ** 2 + (
                (c.values["BOID_T_LEAD"] - 21) / 30
            ) ** 2
            done(c)

    start = {"BOID_K_A": 0.25, "BOID_T_LEAD": 6.0}
    result = optimise(space, start, bowl, budget=150, sigma=0.3)
    assert len(result.history) == 150 and result.history[0].values == start
    assert result.best.values["BOID_K_A"] == pytest.approx(0.9, abs=0.02)
    assert result.best.values["BOID_T_LEAD"] == pytest.approx(21.0, abs=0.6)
    assert result.best.objective == min(c.objective for c in result.history)


def test_the_unit_box_maps_both_ways_and_wide_ranges_on_a_log_scale():
    space = Space.of(["RPSO_R_S", "BOID_T_LEAD"])
    assert list(space.log) == [True, False]  # 10 m .. 100 km: four decades; 0 .. 30 s linear
    values = {"RPSO_R_S": 2000.0, "BOID_T_LEAD": 6.0}
    x = space.to_unit(list(values.values()))
    assert x[0] == pytest.approx(math.log10(2000 / 10) / 4)  # a quarter of the box a decade
    assert x[1] == pytest.approx(6.0 / 30.0)
    assert space.from_unit(x) == pytest.approx(values)


def test_the_objective_is_the_cells_mean_plus_std_and_the_separation_penalty():
    runs = [{"errors_m": {"swarm_centre": {"mean": 4.0, "std": 2.0}}, "min_separation_m": 20.0},
            {"errors_m": {"swarm_centre": {"mean": 6.0, "std": 4.0}}, "min_separation_m": 12.5}]  # fmt: skip
    got = cell_objective(runs, "boids")
    # the paper's table: mean 5 m, std 3 m over the runs; closest 12.5 m, 2.5 m short of 15 m
    assert got == {"error_m": 8.0, "closest_m": 12.5, "penalty": 25.0, "objective": 33.0}


def _run_metrics(tmp_path, name, *extra, scenario=BOIDS_TARGET):
    out = tmp_path / name
    argv = ["run", str(scenario), "--out", str(out), "--quiet", "--seed", "1", *extra]
    assert cli.main(argv) == 0
    return json.loads((out / "metrics.json").read_text())


def test_run_with_params_flies_them(tmp_path):
    # the Boids attraction weakened tenfold: the flock, starting 60 m behind the walking target
    # (the paper cell's harder start), keeps pace with the target (the goal's velocity is still
    # mimicked) but no longer closes on it
    weak = tmp_path / "weak.toml"
    write_params_file(weak, {"BOID_K_A": 0.025})
    acquire = BOIDS_TARGET.parents[1] / "beyond" / "boids_target_acquire.toml"
    default = _run_metrics(tmp_path, "default", "--duration-s", "40", scenario=acquire)
    weakened = _run_metrics(
        tmp_path, "weak", "--duration-s", "40", "--params", str(weak), scenario=acquire
    )
    d, w = default["errors_m"]["swarm_centre"], weakened["errors_m"]["swarm_centre"]
    assert w["mean"] > d["mean"] + 10.0, (d, w)


def test_paper_with_params_marks_the_cells_that_fly_them(tmp_path):
    short = tmp_path / "scenarios"
    short.mkdir()
    for f in PAPER_SCENARIOS.glob("*.toml"):
        text = re.sub(r"(?m)^duration_s = .*$", "duration_s = 8.0", f.read_text(), count=1)
        (short / f.name).write_text(text)
    params = (("BOID_K_A", 0.3),)
    table = run_paper(tmp_path / "out", jobs=2, folder=short, log=open("/dev/null", "w"),  # noqa: SIM115
                      only=frozenset({"boids_target", "rpso_target"}), params=params,
                      params_name="tuned.toml")  # fmt: skip
    assert table["boids"]["target"]["swarm_centre"]["params"] == "tuned.toml"
    assert "params" not in table["rpso"]["target"]["swarm_centre"]  # RPSO reads no BOID_*
    md = (tmp_path / "out" / "paper_table.md").read_text()
    assert re.search(r"\| boids \| target \| swarm_centre \|.* tuned \|$", md, re.M)
    assert re.search(r"\| rpso \| target \| swarm_centre \|.* default \|$", md, re.M)
    assert "BOID_K_A = 0.3" in md


def test_a_tiny_tune_improves_a_detuned_start_and_its_best_is_what_run_flies(tmp_path, capsys):
    start = tmp_path / "detuned.toml"
    write_params_file(start, {"BOID_K_A": 0.02})  # the attraction an order of magnitude weak
    out = tmp_path / "tune"
    argv = ["tune", str(BOIDS_TARGET), "--out", str(out), "--seeds", "1", "--budget", "5",
            "--duration-s", "30", "--start", str(start), "--params", "BOID_K_A,BOID_K_GOAL",
            "--sigma", "0.3", "--quiet"]  # fmt: skip
    assert cli.main(argv) == 0
    history = json.loads((out / "history.json").read_text())
    assert len(history) == 5 and history[0]["values"]["BOID_K_A"] == 0.02
    best = min(history, key=lambda c: c["objective"])
    assert best["objective"] < history[0]["objective"]  # better than the detuned start
    assert (out / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tuned = dict(load_params_file(out / "tuned.toml"))
    assert tuned == best["values"]
    # flown again by `airswarm run` with the file: its metrics give the same objective, taken
    # as docs/tuning.md defines it (swarm centre mean + std, 10 per metre under 15 m)
    m = _run_metrics(tmp_path, "again", "--duration-s", "30", "--params", str(out / "tuned.toml"))
    e = m["errors_m"]["swarm_centre"]
    penalty = 10.0 * max(0.0, 15.0 - m["min_separation_m"])
    assert e["mean"] + e["std"] + penalty == pytest.approx(best["objective"], rel=1e-12)
    assert f"{best['objective']:.3f} best" in capsys.readouterr().out


def test_every_tunable_of_the_default_sets_is_a_float_gain_of_the_schema():
    from airswarm.tune import DEFAULT_TUNED

    for names in DEFAULT_TUNED.values():
        Space.of(names)
        assert all(PARAM_DEFS[n].kind is float for n in names)


def test_a_scenarios_own_gains_are_held_to_the_records_conditions_too(tmp_path):
    from airswarm.scenario import ScenarioError, load_scenario

    text = BOIDS_TARGET.read_text() + "\n[autopilot]\nFOL_KIN_KZETA = 0.05\n"  # below k_rho 0.1
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ScenarioError, match=re.escape("k_zeta > k_rho")):
        load_scenario(tmp_path / "s.toml")
