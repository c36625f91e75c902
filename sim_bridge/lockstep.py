"""The world <-> autopilot exchange: frame-stamped sensor and actuator messages, and their keys.

Every control frame the world publishes each airship's truth stamped with the frame index and sim
time; each autopilot answers with an actuator command stamped with the frame it answers. The world
steps once it has an answer from every live autopilot for the current frame, or when the wait times
out (then a slow autopilot's airship keeps its last command, as real actuators hold theirs, and a
dead one's is uncontrolled: thrust off, surfaces neutral). Duplicate, stale and foreign messages are
recognised here and dropped by the callers (ArduPilot's SITL JSON interface handles its frames the
same way).

Wire format: little-endian ``struct``; a 4-byte magic and version first, so anything else published
on these keys is refused rather than misread. A pseudo-kinematic airship's messages have magics of
their own: its sensors carry its three commands (u, r, vd) where a 6-DOF one's carry the ten
actuators, and its autopilot answers with those three.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from sim_bridge.messages import AirshipSensors

MAGIC_SENSORS = b"ASS1"  # airswarm sensors, format 1
MAGIC_ACTUATORS = b"ASA1"  # airswarm actuators, format 1
MAGIC_TARGET = b"AST1"  # airswarm ground target, format 1
SENSOR_BLOCK_SIZE = 29  # p_ned 3, v_ned 3, q 4, w_frd 3, v_air_frd 3, wind_ned 3, actuators 10
_SENSORS = struct.Struct(f"<4sIQd{SENSOR_BLOCK_SIZE}d")  # magic, sysid, frame, t_s, block
_ACTUATORS = struct.Struct("<4sIQ10d")  # magic, sysid, frame, u
_TARGET = struct.Struct("<4sIQd6d")  # magic, index, frame, t_s, p_ned, v_ned
MAGIC_KINEMATIC_SENSORS = b"ASK1"  # airswarm sensors of a pseudo-kinematic airship, format 1
MAGIC_KINEMATIC_COMMAND = b"ASC1"  # airswarm kinematic command (u, r, vd), format 1
KINEMATIC_BLOCK_SIZE = 22  # as the 6-DOF block, with the 3 commands in place of the 10 actuators
_KINEMATIC_SENSORS = struct.Struct(f"<4sIQd{KINEMATIC_BLOCK_SIZE}d")
_KINEMATIC_COMMAND = struct.Struct("<4sIQ3d")  # magic, sysid, frame, (u, r, vd)
MAX_TARGET_RANGE_M = 1.0e6
MAX_TARGET_SPEED_MPS = 100.0


class WireError(ValueError):
    """A payload that is not one of ours, or not whole."""


def sensors_key(world_id: str, sysid: int) -> str:
    return f"airswarm/{world_id}/sensors/{sysid}"


def actuators_key(world_id: str, sysid: int | str = "*") -> str:
    return f"airswarm/{world_id}/actuators/{sysid}"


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


def encode_sensors(sysid: int, s: AirshipSensors) -> bytes:
    block = np.concatenate([s.p_ned_m, s.v_ned_mps, s.q_wxyz, s.w_frd_radps, s.v_air_frd_mps, s.wind_ned_mps,
                            s.actuators])  # fmt: skip
    if block.shape == (KINEMATIC_BLOCK_SIZE,):
        return _KINEMATIC_SENSORS.pack(
            MAGIC_KINEMATIC_SENSORS, sysid, s.frame, s.t_s, *block.tolist()
        )
    if block.shape != (SENSOR_BLOCK_SIZE,):
        raise WireError(
            f"a sensor message has {SENSOR_BLOCK_SIZE} numbers (6-DOF) or {KINEMATIC_BLOCK_SIZE} "
            f"(kinematic), got {block.shape[0]}"
        )
    return _SENSORS.pack(MAGIC_SENSORS, sysid, s.frame, s.t_s, *block.tolist())


def decode_sensors(payload: bytes) -> tuple[int, AirshipSensors]:
    """(sysid, sensors); WireError for anything that is not a whole, finite sensor message."""
    formats = {_SENSORS.size: (_SENSORS, MAGIC_SENSORS),
               _KINEMATIC_SENSORS.size: (_KINEMATIC_SENSORS, MAGIC_KINEMATIC_SENSORS)}  # fmt: skip
    if len(payload) not in formats:
        raise WireError(
            f"sensor message of {len(payload)} bytes, expected {_SENSORS.size} (6-DOF) or "
            f"{_KINEMATIC_SENSORS.size} (kinematic)"
        )
    layout, expected = formats[len(payload)]
    magic, sysid, frame, t_s, *block = layout.unpack(payload)
    if magic != expected:
        raise WireError(f"not an airswarm sensor message (magic {magic!r})")
    if not all(math.isfinite(v) for v in block) or not math.isfinite(t_s):
        raise WireError("sensor message with a non-finite value")
    b = np.array(block)
    b.setflags(write=False)
    return sysid, AirshipSensors(
        frame, t_s, b[0:3], b[3:6], b[6:10], b[10:13], b[13:16], b[16:19], b[19:]
    )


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


def zenoh_peer_config(listen: list[str], connect: list[str]):
    """A Zenoh peer on loopback without multicast: listen where told, connect to seeds, gossip on.

    DESIGN.md: on one machine peers find each other through a seed and gossip; the greater-zid
    autoconnect strategy avoids duplicate links that outlive a short lease. Built by
    ``sim_bridge.zenoh_config``; the lease and reconnect timing stay Zenoh's defaults here.
    """
    from sim_bridge.zenoh_config import ZENOH_DEFAULT_LEASE_S, build_config, peer_options

    options = peer_options(listen, connect, lease_s=ZENOH_DEFAULT_LEASE_S, reconnect_s=None)
    return build_config(options)
