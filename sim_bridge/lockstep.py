"""The world <-> autopilot exchange: frame-stamped sensor and actuator messages, and their keys.

Every control frame the world publishes each airship's truth stamped with the frame index and sim
time; each autopilot answers with an actuator command stamped with the frame it answers. The world
steps once it has an answer from every live autopilot for the current frame, or when the wait times
out (then a slow autopilot's airship keeps its last command, as real actuators hold theirs, and a
dead one's is uncontrolled: thrust off, surfaces neutral). Duplicate, stale and foreign messages are
recognised here and dropped by the callers (ArduPilot's SITL JSON interface handles its frames the
same way).

Wire format: little-endian ``struct``; a 4-byte magic and version first, so anything else published
on these keys is refused rather than misread.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from sim_bridge.messages import AirshipSensors

MAGIC_SENSORS = b"ASS1"  # airswarm sensors, format 1
MAGIC_ACTUATORS = b"ASA1"  # airswarm actuators, format 1
SENSOR_BLOCK_SIZE = 29  # p_ned 3, v_ned 3, q 4, w_frd 3, v_air_frd 3, wind_ned 3, actuators 10
_SENSORS = struct.Struct(f"<4sIQd{SENSOR_BLOCK_SIZE}d")  # magic, sysid, frame, t_s, block
_ACTUATORS = struct.Struct("<4sIQ10d")  # magic, sysid, frame, u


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


@dataclass(frozen=True, slots=True)
class ActuatorFrame:
    sysid: int
    frame: int  # the sensor frame this command answers
    u: tuple[float, ...]  # the 10 actuators (sim_bridge.messages.ActuatorCommand order)


def encode_sensors(sysid: int, s: AirshipSensors) -> bytes:
    block = np.concatenate([s.p_ned_m, s.v_ned_mps, s.q_wxyz, s.w_frd_radps, s.v_air_frd_mps, s.wind_ned_mps,
                            s.actuators])  # fmt: skip
    if block.shape != (SENSOR_BLOCK_SIZE,):
        raise WireError(
            f"a 6-DOF sensor message has {SENSOR_BLOCK_SIZE} numbers, got {block.shape[0]}"
        )
    return _SENSORS.pack(MAGIC_SENSORS, sysid, s.frame, s.t_s, *block.tolist())


def decode_sensors(payload: bytes) -> tuple[int, AirshipSensors]:
    """(sysid, sensors); WireError for anything that is not a whole, finite sensor message."""
    if len(payload) != _SENSORS.size:
        raise WireError(f"sensor message of {len(payload)} bytes, expected {_SENSORS.size}")
    magic, sysid, frame, t_s, *block = _SENSORS.unpack(payload)
    if magic != MAGIC_SENSORS:
        raise WireError(f"not an airswarm sensor message (magic {magic!r})")
    if not all(math.isfinite(v) for v in block) or not math.isfinite(t_s):
        raise WireError("sensor message with a non-finite value")
    b = np.array(block)
    b.setflags(write=False)
    return sysid, AirshipSensors(
        frame, t_s, b[0:3], b[3:6], b[6:10], b[10:13], b[13:16], b[16:19], b[19:29]
    )


def encode_actuators(sysid: int, frame: int, u) -> bytes:
    values = [float(v) for v in u]
    if len(values) != 10:
        raise WireError(f"an actuator command has 10 values, got {len(values)}")
    return _ACTUATORS.pack(MAGIC_ACTUATORS, sysid, frame, *values)


def decode_actuators(payload: bytes) -> ActuatorFrame:
    """The command; WireError for a foreign or partial payload. NaNs pass: the world neutralises them."""
    if len(payload) != _ACTUATORS.size:
        raise WireError(f"actuator message of {len(payload)} bytes, expected {_ACTUATORS.size}")
    magic, sysid, frame, *u = _ACTUATORS.unpack(payload)
    if magic != MAGIC_ACTUATORS:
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
