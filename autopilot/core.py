"""One airship's autopilot: flight modes over guidance (layer 2) over the SMC (layer 3).

``Autopilot.update(measurement, dt)`` is the whole brain for one control step: the flight mode picks
the guidance law and its goal, guidance gives the airspeed and yaw-rate references, the height
reference comes from the mode, and the inner loop turns them into actuator commands: the SMC and
allocation for the 6-DOF airship, or the references themselves for the pseudo-kinematic one.

Mode and setpoint changes are safe in any state: every mode derives what it needs from the present
measurement when it is entered (HOLD captures the position, LAND the spot to land on), a mode that
cannot run says why and changes nothing (MISSION without a mission), and disarmed means thrust off
whatever the mode. The same object runs in the fast batch loop and inside the live autopilot
process; it imports no pymavlink, zenoh or asyncio, and never reads a clock.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

from autopilot import guidance as gd
from autopilot.mission import (
    HOVER_COMMANDS,
    ItemPhase,
    MissionCommand,
    MissionItem,
    MissionProgress,
    mission_step,
)
from autopilot.params import AutopilotParams
from autopilot.smc import InnerLoopMeasurement, InnerLoopReference, SlidingModeController
from autopilot.trim import TrimTable
from sim_bridge.frames import quat_to_euler, wrap_pi
from sim_bridge.messages import ActuatorCommand, AirshipSensors
from sim_bridge.noamay import AirshipParams

_wrap = getattr(wrap_pi, "py_func", wrap_pi)
LANDED_HEIGHT_M = 0.5  # on the ground below this height above home, with a small sink rate
TAKEOFF_REACHED_M = 2.0  # a takeoff item is done within this of its height
HOVER_AIRSPEED_CAP_MPS = 13.0
HOVER_CAPTURE_RADII = 2.0  # a hover point's approach switches to the hover law this many radii out


class FlightMode(enum.Enum):
    """What the airship is doing. Values are the names a ground station shows."""

    HOLD = "HOLD"  # station keeping where the mode was entered, nose into the wind
    MISSION = "MISSION"  # flying the mission items
    GUIDED = "GUIDED"  # to a position set from outside, then hover there
    CRUISE = "CRUISE"  # airspeed, heading and height set from outside
    VELOCITY = "VELOCITY"  # ground velocity set from outside (swarm controllers)
    TARGET = "TARGET"  # walk-stop-walk tracking of a ground target
    FOLLOW = "FOLLOW"  # leader/follower: hold a formation slot
    RETURN = "RETURN"  # fly home at the return height, then hover there
    LAND = "LAND"  # descend where the mode was entered, disarm on the ground


class InnerLoop(enum.Enum):
    SMC = "smc"  # the 6-DOF airship: SMC and allocation onto the actuators
    KINEMATIC = "kinematic"  # the pseudo-kinematic airship: the references are the commands


@dataclass(frozen=True, slots=True)
class Measurement:
    """The autopilot's view of its airship (truth from the world; a real one would estimate it)."""

    t_s: float
    p_ned_m: tuple[float, float, float]
    v_ned_mps: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    w_frd_radps: tuple[float, float, float]
    v_air_frd_mps: tuple[float, float, float]
    wind_ned_mps: tuple[float, float, float]
    tilt_rad: tuple[float, float, float, float]
    thrust_n: tuple[float, float, float, float] = (
        0.0,
        0.0,
        0.0,
        0.0,
    )  # actual thrusts (battery use)

    @classmethod
    def from_sensors(cls, s: AirshipSensors) -> Measurement:
        roll, pitch, yaw = quat_to_euler(s.q_wxyz)
        a = s.actuators
        six_dof = a.shape[0] == 10
        tilt = tuple(a[6:10].tolist()) if six_dof else (0.0,) * 4
        thrust = tuple(a[2:6].tolist()) if six_dof else (0.0,) * 4
        return cls(
            t_s=s.t_s,
            p_ned_m=tuple(s.p_ned_m.tolist()),
            v_ned_mps=tuple(s.v_ned_mps.tolist()),
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            w_frd_radps=tuple(s.w_frd_radps.tolist()),
            v_air_frd_mps=tuple(s.v_air_frd_mps.tolist()),
            wind_ned_mps=tuple(s.wind_ned_mps.tolist()),
            tilt_rad=tilt,
            thrust_n=thrust,
        )

    @property
    def airspeed_mps(self) -> float:
        u, v, w = self.v_air_frd_mps
        return math.sqrt(u * u + v * v + w * w)


# --- setpoints from outside -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    north_m: float
    east_m: float
    down_m: float = math.nan  # NaN keeps the present height
    hover_radius_m: float = math.nan  # NaN: the GDN_HOVER_RAD parameter
    speed_mps: float = math.nan  # NaN: the cruise speed


@dataclass(frozen=True, slots=True)
class CruiseSetpoint:
    airspeed_mps: float
    heading_rad: float
    down_m: float = math.nan


@dataclass(frozen=True, slots=True)
class VelocitySetpoint:
    v_north_mps: float
    v_east_mps: float
    down_m: float = math.nan


@dataclass(frozen=True, slots=True)
class TargetSetpoint:
    north_m: float
    east_m: float
    v_north_mps: float = 0.0
    v_east_mps: float = 0.0
    down_m: float = math.nan  # the airship's height while tracking; NaN keeps the present


@dataclass(frozen=True, slots=True)
class FollowSetpoint:
    """The leader's state and this follower's slot (the paper's rho_d, zeta_d)."""

    leader_north_m: float
    leader_east_m: float
    leader_yaw_rad: float
    leader_v_north_mps: float
    leader_v_east_mps: float
    rho_d_m: float
    zeta_d_rad: float
    down_m: float = math.nan


# --- outputs --------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AutopilotEvent:
    """Something worth telling a ground station (STATUSTEXT, MISSION_ITEM_REACHED, ...)."""

    kind: str  # mode, reached, current, finished, landed, refused, armed, disarmed
    text: str
    seq: int = -1


@dataclass(frozen=True, slots=True)
class GuidanceStatus:
    """How guidance sees its task at this step, for telemetry and error metrics."""

    mode: FlightMode
    goal_ne_m: (
        tuple[float, float] | None
    )  # where the mode is heading (waypoint, hover centre, target, slot)
    distance_to_goal_m: float  # horizontal
    cross_track_m: float  # on a mission leg, NaN otherwise
    target_phase: str  # walk / stop for TARGET, "" otherwise
    mission_seq: int  # current mission item, -1 outside MISSION


@dataclass(frozen=True, slots=True)
class AutopilotOutput:
    command: ActuatorCommand | None  # 6-DOF actuators (None for the kinematic inner loop)
    kinematic_command: tuple[float, float, float] | None  # (u, r, vd) for the kinematic model
    reference: InnerLoopReference
    status: GuidanceStatus
    events: tuple[AutopilotEvent, ...]


@dataclass(slots=True)
class _ModeState:
    """What the present mode captured when it was entered, and its running memory."""

    hold_ne_m: tuple[float, float] = (0.0, 0.0)
    hold_down_m: float = -100.0
    setpoint: object | None = None
    target_phase: gd.TargetPhase = gd.TargetPhase.WALK
    slot_estimator: gd.SlotVelocityEstimator = field(default_factory=gd.SlotVelocityEstimator)
    leg_start_ne_m: tuple[float, float] = (0.0, 0.0)
    land_ne_m: tuple[float, float] = (0.0, 0.0)
    returned_home: bool = False


class Autopilot:
    """Flight modes, mission, guidance and inner loop of one airship."""

    def __init__(self, airship_params: AirshipParams, trim_table: TrimTable,
                 params: AutopilotParams | None = None, inner_loop: InnerLoop = InnerLoop.SMC) -> None:  # fmt: skip
        self.airship_params = airship_params
        self.params = params or AutopilotParams.defaults()
        self.inner_loop = inner_loop
        self.smc = SlidingModeController(trim_table, airship_params, self.params.smc_gains())
        self._hover_gains = self.params.hover_gains()
        # over a moving target the hover keeps close rather than keeping the nose in the wind
        self._target_hover_gains = replace(self._hover_gains, max_nose_off_wind_rad=math.pi / 2)
        self._limits = gd.GuidanceLimits(airspeed_max_mps=HOVER_AIRSPEED_CAP_MPS)
        self.armed = True
        self.mode = FlightMode.HOLD
        self.mission: tuple[MissionItem, ...] = ()
        self.progress = MissionProgress()
        self._state = _ModeState()
        self._entered = False  # the mode's entry actions wait for the first measurement
        self._events: list[AutopilotEvent] = []
        self._wind_ne = (0.0, 0.0)
        self._wind_initialised = False
        self._last: Measurement | None = None

    # --- commands from outside (MAVLink, swarm agent, batch host) --------------------------------
    def set_params(self, params: AutopilotParams) -> None:
        self.params = params
        self.smc.gains = params.smc_gains()
        self._hover_gains = params.hover_gains()
        self._target_hover_gains = replace(self._hover_gains, max_nose_off_wind_rad=math.pi / 2)

    def arm(self) -> None:
        if not self.armed:
            self.armed = True
            self._events.append(AutopilotEvent("armed", "armed"))

    def disarm(self) -> None:
        if self.armed:
            self.armed = False
            self.smc.reset()
            self._events.append(AutopilotEvent("disarmed", "disarmed"))

    def set_mission(self, items: tuple[MissionItem, ...] | list[MissionItem]) -> None:
        """Replace the mission; a mission being flown restarts at its first item."""
        self.mission = tuple(items)
        self.progress = MissionProgress.start(self.mission, self.params["GDN_CRUISE_SPD"])
        if self.mode is FlightMode.MISSION:
            self._entered = False

    def set_current_item(self, seq: int) -> bool:
        if not 0 <= seq < len(self.mission):
            self._events.append(AutopilotEvent("refused", f"no mission item {seq}"))
            return False
        self.progress = MissionProgress.start(
            self.mission, self.progress.cruise_speed_mps, current=seq
        )
        self._entered = False if self.mode is FlightMode.MISSION else self._entered
        self._events.append(AutopilotEvent("current", f"mission item {seq}", seq))
        return True

    def set_mode(self, mode: FlightMode, setpoint: object | None = None) -> bool:
        """Change mode (with its setpoint where it takes one); False and a reason if it cannot."""
        needs = {
            FlightMode.GUIDED: PositionSetpoint,
            FlightMode.CRUISE: CruiseSetpoint,
            FlightMode.VELOCITY: VelocitySetpoint,
            FlightMode.TARGET: TargetSetpoint,
            FlightMode.FOLLOW: FollowSetpoint,
        }
        if mode in needs and not isinstance(setpoint, needs[mode]):
            self._events.append(
                AutopilotEvent("refused", f"{mode.value} needs a {needs[mode].__name__}")
            )
            return False
        if mode is FlightMode.MISSION and not any(item.is_nav for item in self.mission):
            self._events.append(AutopilotEvent("refused", "MISSION: no mission uploaded"))
            return False
        previous = self.mode
        keep_memory = mode is previous and mode in (FlightMode.TARGET, FlightMode.FOLLOW)
        if not keep_memory:
            self._state = _ModeState()
        self._state.setpoint = setpoint
        self.mode = mode
        if not keep_memory:
            self._entered = False
        if mode is not previous:
            self._events.append(AutopilotEvent("mode", f"mode {mode.value}"))
        return True

    def update_setpoint(self, setpoint: object) -> None:
        """A new setpoint for the present mode (a moving target, a leader's new state)."""
        self._state.setpoint = setpoint

    # --- the control step ------------------------------------------------------------------------
    def update(self, m: Measurement, dt_s: float) -> AutopilotOutput:
        self._estimate_wind(m, dt_s)
        if not self._entered:
            self._enter(m)
        ref_gd, down_ref, status = self._guidance(m, dt_s)
        reference = InnerLoopReference(ref_gd.airspeed_mps, ref_gd.yaw_rate_radps, down_ref)
        command: ActuatorCommand | None = None
        kinematic: tuple[float, float, float] | None = None
        if not self.armed:
            if self.inner_loop is InnerLoop.SMC:
                command = ActuatorCommand(tilt_rad=m.tilt_rad)
            else:
                kinematic = (0.0, 0.0, 0.0)
        elif self.inner_loop is InnerLoop.SMC:
            inner = InnerLoopMeasurement(m.v_air_frd_mps, m.w_frd_radps, m.roll_rad, m.pitch_rad,
                                         m.p_ned_m[2], m.v_ned_mps[2])  # fmt: skip
            command = self.smc.update(inner, reference, dt_s, m.tilt_rad).command
        else:
            g = self.smc.gains
            e_z = m.p_ned_m[2] - down_ref
            vd = -max(-g.vz_max_mps, min(g.vz_max_mps, g.lambda_z_per_s * e_z))
            kinematic = (ref_gd.airspeed_mps, ref_gd.yaw_rate_radps, vd)
        self._last = m
        events = tuple(self._events)
        self._events.clear()
        return AutopilotOutput(command, kinematic, reference, status, events)

    @property
    def wind_estimate_ne_mps(self) -> tuple[float, float]:
        return self._wind_ne

    def _estimate_wind(self, m: Measurement, dt_s: float) -> None:
        w_n, w_e = m.wind_ned_mps[0], m.wind_ned_mps[1]
        if not self._wind_initialised:
            self._wind_ne = (w_n, w_e)
            self._wind_initialised = True
            return
        a = min(1.0, max(0.0, dt_s) / self.params["GDN_WIND_TAU"])
        self._wind_ne = (
            self._wind_ne[0] + a * (w_n - self._wind_ne[0]),
            self._wind_ne[1] + a * (w_e - self._wind_ne[1]),
        )

    def _enter(self, m: Measurement) -> None:
        st = self._state
        st.hold_ne_m = (m.p_ned_m[0], m.p_ned_m[1])
        st.hold_down_m = m.p_ned_m[2]
        st.leg_start_ne_m = st.hold_ne_m
        st.land_ne_m = st.hold_ne_m
        if self.mode is FlightMode.LAND and isinstance(st.setpoint, PositionSetpoint):
            st.land_ne_m = (st.setpoint.north_m, st.setpoint.east_m)
        self._entered = True

    # --- guidance per mode -----------------------------------------------------------------------
    def _guidance(
        self, m: Measurement, dt_s: float
    ) -> tuple[gd.GuidanceReference, float, GuidanceStatus]:
        own = (m.p_ned_m[0], m.p_ned_m[1])
        wind = self._wind_ne
        p = self.params
        st = self._state
        hover_radius = p["GDN_HOVER_RAD"]
        limits = self._limits
        nan = math.nan

        hover_gains = self._hover_gains

        def hover(centre, radius=hover_radius):
            return gd.hover_reference(own, m.yaw_rad, centre, radius, wind, hover_gains, limits)

        def status(goal, cross=nan, phase="", seq=-1):
            dist = math.hypot(goal[0] - own[0], goal[1] - own[1]) if goal is not None else nan
            return GuidanceStatus(self.mode, goal, dist, cross, phase, seq)

        mode = self.mode
        if mode is FlightMode.HOLD:
            return hover(st.hold_ne_m), st.hold_down_m, status(st.hold_ne_m)
        if mode is FlightMode.MISSION:
            return self._mission_guidance(m, own, dt_s, limits, status)
        if mode is FlightMode.GUIDED:
            sp: PositionSetpoint = st.setpoint
            goal = (sp.north_m, sp.east_m)
            radius = hover_radius if math.isnan(sp.hover_radius_m) else sp.hover_radius_m
            down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
            speed = self.progress.cruise_speed_mps if math.isnan(sp.speed_mps) else sp.speed_mps
            return self._go_to(own, m, goal, radius, speed, limits), down, status(goal)
        if mode is FlightMode.CRUISE:
            sp = st.setpoint
            r = max(
                -limits.yaw_rate_max_radps,
                min(limits.yaw_rate_max_radps, 0.2 * _wrap(sp.heading_rad - m.yaw_rad)),
            )
            down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
            return gd.GuidanceReference(sp.airspeed_mps, r), down, status(None)
        if mode is FlightMode.VELOCITY:
            sp = st.setpoint
            down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
            return (
                gd.ground_velocity_reference(
                    m.yaw_rad, (sp.v_north_mps, sp.v_east_mps), wind, hover_gains, limits
                ),
                down,
                status(None),
            )
        if mode is FlightMode.TARGET:
            sp = st.setpoint
            target = (sp.north_m, sp.east_m)
            target_v = (sp.v_north_mps, sp.v_east_mps)
            if p["GDN_TGT_LAW"] == TARGET_LAW_PAPER:
                ref, st.target_phase = gd.target_reference(
                    own, m.yaw_rad, target, target_v, wind, p["GDN_TGT_LIMIT"], p["GDN_TGT_SPD"],
                    limits=limits, hover_gains=self._target_hover_gains, previous_phase=st.target_phase,
                )  # fmt: skip
            else:
                ref, st.target_phase = pursuit_reference(
                    own, m.yaw_rad, target, target_v, wind, p["GDN_TGT_LIMIT"], p["GDN_TGT_KPOS"],
                    p["GDN_TGT_SPD"], limits, self._target_hover_gains, st.target_phase,
                )  # fmt: skip
            down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
            return ref, down, status(target, phase=st.target_phase.value)
        if mode is FlightMode.FOLLOW:
            sp = st.setpoint
            leader = gd.PlanarPose(sp.leader_north_m, sp.leader_east_m, sp.leader_yaw_rad)
            slot = gd.FormationSlot(sp.rho_d_m, sp.zeta_d_rad)
            slot_ne = gd.slot_position(leader.ne_m, leader.yaw_rad, slot.rho_d_m, slot.zeta_d_rad)
            st.slot_estimator, _ = st.slot_estimator.update(slot_ne, dt_s)
            v_ff = gd.feedforward_airspeed_mps(st.slot_estimator.v_ne_mps, wind)
            ref = gd.follow_slot(
                gd.PlanarPose(own[0], own[1], m.yaw_rad), leader, slot, v_ff, limits=limits
            )
            down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
            return ref, down, status(slot_ne)
        if mode is FlightMode.RETURN:
            home = (0.0, 0.0)
            down = -p["RTL_ALT"]
            return (
                self._go_to(own, m, home, hover_radius, self.progress.cruise_speed_mps, limits),
                down,
                status(home),
            )
        # LAND: hold the spot, descend at the landing rate, disarm on the ground
        height = -m.p_ned_m[2]
        if self.armed and height < LANDED_HEIGHT_M and abs(m.v_ned_mps[2]) < 0.3:
            self.disarm()
            self._events.append(AutopilotEvent("landed", "landed"))
        down = m.p_ned_m[2] + p["LND_SPEED"] / max(self.smc.gains.lambda_z_per_s, 1e-3)
        return hover(st.land_ne_m, 5.0), min(down, 0.0), status(st.land_ne_m)

    def _go_to(self, own, m: Measurement, goal, radius, speed, limits) -> gd.GuidanceReference:
        """Approach a point along the straight line from where the approach began, then hover."""
        st = self._state
        if math.hypot(goal[0] - own[0], goal[1] - own[1]) <= radius:
            return gd.hover_reference(
                own, m.yaw_rad, goal, radius, self._wind_ne, self._hover_gains, limits
            )
        return gd.waypoint_reference(
            own, m.yaw_rad, st.leg_start_ne_m, goal, speed, self.params["GDN_LOOKAHEAD"], limits=limits,
            ramp_down_m=4.0 * radius, wind_ne_mps=self._wind_ne,
        )  # fmt: skip

    def _mission_guidance(self, m: Measurement, own, dt_s, limits, status):
        st = self._state
        items = self.mission
        if self.progress.finished or not items:
            # mission done: hold where it ended
            if self.progress.finished and self.mode is FlightMode.MISSION:
                self.set_mode(FlightMode.HOLD)
                self._enter(m)
            ref = gd.hover_reference(own, m.yaw_rad, st.hold_ne_m, self.params["GDN_HOVER_RAD"], self._wind_ne,
                                     self._hover_gains, limits)  # fmt: skip
            return ref, st.hold_down_m, status(st.hold_ne_m)
        item = items[self.progress.current]
        if item.command is MissionCommand.RETURN_TO_LAUNCH:
            self.set_mode(FlightMode.RETURN)
            self._enter(m)
            return self._guidance(m, dt_s)
        if item.command is MissionCommand.LAND:
            spot = (
                PositionSetpoint(item.north_m, item.east_m)
                if not math.isnan(item.north_m)
                else None
            )
            self.set_mode(FlightMode.LAND, spot)
            self._enter(m)
            return self._guidance(m, dt_s)
        goal = own if math.isnan(item.north_m) else (item.north_m, item.east_m)
        if math.isnan(item.north_m):
            goal = st.leg_start_ne_m  # "here": the position where the item became current
        down = st.hold_down_m if math.isnan(item.down_m) else item.down_m
        if item.command is MissionCommand.TAKEOFF and math.isnan(item.down_m):
            down = -self.params["TKO_ALT"]
        distance = math.hypot(goal[0] - own[0], goal[1] - own[1])
        if item.command is MissionCommand.TAKEOFF:
            distance = 0.0 if abs(m.p_ned_m[2] - down) < TAKEOFF_REACHED_M else math.inf
        seq_before = self.progress.current
        self.progress, mission_events = mission_step(items, self.progress, distance, dt_s)
        for ev in mission_events:
            text = {
                "reached": f"reached item {ev.seq}",
                "current": f"item {ev.seq}",
                "finished": "mission finished",
            }
            self._events.append(AutopilotEvent(ev.kind, text[ev.kind], ev.seq))
        if self.progress.current != seq_before:
            # the next leg starts at the item just left (or here, if it had no position)
            st.leg_start_ne_m = goal
            st.hold_down_m = down
        radius = item.reached_radius_m
        hover_item = item.command in HOVER_COMMANDS or item.hold_s > 0
        # A hover point is approached on the leg until HOVER_CAPTURE_RADII radii out, then by the
        # hover law's velocity field, which brings the airship in against the wind at any speed.
        capture = hover_item and distance <= HOVER_CAPTURE_RADII * max(radius, 1.0)
        if (
            self.progress.phase is ItemPhase.DWELL
            or item.command is MissionCommand.TAKEOFF
            or capture
        ):
            ref = gd.hover_reference(
                own, m.yaw_rad, goal, max(radius, 1.0), self._wind_ne, self._hover_gains, limits
            )
            cross = math.nan
        else:
            speed = leg_airspeed_mps(st.leg_start_ne_m, goal, self._wind_ne, self.progress.cruise_speed_mps,
                                     self.params["GDN_MIN_GSPD"], limits.airspeed_max_mps)  # fmt: skip
            ref = gd.waypoint_reference(
                own, m.yaw_rad, st.leg_start_ne_m, goal, speed,
                self.params["GDN_LOOKAHEAD"], limits=limits, wind_ne_mps=self._wind_ne,
                turn_speed_floor=self.params["GDN_TURN_FLOOR"],
            )  # fmt: skip
            cross = gd.cross_track_error_m(own, st.leg_start_ne_m, goal)
        return ref, down, status(goal, cross, seq=self.progress.current)


TARGET_LAW_PAPER = 0  # GDN_TGT_LAW: the paper's constant-airspeed walk, hover inside the limit
TARGET_LAW_PURSUIT = 1  # the walk flies the target's velocity plus a closing speed


def pursuit_reference(own, yaw_rad, target, target_v, wind, limit_m, k_pos_per_s, walk_airspeed_mps,
                      limits, hover_gains, previous_phase):  # fmt: skip
    """Walk-stop-walk with a velocity-matching walk.

    STOP as in the paper (hover over the target inside ``limit_m``, `guidance.target_phase` with its
    hysteresis). WALK asks for the ground velocity ``v_target + k_pos (target - own)``, its closing
    part limited so the airspeed stays within ``walk_airspeed_mps`` plus the target's own speed: the
    airship keeps pace with the target instead of overtaking it at a constant airspeed and looping
    back, which is what makes the paper's leader error of 21 m (its hover radius) hard to beat.
    """
    d_n, d_e = target[0] - own[0], target[1] - own[1]
    distance = math.hypot(d_n, d_e)
    phase = gd.target_phase(previous_phase, distance, limit_m)
    if phase is gd.TargetPhase.STOP:
        return gd.hover_reference(own, yaw_rad, target, limit_m, wind, hover_gains, limits), phase
    closing = min(k_pos_per_s * (distance - limit_m), walk_airspeed_mps)
    scale = max(closing, 0.0) / distance if distance > 1e-6 else 0.0
    v_g = (target_v[0] + scale * d_n, target_v[1] + scale * d_e)
    return gd.ground_velocity_reference(yaw_rad, v_g, wind, hover_gains, limits), phase


def leg_airspeed_mps(
    start, end, wind_ne, cruise_mps: float, min_ground_mps: float, max_mps: float
) -> float:
    """The cruise airspeed, raised where the wind would leave less than ``min_ground_mps`` along the leg.

    The air velocity that gives a ground velocity g along the leg's direction d is g d - wind; its
    magnitude is the airspeed needed (ArduPlane's minimum-groundspeed idea). Capped at ``max_mps``.
    """
    d_n, d_e = end[0] - start[0], end[1] - start[1]
    length = math.hypot(d_n, d_e)
    if length < 1e-6:
        return cruise_mps
    t_n, t_e = d_n / length, d_e / length
    needed = math.hypot(min_ground_mps * t_n - wind_ne[0], min_ground_mps * t_e - wind_ne[1])
    return min(max(cruise_mps, needed), max_mps)


__all__ = [
    "Autopilot",
    "AutopilotEvent",
    "AutopilotOutput",
    "CruiseSetpoint",
    "FlightMode",
    "FollowSetpoint",
    "GuidanceStatus",
    "InnerLoop",
    "Measurement",
    "PositionSetpoint",
    "TargetSetpoint",
    "VelocitySetpoint",
]
