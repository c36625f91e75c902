"""The swarm mesh's messages on the wire, and their key expressions.

Keys, under a world id (``default`` unless told), documented in docs/swarm.md:

* ``airswarm/{world}/swarm/state/{sysid}``: a member's `MemberState`, every control frame (10 Hz
  of sim time), 100 bytes;
* ``airswarm/{world}/swarm/far/{sysid}``: the same, the first state of every second of sim time
  (it goes here instead of on the state key): what a member farther than ``SWM_NEAR`` hears of it
  (swarm/mesh.py);
* ``airswarm/{world}/swarm/mission``: the swarm mission (`SwarmMission`) stamped with the sim time
  it was sent at, when it changes and once a second after that, so a member that joins late or
  comes back gets it;
* ``airswarm/{world}/swarm/alive/{sysid}``: a liveliness token per member.

Encoding: little-endian ``struct`` with a 4-byte magic and format version first. A decoder takes
nothing on trust: a payload of the wrong size or magic, a non-finite or absurd number (a position
beyond ``range_m`` from home on any axis, the swarm's operating area, ``SWM_RANGE``, at most
``MAX_RANGE_M``; a speed over ``MAX_SPEED_MPS``), an id out of range, or a state whose id is not the
one its key names, is a `WireError` for the caller to count and drop. What a well-formed message
may change (its time against the receiver's clock, its position against the sender's history, a
mission's version) is the agent's to judge (swarm/agent.py).
"""

from __future__ import annotations

import functools
import math
import struct

from autopilot.mission import MissionCommand, MissionItem
from swarm.agent import LEFT, MAX_SYSID, SwarmMission, SwarmTask
from swarm.types import MemberState

MAGIC_STATE = b"ASM1"  # airswarm member state, format 1
MAGIC_MISSION = b"ASW2"  # airswarm swarm mission, format 2 (format 1 had no sim time)
MAX_RANGE_M = 1.0e6  # the widest operating area SWM_RANGE may set
MAX_SPEED_MPS = 100.0  # an airship does 15 m/s; 100 m/s is a broken or hostile sender
MAX_ITEMS = 1000
MAX_CACHED_KEYS = 1024  # keys whose system id is remembered (there are MAX_SYSID members at most)

_STATE = struct.Struct("<4sId3d3ddi3d")  # magic, sysid, t_s, p_ned, v_ned, yaw, seq, best n/e/f
_MISSION = struct.Struct("<4sdQIBiH")  # magic, t_s, version, origin, flags, start_seq, count
FLAG_ACTIVE = 1  # the task is running
FLAG_TARGET = 2  # the task is target tracking (else the mission's items)
_ITEM = struct.Struct("<B8dii")  # command, n, e, d, acc, hold, hover, speed, turns, jump, repeat
_COMMANDS = list(MissionCommand)
_YAW_BOUND = 4 * math.pi  # a heading is sent wrapped; two turns either way is already absurd
# decode_state's quick check: speed squared below this is surely under MAX_SPEED_MPS (1e-9 below
# its square, far above the rounding of a sum of three squares); a speed closer is checked in full
_FAST_SPEED2 = MAX_SPEED_MPS**2 * (1.0 - 1e-9)


class WireError(ValueError):
    """A payload that is not a whole, sane swarm message."""


def state_key(world_id: str, sysid: int | str = "*") -> str:
    return f"airswarm/{world_id}/swarm/state/{sysid}"


def far_key(world_id: str, sysid: int | str = "*") -> str:
    return f"airswarm/{world_id}/swarm/far/{sysid}"


def mission_key(world_id: str) -> str:
    return f"airswarm/{world_id}/swarm/mission"


def alive_key(world_id: str, sysid: int | str = "*") -> str:
    return f"airswarm/{world_id}/swarm/alive/{sysid}"


@functools.lru_cache(maxsize=MAX_CACHED_KEYS)
def sysid_of_key(key: str) -> int:
    """The system id a state or liveliness key names; WireError if it names none.

    The id is its last chunk, ASCII digits (leading zeros allowed) of a value 1..MAX_SYSID. A key
    read once is remembered (every state arrives on one of a few keys); a refused one is not, and
    at most MAX_CACHED_KEYS are, the least recently used going first, so a stream of made-up keys
    costs only their checks.
    """
    tail = key.rpartition("/")[2]
    digits = tail.lstrip("0")  # at most 3 digits left: int() never sees a huge or Unicode number
    if not (
        tail.isascii() and tail.isdigit() and 0 < len(digits) <= 3 and int(digits) <= MAX_SYSID
    ):
        raise WireError(f"key {key!r} does not end in a system id 1..{MAX_SYSID}")
    return int(digits)


def encode_state(s: MemberState) -> bytes:
    return _STATE.pack(MAGIC_STATE, s.sysid, s.t_s, *s.p_ned_m, *s.v_ned_mps, s.yaw_rad, s.mission_seq,
                       s.best_north_m, s.best_east_m, s.best_fitness)  # fmt: skip


def decode_state(
    payload: bytes, key_sysid: int | None = None, range_m: float = MAX_RANGE_M
) -> MemberState:
    """The member state in ``payload`` (from ``key_sysid``'s key if given); WireError if not sane."""
    # One chained comparison of every field first, as a good state passes it: a comparison with NaN
    # is false, so `-r <= pn <= r` refuses NaN and both infinities; NaN is allowed only where it
    # means "none" (v != v). The speed is held within a hair under MAX_SPEED_MPS here, so a state
    # on that bound (and anything failing here) goes to _checked_state, which decides as ever and
    # says why it refuses.
    if len(payload) == _STATE.size:
        magic, sysid, t_s, pn, pe, pd, vn, ve, vd, yaw, seq, bn, be, bf = _STATE.unpack(payload)
        r = range_m
        if (
            magic == MAGIC_STATE
            and 1 <= sysid <= MAX_SYSID
            and (key_sysid is None or sysid == key_sysid)
            and r < math.inf
            and 0.0 <= t_s < math.inf
            and -r <= pn <= r
            and -r <= pe <= r
            and -r <= pd <= r
            and vn * vn + ve * ve + vd * vd < _FAST_SPEED2
            and -_YAW_BOUND <= yaw <= _YAW_BOUND
            and LEFT <= seq <= MAX_ITEMS
            and (bn != bn or -r <= bn <= r)
            and (be != be or -r <= be <= r)
            and (bf != bf or -math.inf < bf < math.inf)
        ):
            return MemberState(sysid, t_s, (pn, pe, pd), (vn, ve, vd), yaw, seq, bn, be, bf)
    return _checked_state(payload, key_sysid, range_m)


def _checked_state(payload: bytes, key_sysid: int | None, range_m: float) -> MemberState:
    """decode_state, field by field: the first check a bad payload fails names what is wrong."""
    if len(payload) != _STATE.size:
        raise WireError(f"member state of {len(payload)} bytes, expected {_STATE.size}")
    magic, sysid, t_s, pn, pe, pd, vn, ve, vd, yaw, seq, bn, be, bf = _STATE.unpack(payload)
    if magic != MAGIC_STATE:
        raise WireError(f"not an airswarm member state (magic {magic!r})")
    if not 1 <= sysid <= MAX_SYSID:
        raise WireError(f"member state from system id {sysid}, outside 1..{MAX_SYSID}")
    if key_sysid is not None and sysid != key_sysid:
        raise WireError(f"member state of airship {sysid} on airship {key_sysid}'s key")
    _finite("t_s", t_s, 0.0, math.inf)
    for name, v in (("north", pn), ("east", pe), ("down", pd)):
        _finite(name, v, -range_m, range_m)
    if math.hypot(vn, ve, vd) > MAX_SPEED_MPS or not all(map(math.isfinite, (vn, ve, vd))):
        raise WireError(f"member state with speed {math.hypot(vn, ve, vd):g} m/s")
    _finite("yaw", yaw, -_YAW_BOUND, _YAW_BOUND)
    if seq < LEFT or seq > MAX_ITEMS:
        raise WireError(f"member state with mission item {seq}")
    for name, v in (("best north", bn), ("best east", be)):
        if not math.isnan(v):
            _finite(name, v, -range_m, range_m)
    if math.isinf(bf):
        raise WireError("member state with an infinite fitness")
    return MemberState(sysid, t_s, (pn, pe, pd), (vn, ve, vd), yaw, seq, bn, be, bf)


def encode_mission(m: SwarmMission, t_s: float = 0.0) -> bytes:
    """The mission as a member publishes it at sim time ``t_s`` (the frame it was sent in)."""
    if len(m.items) > MAX_ITEMS:
        raise WireError(f"a swarm mission has at most {MAX_ITEMS} items, got {len(m.items)}")
    flags = (FLAG_ACTIVE if m.active else 0) | (FLAG_TARGET if m.task is SwarmTask.TARGET else 0)
    head = _MISSION.pack(
        MAGIC_MISSION, t_s, m.version, m.origin_sysid, flags, m.start_seq, len(m.items)
    )
    body = b"".join(
        _ITEM.pack(_COMMANDS.index(i.command), i.north_m, i.east_m, i.down_m, i.acceptance_radius_m, i.hold_s,
                   i.hover_radius_m, i.speed_mps, i.turns, i.jump_to, i.repeat)
        for i in m.items
    )  # fmt: skip
    return head + body


def decode_mission(payload: bytes, range_m: float = MAX_RANGE_M) -> SwarmMission:
    return decode_stamped_mission(payload, range_m)[1]


def decode_stamped_mission(
    payload: bytes, range_m: float = MAX_RANGE_M
) -> tuple[float, SwarmMission]:
    """(the sim time it was sent at, the mission); WireError for anything else."""
    if len(payload) < _MISSION.size:
        raise WireError(f"swarm mission of {len(payload)} bytes is shorter than its header")
    magic, t_s, version, origin, flags, start, count = _MISSION.unpack_from(payload)
    if magic != MAGIC_MISSION:
        raise WireError(f"not an airswarm swarm mission (magic {magic!r})")
    _finite("mission time", t_s, 0.0, math.inf)
    if len(payload) != _MISSION.size + count * _ITEM.size:
        raise WireError(f"swarm mission of {count} items in {len(payload)} bytes")
    if not 1 <= origin <= MAX_SYSID or not 0 <= start <= max(count - 1, 0):
        raise WireError(f"swarm mission header out of range (origin {origin}, start {start})")
    if flags & ~(FLAG_ACTIVE | FLAG_TARGET):
        raise WireError(f"swarm mission with unknown flags {flags:#04x}")
    items = []
    for k in range(count):
        c, n, e, d, acc, hold, hover, speed, turns, jump, repeat = _ITEM.unpack_from(
            payload, _MISSION.size + k * _ITEM.size
        )
        if c >= len(_COMMANDS):
            raise WireError(f"swarm mission item {k}: unknown command {c}")
        for name, v in (("north", n), ("east", e), ("down", d)):
            if not math.isnan(v):
                _finite(f"item {k} {name}", v, -range_m, range_m)
        for name, v in (("acceptance radius", acc), ("hold", hold), ("hover radius", hover),
                        ("turns", turns)):  # fmt: skip
            _finite(f"item {k} {name}", v, 0.0, 1.0e7)
        if not math.isnan(speed):
            _finite(f"item {k} speed", speed, 0.0, MAX_SPEED_MPS)
        if not -1 <= jump < count or repeat < 0:
            raise WireError(f"swarm mission item {k}: jump to {jump} x {repeat}")
        items.append(
            MissionItem(_COMMANDS[c], n, e, d, acc, hold, hover, speed, jump, repeat, turns)
        )
    task = SwarmTask.TARGET if flags & FLAG_TARGET else SwarmTask.MISSION
    return t_s, SwarmMission(version, origin, tuple(items), bool(flags & FLAG_ACTIVE), start, task)


def _finite(name: str, v: float, lo: float, hi: float) -> None:
    if not (math.isfinite(v) and lo <= v <= hi):
        raise WireError(f"{name} {v!r} is not a finite number in [{lo:g}, {hi:g}]")
