"""One airship's autopilot: flight modes over guidance (layer 2) over the SMC (layer 3).

``Autopilot.update(measurement, dt)`` is the whole brain for one control step: the flight mode picks
the guidance law and its goal, guidance gives the airspeed and yaw-rate references, the height
reference comes from the mode, and the inner loop turns them into actuator commands: the SMC and
allocation for the 6-DOF airship, or the references themselves for the pseudo-kinematic one. Each
flight mode is one object in `modes.py` (`modes.MODES`); the Autopilot owns what they share (the
mission and its progress, the wind estimates, the mode's memory, arming, events) and shows them
to the modes as `modes.ModeContext`.

Mode and setpoint changes are safe in any state: every mode derives what it needs from the present
measurement when it is entered (HOLD captures the position, LAND the spot to land on), a mode that
cannot run says why and changes nothing (MISSION without a mission), and disarmed means thrust off
whatever the mode. The same object runs in the fast batch loop and inside the live autopilot
process; it imports no pymavlink, zenoh or asyncio, and never reads a clock.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

from autopilot.geofence import (
    FenceAction,
    FenceStatus,
    FenceZone,
    RallyPoint,
    fence_breach,
)
from autopilot.mission import MissionItem, MissionProgress
from autopilot.modes import (
    LANDED_HEIGHT_M,
    MODES,
    CruiseSetpoint,
    FlightMode,
    FollowSetpoint,
    GuidanceStatus,
    GuidanceTuning,
    ModeMemory,
    PositionSetpoint,
    TargetSetpoint,
    VelocitySetpoint,
)
from autopilot.params import AutopilotParams
from autopilot.smc import InnerLoopReference, SlidingModeController
from autopilot.trim import TrimTable
from sim_bridge.frames import quat_to_euler
from sim_bridge.messages import ActuatorCommand, AirshipSensors
from sim_bridge.noamay import AirshipParams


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


# --- outputs --------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AutopilotEvent:
    """Something worth telling a ground station (STATUSTEXT, MISSION_ITEM_REACHED, ...)."""

    kind: str  # mode, reached, current, finished, landed, refused, armed, disarmed
    text: str
    seq: int = -1


@dataclass(frozen=True, slots=True)
class AutopilotOutput:
    command: ActuatorCommand | None  # 6-DOF actuators (None for the kinematic inner loop)
    kinematic_command: tuple[float, float, float] | None  # (u, r, vd) for the kinematic model
    reference: InnerLoopReference
    status: GuidanceStatus
    events: tuple[AutopilotEvent, ...]


class Autopilot:
    """Flight modes, mission, guidance and inner loop of one airship."""

    def __init__(self, airship_params: AirshipParams, trim_table: TrimTable,
                 params: AutopilotParams | None = None, inner_loop: InnerLoop = InnerLoop.SMC) -> None:  # fmt: skip
        self.airship_params = airship_params
        self.params = params or AutopilotParams.defaults()
        self.inner_loop = inner_loop
        self.smc = SlidingModeController(trim_table, airship_params, self.params.smc_gains())
        self.tuning = GuidanceTuning.from_params(self.params, inner_loop is InnerLoop.SMC)
        self._last_yaw_rate_ref = 0.0
        self.armed = True
        self.mode = FlightMode.HOLD
        self.mission: tuple[MissionItem, ...] = ()
        self.progress = MissionProgress()
        self._state = ModeMemory()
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
        self.tuning = GuidanceTuning.from_params(params, self.inner_loop is InnerLoop.SMC)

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
        entering = MODES[mode]
        needs = entering.setpoint_type
        if needs is not None and not isinstance(setpoint, needs):
            self._events.append(AutopilotEvent("refused", f"{mode.value} needs a {needs.__name__}"))
            return False
        refusal = entering.refusal(self)
        if refusal is not None:
            self._events.append(AutopilotEvent("refused", refusal))
            return False
        previous = self.mode
        keep_memory = mode is previous and entering.keeps_memory
        if not keep_memory:
            self._state = ModeMemory()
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
            self.enter_mode(m)
        guidance = MODES[self.mode].guidance(self, m, dt_s)
        ref_gd, down_ref = guidance.reference, guidance.down_m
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
        return AutopilotOutput(command, kinematic, reference, guidance.status, events)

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

    # --- what the flight modes see of their autopilot (modes.ModeContext) ------------------------
    @property
    def memory(self) -> ModeMemory:
        """The present mode's memory, renewed at each mode change."""
        return self._state

    @property
    def wind_nose_ne_mps(self) -> tuple[float, float]:
        """The quicker wind estimate the hover and leg laws point the nose by (GDN_WIND_TAU_N)."""
        return self._wind_nose_ne

    @property
    def last_yaw_rate_ref_radps(self) -> float:
        """The yaw-rate reference of the last step (a large turn goes on the way it began)."""
        return self._last_yaw_rate_ref

    def enter_mode(self, m: Measurement) -> None:
        """The present mode's entry actions, from this measurement."""
        MODES[self.mode].enter(self, m)
        self._entered = True

    def report(self, kind: str, text: str, seq: int = -1) -> None:
        """An event for the ground station, sent with this step's output."""
        self._events.append(AutopilotEvent(kind, text, seq))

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


__all__ = [
    "LANDED_HEIGHT_M",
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
