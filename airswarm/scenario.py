"""Scenario files: TOML, validated against declarative schemas, loaded into frozen dataclasses.

A scenario names the world (home, wind, turbulence, airships, targets) and what each airship is
told to do. A broken file is reported as one line, ``FILE: table.field: reason``, and nothing runs.
See docs/scenarios.md for the format, and scenarios/ for examples.
"""

from __future__ import annotations

import enum
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from autopilot import failures as fi
from autopilot.mavlink.geo import Home
from autopilot.mission import MissionCommand, MissionItem
from autopilot.params import PARAM_DEFS, AutopilotParams
from sim_bridge import targets as tg
from sim_bridge.noamay import noamay_params
from sim_bridge.param_schema import REQUIRED, Field, SchemaError, parse_table, record_fields
from sim_bridge.turbulence import (
    OPEN_TERRAIN_ROUGHNESS_M,
    TurbulenceSeverity,
    w20_for,
    w20_from_mean_wind,
)
from sim_bridge.wind import WindFromDirection
from sim_bridge.world import AirshipModel, AirshipStart, WorldConfig


class Controller(enum.Enum):
    OPEN_LOOP = "open_loop"  # the airships follow their command schedules
    AUTOPILOT = "autopilot"  # each airship's autopilot flies its mode and the mission
    # a swarm: each airship's swarm agent (swarm/agent.py) sets its autopilot's setpoints
    FORMATION = "formation"  # leader/follower: the lowest id leads, the others hold their slots
    BOIDS = "boids"
    RPSO = "rpso"

    @property
    def is_swarm(self) -> bool:
        return self in (Controller.FORMATION, Controller.BOIDS, Controller.RPSO)


class Task(enum.Enum):
    """What a run's error_m measures (docs/contracts.md: metres, Euclidean)."""

    NONE = "none"
    SPEED_STEPS = "speed_steps"  # airspeed minus its reference, m/s (reported in error_m)
    WAYPOINT = "waypoint"  # distance off the mission leg (cross-track), on legs only
    HOVER = "hover"  # distance to the hover centre
    TARGET = "target"  # horizontal distance to the target


_P = noamay_params()
_THRUST_MAX = _P.thrust_max_n
_TILT_MIN, _TILT_MAX = math.degrees(_P.tilt_min_rad), math.degrees(_P.tilt_max_rad)
_SURF = math.degrees(_P.surface_max_rad)

SCENARIO_FIELDS = (
    Field("name", str, description="a short name"),
    Field("description", str, ""),
    Field("duration_s", float, REQUIRED, 0.1, 86400.0, "s", "how long to fly"),
    Field(
        "model", str, "6dof", choices=tuple(m.value for m in AirshipModel), description="dynamics"
    ),
    Field("seed", int, 0, 0, 2**63 - 1, description="seed of every random process"),
    Field("physics_rate_hz", float, 100.0, 10.0, 1000.0, "Hz", "physics steps per second"),
    Field("log_rate_hz", float, 10.0, 0.1, 100.0, "Hz", "telemetry rows per airship per second"),
    Field(
        "controller",
        str,
        "open_loop",
        choices=tuple(c.value for c in Controller),
        description="who flies",
    ),
    Field(
        "task",
        str,
        "none",
        choices=tuple(t.value for t in Task),
        description="what the error measures",
    ),
    Field("control_rate_hz", float, 10.0, 1.0, 100.0, "Hz", "autopilot updates per second"),
)
HOME_FIELDS = record_fields(Home)  # the home's own schema (autopilot/mavlink/geo.py)
# [wind] turbulence = "mean_wind": W20 from the mean wind's log profile (sim_bridge/turbulence.py,
# w20_from_mean_wind); the other choices are MIL-F-8785C's presets, explicit intensities.
MEAN_WIND_TURBULENCE = "mean_wind"
TURBULENCE_CHOICES = (
    "none",
    MEAN_WIND_TURBULENCE,
    *(s.name.lower() for s in TurbulenceSeverity if s is not TurbulenceSeverity.NONE),
)
WIND_FIELDS = (
    Field("speed_mps", float, 0.0, 0.0, 30.0, "m/s", "mean wind speed, at height_m"),
    Field("from_deg", float, 0.0, 0.0, 360.0, "deg", "direction the mean wind blows from"),
    Field(
        "height_m",
        float,
        -1.0,
        -1.0,
        3000.0,
        "m",
        "height above ground speed_mps is given at; -1: the airships' mean start height",
    ),
    Field(
        "roughness_m",
        float,
        OPEN_TERRAIN_ROUGHNESS_M,
        1e-4,
        2.0,
        "m",
        "terrain roughness length z0 of the log profile (0.03: open grassland)",
    ),
    Field(
        "turbulence",
        str,
        "none",
        choices=TURBULENCE_CHOICES,
        description="mean_wind: W20 from the mean wind; light | moderate | severe: the presets",
    ),
    Field(
        "w20_mps", float, -1.0, -1.0, 40.0, "m/s", "MIL-F-8785C W20; overrides turbulence if >= 0"
    ),
    Field("v_min_mps", float, 3.0, 0.1, 20.0, "m/s", "frozen-turbulence airspeed clamp"),
)
AIRSHIP_FIELDS = (
    Field("role", str, "member", choices=("leader", "follower", "member")),
    Field(
        "mode",
        str,
        "hold",
        choices=("hold", "mission", "target", "cruise", "return", "land"),
        description="the autopilot's flight mode at the start (controller = autopilot)",
    ),
    Field("north_m", float, 0.0, -1e6, 1e6, "m"),
    Field("east_m", float, 0.0, -1e6, 1e6, "m"),
    Field("alt_m", float, 100.0, 0.0, 3000.0, "m", "height above home"),
    Field("yaw_deg", float, 0.0, -360.0, 360.0, "deg"),
    Field("airspeed_mps", float, 0.0, 0.0, 15.0, "m/s", "initial forward airspeed"),
)
COMMAND_6DOF_FIELDS = (
    Field("t_s", float, 0.0, 0.0, 86400.0, "s", "time from which the command holds"),
    Field("thrust_n", "floats", (0.0,) * 4, 0.0, _THRUST_MAX, "N", size=4),
    Field("tilt_deg", "floats", (0.0,) * 4, _TILT_MIN, _TILT_MAX, "deg", size=4),
    Field("elevator_deg", float, 0.0, -_SURF, _SURF, "deg"),
    Field("rudder_deg", float, 0.0, -_SURF, _SURF, "deg"),
)
COMMAND_KINEMATIC_FIELDS = (
    Field("t_s", float, 0.0, 0.0, 86400.0, "s", "time from which the command holds"),
    Field("airspeed_mps", float, 0.0, 0.0, 15.0, "m/s"),
    Field("yaw_rate_degps", float, 0.0, -90.0, 90.0, "deg/s"),
    Field("climb_rate_mps", float, 0.0, -10.0, 10.0, "m/s"),
)
SETPOINT_FIELDS = (
    Field("t_s", float, 0.0, 0.0, 86400.0, "s", "time from which the setpoint holds"),
    Field("airspeed_mps", float, REQUIRED, 0.0, 15.0, "m/s"),
    Field("heading_deg", float, 0.0, -360.0, 360.0, "deg"),
    Field("alt_m", float, -1.0, -1.0, 3000.0, "m", "height above home; -1 keeps the start height"),
)
MISSION_ITEM_FIELDS = (
    Field("kind", str, REQUIRED, choices=tuple(c.value for c in MissionCommand)),
    Field("north_m", float, math.nan, -1e6, 1e6, "m", "NaN or absent: where the airship is"),
    Field("east_m", float, math.nan, -1e6, 1e6, "m"),
    Field(
        "alt_m", float, -1.0, -1.0, 3000.0, "m", "height above home; -1 keeps the present height"
    ),
    Field("acceptance_m", float, 10.0, 0.5, 1000.0, "m"),
    Field("hold_s", float, 0.0, 0.0, 86400.0, "s"),
    Field("hover_radius_m", float, 20.0, 1.0, 1000.0, "m"),
    Field("speed_mps", float, math.nan, 0.0, 15.0, "m/s"),
    Field("jump_to", int, -1, -1, 10000),
    Field("repeat", int, 0, 0, 10000),
    Field("turns", float, 0.0, 0.0, 1000.0),
)
# a [[fault]] kind other than kill -> (FAILURE_UNIT, FAILURE_TYPE, instance; None: the fault's own)
FAULT_FAILURES = {
    "thruster_off": (fi.FailureUnit.SYSTEM_MOTOR, fi.FailureType.OFF, None),
    "surface_off": (fi.FailureUnit.SYSTEM_SERVO, fi.FailureType.OFF, None),
    "surface_stuck": (fi.FailureUnit.SYSTEM_SERVO, fi.FailureType.STUCK, None),
    "link_off": (fi.FailureUnit.SYSTEM_MAVLINK_SIGNAL, fi.FailureType.OFF, fi.DataLink.GROUND),
    "radio_off": (
        fi.FailureUnit.SYSTEM_MAVLINK_SIGNAL,
        fi.FailureType.OFF,
        fi.DataLink.SWARM_RADIO,
    ),
}
FAULT_FIELDS = (
    Field(
        "kind",
        str,
        REQUIRED,
        choices=("kill", *FAULT_FAILURES),
        description="kill: the autopilot stops; the others: autopilot/failures.py",
    ),
    Field("t_s", float, REQUIRED, 0.0, 86400.0, "s", "when"),
    Field("sysid", int, REQUIRED, 1, 255, description="which airship"),
    Field(
        "instance", int, 0, 0, 4, description="thruster 1..4, surface 1 elevator 2 rudder, 0 all"
    ),
    Field("duration_s", float, 0.0, 0.0, 86400.0, "s", "cleared after this long (0: for good)"),
)
TARGET_FIELDS = (
    Field("north_m", float, 0.0, -1e6, 1e6, "m"),
    Field("east_m", float, 0.0, -1e6, 1e6, "m"),
    Field("heading_deg", float, 0.0, -360.0, 360.0, "deg"),
    Field("max_accel_mps2", float, tg.DEFAULT_MAX_ACCEL_MPS2, 0.01, 20.0, "m/s^2"),
    Field("repeat", bool, False),
)
_DURATION = Field("duration_s", float, REQUIRED, 0.0, 86400.0, "s")
_SPEED = Field("speed_mps", float, REQUIRED, 0.0, 40.0, "m/s")
LEG_FIELDS: dict[str, tuple[type, tuple[Field, ...]]] = {
    "straight": (
        tg.Straight,
        (_DURATION, _SPEED, Field("heading_deg", float, REQUIRED, -360.0, 360.0, "deg")),
    ),
    "turn": (
        tg.Turn,
        (_DURATION, _SPEED, Field("turn_rate_degps", float, REQUIRED, -90.0, 90.0, "deg/s")),
    ),
    "stop": (tg.Stop, (_DURATION,)),
    "reverse": (tg.Reverse, (_DURATION, _SPEED)),
    "random_walk": (
        tg.RandomWalk,
        (
            _DURATION,
            Field("mean_speed_mps", float, REQUIRED, 0.0, 40.0, "m/s"),
            Field("speed_sigma_mps", float, 0.0, 0.0, 20.0, "m/s"),
            Field("heading_sigma_degps", float, 0.0, 0.0, 90.0, "deg/s"),
            Field("speed_tau_s", float, 30.0, 0.1, 3600.0, "s"),
            Field("turn_tau_s", float, 10.0, 0.1, 3600.0, "s"),
            Field("max_speed_mps", float, 40.0, 0.0, 100.0, "m/s"),
        ),
    ),
}


class ScenarioError(ValueError):
    """A scenario file that cannot be flown; the message is one line: FILE: field: reason."""


@dataclass(frozen=True, slots=True)
class OpenLoopCommand:
    """A command held from t_s on: the 10 actuators (6-DOF) or (u, r, vd) (kinematic), SI units."""

    t_s: float
    u: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class CruiseSchedule:
    """A cruise setpoint held from t_s on: airspeed, heading, height (NaN keeps the start height)."""

    t_s: float
    airspeed_mps: float
    heading_rad: float
    down_m: float


@dataclass(frozen=True, slots=True)
class Fault:
    """kill: airship sysid's autopilot stops at t_s for good; its airship drifts, uncontrolled.
    The other kinds (``FAULT_FAILURES``) are the MAV_CMD_INJECT_FAILURE failures, given by the
    airship to itself at t_s and cleared ``duration_s`` later (0: never)."""

    kind: str
    t_s: float
    sysid: int
    instance: int = 0
    duration_s: float = 0.0

    def timed_failures(self) -> tuple[fi.TimedFailure, ...]:
        if self.kind == "kill":
            return ()
        unit, kind, instance = FAULT_FAILURES[self.kind]
        instance = self.instance if instance is None else instance
        events = [fi.TimedFailure(self.t_s, unit, kind, instance)]
        if self.duration_s > 0.0:
            events.append(
                fi.TimedFailure(self.t_s + self.duration_s, unit, fi.FailureType.OK, instance)
            )
        return tuple(events)


@dataclass(frozen=True, slots=True)
class AirshipSpec:
    sysid: int
    role: str
    start: AirshipStart
    commands: tuple[OpenLoopCommand, ...]
    mode: str = "hold"
    setpoints: tuple[CruiseSchedule, ...] = ()


@dataclass(frozen=True, slots=True)
class Scenario:
    path: str
    name: str
    description: str
    duration_s: float
    model: AirshipModel
    seed: int
    physics_rate_hz: float
    log_rate_hz: float
    home: Home
    mean_wind_ned_mps: tuple[float, float, float]
    w20_mps: float
    turbulence_label: str  # the level, as every report and table names it
    turbulence_v_min_mps: float
    airships: tuple[AirshipSpec, ...]
    targets: tuple[tg.TargetPlan, ...]
    controller: Controller = Controller.OPEN_LOOP
    task: Task = Task.NONE
    control_rate_hz: float = 10.0
    mission: tuple[MissionItem, ...] = ()
    autopilot_params: tuple[tuple[str, float], ...] = ()  # overrides of the parameter schema
    faults: tuple[Fault, ...] = ()
    wind_height_m: float = 100.0  # the height above ground the mean wind is given at
    wind_roughness_m: float = OPEN_TERRAIN_ROUGHNESS_M

    def with_turbulence(self, level: str) -> Scenario:
        """This scenario at another turbulence level: one of TURBULENCE_CHOICES (mean_wind takes
        W20 from this scenario's own mean wind). ValueError for any other."""
        w20, label = turbulence_level(
            level, math.hypot(*self.mean_wind_ned_mps[:2]), self.wind_height_m,
            self.wind_roughness_m,
        )  # fmt: skip
        return replace(self, w20_mps=w20, turbulence_label=label)

    def with_params(self, overrides: Sequence[tuple[str, float]]) -> Scenario:
        """This scenario with these autopilot parameter values over its own ``[autopilot]`` ones
        (a parameter file's: airswarm/params_file.py; checked there)."""
        merged = dict(self.autopilot_params) | dict(overrides)
        return replace(self, autopilot_params=tuple(merged.items()))

    def failure_schedule(self, sysid: int) -> fi.FailureSchedule:
        """Airship sysid's injected failures (every [[fault]] of it but kill), at sim times."""
        return fi.FailureSchedule(
            e for f in self.faults if f.sysid == sysid for e in f.timed_failures()
        )

    def kill_time_s(self, sysid: int) -> float | None:
        """When airship sysid's autopilot is killed, if it is."""
        return min(
            (f.t_s for f in self.faults if f.sysid == sysid and f.kind == "kill"), default=None
        )

    def stack_plan(self, sysid: int, ground_start: bool = True):
        """What this scenario tells airship sysid's stack (autopilot/stack.py), in every host.

        ``ground_start``: for a swarm, airship 1 also gets the ground station's part (the mission
        loaded and the task started at the second control step); the batch host always plays it,
        a live airship only when told (``--ground-start``), as a MAVSDK script plays it otherwise."""
        from autopilot.stack import CruiseStep, Plan, SwarmStart

        spec = next((a for a in self.airships if a.sysid == sysid), None)
        if spec is None:
            raise ScenarioError(f"{self.path}: no airship {sysid} (it has {len(self.airships)})")
        swarm_start = None
        if self.controller.is_swarm and ground_start and sysid == self.airships[0].sysid:
            task = "target" if self.task is Task.TARGET else "mission"
            swarm_start = SwarmStart(task, self.mission)
        swarm = self.controller.is_swarm
        return Plan(
            start_mode="hold" if swarm else spec.mode,
            mission=() if swarm else self.mission,
            cruise=tuple(
                CruiseStep(c.t_s, c.airspeed_mps, c.heading_rad, c.down_m) for c in spec.setpoints
            ),
            schedule=self.failure_schedule(sysid),
            kill_at_s=self.kill_time_s(sysid),
            swarm_start=swarm_start,
        )

    def world_config(self, seed: int | None = None) -> WorldConfig:
        return WorldConfig(
            starts=tuple(a.start for a in self.airships),
            model=self.model,
            dt_s=1.0 / self.physics_rate_hz,
            mean_wind_ned_mps=self.mean_wind_ned_mps,
            w20_mps=self.w20_mps,
            turbulence_v_min_mps=self.turbulence_v_min_mps,
            targets=self.targets,
            seed=self.seed if seed is None else seed,
        )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; ScenarioError (one line) on any problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror or e}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    try:
        return _parse(raw, str(path))
    except SchemaError as e:
        raise ScenarioError(f"{path}: {e}") from None


def _parse(raw: dict[str, Any], path: str) -> Scenario:
    parse_table(
        raw, (), "",
        extra=("scenario", "home", "wind", "airship", "target", "mission", "autopilot", "fault"),
    )  # fmt: skip
    if "scenario" not in raw:
        raise SchemaError("scenario", "missing table [scenario]")
    sc = parse_table(raw["scenario"], SCENARIO_FIELDS, "scenario")
    model = AirshipModel(sc["model"])
    home = Home(**parse_table(raw.get("home", {}), HOME_FIELDS, "home"))
    wind = parse_table(raw.get("wind", {}), WIND_FIELDS, "wind")
    mean_wind = WindFromDirection(wind["speed_mps"], wind["from_deg"]).wind_ned(
        0.0, (0.0, 0.0, 0.0)
    )
    raw_airships = raw.get("airship")
    if not isinstance(raw_airships, list) or not raw_airships:
        raise SchemaError("airship", "at least one [[airship]] table is needed")
    command_fields = (
        COMMAND_6DOF_FIELDS if model is AirshipModel.SIX_DOF else COMMAND_KINEMATIC_FIELDS
    )
    airships = []
    for k, entry in enumerate(raw_airships):
        where = f"airship[{k}]"
        a = parse_table(entry, AIRSHIP_FIELDS, where, extra=("command", "setpoint"))
        start = AirshipStart(
            p_ned_m=(a["north_m"], a["east_m"], -a["alt_m"]),
            yaw_rad=math.radians(a["yaw_deg"]),
            airspeed_mps=a["airspeed_mps"],
        )
        commands = [
            OpenLoopCommand(cmd["t_s"], _command_vector(cmd, model))
            for cmd in _schedule(entry, "command", command_fields, where)
        ]
        setpoints = [
            CruiseSchedule(
                sp["t_s"],
                sp["airspeed_mps"],
                math.radians(sp["heading_deg"]),
                start.p_ned_m[2] if sp["alt_m"] < 0 else -sp["alt_m"],
            )
            for sp in _schedule(entry, "setpoint", SETPOINT_FIELDS, where)
        ]
        if a["mode"] == "cruise" and not setpoints:
            raise SchemaError(
                f"{where}.setpoint", "mode cruise needs at least one [[airship.setpoint]]"
            )
        airships.append(
            AirshipSpec(k + 1, a["role"], start, tuple(commands), a["mode"], tuple(setpoints))
        )

    targets = []
    raw_targets = raw.get("target", [])
    if not isinstance(raw_targets, list):
        raise SchemaError("target", "expected a list of [[target]] tables")
    for k, entry in enumerate(raw_targets):
        targets.append(_parse_target(entry, f"target[{k}]"))

    wind_height_m = wind["height_m"]
    if wind_height_m < 0.0:
        wind_height_m = sum(-a.start.p_ned_m[2] for a in airships) / len(airships)
    if wind["w20_mps"] >= 0.0:
        w20, label = wind["w20_mps"], f"W20 = {wind['w20_mps']:g} m/s (set)"
    else:
        w20, label = turbulence_level(
            wind["turbulence"], wind["speed_mps"], wind_height_m, wind["roughness_m"]
        )

    mission = _parse_mission(raw.get("mission", []))
    autopilot_params = parse_autopilot_params(raw.get("autopilot", {}))
    controller = Controller(sc["controller"])
    task = Task(sc["task"])
    faults = _parse_faults(raw.get("fault", []), len(airships), model is AirshipModel.KINEMATIC)
    if faults and controller is Controller.OPEN_LOOP:
        raise SchemaError(
            "fault",
            "a [[fault]] needs an autopilot to fail or kill: scenario.controller "
            "autopilot or a swarm (open_loop airships fly their command schedules)",
        )
    if controller.is_swarm:
        _check_swarm(controller, task, mission, targets)
        airships = [replace(a, role=_swarm_role(controller, a.sysid)) for a in airships]
    if controller is Controller.AUTOPILOT:
        for k, a in enumerate(airships):
            if a.mode == "mission" and not mission:
                raise SchemaError(f"airship[{k}].mode", "mode mission needs [[mission]] items")
            if a.mode == "target" and not targets:
                raise SchemaError(f"airship[{k}].mode", "mode target needs a [[target]]")
    return Scenario(
        controller=controller,
        task=task,
        faults=faults,
        control_rate_hz=sc["control_rate_hz"],
        mission=mission,
        autopilot_params=autopilot_params,
        path=path,
        name=sc["name"],
        description=sc["description"],
        duration_s=sc["duration_s"],
        model=model,
        seed=sc["seed"],
        physics_rate_hz=sc["physics_rate_hz"],
        log_rate_hz=sc["log_rate_hz"],
        home=home,
        mean_wind_ned_mps=tuple(
            round(float(v), 9) for v in mean_wind
        ),  # no 1e-16 residue of sin/cos
        w20_mps=w20,
        turbulence_label=label,
        turbulence_v_min_mps=wind["v_min_mps"],
        airships=tuple(airships),
        targets=tuple(targets),
        wind_height_m=wind_height_m,
        wind_roughness_m=wind["roughness_m"],
    )


def turbulence_level(
    level: str, speed_mps: float, height_m: float, roughness_m: float = OPEN_TERRAIN_ROUGHNESS_M
) -> tuple[float, str]:
    """(W20 in m/s, the level's name for reports) of a turbulence level (TURBULENCE_CHOICES).

    ``mean_wind`` takes W20 down the log profile from a mean wind of speed_mps at height_m
    (sim_bridge/turbulence.py, w20_from_mean_wind); the presets are MIL-F-8785C's W20 of 15, 30
    and 45 kt, whatever the mean wind. ValueError for an unknown level.
    """
    if level == MEAN_WIND_TURBULENCE:
        w20 = w20_from_mean_wind(speed_mps, max(height_m, 0.0), roughness_m)
        return w20, (
            f"mean_wind (W20 = {w20:.2f} m/s from {speed_mps:g} m/s at {height_m:.0f} m, "
            f"z0 = {roughness_m:g} m)"
        )
    if level not in TURBULENCE_CHOICES:
        raise ValueError(
            f"turbulence must be one of {', '.join(TURBULENCE_CHOICES)}, got {level!r}"
        )
    severity = TurbulenceSeverity[level.upper()]
    w20 = w20_for(severity)
    if severity is TurbulenceSeverity.NONE:
        return w20, "none"
    return w20, f"{severity.name.lower()} (W20 = {w20:.1f} m/s, MIL-F-8785C preset)"


def _swarm_role(controller: Controller, sysid: int) -> str:
    """The role a swarm member starts in: the formation's leader is the lowest id (swarm/agent.py)."""
    if controller is Controller.FORMATION:
        return "leader" if sysid == 1 else "follower"
    return "member"


def _check_swarm(controller: Controller, task: Task, mission, targets) -> None:
    if task is Task.WAYPOINT and not mission:
        raise SchemaError(
            "mission", f"a {controller.value} swarm on the waypoint task needs [[mission]] items"
        )
    if task is Task.TARGET and not targets:
        raise SchemaError(
            "target", f"a {controller.value} swarm on the target task needs a [[target]]"
        )
    if task not in (Task.WAYPOINT, Task.TARGET):
        raise SchemaError(
            "scenario.task", f"a swarm flies the waypoint or the target task, not {task.value}"
        )


def _parse_faults(raw: Any, n_airships: int, kinematic: bool) -> tuple[Fault, ...]:
    if not isinstance(raw, list):
        raise SchemaError("fault", "expected a list of [[fault]] tables")
    faults = []
    for j, table in enumerate(raw):
        f = parse_table(table, FAULT_FIELDS, f"fault[{j}]")
        if f["sysid"] > n_airships:
            raise SchemaError(f"fault[{j}].sysid", f"there are {n_airships} airships")
        fault = Fault(f["kind"], f["t_s"], f["sysid"], f["instance"], f["duration_s"])
        if fault.kind == "kill" and (fault.instance or fault.duration_s):
            raise SchemaError(f"fault[{j}]", "a kill takes no instance and lasts for good")
        for event in fault.timed_failures()[:1]:
            judged = fi.inject(fi.HEALTHY, event.unit, event.kind, event.instance, enabled=True,
                               kinematic=kinematic)  # fmt: skip
            if isinstance(judged, fi.Refusal):
                raise SchemaError(f"fault[{j}]", judged.reason)
        faults.append(fault)
    return tuple(sorted(faults, key=lambda f: f.t_s))


def _schedule(
    entry: dict[str, Any], key: str, fields: tuple[Field, ...], where: str
) -> list[dict[str, Any]]:
    """The [[airship.KEY]] tables of an airship, each checked, in strictly increasing t_s."""
    raw = entry.get(key, [])
    if not isinstance(raw, list):
        raise SchemaError(f"{where}.{key}", f"expected a list of [[airship.{key}]] tables")
    out: list[dict[str, Any]] = []
    for j, table in enumerate(raw):
        item_where = f"{where}.{key}[{j}]"
        item = parse_table(table, fields, item_where)
        if out and item["t_s"] <= out[-1]["t_s"]:
            raise SchemaError(
                f"{item_where}.t_s",
                f"{key}s must be in increasing time, {item['t_s']:g} s follows {out[-1]['t_s']:g} s",
            )
        out.append(item)
    return out


def _parse_mission(raw_items: Any) -> tuple[MissionItem, ...]:
    if not isinstance(raw_items, list):
        raise SchemaError("mission", "expected a list of [[mission]] tables")
    items = []
    for j, raw_item in enumerate(raw_items):
        where = f"mission[{j}]"
        it = parse_table(raw_item, MISSION_ITEM_FIELDS, where)
        command = MissionCommand(it["kind"])
        if command is MissionCommand.WAYPOINT and (
            math.isnan(it["north_m"]) or math.isnan(it["east_m"])
        ):
            raise SchemaError(where, "a waypoint needs north_m and east_m")
        if command is MissionCommand.JUMP and not 0 <= it["jump_to"] < len(raw_items):
            raise SchemaError(f"{where}.jump_to", f"must name an item 0..{len(raw_items) - 1}")
        items.append(
            MissionItem(
                command=command,
                north_m=it["north_m"],
                east_m=it["east_m"],
                down_m=math.nan if it["alt_m"] < 0 else -it["alt_m"],
                acceptance_radius_m=it["acceptance_m"],
                hold_s=it["hold_s"],
                hover_radius_m=it["hover_radius_m"],
                speed_mps=it["speed_mps"],
                jump_to=it["jump_to"],
                repeat=it["repeat"],
                turns=it["turns"],
            )
        )
    return tuple(items)


def parse_autopilot_params(raw: Any, where: str = "autopilot") -> tuple[tuple[str, float], ...]:
    """An ``[autopilot]`` table (a scenario's, or a parameter file's: airswarm/params_file.py):
    (name, value) pairs, each name in the schema and each value in its range, and the values
    together what the gain records take (the SFKC's k_zeta > k_rho); SchemaError otherwise."""
    if not isinstance(raw, dict):
        raise SchemaError(where, "expected a table of parameter names and values")
    out = []
    for name, value in raw.items():
        if name not in PARAM_DEFS:
            raise SchemaError(f"{where}.{name}", "unknown parameter (see docs/parameters.md)")
        out.append((name, float(PARAM_DEFS[name].check(value, f"{where}.{name}"))))
    try:
        AutopilotParams.from_values(dict(out))
    except ValueError as e:
        raise SchemaError(where, str(e)) from None
    return tuple(out)


def _command_vector(cmd: dict[str, Any], model: AirshipModel) -> tuple[float, ...]:
    if model is AirshipModel.SIX_DOF:
        return (
            math.radians(cmd["elevator_deg"]),
            math.radians(cmd["rudder_deg"]),
            *cmd["thrust_n"],
            *(math.radians(v) for v in cmd["tilt_deg"]),
        )
    return (cmd["airspeed_mps"], math.radians(cmd["yaw_rate_degps"]), -cmd["climb_rate_mps"])


def _parse_target(entry: Any, where: str) -> tg.TargetPlan:
    t = parse_table(entry, TARGET_FIELDS, where, extra=("leg",))
    raw_legs = entry.get("leg")
    if not isinstance(raw_legs, list) or not raw_legs:
        raise SchemaError(f"{where}.leg", "at least one [[target.leg]] table is needed")
    legs = []
    for j, raw_leg in enumerate(raw_legs):
        lw = f"{where}.leg[{j}]"
        kind = raw_leg.get("kind") if isinstance(raw_leg, dict) else None
        if kind not in LEG_FIELDS:
            raise SchemaError(
                f"{lw}.kind", f"expected one of {', '.join(LEG_FIELDS)}; got {kind!r}"
            )
        cls, fields = LEG_FIELDS[kind]
        values = parse_table({k: v for k, v in raw_leg.items() if k != "kind"}, fields, lw)
        legs.append(cls(**values))
    return tg.TargetPlan(
        legs=tuple(legs),
        start_ned_m=(t["north_m"], t["east_m"], 0.0),
        start_heading_deg=t["heading_deg"],
        max_accel_mps2=t["max_accel_mps2"],
        repeat=t["repeat"],
    )
