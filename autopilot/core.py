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
from autopilot.geofence import (
    FenceAction,
    FenceStatus,
    FenceZone,
    RallyPoint,
    fence_breach,
    return_destination,
)
from autopilot.mission import (
    HOVER_COMMANDS,
    ItemPhase,
    MissionCommand,
    MissionItem,
    MissionProgress,
    mission_step,
)
from autopilot.params import AutopilotParams
from autopilot.smc import InnerLoopReference, SlidingModeController
from autopilot.trim import TrimTable
from sim_bridge.frames import quat_to_euler, wrap_pi
from sim_bridge.messages import ActuatorCommand, AirshipSensors
from sim_bridge.noamay import AirshipParams

_wrap = getattr(wrap_pi, "py_func", wrap_pi)
LANDED_HEIGHT_M = 0.5  # on the ground below this height above home, with a small sink rate
TAKEOFF_REACHED_M = 2.0  # a takeoff item is done within this of its height
HOVER_AIRSPEED_CAP_MPS = 13.0
# The leg law over the kinematic airship's slower yaw-rate response (see Autopilot._leg_parameters).
KINEMATIC_LOOK_T_S = 5.0
KINEMATIC_PATH_K_ZETA = 0.5
# Yaw-rate limit of the hover law over the sliding-mode loop (a light wind can swing round faster
# than the 0.25 rad/s of the other laws, and the nose is to follow it).
HOVER_YAW_RATE_MAX_RADPS = 0.4
# A follower over the sliding-mode loop flying slower than FOLLOW_SLOW_AIRSPEED_MPS (m/s), as in
# its leader's hover, may yaw at HOVER_YAW_RATE_MAX_RADPS too (the rate the 6-DOF airship holds on
# differential thrust at rest and at 3 m/s), the limit falling linearly to the other laws' 0.25 rad/s
# at FOLLOW_FAST_AIRSPEED_MPS: when the leader leaves a hover, a follower that held its slot nose
# into its own wind may have to turn half round after it, 8 s at 0.4 rad/s against 13 s
# (followers' mean slot error on the paper's formation waypoint run, seeds 1-6: 4.7 m against 5.7 m).
FOLLOW_SLOW_AIRSPEED_MPS = 3.0
FOLLOW_FAST_AIRSPEED_MPS = 5.0
# A fly-by turn is planned at this share of the yaw-rate limit, leaving the rest for gusts.
FLY_BY_TURN_RATE_SHARE = 0.6
HOVER_CAPTURE_RADII = 2.0  # a hover point's approach switches to the hover law this many radii out
# The approach to a corner looks this many fly-by corners ahead for the speed to arrive at (a
# corner after a short leg has to be braked for before the leg begins).
CORNERS_AHEAD = 3
TARGET_LAW_PAPER = 0  # GDN_TGT_LAW: the paper's constant-airspeed walk, hover inside the limit
TARGET_LAW_PURSUIT = 1  # the walk flies the target's velocity plus a closing speed


class FlightMode(enum.Enum):
    """What the airship is doing. Values are the names a ground station shows."""

    HOLD = "HOLD"  # station keeping where the mode was entered, nose into the wind
    MISSION = "MISSION"  # flying the mission items
    GUIDED = "GUIDED"  # to a position set from outside, then hover there
    CRUISE = "CRUISE"  # airspeed, heading and height set from outside
    VELOCITY = "VELOCITY"  # ground velocity set from outside (swarm controllers)
    TARGET = "TARGET"  # walk-stop-walk tracking of a ground target
    FOLLOW = "FOLLOW"  # leader/follower: hold a formation slot
    RETURN = "RETURN"  # fly home or to a rally point at the return height, then hover there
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
            s.t_s, tuple(s.p_ned_m.tolist()), tuple(s.v_ned_mps.tolist()), roll, pitch, yaw,
            tuple(s.w_frd_radps.tolist()), tuple(s.v_air_frd_mps.tolist()),
            tuple(s.wind_ned_mps.tolist()), tilt, thrust,
        )  # fmt: skip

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
    down_m: float = math.nan  # NaN: the height where the mode was entered, moved by v_down_mps
    v_down_mps: float = math.nan  # a sink (climb < 0) rate, used when down_m is NaN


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
    frame_rad: float = math.nan  # the way the formation faces (NaN: the leader's yaw); follow_slot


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
    returned_home: bool = False  # RETURN: reached its destination (home or a rally point)
    return_point: RallyPoint | None = None  # RETURN: the rally point it flies to; None is home
    fly_by: gd.FlyByArc | None = None  # MISSION: the turn through a fly-by waypoint under way


class Autopilot:
    """Flight modes, mission, guidance and inner loop of one airship."""

    def __init__(self, airship_params: AirshipParams, trim_table: TrimTable,
                 params: AutopilotParams | None = None, inner_loop: InnerLoop = InnerLoop.SMC) -> None:  # fmt: skip
        self.airship_params = airship_params
        self.params = params or AutopilotParams.defaults()
        self.inner_loop = inner_loop
        self.smc = SlidingModeController(trim_table, airship_params, self.params.smc_gains())
        self._hover_gains = self.params.hover_gains()
        self._path_gains = self._leg_gains()
        self._station_gains = self._station_keeping_gains()
        # over a moving target the hover keeps close rather than keeping the nose in the wind
        self._target_hover_gains = replace(self._hover_gains, max_nose_off_wind_rad=math.pi / 2)
        self._limits = gd.GuidanceLimits(airspeed_max_mps=HOVER_AIRSPEED_CAP_MPS)
        # Hovering, the 6-DOF airship yaws on differential thrust, which holds 0.4 rad/s at rest and
        # at 3 m/s without saturating (measured); the kinematic airship keeps the other laws' limit.
        self._hover_limits = replace(
            self._limits,
            yaw_rate_max_radps=HOVER_YAW_RATE_MAX_RADPS
            if inner_loop is InnerLoop.SMC
            else self._limits.yaw_rate_max_radps,
        )
        self._last_yaw_rate_ref = 0.0
        self._item_facts_cache: tuple = (None, None, None)
        self._corner_cache: tuple = (None, ())
        self._leg_params = self._leg_parameters()
        self.armed = True
        self.mode = FlightMode.HOLD
        self.mission: tuple[MissionItem, ...] = ()
        self.progress = MissionProgress()
        self._state = _ModeState()
        self._entered = False  # the mode's entry actions wait for the first measurement
        self._events: list[AutopilotEvent] = []
        self._wind_ne = (0.0, 0.0)
        self._wind_nose_ne = (0.0, 0.0)  # the quicker estimate the hover and leg laws steer by
        self._wind_initialised = False
        self._last: Measurement | None = None
        self.geofence: tuple[FenceZone, ...] = ()
        self.rally_points: tuple[RallyPoint, ...] = ()
        self.fence_status = FenceStatus()

    # --- commands from outside (MAVLink, swarm agent, batch host) --------------------------------
    def set_params(self, params: AutopilotParams) -> None:
        self.params = params
        self.smc.gains = params.smc_gains()
        self._hover_gains = params.hover_gains()
        self._path_gains = self._leg_gains()
        self._station_gains = self._station_keeping_gains()
        self._leg_params = self._leg_parameters()
        self._target_hover_gains = replace(self._hover_gains, max_nose_off_wind_rad=math.pi / 2)

    def set_geofence(self, zones: tuple[FenceZone, ...] | list[FenceZone]) -> None:
        """Replace the fence zones; the new fence is judged afresh (a breach of it acts again)."""
        self.geofence = tuple(zones)
        self.fence_status = replace(self.fence_status, breach=None)

    def set_rally_points(self, points: tuple[RallyPoint, ...] | list[RallyPoint]) -> None:
        """Replace the rally points; a RETURN under way chooses its destination again."""
        self.rally_points = tuple(points)
        if self.mode is FlightMode.RETURN:
            self._entered = False

    @property
    def fence_enabled(self) -> bool:
        """A fence is uploaded, or a distance or height limit around home is set."""
        p = self.params
        return bool(self.geofence) or p["GF_MAX_HOR_DIST"] > 0.0 or p["GF_MAX_VER_DIST"] > 0.0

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
        self._enforce_geofence(m)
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
            command = self.smc.command(m.v_air_frd_mps, m.w_frd_radps, m.roll_rad, m.pitch_rad,
                                       m.p_ned_m[2], m.v_ned_mps[2], reference, dt_s, m.tilt_rad)  # fmt: skip
        else:
            g = self.smc.gains
            e_z = m.p_ned_m[2] - down_ref
            vd = -max(-g.vz_max_mps, min(g.vz_max_mps, g.lambda_z_per_s * e_z))
            kinematic = (ref_gd.airspeed_mps, ref_gd.yaw_rate_radps, vd)
        self._last = m
        self._last_yaw_rate_ref = reference.yaw_rate_radps
        events = tuple(self._events)
        self._events.clear()
        return AutopilotOutput(command, kinematic, reference, status, events)

    @property
    def wind_estimate_ne_mps(self) -> tuple[float, float]:
        return self._wind_ne

    def _estimate_wind(self, m: Measurement, dt_s: float) -> None:
        w_n, w_e = m.wind_ned_mps[0], m.wind_ned_mps[1]
        if not self._wind_initialised:
            self._wind_ne = self._wind_nose_ne = (w_n, w_e)
            self._wind_initialised = True
            return
        dt = max(0.0, dt_s)
        a = min(1.0, dt / self.params["GDN_WIND_TAU"])
        self._wind_ne = (
            self._wind_ne[0] + a * (w_n - self._wind_ne[0]),
            self._wind_ne[1] + a * (w_e - self._wind_ne[1]),
        )
        # The hover and leg laws point the nose against the wind (into it, or at the crab angle):
        # for them lag costs more than gust noise (hover, seed 2: the nose within 30 deg of the
        # wind 95.5 % of the time with 0.5 s, 93.2 % with 1 s), while the laws that feed the wind
        # forward into an airspeed (followers, target, velocity) keep GDN_WIND_TAU as it was.
        b = min(1.0, dt / self.params["GDN_WIND_TAU_N"])
        self._wind_nose_ne = (
            self._wind_nose_ne[0] + b * (w_n - self._wind_nose_ne[0]),
            self._wind_nose_ne[1] + b * (w_e - self._wind_nose_ne[1]),
        )

    def _enter(self, m: Measurement) -> None:
        st = self._state
        st.hold_ne_m = (m.p_ned_m[0], m.p_ned_m[1])
        st.hold_down_m = m.p_ned_m[2]
        st.leg_start_ne_m = st.hold_ne_m
        st.land_ne_m = st.hold_ne_m
        st.fly_by = None
        if self.mode is FlightMode.LAND and isinstance(st.setpoint, PositionSetpoint):
            st.land_ne_m = (st.setpoint.north_m, st.setpoint.east_m)
        if self.mode is FlightMode.RETURN:
            st.returned_home = False
            st.return_point = return_destination(
                self.rally_points, st.hold_ne_m, int(self.params["RTL_TYPE"])
            )
        self._entered = True

    def _enforce_geofence(self, m: Measurement) -> None:
        """Judge the position against the fence; take GF_ACTION when a breach begins.

        The action is taken once, when the airship leaves the allowed region (as PX4 does), so a
        ground station may take over while it is still outside. A breach that begins while
        disarmed, or in RETURN or LAND (modes already bringing the airship to safety), is only
        reported.
        """
        status = self.fence_status
        p = self.params
        breach = None
        if self.fence_enabled:
            breach = fence_breach(
                self.geofence, m.p_ned_m, p["GF_MAX_HOR_DIST"], p["GF_MAX_VER_DIST"]
            )
        if breach is None:
            if status.breach is not None:
                self.fence_status = replace(status, breach=None)
                if self.fence_enabled:  # (a fence switched off is no news of the airship)
                    self._events.append(AutopilotEvent("fence_ok", "Geofence: back inside"))
            return
        if status.breach is not None:
            self.fence_status = replace(status, breach=breach)  # still outside: acted already
            return
        self.fence_status = FenceStatus(breach, status.breach_count + 1, m.t_s)
        action = FenceAction(int(p["GF_ACTION"]))
        if action is FenceAction.NONE:
            return
        text = f"Geofence breach: {breach.kind.value}"
        modes = {
            FenceAction.HOLD: (FlightMode.HOLD, "holding"),
            FenceAction.RETURN: (FlightMode.RETURN, "returning"),
            FenceAction.LAND: (FlightMode.LAND, "landing"),
        }
        safe = self.mode in (FlightMode.RETURN, FlightMode.LAND)
        if action in modes and self.armed and not safe:
            mode, doing = modes[action]
            self._events.append(AutopilotEvent("fence", f"{text}, {doing}"))
            self.set_mode(mode)
        else:
            self._events.append(AutopilotEvent("fence", text))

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
            return self._hover(own, m, centre, radius)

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
            if math.isnan(sp.down_m) and math.isfinite(sp.v_down_mps):
                # the height reference moves at the rate asked, kept within the error that asks
                # the top climb rate of the airship, so it never runs away from it
                g = self.smc.gains
                lead = g.vz_max_mps / max(g.lambda_z_per_s, 1e-3)
                ref = max(st.hold_down_m + sp.v_down_mps * dt_s, m.p_ned_m[2] - lead)
                st.hold_down_m = min(ref, m.p_ned_m[2] + lead, 0.0)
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
                ref, st.target_phase = gd.pursuit_reference(
                    own, m.yaw_rad, target, target_v, wind, p["GDN_TGT_LIMIT"], p["GDN_TGT_KPOS"],
                    p["GDN_TGT_SPD"], limits, self._target_hover_gains, previous_phase=st.target_phase,
                )  # fmt: skip
            down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
            return ref, down, status(target, phase=st.target_phase.value)
        if mode is FlightMode.FOLLOW:
            sp = st.setpoint
            leader = gd.PlanarPose(sp.leader_north_m, sp.leader_east_m, sp.leader_yaw_rad)
            slot = gd.FormationSlot(sp.rho_d_m, sp.zeta_d_rad)
            frame = None if math.isnan(sp.frame_rad) else sp.frame_rad
            slot_ne = gd.slot_position(
                leader.ne_m,
                leader.yaw_rad if frame is None else frame,
                slot.rho_d_m,
                slot.zeta_d_rad,
            )
            smc = self.inner_loop is InnerLoop.SMC
            if smc and st.slot_estimator.last_slot_ne_m is None:
                st.slot_estimator = gd.SlotVelocityEstimator(gd.SLOT_VELOCITY_TIME_CONSTANT_SMC_S)
            st.slot_estimator, _ = st.slot_estimator.update(slot_ne, dt_s)
            v_slot = st.slot_estimator.v_ne_mps
            v_ff = gd.feedforward_airspeed_mps(v_slot, wind)
            heading = gd.follower_heading_rad(v_slot, wind, leader.yaw_rad)
            look_s, look_min_m = (
                (gd.FOLLOWER_LOOKAHEAD_SMC_S, gd.FOLLOWER_LOOKAHEAD_SMC_MIN_M)
                if smc
                else (gd.FOLLOWER_LOOKAHEAD_S, gd.FOLLOWER_LOOKAHEAD_MIN_M)
            )
            gains = gd.FOLLOWER_GAINS_SMC if smc else gd.DEFAULT_GAINS
            slow = (FOLLOW_FAST_AIRSPEED_MPS - m.v_air_frd_mps[0]) / (
                FOLLOW_FAST_AIRSPEED_MPS - FOLLOW_SLOW_AIRSPEED_MPS
            )
            if smc and slow > 0.0:
                r_max = limits.yaw_rate_max_radps
                r_max += min(slow, 1.0) * max(HOVER_YAW_RATE_MAX_RADPS - r_max, 0.0)
                limits = replace(limits, yaw_rate_max_radps=r_max)
            ref = gd.follow_slot(
                gd.PlanarPose(own[0], own[1], m.yaw_rad), leader, slot, v_ff, gains, limits,
                lookahead_s=look_s, lookahead_min_m=look_min_m, frame_rad=frame,
                heading_rad=heading,
            )  # fmt: skip
            down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
            return ref, down, status(slot_ne)
        if mode is FlightMode.RETURN:
            # home, or the rally point chosen on entry (RTL_TYPE), at the return height; at a
            # rally point the airship then takes the point's own height
            rally = st.return_point
            goal = (0.0, 0.0) if rally is None else (rally.north_m, rally.east_m)
            if math.hypot(goal[0] - own[0], goal[1] - own[1]) <= hover_radius:
                st.returned_home = True
            down = -p["RTL_ALT"]
            if rally is not None and st.returned_home and not math.isnan(rally.down_m):
                down = rally.down_m
            return (
                self._go_to(own, m, goal, hover_radius, self.progress.cruise_speed_mps, limits),
                down,
                status(goal),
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
            return self._hover(own, m, goal, radius)
        return self._leg_reference(own, m, st.leg_start_ne_m, goal, speed, limits, 4.0 * radius)

    def _hover(self, own, m: Measurement, centre, radius):
        """The hover law (`guidance.hover_reference`) with this autopilot's gains and limits."""
        return gd.hover_reference(
            own, m.yaw_rad, centre, radius, self._wind_nose_ne, self._station_gains,
            self._hover_limits, turning_radps=self._last_yaw_rate_ref,
        )  # fmt: skip

    def _leg_parameters(self) -> tuple[float, float, float, float]:
        """The leg law's parameters, looked up once: lookahead, turn floor, lookahead time, g_min.

        GDN_LOOK_T and GDN_PATH_KZ are tuned over the sliding-mode loop, whose yaw rate lags its
        reference by about 0.6 s; the kinematic airship's 2.5 s lag asks for a longer look-ahead
        and a softer heading gain (`_leg_gains`): the waypoint route's mean cross-track error over
        seeds 1-5 was 5.1 m with the 6-DOF values and 4.3 m with 5 s and 0.5 1/s.
        """
        p = self.params
        look_s = p["GDN_LOOK_T"]
        if self.inner_loop is InnerLoop.KINEMATIC:
            look_s = max(look_s, KINEMATIC_LOOK_T_S)
        return p["GDN_LOOKAHEAD"], p["GDN_TURN_FLOOR"], look_s, p["GDN_MIN_GSPD"]

    def _leg_gains(self) -> gd.SfkcGains:
        """The leg law's SFKC gains (GDN_PATH_KZ, GDN_PATH_KE; see `_leg_parameters`)."""
        gains = self.params.path_gains()
        if self.inner_loop is InnerLoop.KINEMATIC and gains.k_zeta_per_s > KINEMATIC_PATH_K_ZETA:
            gains = replace(gains, k_zeta_per_s=KINEMATIC_PATH_K_ZETA)
        return gains

    def _station_keeping_gains(self) -> gd.HoverGains:
        """The hover law's gains: over the sliding-mode loop, whose yaw rate lags its reference by
        about 0.6 s, the heading gain GDN_HOV_KPSI, so the nose keeps up with a wandering light
        wind; the kinematic airship's 2.5 s yaw-rate lag keeps HoverGains' 0.2 1/s (damping 0.71)."""
        if self.inner_loop is InnerLoop.SMC:
            return replace(self._hover_gains, k_psi_per_s=self.params["GDN_HOV_KPSI"])
        return self._hover_gains

    def _leg_reference(self, own, m: Measurement, start, end, speed, limits, ramp_down_m=0.0):
        """The leg law (`guidance.waypoint_reference`) with this autopilot's parameters."""
        look, floor, look_s, g_min = self._leg_params
        return gd.waypoint_reference(
            own, m.yaw_rad, start, end, speed, look, self._path_gains, limits, ramp_down_m,
            self._wind_nose_ne, floor, lookahead_s=look_s, min_ground_speed_mps=g_min,
        )  # fmt: skip

    def _mission_guidance(self, m: Measurement, own, dt_s, limits, status):
        st = self._state
        items = self.mission
        if self.progress.finished or not items:
            # mission done: hold where it ended
            if self.progress.finished and self.mode is FlightMode.MISSION:
                self.set_mode(FlightMode.HOLD)
                self._enter(m)
            ref = self._hover(own, m, st.hold_ne_m, self.params["GDN_HOVER_RAD"])
            return ref, st.hold_down_m, status(st.hold_ne_m)
        item = items[self.progress.current]
        if item.command is MissionCommand.RETURN_TO_LAUNCH:
            # The mission ends here and RETURN takes over: the item counts as reached and the
            # mission as complete, as PX4 reports them (MAVSDK's mission progress and
            # is_mission_finished wait for that before they show a mission with RTL done).
            seq = self.progress.current
            self.progress = replace(self.progress, finished=True)
            self._events.append(AutopilotEvent("reached", f"reached item {seq}", seq))
            self._events.append(AutopilotEvent("finished", "mission finished", seq))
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
        arc = st.fly_by
        if arc is not None and arc.corner_ne_m == goal and gd.fly_by_passed(own, arc):
            distance = 0.0  # a fly-by waypoint is also reached by passing its turn's midpoint
        # A fly-through waypoint is also reached by crossing the line through it perpendicular to
        # its leg, so an airship that turns wider than the acceptance radius never circles it. A
        # waypoint with a hold is a hover point, whose hover law brings the airship inside.
        passed = (
            item.command is MissionCommand.WAYPOINT
            and item.hold_s <= 0.0
            and not math.isnan(item.north_m)
            and gd.passed_finish_line(own, st.leg_start_ne_m, goal)
        )
        seq_before = self.progress.current
        self.progress, mission_events = mission_step(items, self.progress, distance, dt_s, passed)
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
            if not self.progress.finished:
                nxt = items[self.progress.current]
                if not math.isnan(nxt.north_m) and gd.passed_finish_line(
                    own, goal, (nxt.north_m, nxt.east_m)
                ):
                    # already past the new leg's finish line (a wide turn beyond a short leg, a jump):
                    # the leg starts here instead, as ArduPlane's set_next_WP does, so the waypoint
                    # is flown to rather than reached at once
                    st.leg_start_ne_m = own
                    st.fly_by = None
            return self._mission_guidance(m, own, dt_s, limits, status)  # fly the new item
        radius, hover_item, following, reach = self._item_facts(item, goal)
        # A hover point is approached on the leg until HOVER_CAPTURE_RADII radii out, then by the
        # hover law's velocity field, which brings the airship in against the wind at any speed.
        capture = hover_item and distance <= HOVER_CAPTURE_RADII * max(radius, 1.0)
        if (
            self.progress.phase is ItemPhase.DWELL
            or item.command is MissionCommand.TAKEOFF
            or capture
        ):
            ref = self._hover(own, m, goal, max(radius, 1.0))
            cross = math.nan
        else:
            rate = FLY_BY_TURN_RATE_SHARE * limits.yaw_rate_max_radps
            speed = self._corner_limited_speed(own, goal, rate)
            if st.fly_by is None and following is not None and distance <= reach:
                # a fly-by waypoint: the turn onto the next leg follows an arc that begins before
                # the waypoint, so the airship rolls out on the next leg instead of overshooting it
                ground_speed = math.hypot(m.v_ned_mps[0], m.v_ned_mps[1])
                arc = gd.fly_by_arc(st.leg_start_ne_m, goal, following, ground_speed, rate, radius,
                                    m.airspeed_mps)  # fmt: skip
                leg_length = math.hypot(
                    goal[0] - st.leg_start_ne_m[0], goal[1] - st.leg_start_ne_m[1]
                )
                if (
                    arc is not None
                    and gd.along_track_m(own, st.leg_start_ne_m, goal) >= leg_length - arc.lead_m
                ):
                    st.fly_by = arc
            ref = None
            if st.fly_by is not None:
                # on the arc, at most the speed that turns on it
                speed = min(speed, gd.corner_speed_mps(st.fly_by, rate, speed))
                look, floor, look_s, g_min = self._leg_params
                ref = gd.fly_by_reference(
                    own, m.yaw_rad, st.fly_by, speed, look, self._path_gains, limits, self._wind_nose_ne,
                    floor, lookahead_s=look_s, min_ground_speed_mps=g_min,
                )  # fmt: skip
                if ref is None:
                    st.fly_by = None  # rolled out on the next leg
            if ref is None:
                ref = self._leg_reference(own, m, st.leg_start_ne_m, goal, speed, limits)
            cross = gd.cross_track_error_m(own, st.leg_start_ne_m, goal)
        return ref, down, status(goal, cross, seq=self.progress.current)

    def _item_facts(self, item: MissionItem, goal) -> tuple[float, bool, tuple | None, float]:
        """(reached radius, hover item, the fly-by's next leg end or None, the distance inside
        which its arc may begin) of the current item, worked out once per item and leg."""
        key = (self.progress.current, self._state.leg_start_ne_m, goal)
        cached_mission, cached_key, facts = self._item_facts_cache
        if cached_mission is not self.mission or cached_key != key:
            following = self._fly_by_next(item)
            reach = -1.0
            if following is not None:
                # beyond the longest lead any ground speed gives, with a margin
                arc = gd.fly_by_arc(key[1], goal, following, math.inf, 1.0, item.reached_radius_m)
                reach = -1.0 if arc is None else 1.5 * arc.lead_m + 20.0
            hover_item = item.command in HOVER_COMMANDS or item.hold_s > 0
            facts = (item.reached_radius_m, hover_item, following, reach)
            self._item_facts_cache = (self.mission, key, facts)
        return facts

    def _fly_by_next(self, item: MissionItem) -> tuple[float, float] | None:
        """Where the next leg goes, when the current item is a fly-by waypoint (no hold) followed by
        a positioned waypoint or hover point; None otherwise (the leg ends at the item)."""
        following = self._next_leg_end(self.progress.current)
        return None if following is None else following[1]

    def _next_leg_end(self, index: int) -> tuple[int, tuple[float, float]] | None:
        """(index, position) of the item the leg after item ``index`` goes to, when that item is
        a fly-by waypoint (no hold) followed by a positioned waypoint or hover point, else None."""
        item = self.mission[index]
        if item.command is not MissionCommand.WAYPOINT or item.hold_s > 0.0:
            return None
        for j in range(index + 1, len(self.mission)):
            following = self.mission[j]
            if following.command is MissionCommand.CHANGE_SPEED:
                continue
            positioned = not (math.isnan(following.north_m) or math.isnan(following.east_m))
            if positioned and (
                following.command is MissionCommand.WAYPOINT or following.command in HOVER_COMMANDS
            ):
                return j, (following.north_m, following.east_m)
            return None
        return None

    def _corner_limited_speed(self, own, goal, rate_radps: float) -> float:
        """The cruise speed, or less where a fly-by corner ahead has an arc tighter than the cruise
        speed turns on (a leg too short for the turn, or an acceptance radius the turn must pass
        within): the braking curve `guidance.approach_speed_mps` to each corner's speed."""
        cruise = self.progress.cruise_speed_mps
        start = self._state.leg_start_ne_m
        key = (self.mission, self.progress.current, start, goal, cruise, rate_radps)
        if self._corner_cache[0] != key:
            self._corner_cache = (key, self._corners_ahead(start, goal, cruise, rate_radps))
        corners = self._corner_cache[1]
        if not corners:
            return cruise
        leg = math.hypot(goal[0] - start[0], goal[1] - start[1])
        remaining = max(leg - gd.along_track_m(own, start, goal), 0.0)
        speed = cruise
        for offset_m, corner_speed in corners:
            speed = min(speed, gd.approach_speed_mps(remaining + offset_m, corner_speed, cruise))
        return speed

    def _corners_ahead(self, start, goal, cruise: float, rate_radps: float) -> tuple:
        """((distance from the current waypoint along the route to the arc's start, corner speed),
        ...) of the next `CORNERS_AHEAD` fly-by corners whose arcs, planned at the cruise speed,
        must be flown slower than it; the walk stops where braking from cruise needs no more."""
        corners = []
        prev, corner, index, offset = start, goal, self.progress.current, 0.0
        braking_m = cruise * cruise / (2.0 * gd.CORNER_DECELERATION_MPS2)
        for _ in range(CORNERS_AHEAD):
            following = self._next_leg_end(index)
            if following is None or offset > braking_m:
                break
            j, point = following
            arc = gd.fly_by_arc(prev, corner, point, cruise, rate_radps,
                                self.mission[index].reached_radius_m, cruise)  # fmt: skip
            if arc is not None:
                v = gd.corner_speed_mps(arc, rate_radps, cruise)
                if v < cruise:
                    corners.append((offset - arc.lead_m, v))
            offset += math.hypot(point[0] - corner[0], point[1] - corner[1])
            prev, corner, index = corner, point, j
        return tuple(corners)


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
