"""The world <-> autopilot exchange: frame-stamped sensor and actuator messages, and their keys.

Every control frame the world publishes each airship's truth stamped with the frame index and sim
time; each autopilot answers with an actuator command stamped with the frame it answers. The world
steps once it has an answer from every live autopilot for the current frame, or when the wait times
out (then a slow autopilot's airship keeps its last command, as real actuators hold theirs, and a
dead one's is uncontrolled: thrust off, surfaces neutral). Duplicate, stale and foreign messages are
recognised here and dropped by the callers (ArduPilot's SITL JSON interface handles its frames the
same way).

Wire format: little-endian ``struct``; a 4-byte magic and version first, so anything else published
on these keys is refused rather than misread. Every sensor frame carries the world's epoch, a random
number a world draws when it starts: frames count from 0 again in a restarted world, and the epoch
tells an autopilot that it is another world's stream, not old frames of this one.

A well-formed frame can still be absurd (numbered 2^64-1, stamped 1e15 s): `FrameGate` judges each
frame against the stream it has followed and steps only on one that continues it; a frame that
does not (another epoch, a jump ahead, a step back) is held, and the stream changes to it only when
the next frame continues from it. One stray frame therefore stalls nothing (at most, one within
the bounds is stepped on once), and a restarted world, or a stream resumed after a long stall, is
followed from its second frame.

A pseudo-kinematic airship's messages have magics of their own: its sensors carry its three
commands (u, r, vd) where a 6-DOF one's carry the ten actuators, and its autopilot answers with
those three.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

import numpy as np

from sim_bridge.messages import AirshipSensors

MAGIC_SENSORS = b"ASS2"  # airswarm sensors, format 2 (format 1 had no world epoch)
MAGIC_ACTUATORS = b"ASA1"  # airswarm actuators, format 1
MAGIC_TARGET = b"AST1"  # airswarm ground target, format 1
SENSOR_BLOCK_SIZE = 29  # p_ned 3, v_ned 3, q 4, w_frd 3, v_air_frd 3, wind_ned 3, actuators 10
_SENSORS = struct.Struct(f"<4sIQQd{SENSOR_BLOCK_SIZE}d")  # magic, sysid, epoch, frame, t_s, block
_ACTUATORS = struct.Struct("<4sIQ10d")  # magic, sysid, frame, u
_TARGET = struct.Struct("<4sIQd6d")  # magic, index, frame, t_s, p_ned, v_ned
MAGIC_KINEMATIC_SENSORS = b"ASK2"  # airswarm sensors of a pseudo-kinematic airship, format 2
MAGIC_KINEMATIC_COMMAND = b"ASC1"  # airswarm kinematic command (u, r, vd), format 1
KINEMATIC_BLOCK_SIZE = 22  # as the 6-DOF block, with the 3 commands in place of the 10 actuators
_KINEMATIC_SENSORS = struct.Struct(f"<4sIQQd{KINEMATIC_BLOCK_SIZE}d")
_KINEMATIC_COMMAND = struct.Struct("<4sIQ3d")  # magic, sysid, frame, (u, r, vd)
MAX_TARGET_RANGE_M = 1.0e6
MAX_TARGET_SPEED_MPS = 100.0
# How far a sensor frame may be ahead of the last one followed and still continue the stream: the
# world steps 0.1 s of sim time per control frame, and an autopilot late by a few frames skips
# them; 10 s of sim time (100 control frames) is far beyond any skip, and far short of 1e15 s. In
# physics frames, 2^20 covers 10 s at 100 kHz.
MAX_FRAME_STEP_S = 10.0
MAX_FRAME_STEP = 1 << 20


class WireError(ValueError):
    """A payload that is not one of ours, or not whole."""


def sensors_key(world_id: str, sysid: int) -> str:
    return f"airswarm/{world_id}/sensors/{sysid}"


def actuators_key(world_id: str, sysid: int | str = "*") -> str:
    return f"airswarm/{world_id}/actuators/{sysid}"


def sysid_of_key(key: str) -> int | None:
    """The system id a per-airship key ends in (``.../sensors/3`` -> 3); None if it ends in none."""
    tail = key.rsplit("/", 1)[-1]
    return int(tail) if tail.isdigit() and len(tail) <= 10 else None


def autopilot_token_key(world_id: str, sysid: int | str = "*") -> str:
    """Liveliness token an autopilot holds while it runs; the world watches these."""
    return f"airswarm/{world_id}/autopilot/{sysid}"


def status_key(world_id: str) -> str:
    return f"airswarm/{world_id}/status"


def target_key(world_id: str, index: int | str = "*") -> str:
    """A ground target's truth, every control frame (what a tracking sensor would report)."""
    return f"airswarm/{world_id}/target/{index}"


@dataclass(frozen=True, slots=True)
class TargetReport:
    index: int
    frame: int
    t_s: float
    p_ned_m: tuple[float, float, float]
    v_ned_mps: tuple[float, float, float]


def encode_target(r: TargetReport) -> bytes:
    return _TARGET.pack(MAGIC_TARGET, r.index, r.frame, r.t_s, *r.p_ned_m, *r.v_ned_mps)


def decode_target(payload: bytes) -> TargetReport:
    """The report; WireError for a foreign, partial, non-finite or absurd one."""
    if len(payload) != _TARGET.size:
        raise WireError(f"target report of {len(payload)} bytes, expected {_TARGET.size}")
    magic, index, frame, t_s, *pv = _TARGET.unpack(payload)
    if magic != MAGIC_TARGET:
        raise WireError(f"not an airswarm target report (magic {magic!r})")
    if not all(math.isfinite(v) for v in (t_s, *pv)):
        raise WireError("target report with a non-finite value")
    if max(map(abs, pv[:3])) > MAX_TARGET_RANGE_M or math.hypot(*pv[3:]) > MAX_TARGET_SPEED_MPS:
        raise WireError("target report out of range")
    return TargetReport(index, frame, t_s, tuple(pv[:3]), tuple(pv[3:]))


@dataclass(frozen=True, slots=True)
class ActuatorFrame:
    sysid: int
    frame: int  # the sensor frame this command answers
    u: tuple[float, ...]  # 10 actuators (ActuatorCommand order), or a kinematic (u, r, vd)


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """One sensor message: whose, from which world (its epoch), and the sensors."""

    sysid: int
    epoch: int  # the world's epoch: drawn at random when the world starts
    sensors: AirshipSensors


def encode_sensors(sysid: int, s: AirshipSensors, epoch: int = 0) -> bytes:
    block = np.concatenate([s.p_ned_m, s.v_ned_mps, s.q_wxyz, s.w_frd_radps, s.v_air_frd_mps, s.wind_ned_mps,
                            s.actuators])  # fmt: skip
    if block.shape == (KINEMATIC_BLOCK_SIZE,):
        return _KINEMATIC_SENSORS.pack(
            MAGIC_KINEMATIC_SENSORS, sysid, epoch, s.frame, s.t_s, *block.tolist()
        )
    if block.shape != (SENSOR_BLOCK_SIZE,):
        raise WireError(
            f"a sensor message has {SENSOR_BLOCK_SIZE} numbers (6-DOF) or {KINEMATIC_BLOCK_SIZE} "
            f"(kinematic), got {block.shape[0]}"
        )
    return _SENSORS.pack(MAGIC_SENSORS, sysid, epoch, s.frame, s.t_s, *block.tolist())


def decode_sensors(payload: bytes) -> SensorFrame:
    """The frame; WireError for anything that is not a whole, finite sensor message."""
    formats = {_SENSORS.size: (_SENSORS, MAGIC_SENSORS),
               _KINEMATIC_SENSORS.size: (_KINEMATIC_SENSORS, MAGIC_KINEMATIC_SENSORS)}  # fmt: skip
    if len(payload) not in formats:
        raise WireError(
            f"sensor message of {len(payload)} bytes, expected {_SENSORS.size} (6-DOF) or "
            f"{_KINEMATIC_SENSORS.size} (kinematic)"
        )
    layout, expected = formats[len(payload)]
    magic, sysid, epoch, frame, t_s, *block = layout.unpack(payload)
    if magic != expected:
        raise WireError(f"not an airswarm sensor message (magic {magic!r})")
    if not all(math.isfinite(v) for v in block) or not math.isfinite(t_s):
        raise WireError("sensor message with a non-finite value")
    b = np.array(block)
    b.setflags(write=False)
    sensors = AirshipSensors(
        frame, t_s, b[0:3], b[3:6], b[6:10], b[10:13], b[13:16], b[16:19], b[19:]
    )
    return SensorFrame(sysid, epoch, sensors)


class Verdict(enum.Enum):
    """What `FrameGate.judge` makes of a sensor frame."""

    NEXT = "next"  # continues the stream followed: step on it
    DUPLICATE = "duplicate"  # the frame stepped on last, again: answer it again
    RESET = "reset"  # a stream begins (the first frame, or a new one confirmed): step afresh
    STALE = "stale"  # behind the stream followed, in the same world: dropped
    HELD = "held"  # another world's, or a jump: dropped until the next frame continues it


@dataclass(frozen=True, slots=True)
class _Mark:
    epoch: int
    frame: int
    t_s: float

    def continued_by(self, epoch: int, frame: int, t_s: float) -> bool:
        return (
            epoch == self.epoch
            and 0 < frame - self.frame <= MAX_FRAME_STEP
            and 0.0 < t_s - self.t_s <= MAX_FRAME_STEP_S
        )


class FrameGate:
    """Which sensor frames an autopilot steps on; judged against the stream it follows.

    Pure: no clock, no I/O. A frame continues the stream when it is of the same epoch and ahead of
    the last frame stepped on by at most ``MAX_FRAME_STEP`` frames and ``MAX_FRAME_STEP_S``
    seconds. A frame that continues the one stepped on before the last (and not the last) shows
    the last to have been a stray within those bounds: the stream goes on from the frame before it,
    so a stray costs the one step taken on it and stalls nothing. Any other frame is held, and
    adopted as a new stream (a restarted world, a resumption after a stall) only when the next
    frame continues it. The stream's own frames are never judged against a held one, so a stray
    (a forged 2^64-1, a time 1e15) delays nothing.
    """

    def __init__(self) -> None:
        self._last: _Mark | None = None  # the frame stepped on last
        self._before: _Mark | None = None  # the frame stepped on before it
        self._held: _Mark | None = None  # the latest frame that continued neither

    @property
    def epoch(self) -> int | None:
        """The epoch of the world followed (None before the first frame)."""
        return None if self._last is None else self._last.epoch

    def judge(self, epoch: int, frame: int, t_s: float) -> tuple[Verdict, float]:
        """The verdict on a frame, and the sim time since the frame it continues (NaN unless
        NEXT: a new stream has no previous frame)."""
        last, mark = self._last, _Mark(epoch, frame, t_s)
        if last is None:
            self._last = mark
            return Verdict.RESET, math.nan
        if epoch == last.epoch and frame == last.frame:
            return Verdict.DUPLICATE, math.nan
        for ref in (last, self._before):
            if ref is not None and ref.continued_by(epoch, frame, t_s):
                self._before, self._last = ref, mark
                return Verdict.NEXT, t_s - ref.t_s
        if self._held is not None and self._held.continued_by(epoch, frame, t_s):
            self._before, self._last, self._held = None, mark, None
            return Verdict.RESET, math.nan
        self._held = mark
        stale = epoch == last.epoch and frame < last.frame
        return (Verdict.STALE if stale else Verdict.HELD), math.nan


def encode_actuators(sysid: int, frame: int, u) -> bytes:
    values = [float(v) for v in u]
    if len(values) != 10:
        raise WireError(f"an actuator command has 10 values, got {len(values)}")
    return _ACTUATORS.pack(MAGIC_ACTUATORS, sysid, frame, *values)


def encode_kinematic_command(sysid: int, frame: int, u) -> bytes:
    """A pseudo-kinematic airship's command: airspeed (m/s), yaw rate (rad/s), vd (m/s, down)."""
    values = [float(v) for v in u]
    if len(values) != 3:
        raise WireError(f"a kinematic command has 3 values (u, r, vd), got {len(values)}")
    return _KINEMATIC_COMMAND.pack(MAGIC_KINEMATIC_COMMAND, sysid, frame, *values)


def decode_actuators(payload: bytes) -> ActuatorFrame:
    """The command (10 actuators or a kinematic 3); WireError for a foreign or partial payload.

    NaNs pass: the world neutralises them.
    """
    formats = {_ACTUATORS.size: (_ACTUATORS, MAGIC_ACTUATORS),
               _KINEMATIC_COMMAND.size: (_KINEMATIC_COMMAND, MAGIC_KINEMATIC_COMMAND)}  # fmt: skip
    if len(payload) not in formats:
        raise WireError(
            f"actuator message of {len(payload)} bytes, expected {_ACTUATORS.size} (6-DOF) or "
            f"{_KINEMATIC_COMMAND.size} (kinematic)"
        )
    layout, expected = formats[len(payload)]
    magic, sysid, frame, *u = layout.unpack(payload)
    if magic != expected:
        raise WireError(f"not an airswarm actuator message (magic {magic!r})")
    return ActuatorFrame(sysid, frame, tuple(u))
