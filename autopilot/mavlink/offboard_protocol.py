"""Offboard control and follow-me, as PX4 has them, for what an airship can fly; sans I/O.

Setpoints (SET_POSITION_TARGET_LOCAL_NED #84, SET_POSITION_TARGET_GLOBAL_INT #86)
    ``type_mask`` says which fields to ignore (POSITION_TARGET_TYPEMASK); ignored fields may hold
    anything, NaN included. What an airship flies of them:

    * a position (x and y given): a ``PositionSetpoint``, flown in GUIDED (there, then hover
      there); z gives the height, or (ignored) the present height is kept; a velocity given
      alongside is not used (the approach flies the cruise speed);
    * a horizontal velocity (x, y ignored, vx and vy given): a ``VelocitySetpoint``, the ground
      velocity north and east flown in VELOCITY; z given holds that height, else vz given climbs or
      sinks at that rate, else the height where the mode was entered is held;
    * yaw and yaw rate are not used: an airship points its nose where its guidance needs it (into
      the wind in a hover, along the course when moving); accelerations are taken as feed-forward
      and not used, but a setpoint of accelerations (or forces) alone is refused.

    Frames. LOCAL_NED: the local frame, whose origin is the home's ground (the world's NED).
    LOCAL_OFFSET_NED: positions relative to the airship, NED axes. BODY_NED (deprecated, what
    MAVSDK's ``set_velocity_body`` sends): positions as LOCAL_NED, velocities forward-right-down.
    BODY_OFFSET_NED (deprecated) and BODY_FRD: positions relative to the airship and velocities,
    both forward-right-down. The body axes are the heading's, level, as PX4 rotates them (an
    airship flies level; its pitch and roll would only tilt the setpoint into the ground).
    GLOBAL_INT (and GLOBAL): lat_int, lon_int degE7 and alt AMSL; GLOBAL_RELATIVE_ALT(_INT): alt
    above home; GLOBAL_TERRAIN_ALT(_INT) (MAVSDK's ``set_position_global`` with AGL): alt above the
    ground, which in this flat world is the home's ground everywhere. Global velocities are NED.

    Refused, with no effect at all (the stream's clock does not advance either) and a STATUSTEXT
    at most once a second: a NaN or infinite value in a field used, x without y (or vx without
    vy), a frame not listed, a position beyond 100 km of home, below the ground or above 10 km,
    a ground speed above 13 m/s (the airship's top airspeed) or a climb rate above 15 m/s, an
    offset frame before the airship knows its position (or, for body axes, its heading).

The offboard stream (PX4's ``offboard_control_mode`` proof of life)
    Every accepted setpoint refreshes the stream; outside OFFBOARD it changes nothing else, as in
    PX4. DO_SET_MODE OFFBOARD is accepted only while the stream is live: a setpoint within the last
    ``LIVE_S`` (0.5 s; PX4 wants a stream faster than 2 Hz), and the mode is the one the latest
    setpoint calls for. In OFFBOARD each new setpoint is flown at once (a new position restarts the
    approach from where the airship is; a new velocity keeps the height reference running), a
    setpoint of the other kind switches between GUIDED and VELOCITY, and the heartbeat shows PX4's
    OFFBOARD. A stream silent for COM_OF_LOSS_T (1 s) in OFFBOARD is lost: the failsafe is HOLD
    where the airship is, with a STATUSTEXT (CRITICAL). Any other mode change (a command, the
    geofence, the swarm agent) ends OFFBOARD without a failsafe.

Follow-me (FOLLOW_TARGET #144, MAVSDK's follow_me plugin)
    MAVSDK switches to AUTO.FOLLOW_TARGET first and sends the target only once the heartbeat shows
    that mode, at 1 Hz and on every ``set_target_location``: lat, lon (degE7), alt, vel (NED m/s,
    NaN where the user gave none), est_capabilities = 1 (position), timestamp 0. As PX4's target
    estimator does, the velocity is used when all three components are finite (est_capabilities
    is not looked at) and taken as zero otherwise; alt is not used (the airship tracks at its own
    height). While the mode is FOLLOW_TARGET's, every message moves the target (TARGET mode,
    walk-stop-walk); a target not heard of for ``TARGET_STALE_S`` (3 s, PX4's) stops moving: the
    airship hovers over its last position, with a STATUSTEXT, until it is heard again.

Time: ``now_s`` is the caller's clock, and the endpoint gives the wall clock (monotonic), not the
sim time: these streams come from ground stations, which keep wall time. At a 20x speed-up
MAVSDK's 20 Hz offboard stream is 1 Hz of sim time, and a 1 s loss timeout in sim time would be
50 ms of the ground station's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.core import FlightMode, PositionSetpoint, TargetSetpoint, VelocitySetpoint
from autopilot.mavlink.command_protocol import VehicleState
from autopilot.mavlink.effects import (
    NOTHING,
    EngageOffboard,
    Outcome,
    SetMode,
    UpdateSetpoint,
)
from autopilot.mavlink.geo import Home, geodetic_to_ned
from autopilot.mavlink.messages import (
    DEFAULT_ADDRESS,
    Address,
    MAVLinkMessage,
    is_for,
    mavlink,
    statustext,
)
from autopilot.params import PARAM_DEFS

M = mavlink
IGNORE_X = M.POSITION_TARGET_TYPEMASK_X_IGNORE
IGNORE_Y = M.POSITION_TARGET_TYPEMASK_Y_IGNORE
IGNORE_Z = M.POSITION_TARGET_TYPEMASK_Z_IGNORE
IGNORE_VX = M.POSITION_TARGET_TYPEMASK_VX_IGNORE
IGNORE_VY = M.POSITION_TARGET_TYPEMASK_VY_IGNORE
IGNORE_VZ = M.POSITION_TARGET_TYPEMASK_VZ_IGNORE
IGNORE_ACCELERATION = (
    M.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
FORCE_SET = M.POSITION_TARGET_TYPEMASK_FORCE_SET

LIVE_S = 0.5  # a stream is live with a setpoint this recent (PX4: faster than 2 Hz)
TARGET_STALE_S = 3.0  # PX4's TargetEstimator GPS_MESSAGE_STALE_TIMEOUT_MS
REFUSAL_TEXT_EVERY_S = 1.0  # a bad 20 Hz stream says why once a second, not 20 times
RANGE_M = 100_000.0  # from home; the local chart is meant for some tens of km (geo.py)
CEILING_M = PARAM_DEFS["GF_MAX_VER_DIST"].max  # 10 km above home
SPEED_LIMIT_MPS = PARAM_DEFS["GDN_CRUISE_SPD"].max  # 13 m/s, the top airspeed (FW_AIRSPD_MAX)
CLIMB_LIMIT_MPS = PARAM_DEFS["SMC_VZ_MAX"].max  # 15 m/s; the height loop limits it to SMC_VZ_MAX
TARGET_SPEED_LIMIT_MPS = 50.0  # a target reported faster than this is taken for bad data

# frames: (positions relative to the airship, position axes the body's, velocity axes the body's)
LOCAL_FRAMES: dict[int, tuple[bool, bool, bool]] = {
    M.MAV_FRAME_LOCAL_NED: (False, False, False),
    M.MAV_FRAME_LOCAL_OFFSET_NED: (True, False, False),
    M.MAV_FRAME_BODY_NED: (False, False, True),
    M.MAV_FRAME_BODY_OFFSET_NED: (True, True, True),
    M.MAV_FRAME_BODY_FRD: (True, True, True),
}
GLOBAL_AMSL_FRAMES = frozenset({M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT})
GLOBAL_RELATIVE_FRAMES = frozenset(
    {
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        M.MAV_FRAME_GLOBAL_TERRAIN_ALT,  # the ground is the home's ground everywhere
        M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
_SETPOINT_MODES = {PositionSetpoint: FlightMode.GUIDED, VelocitySetpoint: FlightMode.VELOCITY}
Setpoint = PositionSetpoint | VelocitySetpoint


@dataclass(frozen=True, slots=True)
class Refusal:
    """Why a setpoint or a target is refused, in words that fit a STATUSTEXT."""

    reason: str


# --- decoding: pure functions of a message and what the airship knows ---------------------------


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _pair(mask: int, bit_a: int, bit_b: int, what: str) -> bool | Refusal:
    """True if both fields of a pair are given, False if both are ignored, else a Refusal."""
    ignored_a, ignored_b = bool(mask & bit_a), bool(mask & bit_b)
    if ignored_a != ignored_b:
        return Refusal(f"{what} needs both axes")
    return not ignored_a


def _velocity_check(v_n: float, v_e: float, v_d: float | None) -> Refusal | None:
    if not _finite(v_n, v_e):
        return Refusal("velocity is not finite")
    if math.hypot(v_n, v_e) > SPEED_LIMIT_MPS:
        return Refusal(f"ground speed {math.hypot(v_n, v_e):.1f} > {SPEED_LIMIT_MPS:g} m/s")
    if v_d is not None and not (math.isfinite(v_d) and abs(v_d) <= CLIMB_LIMIT_MPS):
        return Refusal(f"climb rate {v_d:g} m/s refused")
    return None


def _position_check(north_m: float, east_m: float, down_m: float) -> Refusal | None:
    """``down_m`` NaN: not given (the height is kept)."""
    if not _finite(north_m, east_m) or math.isinf(down_m):
        return Refusal("position is not finite")
    if math.hypot(north_m, east_m) > RANGE_M:
        return Refusal(f"position {math.hypot(north_m, east_m) / 1000:.0f} km from home")
    if down_m > 0.0:
        return Refusal(f"height {-down_m:.0f} m is below the ground")
    if -down_m > CEILING_M:
        return Refusal(f"height {-down_m:.0f} m above the ceiling")
    return None


def _fields(mask: int) -> tuple[bool, bool, bool, bool] | Refusal:
    """(xy, z, vxy, vz) given, from a type_mask; a Refusal for what an airship cannot fly."""
    xy = _pair(mask, IGNORE_X, IGNORE_Y, "position")
    if isinstance(xy, Refusal):
        return xy
    vxy = _pair(mask, IGNORE_VX, IGNORE_VY, "velocity")
    if isinstance(vxy, Refusal):
        return vxy
    z, vz = not mask & IGNORE_Z, not mask & IGNORE_VZ
    accelerations = (mask & IGNORE_ACCELERATION) != IGNORE_ACCELERATION
    if accelerations and mask & FORCE_SET:
        return Refusal("force setpoints not supported")
    if not (xy or vxy):
        if accelerations:
            return Refusal("acceleration setpoints not supported")
        return Refusal("no horizontal position or velocity")
    return xy, z, vxy, vz


def _setpoint(xy_ned, down_m: float, v_ned, z: bool, vz: bool, xy: bool) -> Setpoint | Refusal:
    """The setpoint of the fields given (NED, absolute), checked."""
    if xy:
        rejection = _position_check(xy_ned[0], xy_ned[1], down_m if z else math.nan)
        if rejection is not None:
            return rejection
        return PositionSetpoint(xy_ned[0], xy_ned[1], down_m if z else math.nan)
    rejection = _velocity_check(v_ned[0], v_ned[1], v_ned[2] if vz and not z else None)
    if rejection is None and z:
        rejection = _position_check(0.0, 0.0, down_m)
    if rejection is not None:
        return rejection
    if z:
        return VelocitySetpoint(v_ned[0], v_ned[1], down_m)
    return VelocitySetpoint(v_ned[0], v_ned[1], math.nan, v_ned[2] if vz else math.nan)


def _yaw_rotation(yaw_rad: float, forward: float, right: float) -> tuple[float, float]:
    """Forward-right (heading axes, level) to north-east."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * forward - s * right, s * forward + c * right


def decode_local_ned(msg: MAVLinkMessage, vehicle: VehicleState) -> Setpoint | Refusal:
    """The setpoint of a SET_POSITION_TARGET_LOCAL_NED, judged against what the airship knows."""
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        return Refusal(f"frame {frame} not supported")
    given = _fields(msg.type_mask)
    if isinstance(given, Refusal):
        return given
    xy, z, vxy, vz = given
    relative, body_position, body_velocity = LOCAL_FRAMES[frame]
    x, y, zz = float(msg.x), float(msg.y), float(msg.z)
    if (xy and not _finite(x, y)) or (z and not math.isfinite(zz)):
        return Refusal("position is not finite")
    needs_heading = (xy and body_position) or (not xy and vxy and body_velocity)
    if needs_heading and not math.isfinite(vehicle.yaw_rad):
        return Refusal("no heading yet")
    if relative and (xy or z) and not vehicle.has_position:
        return Refusal("no position yet")
    north, east, down = x, y, zz
    if body_position and xy:
        north, east = _yaw_rotation(vehicle.yaw_rad, x, y)
    if relative:
        p = vehicle.p_ned_m
        north, east, down = north + p[0], east + p[1], down + p[2]
    v = (float(msg.vx), float(msg.vy), float(msg.vz))
    if not xy and body_velocity:
        if not _finite(v[0], v[1]):
            return Refusal("velocity is not finite")
        v = (*_yaw_rotation(vehicle.yaw_rad, v[0], v[1]), v[2])
    return _setpoint((north, east), down, v, z, vz, xy)


def decode_global_int(msg: MAVLinkMessage, home: Home) -> Setpoint | Refusal:
    """The setpoint of a SET_POSITION_TARGET_GLOBAL_INT (velocities NED)."""
    frame = msg.coordinate_frame
    if frame not in GLOBAL_AMSL_FRAMES | GLOBAL_RELATIVE_FRAMES:
        return Refusal(f"frame {frame} not supported")
    given = _fields(msg.type_mask)
    if isinstance(given, Refusal):
        return given
    xy, z, _, vz = given
    alt = float(msg.alt)
    if z and not math.isfinite(alt):
        return Refusal("altitude is not finite")
    down = (home.alt_amsl_m - alt if frame in GLOBAL_AMSL_FRAMES else -alt) if z else math.nan
    north = east = 0.0
    if xy:
        lat, lon = msg.lat_int / 1e7, msg.lon_int / 1e7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return Refusal(f"latitude/longitude {lat:g}, {lon:g} out of range")
        north, east, _ = geodetic_to_ned(lat, lon, home.alt_amsl_m, home)
    v = (float(msg.vx), float(msg.vy), float(msg.vz))
    return _setpoint((north, east), down, v, z, vz, xy)


def decode_follow_target(msg: MAVLinkMessage, home: Home) -> TargetSetpoint | Refusal:
    """The target of a FOLLOW_TARGET: its position, and its velocity when all of it is finite."""
    lat, lon = msg.lat / 1e7, msg.lon / 1e7
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return Refusal(f"target at {lat:g}, {lon:g}: out of range")
    north, east, _ = geodetic_to_ned(lat, lon, home.alt_amsl_m, home)
    if math.hypot(north, east) > RANGE_M:
        return Refusal(f"target {math.hypot(north, east) / 1000:.0f} km from home")
    v = tuple(float(c) for c in msg.vel)
    v_n, v_e = (v[0], v[1]) if _finite(*v) else (0.0, 0.0)
    if math.hypot(v_n, v_e) > TARGET_SPEED_LIMIT_MPS:
        return Refusal(f"target speed {math.hypot(v_n, v_e):.0f} m/s refused")
    return TargetSetpoint(north, east, v_n, v_e)


# --- the stream state machine ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Heard:
    """The latest accepted setpoint (or target), and when it came."""

    value: object
    at_s: float


class OffboardProtocol:
    """The offboard setpoint stream and the follow-me target of one airship.

    ``handle(msg, now_s, vehicle)`` takes SET_POSITION_TARGET_LOCAL_NED, _GLOBAL_INT and
    FOLLOW_TARGET; ``tick(now_s, vehicle)`` runs the watchdogs (the loss failsafe, a stale target).
    The shell tells it when OFFBOARD or FOLLOW_TARGET was entered (``engage_offboard``,
    ``engage_follow_target``, from the EngageOffboard and EngageFollowTarget effects) and asks it
    for the live setpoint and target that DO_SET_MODE is judged against.
    """

    _KINDS = ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "FOLLOW_TARGET")

    def __init__(self, own: Address = DEFAULT_ADDRESS, home: Home | None = None) -> None:
        self.own = own
        self.home = home or Home()
        self._setpoint: _Heard | None = None
        self._target: _Heard | None = None
        self.offboard_mode: FlightMode | None = None  # the mode OFFBOARD flies; None: not engaged
        self.following = False  # in the TARGET mode that AUTO.FOLLOW_TARGET entered
        self._target_lost = False  # the stale target's velocity was zeroed (said once)
        self._flown: Setpoint | None = None  # what OFFBOARD last gave the autopilot
        self._last_refusal_s = -math.inf

    # --- what DO_SET_MODE is judged against ------------------------------------------------------
    def offboard_setpoint(self, now_s: float, loss_timeout_s: float = math.inf) -> Setpoint | None:
        """The latest setpoint if the stream is live (within LIVE_S, and the loss timeout)."""
        heard = self._setpoint
        if heard is None or now_s - heard.at_s > min(LIVE_S, loss_timeout_s):
            return None
        return heard.value

    def follow_target(self, now_s: float) -> TargetSetpoint | None:
        """The latest FOLLOW_TARGET's target, if it is not stale."""
        heard = self._target
        if heard is None or now_s - heard.at_s > TARGET_STALE_S:
            return None
        return heard.value

    def shows_offboard(self, mode: FlightMode) -> bool:
        """Whether the heartbeat of ``mode`` shows PX4's OFFBOARD (the stream flies it)."""
        return self.offboard_mode is not None and mode is self.offboard_mode

    # --- engagement (the shell, after a mode change was applied) ---------------------------------
    def engage_offboard(self, mode: FlightMode) -> None:
        """OFFBOARD entered ``mode`` with the latest setpoint (the one DO_SET_MODE was judged on)."""
        self.offboard_mode = mode
        self._flown = self._setpoint.value if self._setpoint is not None else None

    def engage_follow_target(self) -> None:
        self.following = True
        self._target_lost = False

    def release(self) -> None:
        """Another mode change: neither OFFBOARD nor FOLLOW_TARGET flies the airship any more."""
        self.offboard_mode = None
        self.following = False

    def _notice(self, vehicle: VehicleState) -> None:
        """End the engagements whose mode the autopilot has left (a command, geofence, swarm)."""
        if self.offboard_mode is not None and vehicle.mode is not self.offboard_mode:
            self.offboard_mode = None
        if self.following and vehicle.mode is not FlightMode.TARGET:
            self.following = False

    # --- messages --------------------------------------------------------------------------------
    def handle(self, msg: MAVLinkMessage, now_s: float, vehicle: VehicleState) -> Outcome:
        kind = msg.get_type()
        if kind not in self._KINDS or not is_for(msg, self.own):
            return NOTHING
        self._notice(vehicle)
        if kind == "FOLLOW_TARGET":
            return self._on_target(msg, now_s)
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            setpoint = decode_local_ned(msg, vehicle)
        else:
            setpoint = decode_global_int(msg, self.home)
        if isinstance(setpoint, Refusal):
            return self._refuse(f"Offboard: {setpoint.reason}", now_s)
        self._setpoint = _Heard(setpoint, now_s)
        if self.offboard_mode is None:
            return NOTHING  # a proof of life only, as PX4's outside OFFBOARD
        return self._fly(setpoint, vehicle)

    def _fly(self, setpoint: Setpoint, vehicle: VehicleState) -> Outcome:
        mode = _SETPOINT_MODES[type(setpoint)]
        if mode is FlightMode.VELOCITY and vehicle.mode is mode:
            return Outcome((), (UpdateSetpoint(mode, setpoint),))  # the height reference runs on
        if mode is vehicle.mode and setpoint == self._flown:
            return NOTHING  # the same position again: the approach goes on
        return Outcome((), (SetMode(mode, setpoint), EngageOffboard(mode)))

    def _on_target(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        target = decode_follow_target(msg, self.home)
        if isinstance(target, Refusal):
            return self._refuse(f"Follow target: {target.reason}", now_s)
        self._target = _Heard(target, now_s)
        if not self.following:
            return NOTHING
        found = self._target_lost
        self._target_lost = False
        texts = (statustext(M.MAV_SEVERITY_INFO, "Follow target: found again"),) if found else ()
        return Outcome(texts, (UpdateSetpoint(FlightMode.TARGET, target),))

    def _refuse(self, text: str, now_s: float) -> Outcome:
        if now_s - self._last_refusal_s < REFUSAL_TEXT_EVERY_S:
            return NOTHING
        self._last_refusal_s = now_s
        return Outcome((statustext(M.MAV_SEVERITY_WARNING, text),))

    # --- time ------------------------------------------------------------------------------------
    def tick(self, now_s: float, vehicle: VehicleState) -> Outcome:
        """The watchdogs: OFFBOARD's stream lost (failsafe HOLD), the follow target gone stale."""
        self._notice(vehicle)
        out = NOTHING
        if self.offboard_mode is not None:
            last = self._setpoint.at_s if self._setpoint is not None else -math.inf
            if now_s - last > vehicle.params["COM_OF_LOSS_T"]:
                self.offboard_mode = None
                text = statustext(M.MAV_SEVERITY_CRITICAL, "Offboard signal lost: holding")
                out += Outcome((text,), (SetMode(FlightMode.HOLD),))
        heard = self._target
        if self.following and not self._target_lost and heard is not None:
            stale = now_s - heard.at_s > TARGET_STALE_S
            if stale:  # PX4 keeps the last position and stops moving it
                self._target_lost = True
                still = TargetSetpoint(heard.value.north_m, heard.value.east_m)
                text = statustext(M.MAV_SEVERITY_WARNING, "Follow target: lost, holding over it")
                out += Outcome((text,), (UpdateSetpoint(FlightMode.TARGET, still),))
        return out


Clock = Callable[[], float]  # seconds of a monotonic clock (the endpoint's: time.monotonic)

__all__ = [
    "CEILING_M",
    "LIVE_S",
    "RANGE_M",
    "SPEED_LIMIT_MPS",
    "TARGET_STALE_S",
    "Clock",
    "OffboardProtocol",
    "Refusal",
    "decode_follow_target",
    "decode_global_int",
    "decode_local_ned",
]
