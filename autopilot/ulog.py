"""ULog, PX4's log format, written by each autopilot: what Flight Review, PlotJuggler and pyulog read.

The format is PX4's (https://docs.px4.io/main/en/dev_log/ulog_file_format.html): a 16-byte header
(the magic ``ULog\\x01\\x12\\x35``, version 1, the start time in microseconds), then the
definitions (the flag bits, one format per topic, info values, the parameters), then the data:
subscriptions, data messages and logged strings. Every message is ``<HB`` (payload size, type)
and its payload, little-endian. Times are the sim time in microseconds, as every timestamp the
airship sends (MAVLink's time_boot_ms is the same clock).

The topics, with PX4's names and fields where PX4 has the topic, so that the tools that know
PX4's logs plot them as they are:

* ``vehicle_attitude`` (q, w x y z), ``vehicle_angular_velocity`` (xyz, rad/s, FRD),
  ``vehicle_local_position`` (x y z, vx vy vz, heading: NED from home, m, m/s, rad),
  ``vehicle_global_position`` (lat lon, deg; alt, m AMSL), ``wind`` (the autopilot's estimate,
  windspeed_north / windspeed_east, m/s), ``battery_status`` (voltage_v, current_a, remaining 0-1),
  ``vehicle_status`` (nav_state as PX4 numbers it, arming_state 1 standby / 2 armed) and
  ``mission_result`` (seq_current, finished);
* ``actuator_outputs``: the inner loop's command (output[0..9]: elevator, rudder (rad), thrust
  x4 (N), tilt x4 (rad); noutputs 10);
* two of the airship's own: ``airship_reference``, what guidance asked of the inner loop
  (airspeed m/s, yaw_rate rad/s, z the height setpoint, m down), and ``smc_status``, the sliding
  mode controller's four sliding surfaces (s_u m/s, s_r rad/s, s_z m/s, s_q rad/s), the wrench it
  asked of the allocation (x, z N; m, n N m) and the trim point that gave the model terms;
* logged strings: every event the ground stations get as STATUSTEXT (mode changes, items reached,
  fence breaches, swarm news), at its MAV_SEVERITY, which is ULog's log level too (syslog's).

:class:`ULogWriter` makes the bytes and nothing else; the MAVLink shell feeds it every control
frame and hands the bytes to the storage thread (autopilot/storage.py), which writes them.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes([0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12])
MSG_HEADER = struct.Struct("<HB")  # payload size, message type
_TYPES = {  # ULog type -> struct code
    "int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i",
    "uint32_t": "I", "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d",
    "bool": "?", "char": "c",
}  # fmt: skip


@dataclass(frozen=True, slots=True)
class Topic:
    """One logged topic: its name and fields (ULog ``type name``; the first is the timestamp)."""

    name: str
    fields: tuple[str, ...]

    @property
    def format_text(self) -> str:
        return f"{self.name}:" + "".join(f"{f};" for f in self.fields)

    @property
    def struct(self) -> struct.Struct:
        codes = []
        for f in self.fields:
            kind, _, _name = f.partition(" ")
            base, _, count = kind.partition("[")
            codes.append((count.rstrip("]") if count else "") + _TYPES[base])
        return struct.Struct("<" + "".join(codes))


TOPICS = (
    Topic("vehicle_attitude", ("uint64_t timestamp", "float[4] q")),
    Topic("vehicle_angular_velocity", ("uint64_t timestamp", "float[3] xyz")),
    Topic("vehicle_local_position", ("uint64_t timestamp", "float x", "float y", "float z",
                                     "float vx", "float vy", "float vz", "float heading")),
    Topic("vehicle_global_position", ("uint64_t timestamp", "double lat", "double lon",
                                      "float alt")),
    Topic("wind", ("uint64_t timestamp", "float windspeed_north", "float windspeed_east")),
    Topic("battery_status", ("uint64_t timestamp", "float voltage_v", "float current_a",
                             "float remaining")),
    Topic("vehicle_status", ("uint64_t timestamp", "uint8_t nav_state", "uint8_t arming_state")),
    Topic("mission_result", ("uint64_t timestamp", "int32_t seq_current", "bool finished")),
    Topic("actuator_outputs", ("uint64_t timestamp", "uint32_t noutputs", "float[16] output")),
    Topic("airship_reference", ("uint64_t timestamp", "float airspeed", "float yaw_rate",
                                "float z")),
    Topic("smc_status", ("uint64_t timestamp", "float s_u", "float s_r", "float s_z",
                         "float s_q", "float x", "float z", "float m", "float n",
                         "int32_t trim_index")),
)  # fmt: skip
TOPIC_IDS = {t.name: i for i, t in enumerate(TOPICS)}
ACTUATOR_SLOTS = 16  # actuator_outputs.output is float[16], as PX4's


def message(kind: bytes, payload: bytes) -> bytes:
    """One ULog message: ``<HB`` (payload size, type) and the payload."""
    if len(payload) > 0xFFFF:
        raise ValueError(f"a ULog message holds 65535 bytes at most, not {len(payload)}")
    return MSG_HEADER.pack(len(payload), kind[0]) + payload


def _key_value(kind: bytes, key: str, value: bytes) -> bytes:
    raw = key.encode("ascii")
    return message(kind, bytes([len(raw)]) + raw + value)


def info(key: str, value: str | int | float) -> bytes:
    """An info message ('I'): ``char[n] key`` for text, ``int32_t`` / ``float`` for numbers."""
    if isinstance(value, str):
        raw = value.encode("utf-8")
        return _key_value(b"I", f"char[{len(raw)}] {key}", raw)
    if isinstance(value, int):
        return _key_value(b"I", f"int32_t {key}", struct.pack("<i", value))
    return _key_value(b"I", f"float {key}", struct.pack("<f", value))


def parameter(name: str, value: float) -> bytes:
    """A parameter message ('P'): every airship parameter is a float, as on MAVLink."""
    return _key_value(b"P", f"float {name}", struct.pack("<f", value))


def logged_string(level: int, t_us: int, text: str) -> bytes:
    """A logged string ('L'): its level as PX4 writes it (the ASCII digit, '0' emergency to
    '7' debug), the time, the text."""
    level = min(7, max(0, int(level)))
    return message(b"L", struct.pack("<BQ", ord("0") + level, t_us) + text.encode("utf-8"))


def header(start_us: int) -> bytes:
    return MAGIC + bytes([VERSION]) + struct.pack("<Q", start_us)


def flag_bits() -> bytes:
    """The flag bits ('B'): no compatible or incompatible flags, no appended data."""
    return message(b"B", bytes(8) + bytes(8) + struct.pack("<3Q", 0, 0, 0))


def sync() -> bytes:
    """A synchronisation message ('S'): a reader that lost its place finds the next one."""
    return message(b"S", SYNC_MAGIC)


class ULogWriter:
    """The bytes of one ULog file: ``preamble`` once, then ``data`` and ``text`` records."""

    def __init__(self, start_us: int, infos: Mapping[str, str | int | float],
                 params: Mapping[str, float]) -> None:  # fmt: skip
        self.start_us = int(start_us)
        self._structs = [t.struct for t in TOPICS]
        out = [header(self.start_us), flag_bits()]
        out += [message(b"F", t.format_text.encode("ascii")) for t in TOPICS]
        out += [info(k, v) for k, v in infos.items()]
        out += [parameter(k, v) for k, v in params.items()]
        out += [message(b"A", struct.pack("<BH", 0, i) + t.name.encode("ascii"))
                for i, t in enumerate(TOPICS)]  # fmt: skip
        self.preamble = b"".join(out)

    def data(self, topic: str, t_us: int, *values) -> bytes:
        """A data message ('D') of ``topic`` at ``t_us`` (its fields after the timestamp, arrays
        given element by element); a value that does not fit its field raises struct.error."""
        i = TOPIC_IDS[topic]
        return message(b"D", struct.pack("<H", i) + self._structs[i].pack(t_us, *values))

    def text(self, level: int, t_us: int, text: str) -> bytes:
        return logged_string(level, t_us, text)

    def params(self, values: Iterable[tuple[str, float]]) -> bytes:
        """Parameter messages in the data section: a change in flight, as PX4 logs one."""
        return b"".join(parameter(k, v) for k, v in values)


# PX4's nav_state numbers (vehicle_status.msg) by PX4 custom mode (main, sub)
NAV_STATE = {
    (1, 0): 0,  # MANUAL
    (2, 0): 1,  # ALTCTL
    (3, 0): 2,  # POSCTL
    (4, 4): 3,  # AUTO_MISSION
    (4, 3): 4,  # AUTO_LOITER
    (4, 5): 5,  # AUTO_RTL
    (6, 0): 14,  # OFFBOARD
    (4, 2): 17,  # AUTO_TAKEOFF
    (4, 6): 18,  # AUTO_LAND
    (4, 8): 19,  # AUTO_FOLLOW_TARGET
}
NAV_STATE_UNKNOWN = 255


def nav_state(custom_mode: int) -> int:
    """PX4's nav_state of a heartbeat's custom_mode (main mode in bits 16-23, sub in 24-31)."""
    return NAV_STATE.get(
        ((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF), NAV_STATE_UNKNOWN
    )


def finite(x: float) -> float:
    """NaN stays NaN in a float field (pyulog and PlotJuggler read it as a gap); an infinity
    does too, rather than an overflow."""
    return x if math.isfinite(x) else math.nan


__all__ = [
    "ACTUATOR_SLOTS",
    "TOPICS",
    "Topic",
    "ULogWriter",
    "logged_string",
    "nav_state",
]
