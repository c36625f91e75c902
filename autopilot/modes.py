"""The flight modes: one small object per mode, each with the same interface.

As in ArduPilot, where each flight mode is a `Mode` subclass (ArduCopter/mode.h) that says whether
it can be entered (``init``), and then is ``run`` at every step while the vehicle owns the state the
modes share, a mode here is a `Mode` object:

* ``setpoint_type``: the setpoint it needs from outside, or None; `refusal(ap)`: why it cannot be
  entered now (MISSION without a mission), or None;
* `enter(ap, m)`: what it captures from the first measurement in the mode (where to hold, the spot
  to land on, the rally point to return to);
* `guidance(ap, m, dt_s) -> ModeGuidance`: the airspeed and yaw-rate references of its guidance
  law, its height reference and how it sees its task (`GuidanceStatus`), at every control step.

The objects hold nothing between steps: what a mode remembers is in the autopilot's `ModeMemory`,
renewed at every mode change, and what it reads of its autopilot is listed in `ModeContext`. `MODES`
maps each `FlightMode` to its object. The guidance laws themselves are in `guidance.py`; here is
which law each mode flies, toward what, with this autopilot's tuning (`GuidanceTuning`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, ClassVar, Protocol

from autopilot import guidance as gd
from autopilot.geofence import RallyPoint, return_destination
from autopilot.mission import (
    HOVER_COMMANDS,
    ItemPhase,
    MissionCommand,
    MissionItem,
    MissionProgress,
    mission_step,
)
from sim_bridge.frames import wrap_pi
from sim_bridge.kinematic import yaw_rate_limit_radps

if TYPE_CHECKING:
    from autopilot.core import Measurement
    from autopilot.params import AutopilotParams
    from autopilot.smc import SlidingModeController

_wrap = getattr(wrap_pi, "py_func", wrap_pi)
LANDED_HEIGHT_M = 0.5  # on the ground below this height above home, with a small sink rate
LANDED_SINK_RATE_MPS = 0.3  # ... and sinking slower than this
LAND_HOVER_RADIUS_M = 5.0  # LAND holds its spot within this while it descends
TAKEOFF_REACHED_M = 2.0  # a takeoff item is done within this of its height
CRUISE_K_PSI_PER_S = 0.2  # CRUISE: yaw rate per radian of heading error
# Ceiling of the airspeed reference in every mode: the top of the SMC's tested 3..13 m/s (paper V-B).
HOVER_AIRSPEED_CAP_MPS = 13.0
# The leg law over the kinematic airship's slower yaw-rate response (see GuidanceTuning).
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


class TargetLaw(enum.IntEnum):
    """GDN_TGT_LAW: the walk of TARGET's walk-stop-walk."""

    PAPER = 0  # the paper's constant-airspeed walk (`guidance.target_reference`)
    PURSUIT = 1  # the target's velocity plus a closing speed (`guidance.pursuit_reference`)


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
    # below this needed air speed the nose turns toward the wind (NaN: the autopilot's GDN_VEL_NOSE)
    nose_wind_below_mps: float = math.nan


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


# --- what a mode gives and remembers --------------------------------------------------------------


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
class ModeGuidance:
    """A mode's answer for one control step."""

    reference: gd.GuidanceReference  # airspeed and yaw rate for the inner loop
    down_m: float  # height reference, NED down
    status: GuidanceStatus


@dataclass(slots=True)
class ModeMemory:
    """What the present mode captured when it was entered, and its running memory."""

    hold_ne_m: tuple[float, float] = (0.0, 0.0)
    hold_down_m: float = -100.0
    setpoint: object | None = None
    target_phase: gd.TargetPhase = gd.TargetPhase.WALK
    slot_estimator: gd.SlotVelocityEstimator = field(default_factory=gd.SlotVelocityEstimator)
    leg_start_ne_m: tuple[float, float] = (0.0, 0.0)
    land_ne_m: tuple[float, float] = (0.0, 0.0)
    landing_item: int = -1  # MISSION: the LAND item whose descent is under way (-1: none)
    returned_home: bool = False  # RETURN: reached its destination (home or a rally point)
    return_point: RallyPoint | None = None  # RETURN: the rally point it flies to; None is home
    fly_by: gd.FlyByArc | None = None  # MISSION: the turn through a fly-by waypoint under way
    # MISSION: look-ups worked out once per item and leg (MissionMode.item_facts, corners_ahead)
    item_facts_cache: tuple = (None, None, None)
    corner_cache: tuple = (None, ())


@dataclass(frozen=True, slots=True)
class GuidanceTuning:
    """The guidance laws' gains and limits for this autopilot's parameters and inner loop.

    GDN_LOOK_T and GDN_PATH_KZ are tuned over the sliding-mode loop, whose yaw rate lags its
    reference by about 0.6 s; the kinematic airship's 2.5 s lag asks for a longer look-ahead
    (at least KINEMATIC_LOOK_T_S) and a softer heading gain (at most KINEMATIC_PATH_K_ZETA): the
    waypoint route's mean cross-track error over seeds 1-5 was 5.1 m with the 6-DOF values and
    4.3 m with 5 s and 0.5 1/s. The hover law's heading gain over the sliding-mode loop is
    GDN_HOV_KPSI, so the nose keeps up with a wandering light wind; the kinematic airship keeps
    HoverGains' 0.2 1/s (damping 0.71 with its yaw-rate lag).
    """

    hover_gains: gd.HoverGains  # GDN_HOV_*: flying a ground velocity (VELOCITY)
    velocity_nose_wind_mps: float  # GDN_VEL_NOSE: VELOCITY's nose faces the wind below this
    station_gains: gd.HoverGains  # the hover law (HOLD, hover points, GUIDED's and LAND's hover)
    target_hover_gains: gd.HoverGains  # over a moving target: close, rather than nose in the wind
    path_gains: gd.SfkcGains  # the leg law (GDN_PATH_KZ, GDN_PATH_KE)
    follower_gains: gd.SfkcGains  # the formation follower's law (FOL_SMC_* or FOL_KIN_*)
    lookahead_m: float  # GDN_LOOKAHEAD
    turn_floor: float  # GDN_TURN_FLOOR
    lookahead_s: float  # GDN_LOOK_T
    min_ground_speed_mps: float  # GDN_MIN_GSPD
    limits: gd.GuidanceLimits
    hover_limits: gd.GuidanceLimits
    sliding_mode: bool  # the inner loop is the SMC (6-DOF airship), not the kinematic model

    @classmethod
    def from_params(cls, p: AutopilotParams, sliding_mode: bool) -> GuidanceTuning:
        hover_gains = p.hover_gains()
        path_gains = p.path_gains()
        look_s = p["GDN_LOOK_T"]
        station_gains = hover_gains
        if sliding_mode:
            station_gains = replace(hover_gains, k_psi_per_s=p["GDN_HOV_KPSI"])
        else:
            look_s = max(look_s, KINEMATIC_LOOK_T_S)
            if path_gains.k_zeta_per_s > KINEMATIC_PATH_K_ZETA:
                path_gains = replace(path_gains, k_zeta_per_s=KINEMATIC_PATH_K_ZETA)
        limits = gd.GuidanceLimits(airspeed_max_mps=HOVER_AIRSPEED_CAP_MPS)
        # Hovering, the 6-DOF airship yaws on differential thrust, which holds 0.4 rad/s at rest and
        # at 3 m/s without saturating (measured); the kinematic airship keeps the other laws' limit.
        hover_limits = limits
        if sliding_mode:
            hover_limits = replace(limits, yaw_rate_max_radps=HOVER_YAW_RATE_MAX_RADPS)
        return cls(
            hover_gains=hover_gains,
            velocity_nose_wind_mps=p["GDN_VEL_NOSE"],
            station_gains=station_gains,
            target_hover_gains=replace(hover_gains, max_nose_off_wind_rad=math.pi / 2),
            path_gains=path_gains,
            follower_gains=p.follower_gains(sliding_mode),
            lookahead_m=p["GDN_LOOKAHEAD"],
            turn_floor=p["GDN_TURN_FLOOR"],
            lookahead_s=look_s,
            min_ground_speed_mps=p["GDN_MIN_GSPD"],
            limits=limits,
            hover_limits=hover_limits,
            sliding_mode=sliding_mode,
        )


class ModeContext(Protocol):
    """What a mode sees of its autopilot (`core.Autopilot`), and may change."""

    params: AutopilotParams
    mode: FlightMode
    mission: tuple[MissionItem, ...]
    progress: MissionProgress  # MISSION moves it on
    rally_points: tuple[RallyPoint, ...]
    armed: bool
    smc: SlidingModeController  # its height loop's gains (how fast a height reference is followed)
    tuning: GuidanceTuning

    @property
    def memory(self) -> ModeMemory: ...
    @property
    def wind_estimate_ne_mps(self) -> tuple[float, float]: ...  # for laws feeding wind forward
    @property
    def wind_nose_ne_mps(self) -> tuple[float, float]: ...  # the quicker one the nose follows
    @property
    def last_yaw_rate_ref_radps(self) -> float: ...

    def set_mode(self, mode: FlightMode, setpoint: object | None = None) -> bool: ...
    def enter_mode(self, m: Measurement) -> None: ...  # the mode's entry actions, now
    def disarm(self) -> None: ...
    def report(self, kind: str, text: str, seq: int = -1) -> None: ...  # an AutopilotEvent


def _own(m: Measurement) -> tuple[float, float]:
    return (m.p_ned_m[0], m.p_ned_m[1])


class Mode:
    """A flight mode; the subclasses below are the modes, `MODES` the one object of each."""

    flight_mode: ClassVar[FlightMode]
    setpoint_type: ClassVar[type | None] = None  # the setpoint set_mode needs, if any
    keeps_memory: ClassVar[bool] = False  # set again with a new setpoint, it keeps its memory

    def refusal(self, ap: ModeContext) -> str | None:
        """Why the mode cannot be entered now (beyond a missing setpoint), or None."""
        return None

    def enter(self, ap: ModeContext, m: Measurement) -> None:
        """Entry actions on the first measurement in the mode: hold here, legs start here."""
        st = ap.memory
        st.hold_ne_m = _own(m)
        st.hold_down_m = m.p_ned_m[2]
        st.leg_start_ne_m = st.hold_ne_m
        st.fly_by = None

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        """This step's references, height reference and status. A mode may end itself here
        (MISSION hands over to RETURN, LAND or HOLD; LAND disarms on the ground)."""
        raise NotImplementedError

    # --- the laws as every mode flies them, with the autopilot's tuning ---------------------------
    @staticmethod
    def status(ap: ModeContext, own, goal, cross=math.nan, phase="", seq=-1) -> GuidanceStatus:
        dist = math.hypot(goal[0] - own[0], goal[1] - own[1]) if goal is not None else math.nan
        return GuidanceStatus(ap.mode, goal, dist, cross, phase, seq)

    @staticmethod
    def hover(ap: ModeContext, own, m: Measurement, centre, radius) -> gd.GuidanceReference:
        """The hover law (`guidance.hover_reference`), nose into the quick wind estimate."""
        t = ap.tuning
        return gd.hover_reference(
            own, m.yaw_rad, centre, radius, ap.wind_nose_ne_mps, t.station_gains, t.hover_limits,
            turning_radps=ap.last_yaw_rate_ref_radps,
        )  # fmt: skip

    @staticmethod
    def leg(ap: ModeContext, own, m: Measurement, start, end, speed, limits, ramp_down_m=0.0):
        """The leg law (`guidance.waypoint_reference`) from ``start`` to ``end``."""
        t = ap.tuning
        return gd.waypoint_reference(
            own, m.yaw_rad, start, end, speed, t.lookahead_m, t.path_gains, limits, ramp_down_m,
            ap.wind_nose_ne_mps, t.turn_floor, lookahead_s=t.lookahead_s,
            min_ground_speed_mps=t.min_ground_speed_mps,
        )  # fmt: skip

    @classmethod
    def go_to(cls, ap: ModeContext, own, m: Measurement, goal, radius, speed, limits):
        """Approach a point along the straight line from where the approach began, then hover."""
        if math.hypot(goal[0] - own[0], goal[1] - own[1]) <= radius:
            return cls.hover(ap, own, m, goal, radius)
        return cls.leg(ap, own, m, ap.memory.leg_start_ne_m, goal, speed, limits, 4.0 * radius)


class HoldMode(Mode):
    """Station keeping within GDN_HOVER_RAD of where the mode was entered, nose into the wind."""

    flight_mode = FlightMode.HOLD

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        st, own = ap.memory, _own(m)
        ref = self.hover(ap, own, m, st.hold_ne_m, ap.params["GDN_HOVER_RAD"])
        return ModeGuidance(ref, st.hold_down_m, self.status(ap, own, st.hold_ne_m))


class GuidedMode(Mode):
    """To a position on the line from where the mode was entered, then hover there."""

    flight_mode = FlightMode.GUIDED
    setpoint_type = PositionSetpoint

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        st, own = ap.memory, _own(m)
        sp: PositionSetpoint = st.setpoint
        goal = (sp.north_m, sp.east_m)
        radius = ap.params["GDN_HOVER_RAD"] if math.isnan(sp.hover_radius_m) else sp.hover_radius_m
        down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
        speed = ap.progress.cruise_speed_mps if math.isnan(sp.speed_mps) else sp.speed_mps
        ref = self.go_to(ap, own, m, goal, radius, speed, ap.tuning.limits)
        return ModeGuidance(ref, down, self.status(ap, own, goal))


class CruiseMode(Mode):
    """An airspeed, a heading (turned to at CRUISE_K_PSI_PER_S per radian) and a height.

    CRUISE holds the airspeed asked, so it turns at most at the yaw rate the airship sustains at
    that airspeed: the pseudo-kinematic envelope's (`sim_bridge.kinematic.yaw_rate_limit_radps`,
    measured on the 6-DOF airship), 0.3 rad/s up to 8.3 m/s falling to 0.073 rad/s at 15 m/s, not
    the other laws' 0.25 rad/s at every speed. The 6-DOF airship flies it under the sliding-mode
    loop (tests/scenario/test_kinematic_envelope.py); the kinematic airship is held to it anyway.
    """

    flight_mode = FlightMode.CRUISE
    setpoint_type = CruiseSetpoint

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        st = ap.memory
        sp: CruiseSetpoint = st.setpoint
        r_max = float(yaw_rate_limit_radps(sp.airspeed_mps))
        r = max(-r_max, min(r_max, CRUISE_K_PSI_PER_S * _wrap(sp.heading_rad - m.yaw_rad)))
        down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
        return ModeGuidance(
            gd.GuidanceReference(sp.airspeed_mps, r), down, self.status(ap, _own(m), None)
        )


class VelocityMode(Mode):
    """A ground velocity (the swarm controllers, offboard velocity setpoints) at a height held, or
    moved at a climb rate."""

    flight_mode = FlightMode.VELOCITY
    setpoint_type = VelocitySetpoint

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        st, t = ap.memory, ap.tuning
        sp: VelocitySetpoint = st.setpoint
        if math.isnan(sp.down_m) and math.isfinite(sp.v_down_mps):
            # the height reference moves at the rate asked, kept within the error that asks
            # the top climb rate of the airship, so it never runs away from it
            g = ap.smc.gains
            lead = g.vz_max_mps / max(g.lambda_z_per_s, 1e-3)
            ref = max(st.hold_down_m + sp.v_down_mps * dt_s, m.p_ned_m[2] - lead)
            st.hold_down_m = min(ref, m.p_ned_m[2] + lead, 0.0)
        down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
        below = sp.nose_wind_below_mps
        ref = gd.ground_velocity_reference(
            m.yaw_rad, (sp.v_north_mps, sp.v_east_mps), ap.wind_estimate_ne_mps, t.hover_gains,
            t.limits, nose_wind_below_mps=t.velocity_nose_wind_mps if math.isnan(below) else below,
        )  # fmt: skip
        return ModeGuidance(ref, down, self.status(ap, _own(m), None))


class TargetMode(Mode):
    """Walk-stop-walk over a ground target: hover over it inside GDN_TGT_LIMIT, walk to it beyond
    (GDN_TGT_LAW: the paper's walk or the velocity-matching one)."""

    flight_mode = FlightMode.TARGET
    setpoint_type = TargetSetpoint
    keeps_memory = True  # a moving target's new position keeps the walk-stop-walk phase

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        st, own, p, t = ap.memory, _own(m), ap.params, ap.tuning
        sp: TargetSetpoint = st.setpoint
        target = (sp.north_m, sp.east_m)
        target_v = (sp.v_north_mps, sp.v_east_mps)
        wind = ap.wind_estimate_ne_mps
        if p["GDN_TGT_LAW"] == TargetLaw.PAPER:
            ref, st.target_phase = gd.target_reference(
                own, m.yaw_rad, target, target_v, wind, p["GDN_TGT_LIMIT"], p["GDN_TGT_SPD"],
                limits=t.limits, hover_gains=t.target_hover_gains, previous_phase=st.target_phase,
            )  # fmt: skip
        else:
            ref, st.target_phase = gd.pursuit_reference(
                own, m.yaw_rad, target, target_v, wind, p["GDN_TGT_LIMIT"], p["GDN_TGT_KPOS"],
                p["GDN_TGT_SPD"], t.limits, t.target_hover_gains, previous_phase=st.target_phase,
                nose_wind_below_mps=t.velocity_nose_wind_mps, back_off_mps=p["GDN_TGT_BACK"],
            )  # fmt: skip
        down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
        return ModeGuidance(ref, down, self.status(ap, own, target, phase=st.target_phase.value))


class FollowMode(Mode):
    """Hold a formation slot behind a leader (`guidance.follow_slot`), the slot's velocity fed
    forward."""

    flight_mode = FlightMode.FOLLOW
    setpoint_type = FollowSetpoint
    keeps_memory = True  # the leader's new state keeps the slot-velocity estimate

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        st, own, t = ap.memory, _own(m), ap.tuning
        sp: FollowSetpoint = st.setpoint
        wind, limits, smc = ap.wind_estimate_ne_mps, t.limits, t.sliding_mode
        leader = gd.PlanarPose(sp.leader_north_m, sp.leader_east_m, sp.leader_yaw_rad)
        slot = gd.FormationSlot(sp.rho_d_m, sp.zeta_d_rad)
        frame = None if math.isnan(sp.frame_rad) else sp.frame_rad
        slot_ne = gd.slot_position(
            leader.ne_m, leader.yaw_rad if frame is None else frame, slot.rho_d_m, slot.zeta_d_rad
        )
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
        gains = t.follower_gains
        slow = (FOLLOW_FAST_AIRSPEED_MPS - m.v_air_frd_mps[0]) / (
            FOLLOW_FAST_AIRSPEED_MPS - FOLLOW_SLOW_AIRSPEED_MPS
        )
        if smc and slow > 0.0:
            r_max = limits.yaw_rate_max_radps
            r_max += min(slow, 1.0) * max(HOVER_YAW_RATE_MAX_RADPS - r_max, 0.0)
            limits = replace(limits, yaw_rate_max_radps=r_max)
        ref = gd.follow_slot(
            gd.PlanarPose(own[0], own[1], m.yaw_rad), leader, slot, v_ff, gains, limits,
            lookahead_s=look_s, lookahead_min_m=look_min_m, frame_rad=frame, heading_rad=heading,
        )  # fmt: skip
        down = st.hold_down_m if math.isnan(sp.down_m) else sp.down_m
        return ModeGuidance(ref, down, self.status(ap, own, slot_ne))


class ReturnMode(Mode):
    """Home, or the rally point chosen on entry (RTL_TYPE), at the return height RTL_ALT; at a
    rally point the airship then takes the point's own height. Hovers there."""

    flight_mode = FlightMode.RETURN

    def enter(self, ap: ModeContext, m: Measurement) -> None:
        super().enter(ap, m)
        st = ap.memory
        st.returned_home = False
        st.return_point = return_destination(
            ap.rally_points, st.hold_ne_m, int(ap.params["RTL_TYPE"])
        )

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        st, own, p = ap.memory, _own(m), ap.params
        hover_radius = p["GDN_HOVER_RAD"]
        rally = st.return_point
        goal = (0.0, 0.0) if rally is None else (rally.north_m, rally.east_m)
        if math.hypot(goal[0] - own[0], goal[1] - own[1]) <= hover_radius:
            st.returned_home = True
        down = -p["RTL_ALT"]
        if rally is not None and st.returned_home and not math.isnan(rally.down_m):
            down = rally.down_m
        speed = ap.progress.cruise_speed_mps
        ref = self.go_to(ap, own, m, goal, hover_radius, speed, ap.tuning.limits)
        return ModeGuidance(ref, down, self.status(ap, own, goal))


class LandMode(Mode):
    """Descend at LND_SPEED over where the mode was entered (or the spot a PositionSetpoint gives),
    and disarm on the ground."""

    flight_mode = FlightMode.LAND

    def enter(self, ap: ModeContext, m: Measurement) -> None:
        super().enter(ap, m)
        st = ap.memory
        st.land_ne_m = st.hold_ne_m
        if isinstance(st.setpoint, PositionSetpoint):
            st.land_ne_m = (st.setpoint.north_m, st.setpoint.east_m)

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        return self.descend(ap, m)

    def descend(self, ap: ModeContext, m: Measurement) -> ModeGuidance:
        """Sink at LND_SPEED over ``memory.land_ne_m``; disarm on the ground (also a mission's
        LAND item, flown in MISSION)."""
        st, own = ap.memory, _own(m)
        height = -m.p_ned_m[2]
        if ap.armed and height < LANDED_HEIGHT_M and abs(m.v_ned_mps[2]) < LANDED_SINK_RATE_MPS:
            ap.disarm()
            ap.report("landed", "landed")
        # a height reference LND_SPEED / lambda_z below the airship: the height loop sinks at LND_SPEED
        down = m.p_ned_m[2] + ap.params["LND_SPEED"] / max(ap.smc.gains.lambda_z_per_s, 1e-3)
        ref = self.hover(ap, own, m, st.land_ne_m, LAND_HOVER_RADIUS_M)
        return ModeGuidance(ref, min(down, 0.0), self.status(ap, own, st.land_ne_m))


class MissionMode(Mode):
    """The mission items (`mission.py`): legs to waypoints (fly-by corners turned through on an
    arc, slowed for ahead), hover points, takeoff; a RETURN_TO_LAUNCH or LAND item hands over to
    that mode, and a finished mission to HOLD."""

    flight_mode = FlightMode.MISSION

    def refusal(self, ap: ModeContext) -> str | None:
        if not any(item.is_nav for item in ap.mission):
            return "MISSION: no mission uploaded"
        return None

    def guidance(self, ap: ModeContext, m: Measurement, dt_s: float) -> ModeGuidance:
        own = _own(m)
        while True:
            st, items = ap.memory, ap.mission
            if ap.progress.finished or not items:
                # mission done: hold where it ended. (This step still flies the mission's own
                # hold point and height; HOLD, entered here, holds the present position from the
                # next step on.)
                if ap.progress.finished and ap.mode is FlightMode.MISSION:
                    ap.set_mode(FlightMode.HOLD)
                    ap.enter_mode(m)
                ref = self.hover(ap, own, m, st.hold_ne_m, ap.params["GDN_HOVER_RAD"])
                return ModeGuidance(ref, st.hold_down_m, self.status(ap, own, st.hold_ne_m))
            item = items[ap.progress.current]
            if item.command is MissionCommand.RETURN_TO_LAUNCH:
                # The mission ends here and RETURN takes over: the item counts as reached and the
                # mission as complete, as PX4 reports them (MAVSDK's mission progress and
                # is_mission_finished wait for that before they show a mission with RTL done).
                seq = ap.progress.current
                ap.progress = replace(ap.progress, finished=True)
                ap.report("reached", f"reached item {seq}", seq)
                ap.report("finished", "mission finished", seq)
                return self._hand_over(ap, m, dt_s, FlightMode.RETURN)
            if item.command is MissionCommand.LAND:
                return self._land(ap, m, dt_s, item)
            goal, down, distance = self._item_goal(ap, item, own, m)
            passed = self._passed(item, own, st, goal)
            seq_before = ap.progress.current
            ap.progress, mission_events = mission_step(items, ap.progress, distance, dt_s, passed)
            for ev in mission_events:
                text = {
                    "reached": f"reached item {ev.seq}",
                    "current": f"item {ev.seq}",
                    "finished": "mission finished",
                }
                ap.report(ev.kind, text[ev.kind], ev.seq)
            if ap.progress.current == seq_before:
                return self._fly_item(ap, m, own, item, goal, down, distance)
            self._next_leg(ap, own, goal, down)  # and fly the new item

    @staticmethod
    def _land(ap: ModeContext, m: Measurement, dt_s: float, item: MissionItem) -> ModeGuidance:
        """A LAND item is flown in MISSION, as PX4 flies it: LAND's descent over the item's spot
        (or where the item became current), and once on the ground the item is reached and the
        mission complete (MAVSDK's is_mission_finished and QGroundControl's progress wait for it)."""
        st, seq = ap.memory, ap.progress.current
        if st.landing_item != seq:
            st.landing_item = seq
            here = (m.p_ned_m[0], m.p_ned_m[1])
            st.land_ne_m = here if math.isnan(item.north_m) else (item.north_m, item.east_m)
        guidance = MODES[FlightMode.LAND].descend(ap, m)
        if not ap.armed:  # landed at this step
            ap.progress = replace(ap.progress, finished=True)
            ap.report("reached", f"reached item {seq}", seq)
            ap.report("finished", "mission finished", seq)
        return guidance

    @staticmethod
    def _hand_over(ap: ModeContext, m, dt_s, mode: FlightMode, setpoint=None) -> ModeGuidance:
        """Enter ``mode`` now and fly its guidance at this step."""
        ap.set_mode(mode, setpoint)
        ap.enter_mode(m)
        return MODES[ap.mode].guidance(ap, m, dt_s)

    @staticmethod
    def _item_goal(ap: ModeContext, item: MissionItem, own, m: Measurement):
        """(goal, height reference, horizontal distance to the goal) of the current item; the
        distance is 0 or infinite for a takeoff (done at its height), 0 for a fly-by waypoint
        whose turn is past its midpoint."""
        st = ap.memory
        goal = own if math.isnan(item.north_m) else (item.north_m, item.east_m)
        if math.isnan(item.north_m):
            goal = st.leg_start_ne_m  # "here": the position where the item became current
        down = st.hold_down_m if math.isnan(item.down_m) else item.down_m
        if item.command is MissionCommand.TAKEOFF and math.isnan(item.down_m):
            down = -ap.params["TKO_ALT"]
        distance = math.hypot(goal[0] - own[0], goal[1] - own[1])
        if item.command is MissionCommand.TAKEOFF:
            distance = 0.0 if abs(m.p_ned_m[2] - down) < TAKEOFF_REACHED_M else math.inf
        arc = st.fly_by
        if arc is not None and arc.corner_ne_m == goal and gd.fly_by_passed(own, arc):
            distance = 0.0  # a fly-by waypoint is also reached by passing its turn's midpoint
        return goal, down, distance

    @staticmethod
    def _passed(item: MissionItem, own, st: ModeMemory, goal) -> bool:
        """A fly-through waypoint is also reached by crossing the line through it perpendicular to
        its leg, so an airship that turns wider than the acceptance radius never circles it. A
        waypoint with a hold is a hover point, whose hover law brings the airship inside."""
        return (
            item.command is MissionCommand.WAYPOINT
            and item.hold_s <= 0.0
            and not math.isnan(item.north_m)
            and gd.passed_finish_line(own, st.leg_start_ne_m, goal)
        )

    @staticmethod
    def _next_leg(ap: ModeContext, own, goal, down) -> None:
        """The next leg starts at the item just left (or here, if it had no position)."""
        st = ap.memory
        st.leg_start_ne_m = goal
        st.hold_down_m = down
        if not ap.progress.finished:
            nxt = ap.mission[ap.progress.current]
            if not math.isnan(nxt.north_m) and gd.passed_finish_line(
                own, goal, (nxt.north_m, nxt.east_m)
            ):
                # already past the new leg's finish line (a wide turn beyond a short leg, a jump):
                # the leg starts here instead, as ArduPlane's set_next_WP does, so the waypoint
                # is flown to rather than reached at once
                st.leg_start_ne_m = own
                st.fly_by = None

    def _fly_item(self, ap: ModeContext, m, own, item, goal, down, distance) -> ModeGuidance:
        """The current item's guidance: the hover law over a hover point (or a takeoff, or while
        dwelling), otherwise the leg law to the item, or the arc through a fly-by corner."""
        st, t = ap.memory, ap.tuning
        limits = t.limits
        radius, hover_item, following, reach = self.item_facts(ap, item, goal)
        # A hover point is approached on the leg until HOVER_CAPTURE_RADII radii out, then by the
        # hover law's velocity field, which brings the airship in against the wind at any speed.
        capture = hover_item and distance <= HOVER_CAPTURE_RADII * max(radius, 1.0)
        if (
            ap.progress.phase is ItemPhase.DWELL
            or item.command is MissionCommand.TAKEOFF
            or capture
        ):
            ref = self.hover(ap, own, m, goal, max(radius, 1.0))
            return ModeGuidance(ref, down, self.status(ap, own, goal, seq=ap.progress.current))
        rate = FLY_BY_TURN_RATE_SHARE * limits.yaw_rate_max_radps
        speed = self.corner_limited_speed(ap, own, goal, rate)
        if st.fly_by is None and following is not None and distance <= reach:
            # a fly-by waypoint: the turn onto the next leg follows an arc that begins before
            # the waypoint, so the airship rolls out on the next leg instead of overshooting it
            ground_speed = math.hypot(m.v_ned_mps[0], m.v_ned_mps[1])
            arc = gd.fly_by_arc(st.leg_start_ne_m, goal, following, ground_speed, rate, radius,
                                m.airspeed_mps)  # fmt: skip
            leg_length = math.hypot(goal[0] - st.leg_start_ne_m[0], goal[1] - st.leg_start_ne_m[1])
            if (
                arc is not None
                and gd.along_track_m(own, st.leg_start_ne_m, goal) >= leg_length - arc.lead_m
            ):
                st.fly_by = arc
        ref = None
        if st.fly_by is not None:
            # on the arc, at most the speed that turns on it
            speed = min(speed, gd.corner_speed_mps(st.fly_by, rate, speed))
            ref = gd.fly_by_reference(
                own, m.yaw_rad, st.fly_by, speed, t.lookahead_m, t.path_gains, limits,
                ap.wind_nose_ne_mps, t.turn_floor, lookahead_s=t.lookahead_s,
                min_ground_speed_mps=t.min_ground_speed_mps,
            )  # fmt: skip
            if ref is None:
                st.fly_by = None  # rolled out on the next leg
        if ref is None:
            ref = self.leg(ap, own, m, st.leg_start_ne_m, goal, speed, limits)
        cross = gd.cross_track_error_m(own, st.leg_start_ne_m, goal)
        return ModeGuidance(ref, down, self.status(ap, own, goal, cross, seq=ap.progress.current))

    @classmethod
    def item_facts(cls, ap: ModeContext, item: MissionItem, goal) -> tuple:
        """(reached radius, hover item, the fly-by's next leg end or None, the distance inside
        which its arc may begin) of the current item, worked out once per item and leg."""
        st = ap.memory
        key = (ap.progress.current, st.leg_start_ne_m, goal)
        cached_mission, cached_key, facts = st.item_facts_cache
        if cached_mission is not ap.mission or cached_key != key:
            following = cls.next_leg_end(ap.mission, ap.progress.current)
            following = None if following is None else following[1]
            reach = -1.0
            if following is not None:
                # beyond the longest lead any ground speed gives, with a margin
                arc = gd.fly_by_arc(key[1], goal, following, math.inf, 1.0, item.reached_radius_m)
                reach = -1.0 if arc is None else 1.5 * arc.lead_m + 20.0
            hover_item = item.command in HOVER_COMMANDS or item.hold_s > 0
            facts = (item.reached_radius_m, hover_item, following, reach)
            st.item_facts_cache = (ap.mission, key, facts)
        return facts

    @staticmethod
    def next_leg_end(
        mission: tuple[MissionItem, ...], index: int
    ) -> tuple[int, tuple[float, float]] | None:
        """(index, position) of the item the leg after item ``index`` goes to, when that item is
        a fly-by waypoint (no hold) followed by a positioned waypoint or hover point, else None."""
        item = mission[index]
        if item.command is not MissionCommand.WAYPOINT or item.hold_s > 0.0:
            return None
        for j in range(index + 1, len(mission)):
            following = mission[j]
            if following.command is MissionCommand.CHANGE_SPEED:
                continue
            positioned = not (math.isnan(following.north_m) or math.isnan(following.east_m))
            if positioned and (
                following.command is MissionCommand.WAYPOINT or following.command in HOVER_COMMANDS
            ):
                return j, (following.north_m, following.east_m)
            return None
        return None

    @classmethod
    def corner_limited_speed(cls, ap: ModeContext, own, goal, rate_radps: float) -> float:
        """The cruise speed, or less where a fly-by corner ahead has an arc tighter than the cruise
        speed turns on (a leg too short for the turn, or an acceptance radius the turn must pass
        within): the braking curve `guidance.approach_speed_mps` to each corner's speed."""
        st = ap.memory
        cruise = ap.progress.cruise_speed_mps
        start = st.leg_start_ne_m
        key = (ap.mission, ap.progress.current, start, goal, cruise, rate_radps)
        if st.corner_cache[0] != key:
            st.corner_cache = (key, cls.corners_ahead(ap, start, goal, cruise, rate_radps))
        corners = st.corner_cache[1]
        if not corners:
            return cruise
        leg = math.hypot(goal[0] - start[0], goal[1] - start[1])
        remaining = max(leg - gd.along_track_m(own, start, goal), 0.0)
        speed = cruise
        for offset_m, corner_speed in corners:
            speed = min(speed, gd.approach_speed_mps(remaining + offset_m, corner_speed, cruise))
        return speed

    @classmethod
    def corners_ahead(cls, ap: ModeContext, start, goal, cruise: float, rate_radps: float) -> tuple:
        """((distance from the current waypoint along the route to the arc's start, corner speed),
        ...) of the next `CORNERS_AHEAD` fly-by corners whose arcs, planned at the cruise speed,
        must be flown slower than it; the walk stops where braking from cruise needs no more."""
        corners = []
        prev, corner, index, offset = start, goal, ap.progress.current, 0.0
        braking_m = cruise * cruise / (2.0 * gd.CORNER_DECELERATION_MPS2)
        for _ in range(CORNERS_AHEAD):
            following = cls.next_leg_end(ap.mission, index)
            if following is None or offset > braking_m:
                break
            j, point = following
            arc = gd.fly_by_arc(prev, corner, point, cruise, rate_radps,
                                ap.mission[index].reached_radius_m, cruise)  # fmt: skip
            if arc is not None:
                v = gd.corner_speed_mps(arc, rate_radps, cruise)
                if v < cruise:
                    corners.append((offset - arc.lead_m, v))
            offset += math.hypot(point[0] - corner[0], point[1] - corner[1])
            prev, corner, index = corner, point, j
        return tuple(corners)


MODES: dict[FlightMode, Mode] = {
    mode.flight_mode: mode
    for mode in (
        HoldMode(),
        MissionMode(),
        GuidedMode(),
        CruiseMode(),
        VelocityMode(),
        TargetMode(),
        FollowMode(),
        ReturnMode(),
        LandMode(),
    )
}
"""The one object of each flight mode."""
