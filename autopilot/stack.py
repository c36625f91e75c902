"""One airship between a sensor frame and an actuator frame, the same in every host.

`AirshipStack` owns what one airship is between the world's sensors and the world's actuators: its
autopilot (autopilot/core.py), its swarm agent on its mesh (swarm/mesh.py's `SwarmNode`, when it
has one), the failures injected into it (autopilot/failures.py), the scenario's schedule for it
(start mode, cruise setpoints, failures, kill), and one clock: the sim time of the frames it is
stepped with. Staleness, leases as the agent sees them, timers and the dt of the controllers are
all counted on it, so ten times real time changes nothing but the wall clock.

Three hosts step it and only move frames:

* the live autopilot process (autopilot/node.py): a frame from the world over Zenoh, the answer
  back, the MAVLink endpoint polled between frames;
* the fast-time batch host (airswarm/batch.py): every airship's stack in one process;
* the batch swarm (airswarm/batch_swarm.py): the same with an in-process mesh (`LocalMesh`).

What the hosts give it (the mesh port, the failure holder, the target feed, what a kill does) is
given, not re-implemented beside it. So a scenario means the same thing in every host: the start
mode, a cruise schedule, ``[[fault]]`` failures and kills, a target to track, the swarm's start.

A kill is the host's to carry out (`on_kill`): the live process SIGKILLs itself (the peers see its
sockets go), the batch host leaves the airship uncontrolled (thrust off, surfaces neutral, as the
world does to an airship whose autopilot is gone) and takes its token off the mesh.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from autopilot.core import (
    Autopilot,
    AutopilotOutput,
    CruiseSetpoint,
    FlightMode,
    InnerLoop,
    Measurement,
    TargetSetpoint,
)
from autopilot.failures import HEALTHY, Failures, FailureSchedule
from autopilot.mission import MissionItem

DT_MAX_S = 1.0  # a longer gap between frames of one stream (frames skipped) is stepped as this
KILL_EPS_S = 1e-9  # a kill stamped at a frame's time happens at that frame
GROUND_START_STEP = 1  # the control step at which the scenario's ground station starts a swarm
START_MODES = ("hold", "mission", "target", "cruise", "return", "land")
# STATUSTEXT severities of the stack's events (MAV_SEVERITY: 2 critical, 4 warning, 5 notice,
# 6 info)
EVENT_SEVERITY = {
    "fence": 2,  # a geofence breach (PX4 reports its geofence violation as critical)
    "fence_ok": 6,
    "refused": 4,
    "landed": 5,
    "mode": 6,
    "reached": 6,
    "finished": 5,
    "armed": 5,
    "disarmed": 5,
    "swarm": 5,  # a member lost, a new leader, the task started
    "swarm_warning": 4,  # the mission uploaded here was superseded
    "swarm_failed": 2,
    "failure": 4,  # a failure injected, or cleared
    "killed": 2,
}


class Event(NamedTuple):
    """Something the airship did that its ground station (live) or the run's log (batch) is told."""

    severity: int  # MAV_SEVERITY
    text: str
    kind: str
    seq: int = -1  # the mission item, for "reached"


@dataclass(frozen=True)
class CruiseStep:
    """From ``t_s`` on, fly this airspeed, heading and height (the scenario's cruise schedule)."""

    t_s: float
    airspeed_mps: float
    heading_rad: float
    down_m: float


@dataclass(frozen=True)
class SwarmStart:
    """The scenario's ground station for a swarm: at control step `GROUND_START_STEP` it loads the
    mission into this airship and starts the task here (the batch host's stand-in for the MAVSDK
    script that does it live; a live airship does it itself only when told, ``--ground-start``)."""

    task: str  # "mission" or "target"
    mission: tuple[MissionItem, ...]


@dataclass(frozen=True)
class Plan:
    """What the scenario says of one airship, in the stack's terms (airswarm/scenario.py builds it)."""

    start_mode: str = "hold"  # one of START_MODES (a swarm member starts in HOLD)
    mission: tuple[MissionItem, ...] = ()  # loaded at start (a swarm member's waits for a start)
    cruise: tuple[CruiseStep, ...] = ()
    schedule: FailureSchedule = field(default_factory=FailureSchedule)
    kill_at_s: float | None = None
    swarm_start: SwarmStart | None = None

    def __post_init__(self) -> None:
        if self.start_mode not in START_MODES:
            raise ValueError(
                f"start mode {self.start_mode!r} is not one of {', '.join(START_MODES)}"
            )
        if self.start_mode == "cruise" and not self.cruise:
            raise ValueError("start mode cruise needs a cruise schedule")
        if self.start_mode == "mission" and not self.mission:
            raise ValueError("start mode mission needs a mission")


class LocalFailures:
    """The failures in force where no MAVLink endpoint holds them (the batch host)."""

    def __init__(self) -> None:
        self.failures: Failures = HEALTHY

    def set_failures(self, failures: Failures) -> None:
        self.failures = failures


@dataclass
class StackOutput:
    """One frame's answer: the command for the world and what happened."""

    command: np.ndarray | None  # 10 actuators (6-DOF) or (u, r, vd) (kinematic); None: killed
    autopilot: AutopilotOutput | None
    agent: object | None  # the swarm agent's AgentOutput, when it has one
    events: list[Event]
    mission_changed: bool = False  # the swarm replaced the autopilot's mission


TargetFeed = Callable[[float], TargetSetpoint | None]  # the target as reported at a sim time


class AirshipStack:
    """One airship's autopilot, swarm agent, failures and schedule, stepped on sim time."""

    def __init__(self, sysid: int, autopilot: Autopilot, plan: Plan | None = None, *,
                 swarm=None, failures=None, targets: TargetFeed | None = None,
                 on_kill: Callable[[], None] | None = None, dt_first_s: float = 0.1) -> None:  # fmt: skip
        self.sysid = sysid
        self.autopilot = autopilot
        self.plan = plan or Plan()
        self.swarm = swarm  # a swarm.mesh.SwarmNode, stepped before the autopilot every frame
        self.failure_holder = failures if failures is not None else LocalFailures()
        self.targets = targets
        self.on_kill = on_kill
        self.dt_first_s = dt_first_s
        self.killed = False
        self.steps = 0
        self.last_output: AutopilotOutput | None = None
        self.last_agent = None
        self._last_t_s: float | None = None
        self._held: dict[int, float] = {}  # stuck surfaces' deflections (Failures.apply_actuators)
        self._kinematic = autopilot.inner_loop is InnerLoop.KINEMATIC
        self._start()

    @property
    def last_t_s(self) -> float | None:
        """The sim time of the last frame stepped (None: none yet)."""
        return self._last_t_s

    @property
    def failures(self) -> Failures:
        return self.failure_holder.failures

    # --- the scenario's start -----------------------------------------------------------------------
    def _start(self) -> None:
        ap, plan = self.autopilot, self.plan
        if plan.mission:  # as if uploaded: a MISSION_START flies it (a swarm member's, as its task)
            ap.set_mission(plan.mission)
        if self.swarm is not None:
            ap.set_mode(FlightMode.HOLD)  # the swarm agent takes it from here
            return
        mode = plan.start_mode
        if mode == "mission":
            ap.set_mode(FlightMode.MISSION)
        elif mode == "cruise":
            self._cruise(0.0)
        elif mode == "return":
            ap.set_mode(FlightMode.RETURN)
        elif mode == "land":
            ap.set_mode(FlightMode.LAND)
        elif mode != "target":  # TARGET waits for the first report of the target (`step`)
            ap.set_mode(FlightMode.HOLD)

    def _cruise(self, t_s: float) -> None:
        active = [c for c in self.plan.cruise if c.t_s <= t_s + 1e-9]
        if active:
            c = active[-1]
            setpoint = CruiseSetpoint(c.airspeed_mps, c.heading_rad, c.down_m)
            if self.autopilot.mode is FlightMode.CRUISE:
                self.autopilot.update_setpoint(setpoint)
            else:
                self.autopilot.set_mode(FlightMode.CRUISE, setpoint)

    def _target(self, t_s: float) -> TargetSetpoint | None:
        return self.targets(t_s) if self.targets is not None else None

    def _ground_start(self, t_s: float) -> None:
        start = self.plan.swarm_start
        ap = self.autopilot
        ap.set_mission(start.mission)
        if start.task == "target":
            target = self._target(t_s)
            if target is not None:
                ap.set_mode(FlightMode.TARGET, target)
        else:
            ap.set_mode(FlightMode.MISSION)

    # --- a frame ------------------------------------------------------------------------------------
    def step(self, m: Measurement, reset: bool = False) -> StackOutput:
        """Answer one sensor frame; ``reset``: a new stream (no previous frame to take dt from)."""
        t_s = m.t_s
        events: list[Event] = []
        if self.killed:
            return StackOutput(None, None, None, events)
        if self.plan.kill_at_s is not None and t_s >= self.plan.kill_at_s - KILL_EPS_S:
            self.killed = True
            events.append(Event(EVENT_SEVERITY["killed"], "killed", "killed"))
            if self.swarm is not None:
                self.swarm.close()  # its token goes: the others lose it
            if self.on_kill is not None:
                self.on_kill()
            return StackOutput(None, None, None, events)
        first = reset or self._last_t_s is None
        dt = self.dt_first_s if first else min(t_s - self._last_t_s, DT_MAX_S)
        self._last_t_s = t_s
        self._update_failures(t_s, events)
        failures = self.failures
        agent_out, mission_changed = None, False
        if self.swarm is not None:
            if self.plan.swarm_start is not None and self.steps == GROUND_START_STEP:
                self._ground_start(t_s)
            self.swarm.set_radio(not failures.radio_off, t_s)
            agent_out = self._step_swarm(m, dt, events)
            mission_changed = bool(agent_out is not None and agent_out.mission_changed)
        else:
            self._follow_schedule(t_s)
        out = self.autopilot.update(m, dt)
        self.last_output, self.last_agent = out, agent_out
        for e in out.events:
            events.append(Event(EVENT_SEVERITY.get(e.kind, 6), e.text, e.kind, e.seq))
        if out.command is not None:
            command = failures.apply_actuators(out.command.to_array(), self._held)
        else:  # the pseudo-kinematic airship: the references are its commands
            command = np.asarray(failures.apply_kinematic(out.kinematic_command))
        self.steps += 1
        return StackOutput(command, out, agent_out, events, mission_changed)

    def _update_failures(self, t_s: float, events: list[Event]) -> None:
        if not self.plan.schedule:
            return
        now = self.plan.schedule.due(t_s, self.failures, kinematic=self._kinematic)
        if now != self.failures:
            self.failure_holder.set_failures(now)
            events.append(
                Event(EVENT_SEVERITY["failure"], f"failure injection: {now.describe()}", "failure")
            )

    def _follow_schedule(self, t_s: float) -> None:
        """A TARGET airship tracks the target as reported; a cruise schedule's next leg starts."""
        ap = self.autopilot
        if self.plan.start_mode == "target" and self.steps == 0:
            target = self._target(t_s)
            if target is not None:
                ap.set_mode(FlightMode.TARGET, target)
        elif ap.mode is FlightMode.TARGET:
            target = self._target(t_s)
            if target is not None:
                ap.update_setpoint(target)
        elif ap.mode is FlightMode.CRUISE and self.plan.cruise:
            self._cruise(t_s)

    def _step_swarm(self, m: Measurement, dt: float, events: list[Event]):
        """The swarm agent sets this frame's setpoint; its news goes to the events.

        A fault in the swarm layer must not take the autopilot down with it: the agent is switched
        off, the airship holds where it is, and the events (and stderr) say why.
        """
        try:
            out = self.swarm.step(self.autopilot, m, dt)
        except Exception as e:  # the autopilot flies on without its swarm agent
            traceback.print_exc()
            self.swarm = None
            self.autopilot.set_mode(FlightMode.HOLD)
            events.append(Event(EVENT_SEVERITY["swarm_failed"],
                                f"swarm agent failed ({type(e).__name__}); holding", "swarm"))  # fmt: skip
            return None
        for text in out.texts:
            events.append(Event(EVENT_SEVERITY["swarm"], text, "swarm"))
        for text in out.warnings:  # e.g. this airship's upload superseded by another's
            events.append(Event(EVENT_SEVERITY["swarm_warning"], text, "swarm"))
        return out
