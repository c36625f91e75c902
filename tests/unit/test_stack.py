"""The airship stack: one airship between a sensor frame and an actuator frame, as every host
steps it, and a scenario meaning the same in every host (or refused where a host cannot fly it)."""

from __future__ import annotations

import textwrap
from dataclasses import replace

import numpy as np
import pytest

from airswarm.batch import run_scenario
from airswarm.live import _stack_plan, build_parser
from airswarm.scenario import ScenarioError, load_scenario
from airswarm.up import UpError, scenario_controller
from autopilot.core import Autopilot, FlightMode, InnerLoop, Measurement, TargetSetpoint
from autopilot.stack import AirshipStack, CruiseStep, Plan
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from sim_bridge.world import AirshipStart, World, WorldConfig

P = noamay_params()
TABLE = load_trim_table(P)
ROOT_SCENARIOS = "scenarios"


def _world(kinematic: bool = False) -> World:
    from sim_bridge.world import AirshipModel

    model = AirshipModel.KINEMATIC if kinematic else AirshipModel.SIX_DOF
    start = AirshipStart((0.0, 0.0, -120.0), 0.0, 5.0)
    return World(
        WorldConfig(starts=(start,), model=model, mean_wind_ned_mps=(0.0, 0.0, 0.0), seed=1)
    )


def _fly(stack: AirshipStack, world: World, seconds: float):
    outs = []
    for _ in range(round(seconds * 10)):
        out = stack.step(Measurement.from_sensors(world.sensors(0)))
        outs.append(out)
        world.command(0, np.zeros(world.U_cmd.shape[1]) if out.command is None else out.command)
        world.step(round(0.1 / world.dt_s))
    return outs


def test_a_target_airship_tracks_the_target_as_reported_from_its_first_step():
    world = _world(kinematic=True)
    reports = []

    def feed(t_s: float) -> TargetSetpoint:
        reports.append(t_s)
        return TargetSetpoint(200.0 + 2.0 * t_s, 0.0, 2.0, 0.0)

    stack = AirshipStack(1, Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC), Plan("target"),
                         targets=feed)  # fmt: skip
    _fly(stack, world, 60.0)
    assert stack.autopilot.mode is FlightMode.TARGET
    assert reports[0] == 0.0 and len(reports) >= 600  # asked at every step, on sim time
    p = world.sensors(0).p_ned_m
    assert abs(p[0] - (200.0 + 2.0 * 60.0)) < 150.0  # closing on the walking target


def test_a_cruise_schedule_changes_the_setpoint_at_its_sim_times():
    world = _world(kinematic=True)
    plan = Plan(
        "cruise", cruise=(CruiseStep(0.0, 5.0, 0.0, -120.0), CruiseStep(30.0, 5.0, 1.5708, -120.0))
    )
    stack = AirshipStack(1, Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC), plan)
    _fly(stack, world, 29.0)
    v_before = world.sensors(0).v_ned_mps
    _fly(stack, world, 40.0)
    v_after = world.sensors(0).v_ned_mps
    assert v_before[0] > 3.0 and abs(v_before[1]) < 1.0  # north
    assert v_after[1] > 3.0 and abs(v_after[0]) < 1.5  # then east


def test_a_kill_leaves_the_airship_uncontrolled_and_says_so_once():
    world = _world(kinematic=True)
    kills = []
    stack = AirshipStack(1, Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC),
                         Plan(kill_at_s=2.0), on_kill=lambda: kills.append(1))  # fmt: skip
    outs = _fly(stack, world, 5.0)
    assert all(o.command is not None for o in outs[:20])
    assert all(o.command is None for o in outs[20:])
    assert [e.text for o in outs for e in o.events if e.kind == "killed"] == ["killed"]
    assert kills == [1] and stack.killed


def test_dt_is_the_frames_sim_time_apart_and_a_reset_starts_again():
    world = _world(kinematic=True)
    ap = Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC)
    seen = []
    update = ap.update
    ap.update = lambda m, dt: (seen.append(dt), update(m, dt))[1]
    stack = AirshipStack(1, ap, Plan(), dt_first_s=0.1)
    m = Measurement.from_sensors(world.sensors(0))
    for t in (0.0, 0.1, 0.3, 5.0):
        stack.step(replace(m, t_s=t))
    stack.step(replace(m, t_s=5.1), reset=True)
    assert seen == pytest.approx([0.1, 0.1, 0.2, 1.0, 0.1])  # a long gap is stepped as 1 s


def test_a_plan_that_cannot_be_flown_is_refused():
    with pytest.raises(ValueError, match="start mode"):
        Plan("loiter")
    with pytest.raises(ValueError, match="cruise schedule"):
        Plan("cruise")
    with pytest.raises(ValueError, match="needs a mission"):
        Plan("mission")


def test_the_target_scenario_flies_target_in_the_batch_host_and_its_live_plan_is_the_same():
    path = f"{ROOT_SCENARIOS}/target_tracking.toml"
    scenario = load_scenario(path)
    result = run_scenario(replace(scenario, duration_s=5.0), progress=False)
    assert set(result.modes[1:, 0]) == {"TARGET"}
    args = build_parser().parse_args(["autopilot", "--sysid", "1", "--scenario", path])
    assert _stack_plan(args, scenario) == scenario.stack_plan(1, ground_start=False)
    assert _stack_plan(args, scenario).start_mode == "target"


def test_a_kill_in_an_autopilot_scenario_kills_in_the_batch_host(tmp_path):
    text = tmp_path / "kill.toml"
    text.write_text(textwrap.dedent("""
        [scenario]
        name = "kill"
        duration_s = 20.0
        model = "kinematic"
        controller = "autopilot"

        [[airship]]
        alt_m = 120.0
        airspeed_mps = 5.0

        [[fault]]
        kind = "kill"
        t_s = 10.0
        sysid = 1
    """), encoding="utf-8")  # fmt: skip
    result = run_scenario(load_scenario(text), progress=False)
    t = result.t_s
    assert set(result.modes[t >= 10.0, 0]) == {"KILLED"}
    assert set(result.modes[t < 10.0, 0]) == {"HOLD"}
    assert any("airship 1: killed" in n for n in result.notes)


def test_options_a_host_cannot_honour_are_refused_in_one_line(tmp_path, capsys):
    bad = tmp_path / "fault.toml"
    bad.write_text(    '[scenario]\nname = "x"\nduration_s = 5.0\n\n[[airship]]\nalt_m = 100.0\n\n'
                   '[[fault]]\nkind = "kill"\nt_s = 1.0\nsysid = 1\n', encoding="utf-8")  # fmt: skip
    with pytest.raises(ScenarioError, match="needs an autopilot"):
        load_scenario(bad)
    open_loop = f"{ROOT_SCENARIOS}/open_loop_cruise.toml"
    args = build_parser().parse_args(["autopilot", "--sysid", "1", "--scenario", open_loop])
    with pytest.raises(SystemExit) as e:
        _stack_plan(args, load_scenario(open_loop))
    assert e.value.code == 2 and "only the batch host plays" in capsys.readouterr().err
    with pytest.raises(UpError, match="without a swarm"):
        scenario_controller(f"{ROOT_SCENARIOS}/target_tracking.toml", "formation")
    assert scenario_controller(f"{ROOT_SCENARIOS}/target_tracking.toml", None) == "none"
    assert scenario_controller("scenarios/paper/boids_waypoint.toml", None) == "boids"
    with pytest.raises(UpError, match="boids swarm"):
        scenario_controller("scenarios/paper/boids_waypoint.toml", "rpso")


def test_a_swarm_members_preloaded_mission_waits_in_hold_and_a_mission_start_makes_it_the_task():
    from autopilot.mission import MissionCommand, MissionItem
    from swarm.agent import AgentConfig, SwarmAgent, SwarmController
    from swarm.mesh import LocalMesh, SwarmNode

    mission = (MissionItem(MissionCommand.WAYPOINT, 3000.0, 0.0, -120.0),)
    mesh = LocalMesh((1, 2))
    stacks = []
    for k in (1, 2):
        ap = Autopilot(P, TABLE, inner_loop=InnerLoop.KINEMATIC)
        agent = SwarmAgent(k, AgentConfig.from_params(SwarmController.FORMATION, ap.params),
                           np.random.default_rng([1, k]))  # fmt: skip
        for j in (1, 2):
            agent.member_alive(j)
        plan = Plan(mission=mission) if k == 2 else Plan()  # as an open-loop scenario gives it
        stacks.append(AirshipStack(k, ap, plan, swarm=SwarmNode(mesh.port(k), agent)))
    first, second = stacks
    assert second.autopilot.mission == mission and second.autopilot.mode is FlightMode.HOLD
    assert first.autopilot.mission == ()
    m = Measurement.from_sensors(_world(kinematic=True).sensors(0))
    for j in range(30):
        if j == 5:
            second.autopilot.set_mode(FlightMode.MISSION)  # what a MISSION_START does
        for stack in stacks:
            stack.step(replace(m, t_s=0.1 * j))
        mesh.end_frame()
    assert first.autopilot.mission == mission  # the task reached the other member by the mesh
