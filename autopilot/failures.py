"""Failures injected on purpose, as PX4's SITL takes them (MAV_CMD_INJECT_FAILURE), sans I/O.

PX4's failure injection (its docs/en/debug/failure_injection.md): off until ``SYS_FAILURE_EN`` = 1;
the command's param1 is the FAILURE_UNIT, param2 the FAILURE_TYPE (``OK`` clears), param3 the
instance, 0 for all of them. A combination that is not implemented is answered UNSUPPORTED; MAVSDK's
failure plugin (``drone.failure.inject(unit, type, instance)``) sends exactly this command.

What an airship can lose here:

    ======================  ===========  ======================  =====================================
    unit (param1)           types        instance (param3)       what happens
    ======================  ===========  ======================  =====================================
    SYSTEM_MOTOR (101)      OFF, OK      1..4 a thruster, 0 all  no thrust from it; its tilt servo
                                                                 still turns. The controller is not
                                                                 told, as when a motor dies in flight
                                                                 (PX4 likewise keeps it in the
                                                                 allocation). Kinematic model: it has
                                                                 no thrusters, so only 0 (all): no
                                                                 propulsion, the airship drifts
    SYSTEM_SERVO (102)      STUCK, OFF,  1 elevator, 2 rudder,   STUCK holds the deflection of the
                            OK           0 both                  moment; OFF centres it (a surface
                                                                 without its servo trails in the
                                                                 flow). 6-DOF model only
    SYSTEM_MAVLINK_SIGNAL   OFF, OK      1 the ground links,     OFF: nothing is sent on the links
    (105)                                2 the swarm radio,      (MAVLink: the airship still listens,
                                         0 both                  so an OK brings it back; the ACKs of
                                                                 this command always go out). Radio:
                                                                 the airship neither sends nor hears
                                                                 on the swarm mesh
    ======================  ===========  ======================  =====================================

The swarm radio has no FAILURE_UNIT of its own in MAVLink; it is taken as the second of the airship's
data links, so a ground tool that has only MAVSDK's failure plugin can still cut it. Clearing (OK) is
accepted with ``SYS_FAILURE_EN`` = 0 too: it only takes a failure away.

:func:`inject` is the judge: it returns the new :class:`Failures`, or a :class:`Refusal` with the
MAV_RESULT and the reason. The shell keeps the state and applies it: the actuator command through
:meth:`Failures.apply_actuators` or :meth:`Failures.apply_kinematic`, the links and the radio itself.
A :class:`FailureSchedule` is a scenario's ``[[fault]]`` list for one airship: the same commands,
given at sim times by the airship to itself (the batch host and the live autopilot both run it).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from sim_bridge.noamay import U_ELEVATOR, U_RUDDER, U_THRUST

N_THRUSTERS = 4
SURFACES = {1: ("elevator", U_ELEVATOR), 2: ("rudder", U_RUDDER)}


class FailureUnit(enum.IntEnum):
    """MAVLink's FAILURE_UNIT values this airship implements."""

    SYSTEM_MOTOR = 101
    SYSTEM_SERVO = 102
    SYSTEM_MAVLINK_SIGNAL = 105


class FailureType(enum.IntEnum):
    """MAVLink's FAILURE_TYPE values (all of them; which a unit takes is in the module's table)."""

    OK = 0
    OFF = 1
    STUCK = 2
    GARBAGE = 3
    WRONG = 4
    SLOW = 5
    DELAYED = 6
    INTERMITTENT = 7


class DataLink(enum.IntEnum):
    """The instances of SYSTEM_MAVLINK_SIGNAL."""

    ALL = 0
    GROUND = 1  # every MAVLink link (the API port, the GCS port, TCP clients)
    SWARM_RADIO = 2  # the swarm agent's Zenoh mesh


class MavResult(enum.IntEnum):
    """The MAV_RESULT values a refusal carries (pymavlink's numbers)."""

    DENIED = 2
    UNSUPPORTED = 3


@dataclass(frozen=True, slots=True)
class Refusal:
    result: MavResult
    reason: str


@dataclass(frozen=True, slots=True)
class Failures:
    """The failures in force on one airship (all empty: a healthy airship)."""

    thrusters_off: frozenset[int] = frozenset()  # 1..N_THRUSTERS
    surfaces_off: frozenset[int] = frozenset()  # SURFACES keys: centred
    surfaces_stuck: frozenset[int] = frozenset()  # SURFACES keys: held where they were
    mavlink_off: bool = False
    radio_off: bool = False

    @property
    def any(self) -> bool:
        return bool(
            self.thrusters_off
            or self.surfaces_off
            or self.surfaces_stuck
            or self.mavlink_off
            or self.radio_off
        )

    def apply_actuators(self, u: np.ndarray, held: dict[int, float]) -> np.ndarray:
        """The 6-DOF actuator vector (``sim_bridge.messages``' order) as the failed parts leave it.

        ``held`` keeps the deflection each stuck surface froze at: the shell's, kept across frames
        (a surface newly stuck freezes at this frame's command); entries of surfaces no longer
        stuck are dropped.
        """
        if not (self.thrusters_off or self.surfaces_off or self.surfaces_stuck):
            held.clear()
            return u
        u = np.array(u, dtype=float)
        for k in self.thrusters_off:
            u[U_THRUST.start + k - 1] = 0.0
        for k in list(held):
            if k not in self.surfaces_stuck:
                del held[k]
        for k, (_, index) in SURFACES.items():
            if k in self.surfaces_off:
                u[index] = 0.0
            elif k in self.surfaces_stuck:
                u[index] = held.setdefault(k, float(u[index]))
        return u

    def apply_kinematic(self, command: tuple[float, float, float]) -> tuple[float, float, float]:
        """The kinematic model's (airspeed, yaw rate, down velocity) command: with the thrusters
        off nothing drives the airship through the air, so it moves with the wind."""
        return (0.0, 0.0, 0.0) if self.thrusters_off else command

    def describe(self) -> str:
        """What is failed, for a person: 'thrusters 1, 3 off; rudder stuck' ('nothing failed')."""
        parts = []
        if self.thrusters_off:
            parts.append(_numbered("thruster", self.thrusters_off) + " off")
        for what, ks in (("off", self.surfaces_off), ("stuck", self.surfaces_stuck)):
            if ks:
                parts.append(" and ".join(SURFACES[k][0] for k in sorted(ks)) + f" {what}")
        if self.mavlink_off:
            parts.append("MAVLink off")
        if self.radio_off:
            parts.append("swarm radio off")
        return "; ".join(parts) or "nothing failed"


HEALTHY = Failures()


def _numbered(noun: str, ks: frozenset[int]) -> str:
    return f"{noun}{'s' if len(ks) > 1 else ''} " + ", ".join(str(k) for k in sorted(ks))


def _whole(value: float) -> bool:
    return math.isfinite(value) and value == int(value)


def _instances(instance: float, count: int, what: str) -> frozenset[int] | Refusal:
    if not (_whole(instance) and 0 <= instance <= count):
        return Refusal(MavResult.DENIED, f"{what} instance {instance:g}: 1..{count}, or 0 for all")
    k = int(instance)
    return frozenset(range(1, count + 1)) if k == 0 else frozenset({k})


def inject(
    now: Failures,
    unit: float,
    kind: float,
    instance: float,
    *,
    enabled: bool,
    kinematic: bool = False,
) -> Failures | Refusal:
    """The failures after one MAV_CMD_INJECT_FAILURE (param1 ``unit``, param2 ``kind``, param3
    ``instance``), or why it is refused. ``enabled``: SYS_FAILURE_EN is 1; ``kinematic``: the
    airship flies the pseudo-kinematic model (no actuators of its own)."""
    if not (_whole(unit) and _whole(kind)):
        return Refusal(MavResult.DENIED, f"failure unit {unit:g} type {kind:g}: whole numbers")
    try:
        unit_, kind_ = FailureUnit(int(unit)), FailureType(int(kind))
    except ValueError:
        return Refusal(MavResult.UNSUPPORTED, f"failure unit {unit:g} type {kind:g} not emulated")
    if kind_ is not FailureType.OK and not enabled:
        return Refusal(MavResult.DENIED, "failure injection is off: set SYS_FAILURE_EN to 1")
    if unit_ is FailureUnit.SYSTEM_MOTOR:
        return _motor(now, kind_, instance, kinematic)
    if unit_ is FailureUnit.SYSTEM_SERVO:
        return _servo(now, kind_, instance, kinematic)
    return _link(now, kind_, instance)


def _motor(now: Failures, kind: FailureType, instance: float, kinematic: bool):
    if kind not in (FailureType.OFF, FailureType.OK):
        return Refusal(MavResult.UNSUPPORTED, f"motor failure {kind.name}: only OFF and OK")
    if kinematic and instance != 0:
        return Refusal(MavResult.UNSUPPORTED, "the kinematic model has no single thruster: use 0")
    ks = _instances(instance, N_THRUSTERS, "motor")
    if isinstance(ks, Refusal):
        return ks
    off = now.thrusters_off | ks if kind is FailureType.OFF else now.thrusters_off - ks
    return replace(now, thrusters_off=off)


def _servo(now: Failures, kind: FailureType, instance: float, kinematic: bool):
    if kind not in (FailureType.OFF, FailureType.STUCK, FailureType.OK):
        return Refusal(MavResult.UNSUPPORTED, f"servo failure {kind.name}: only OFF, STUCK and OK")
    if kinematic:
        return Refusal(MavResult.UNSUPPORTED, "the kinematic model has no control surfaces")
    ks = _instances(instance, len(SURFACES), "servo")
    if isinstance(ks, Refusal):
        return ks
    off, stuck = now.surfaces_off - ks, now.surfaces_stuck - ks
    if kind is FailureType.OFF:
        off |= ks
    elif kind is FailureType.STUCK:
        stuck |= ks
    return replace(now, surfaces_off=off, surfaces_stuck=stuck)


def _link(now: Failures, kind: FailureType, instance: float):
    if kind not in (FailureType.OFF, FailureType.OK):
        return Refusal(MavResult.UNSUPPORTED, f"link failure {kind.name}: only OFF and OK")
    if not (_whole(instance) and int(instance) in tuple(DataLink)):
        return Refusal(
            MavResult.DENIED, f"link instance {instance:g}: 1 ground, 2 swarm radio, 0 both"
        )
    link, off = DataLink(int(instance)), kind is FailureType.OFF
    mavlink_off = off if link in (DataLink.ALL, DataLink.GROUND) else now.mavlink_off
    radio_off = off if link in (DataLink.ALL, DataLink.SWARM_RADIO) else now.radio_off
    return replace(now, mavlink_off=mavlink_off, radio_off=radio_off)


@dataclass(frozen=True, slots=True)
class TimedFailure:
    """One MAV_CMD_INJECT_FAILURE (unit, type, instance) due at sim time ``t_s``."""

    t_s: float
    unit: int
    kind: int
    instance: int


class FailureSchedule:
    """Failures due at sim times, applied in time order with :func:`inject` (injection enabled)."""

    def __init__(self, events=()) -> None:
        self._events = sorted(events, key=lambda e: e.t_s)

    def __bool__(self) -> bool:
        return bool(self._events)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FailureSchedule) and self._events == other._events

    __hash__ = None  # mutable: the events due are taken out

    def due(self, t_s: float, now: Failures, *, kinematic: bool = False) -> Failures:
        """``now`` after every event due by ``t_s``; one the airship cannot take is skipped (a
        scenario is checked against :func:`inject` when it is loaded, so none should be)."""
        while self._events and self._events[0].t_s <= t_s + 1e-9:
            e = self._events.pop(0)
            after = inject(now, e.unit, e.kind, e.instance, enabled=True, kinematic=kinematic)
            if not isinstance(after, Refusal):
                now = after
        return now


__all__ = [
    "HEALTHY",
    "N_THRUSTERS",
    "SURFACES",
    "DataLink",
    "FailureSchedule",
    "FailureType",
    "FailureUnit",
    "Failures",
    "MavResult",
    "Refusal",
    "TimedFailure",
    "inject",
]
