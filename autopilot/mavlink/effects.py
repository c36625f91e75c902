"""What the protocols ask of the autopilot and of the I/O shell, as typed records.

A protocol never calls the autopilot: it returns an :class:`Outcome`, the messages to send and the
effects to apply, in order. Autopilot effects go through :func:`apply_effect`; shell effects
(message streams, the offboard and follow-me engagements) are for the I/O shell, which owns the
links and the timers, and ``apply_effect`` refuses them with a TypeError rather than drop them
unseen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from autopilot.core import Autopilot, FlightMode
from autopilot.failures import Failures
from autopilot.geofence import FenceZone, RallyPoint
from autopilot.mavlink.messages import MAVLinkMessage
from autopilot.mission import MissionItem
from autopilot.params import AutopilotParams

# --- autopilot effects ----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Arm:
    armed: bool


@dataclass(frozen=True, slots=True)
class SetMode:
    """Enter ``mode``; ``setpoint`` is one of autopilot.core's setpoints where the mode takes one."""

    mode: FlightMode
    setpoint: object | None = None


@dataclass(frozen=True, slots=True)
class UpdateSetpoint:
    """A new setpoint for ``mode`` (a moving target, the next setpoint of a stream), applied only
    while the autopilot is still in that mode: the mode's memory is kept, nothing else changes."""

    mode: FlightMode
    setpoint: object


@dataclass(frozen=True, slots=True)
class SetMission:
    """Replace the mission (an empty tuple clears it)."""

    items: tuple[MissionItem, ...]


@dataclass(frozen=True, slots=True)
class SetCurrentItem:
    seq: int


@dataclass(frozen=True, slots=True)
class SetGeofence:
    """Replace the fence zones (an empty tuple clears them)."""

    zones: tuple[FenceZone, ...]


@dataclass(frozen=True, slots=True)
class SetRallyPoints:
    """Replace the rally points (an empty tuple clears them)."""

    points: tuple[RallyPoint, ...]


@dataclass(frozen=True, slots=True)
class SetCruiseSpeed:
    """The cruise airspeed of missions, GUIDED and RETURN until the next mission (re)start."""

    speed_mps: float


@dataclass(frozen=True, slots=True)
class SetParams:
    """New parameter values; the shell also saves its ParamStore when it sees this."""

    params: AutopilotParams


# --- shell effects --------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class EngageOffboard:
    """The mode change before this one was OFFBOARD's: the shell shows OFFBOARD in the heartbeat,
    feeds the setpoint stream to the autopilot, and takes the stream's loss as a failsafe."""

    mode: FlightMode


@dataclass(frozen=True, slots=True)
class EngageFollowTarget:
    """The mode change before this one was AUTO.FOLLOW_TARGET's: FOLLOW_TARGET messages update the
    target from now on."""


@dataclass(frozen=True, slots=True)
class SetFailures:
    """MAV_CMD_INJECT_FAILURE: these failures are in force from now on (autopilot/failures.py);
    the shell cuts what they say and tells every link what changed."""

    failures: Failures


@dataclass(frozen=True, slots=True)
class SetMessageInterval:
    """MAV_CMD_SET_MESSAGE_INTERVAL: stream ``msg_id`` every ``interval_us`` (-1 stop, 0 default)."""

    msg_id: int
    interval_us: int


@dataclass(frozen=True, slots=True)
class RequestMessage:
    """MAV_CMD_REQUEST_MESSAGE: send ``msg_id`` once (``param2`` is its index, where it takes one)."""

    msg_id: int
    param2: float = 0.0


AutopilotEffect = (
    Arm
    | SetMode
    | UpdateSetpoint
    | SetMission
    | SetCurrentItem
    | SetCruiseSpeed
    | SetParams
    | SetGeofence
    | SetRallyPoints
)
ShellEffect = (
    SetMessageInterval | RequestMessage | EngageOffboard | EngageFollowTarget | SetFailures
)
Effect = AutopilotEffect | ShellEffect


@dataclass(frozen=True, slots=True)
class Outcome:
    """What one protocol step produced: messages to send, then effects to apply, in order."""

    messages: tuple[MAVLinkMessage, ...] = ()
    effects: tuple[Effect, ...] = ()

    def __add__(self, other: Outcome) -> Outcome:
        return Outcome(self.messages + other.messages, self.effects + other.effects)


NOTHING = Outcome()


def apply_effect(autopilot: Autopilot, effect: AutopilotEffect) -> bool:
    """Apply one autopilot effect; False if the autopilot refused it (its event says why)."""
    if isinstance(effect, Arm):
        if effect.armed:
            autopilot.arm()
        else:
            autopilot.disarm()
        return True
    if isinstance(effect, SetMode):
        return autopilot.set_mode(effect.mode, effect.setpoint)
    if isinstance(effect, UpdateSetpoint):
        if autopilot.mode is effect.mode:  # a mode left meanwhile is not a refusal: nothing to do
            autopilot.update_setpoint(effect.setpoint)
        return True
    if isinstance(effect, SetMission):
        autopilot.set_mission(effect.items)
        return True
    if isinstance(effect, SetCurrentItem):
        return autopilot.set_current_item(effect.seq)
    if isinstance(effect, SetCruiseSpeed):
        if not (math.isfinite(effect.speed_mps) and effect.speed_mps > 0.0):
            return False
        autopilot.progress = replace(autopilot.progress, cruise_speed_mps=effect.speed_mps)
        return True
    if isinstance(effect, SetParams):
        autopilot.set_params(effect.params)
        return True
    if isinstance(effect, SetGeofence):
        autopilot.set_geofence(effect.zones)
        return True
    if isinstance(effect, SetRallyPoints):
        autopilot.set_rally_points(effect.points)
        return True
    raise TypeError(f"{type(effect).__name__} is for the I/O shell, not the autopilot")


def is_shell_effect(effect: Effect) -> bool:
    return isinstance(effect, ShellEffect)


__all__ = [
    "NOTHING",
    "Arm",
    "AutopilotEffect",
    "Effect",
    "EngageFollowTarget",
    "EngageOffboard",
    "Outcome",
    "RequestMessage",
    "SetCruiseSpeed",
    "SetCurrentItem",
    "SetFailures",
    "SetGeofence",
    "SetMessageInterval",
    "SetMission",
    "SetMode",
    "SetParams",
    "SetRallyPoints",
    "ShellEffect",
    "UpdateSetpoint",
    "apply_effect",
    "is_shell_effect",
]
