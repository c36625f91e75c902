"""The MAVLink mission microservice (https://mavlink.io/en/services/mission.html), sans I/O.

:class:`MissionProtocol` keeps the three stores a vehicle has (MISSION, FENCE, RALLY) and runs
their transfers. It is fed decoded messages with ``handle(msg, now_s)`` and the passing of time
with ``tick(now_s)``; both return an :class:`~autopilot.mavlink.effects.Outcome`. ``now_s`` is the
caller's clock, and the endpoint gives a monotonic wall clock, not the sim time: a transfer is a
conversation with a ground station, which keeps wall time (at a 20x speed-up, a 1.5 s timeout in
sim time would cancel the upload of a ground station that answers in 0.1 s).

Upload (GCS -> airship)
    MISSION_COUNT starts it; the airship asks for each item with MISSION_REQUEST_INT, never the
    deprecated MISSION_REQUEST (MAVSDK refuses that). MISSION_ITEM_INT is the item; a legacy
    MISSION_ITEM (float degrees) is converted and treated the same. Every item is checked on
    arrival (:func:`check_item`); the first bad one ends the transfer with a STATUSTEXT saying why
    and a MISSION_ACK with its MAV_MISSION_RESULT, and the store keeps its previous list. An item
    whose seq is not the one asked for (a duplicate, a reordering) is ignored and the request sent
    again; a seq beyond the announced count is a broken transfer (MAV_MISSION_INVALID_SEQUENCE).
    With the last item the new list replaces the old one at once (MISSION_ACK ACCEPTED and, for
    the MISSION store, a ``SetMission`` effect). With no answer for ``timeout_s`` (1.5 s) the same
    item is asked for again, up to ``max_retries`` (5) times; then the airship gives up with
    MISSION_ACK OPERATION_CANCELLED, keeping the old list. A new MISSION_COUNT from the same GCS
    restarts the upload; one from another GCS meanwhile is answered MAV_MISSION_DENIED (busy).
    A count of 0 clears the store; a count above the store's capacity is MAV_MISSION_NO_SPACE. If
    the final ACK was lost and the GCS sends the last item again, the ACK is sent again.
Download (airship -> GCS)
    MISSION_REQUEST_LIST is answered with MISSION_COUNT and opens a download served from a snapshot
    of the store, so an upload finishing meanwhile cannot mix two missions; MISSION_REQUEST_INT (or
    MISSION_REQUEST) is answered with MISSION_ITEM_INT, the item exactly as it was uploaded; the
    GCS's MISSION_ACK closes the download (idle downloads expire after ``download_idle_s``).
Others
    MISSION_CLEAR_ALL (one store or MAV_MISSION_TYPE_ALL) -> MISSION_ACK; MISSION_SET_CURRENT ->
    ``SetCurrentItem`` and MISSION_CURRENT, or a STATUSTEXT if there is no such item. The shell emits
    MISSION_CURRENT and MISSION_ITEM_REACHED with :func:`mission_current_message`,
    :func:`mission_current_for` and :func:`mission_item_reached_message`.

Items and their checks. Every parameter the airship uses must be finite and in range; unused ones
(yaw, reserved fields) may be anything, NaN included, as MAVSDK sends them.

* MISSION store: NAV_WAYPOINT (param1 hold s >= 0; param2 acceptance radius m >= 0, 0 meaning
  GDN_ACC_RAD), NAV_LOITER_UNLIM (param3 radius, its sign the direction, 0 meaning GDN_HOVER_RAD),
  NAV_LOITER_TIME (param1 s, param3 radius), NAV_LOITER_TURNS (param1 turns, param3 radius; an
  airship hovers, a turn counts 60 s), NAV_RETURN_TO_LAUNCH, NAV_TAKEOFF, NAV_LAND, NAV_DELAY
  (param1 s; MAVSDK sends it for a loiter time; flown as a hover where the airship is),
  DO_CHANGE_SPEED (param1 speed type 0 air or 1 ground, both taken as the cruise airspeed; param2
  m/s within GDN_CRUISE_SPD's bounds, or -1 / -2, which keep the present speed, as a MissionItem
  has no "back to the default") and DO_JUMP (param1 a target seq in the mission, param2 repeats
  >= 0).
* FENCE store: NAV_FENCE_POLYGON_VERTEX_INCLUSION/EXCLUSION (param1 vertex count >= 3, all the
  vertices of a polygon in a row; param2 the inclusion group) and
  NAV_FENCE_CIRCLE_INCLUSION/EXCLUSION (param1 radius >= 0). Fence positions are taken as they
  are (latitude = longitude = 0 is a place, not "here"). A circle of radius 0, which MAVSDK's
  geofence example sends as "no circle", is stored and downloaded as uploaded but not enforced,
  with PX4's critical STATUSTEXT "Geofence invalid, doesn't contain Home position", as PX4 does
  (autopilot/geofence.py, `is_empty_zone`).
* RALLY store: NAV_RALLY_POINT.

Fence and rally lists are validated, kept (:attr:`MissionProtocol.fence`, ``.rally``) and given to
the autopilot with ``SetGeofence`` and ``SetRallyPoints`` effects when an upload completes or a
store is cleared: the autopilot enforces the fence (autopilot/geofence.py, GF_ACTION) and RETURN
flies to a rally point (RTL_TYPE). Zones are horizontal: a fence item's altitude is not used.

Frames: MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) (altitude above home: down = -alt) and
MAV_FRAME_GLOBAL(_INT) (AMSL: down = -(alt - home alt)) for items with a position; MAV_FRAME_MISSION
as well for items without one (DO_ items, RETURN_TO_LAUNCH, NAV_DELAY). Latitude must be in
[-90, 90], longitude in [-180, 180] (INVALID_PARAM5_X / 6_Y), altitude finite and not below the
home's ground (INVALID_PARAM7); a NaN altitude keeps the present height (takeoff: TKO_ALT).
Latitude = longitude = 0 means "where the airship is", ArduPilot's convention, for the NAV items
that can do without a position (a legacy MISSION_ITEM may say so with NaN). ``current`` and
``autocontinue`` are kept for download but not acted on (every item continues).

Addressing: messages whose target_system is neither ours nor 0, or whose target_component is
neither ours nor 0, are ignored.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

from autopilot.core import Autopilot, FlightMode
from autopilot.geofence import FenceCircle, FencePolygon, RallyPoint, usable_zones
from autopilot.mavlink.effects import (
    NOTHING,
    Outcome,
    SetCurrentItem,
    SetGeofence,
    SetMission,
    SetRallyPoints,
)
from autopilot.mavlink.geo import Home, deg_to_e7, e7_to_deg, geodetic_to_ned, ned_to_geodetic
from autopilot.mavlink.messages import (
    DEFAULT_ADDRESS,
    Address,
    MAVLinkMessage,
    is_for,
    mavlink,
    sender_of,
    statustext,
)
from autopilot.mission import MissionCommand, MissionItem
from autopilot.params import PARAM_DEFS

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL_TYPES = mavlink.MAV_MISSION_TYPE_ALL
STORE_TYPES = (MISSION, FENCE, RALLY)
DEFAULT_CAPACITY = {MISSION: 1000, FENCE: 256, RALLY: 64}  # items per store

# frames
FRAMES_RELATIVE = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
FRAMES_AMSL = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
FRAMES_GLOBAL = FRAMES_RELATIVE | FRAMES_AMSL
FRAMES_ANY = FRAMES_GLOBAL | {mavlink.MAV_FRAME_MISSION}

# commands
C = mavlink  # short for the MAV_CMD table below
NAV_POSITION_OPTIONAL = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LOITER_TURNS,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_LAND,
    }
)
POLYGON_INCLUSION = C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLYGON_EXCLUSION = C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_INCLUSION = C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EXCLUSION = C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
POLYGON_COMMANDS = frozenset({POLYGON_INCLUSION, POLYGON_EXCLUSION})
CIRCLE_COMMANDS = frozenset({CIRCLE_INCLUSION, CIRCLE_EXCLUSION})
INCLUSION_COMMANDS = frozenset({POLYGON_INCLUSION, CIRCLE_INCLUSION})
SUPPORTED_COMMANDS: Mapping[int, frozenset[int]] = {
    MISSION: NAV_POSITION_OPTIONAL
    | {
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_DO_JUMP,
    },
    FENCE: POLYGON_COMMANDS | CIRCLE_COMMANDS,
    RALLY: frozenset({C.MAV_CMD_NAV_RALLY_POINT}),
}
POSITIONED_COMMANDS = (
    NAV_POSITION_OPTIONAL | POLYGON_COMMANDS | CIRCLE_COMMANDS | {C.MAV_CMD_NAV_RALLY_POINT}
)

_LAT_E7_MAX = 90 * 10**7
_LON_E7_MAX = 180 * 10**7
_SPEED_DEF = PARAM_DEFS["GDN_CRUISE_SPD"]
SPEED_NO_CHANGE, SPEED_DEFAULT = -1.0, -2.0  # DO_CHANGE_SPEED param2 special values
# PX4's words for a fence zone it drops (navigator/geofence.cpp), sent for each empty zone
PX4_FENCE_WITHOUT_HOME_TEXT = "Geofence invalid, doesn't contain Home position"


# --- items as MAVLink carries them ----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WireItem:
    """One mission item in MISSION_ITEM_INT's fields (x, y in degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION

    def to_message(self, target: Address) -> mavlink.MAVLink_mission_item_int_message:
        return mavlink.MAVLink_mission_item_int_message(
            target.system_id,
            target.component_id,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )

    def to_legacy_message(self, target: Address) -> mavlink.MAVLink_mission_item_message:
        """The same item as a (deprecated) MISSION_ITEM, float degrees."""
        scale = 1e-7 if self.frame in FRAMES_GLOBAL else 1.0
        return mavlink.MAVLink_mission_item_message(
            target.system_id,
            target.component_id,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x * scale,
            self.y * scale,
            self.z,
            self.mission_type,
        )

    @property
    def is_here(self) -> bool:
        """Latitude = longitude = 0: "where the airship is" (ArduPilot's convention)."""
        return self.x == 0 and self.y == 0


@dataclass(frozen=True, slots=True)
class Rejection:
    """Why an item (or a transfer) is refused: a MAV_MISSION_RESULT and words for a person."""

    result: int
    reason: str


def wire_item(msg: MAVLinkMessage) -> WireItem | Rejection:
    """A decoded MISSION_ITEM_INT or MISSION_ITEM as a WireItem (legacy float degrees -> degE7)."""
    fields = (
        msg.seq,
        msg.frame,
        msg.command,
        msg.current,
        msg.autocontinue,
        float(msg.param1),
        float(msg.param2),
        float(msg.param3),
        float(msg.param4),
    )
    mission_type = getattr(msg, "mission_type", MISSION)
    if msg.get_type() == "MISSION_ITEM_INT":
        return WireItem(*fields, int(msg.x), int(msg.y), float(msg.z), mission_type)
    x, y = float(msg.x), float(msg.y)
    if msg.frame not in FRAMES_GLOBAL:  # params 5 and 6, not coordinates
        return WireItem(*fields, _int_or_zero(x), _int_or_zero(y), float(msg.z), mission_type)
    if math.isnan(x) and math.isnan(y):
        return WireItem(*fields, 0, 0, float(msg.z), mission_type)  # "here"
    if not math.isfinite(x):
        return Rejection(mavlink.MAV_MISSION_INVALID_PARAM5_X, f"item {msg.seq}: latitude {x}")
    if not math.isfinite(y):
        return Rejection(mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"item {msg.seq}: longitude {y}")
    return WireItem(*fields, deg_to_e7(x), deg_to_e7(y), float(msg.z), mission_type)


def _int_or_zero(value: float) -> int:
    return int(value) if math.isfinite(value) and abs(value) < 2**31 else 0


# --- checks ---------------------------------------------------------------------------------------


def _whole(value: float) -> bool:
    return math.isfinite(value) and value == int(value)


def _altitude_amsl_m(item: WireItem, home: Home) -> float:
    return item.z + home.alt_amsl_m if item.frame in FRAMES_RELATIVE else item.z


def check_item(
    item: WireItem, previous: Sequence[WireItem], count: int, home: Home
) -> Rejection | None:
    """None if ``item`` may follow ``previous`` in an upload of ``count`` items, else why not."""
    c, seq = item.command, item.seq
    where = f"item {seq}"

    def bad(result: int, why: str) -> Rejection:
        return Rejection(result, f"{where}: {why}")

    if item.mission_type not in SUPPORTED_COMMANDS:
        return bad(mavlink.MAV_MISSION_UNSUPPORTED, f"mission type {item.mission_type}")
    if c not in SUPPORTED_COMMANDS[item.mission_type]:
        return bad(mavlink.MAV_MISSION_UNSUPPORTED, f"command {c} not supported here")
    frames = FRAMES_GLOBAL if c in POSITIONED_COMMANDS else FRAMES_ANY
    if item.frame not in frames:
        return bad(mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame}")
    rejection = _check_params(item, count)
    if rejection is not None:
        return bad(rejection.result, rejection.reason)
    if c in POSITIONED_COMMANDS:
        if abs(item.x) > _LAT_E7_MAX:
            return bad(mavlink.MAV_MISSION_INVALID_PARAM5_X, f"latitude {e7_to_deg(item.x):g}")
        if abs(item.y) > _LON_E7_MAX:
            return bad(mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {e7_to_deg(item.y):g}")
        if item.is_here and c not in NAV_POSITION_OPTIONAL | POLYGON_COMMANDS | CIRCLE_COMMANDS:
            return bad(mavlink.MAV_MISSION_INVALID_PARAM5_X, "needs a position, not 0, 0")
        if c in POLYGON_COMMANDS | CIRCLE_COMMANDS or c == C.MAV_CMD_NAV_LAND:
            pass  # altitude unused (fence) or the ground (land)
        elif math.isinf(item.z) or (c == C.MAV_CMD_NAV_RALLY_POINT and math.isnan(item.z)):
            return bad(mavlink.MAV_MISSION_INVALID_PARAM7, f"altitude {item.z}")
        elif not math.isnan(item.z):
            height_m = _altitude_amsl_m(item, home) - home.alt_amsl_m
            if height_m < 0.0 or (c == C.MAV_CMD_NAV_TAKEOFF and height_m <= 0.0):
                return bad(mavlink.MAV_MISSION_INVALID_PARAM7, f"{height_m:.1f} m above home")
    return _check_polygon(item, previous, count)


def _check_params(item: WireItem, count: int) -> Rejection | None:
    c = item.command
    p1, p2, p3 = item.param1, item.param2, item.param3
    invalid = (
        None,
        mavlink.MAV_MISSION_INVALID_PARAM1,
        mavlink.MAV_MISSION_INVALID_PARAM2,
        mavlink.MAV_MISSION_INVALID_PARAM3,
    )

    def need(ok: bool, n: int, what: str, value: float) -> Rejection | None:
        return None if ok else Rejection(invalid[n], f"param{n} {what} = {value}")

    checks: list[Rejection | None] = []
    if c == C.MAV_CMD_NAV_WAYPOINT:
        checks = [
            need(math.isfinite(p1) and p1 >= 0, 1, "hold time", p1),
            need(math.isfinite(p2) and p2 >= 0, 2, "acceptance radius", p2),
        ]
    elif c == C.MAV_CMD_NAV_LOITER_UNLIM:
        checks = [need(math.isfinite(p3), 3, "loiter radius", p3)]
    elif c in (C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LOITER_TURNS):
        what = "loiter time" if c == C.MAV_CMD_NAV_LOITER_TIME else "turns"
        checks = [
            need(math.isfinite(p1) and p1 >= 0, 1, what, p1),
            need(math.isfinite(p3), 3, "loiter radius", p3),
        ]
    elif c == C.MAV_CMD_NAV_DELAY:
        checks = [need(math.isfinite(p1) and p1 >= 0, 1, "delay (time of day unsupported)", p1)]
    elif c == C.MAV_CMD_DO_CHANGE_SPEED:
        in_range = math.isfinite(p2) and _SPEED_DEF.min <= p2 <= _SPEED_DEF.max
        checks = [
            need(p1 in (0.0, 1.0), 1, "speed type (0 air, 1 ground)", p1),
            need(
                in_range or p2 in (SPEED_NO_CHANGE, SPEED_DEFAULT),
                2,
                f"speed (m/s in [{_SPEED_DEF.min:g}, {_SPEED_DEF.max:g}])",
                p2,
            ),
        ]
    elif c == C.MAV_CMD_DO_JUMP:
        target_ok = _whole(p1) and 0 <= p1 < count and p1 != item.seq
        checks = [
            need(target_ok, 1, f"jump target (of {count} items)", p1),
            need(_whole(p2) and p2 >= 0, 2, "repeat count", p2),
        ]
    elif c in POLYGON_COMMANDS:
        checks = [need(_whole(p1) and p1 >= 3, 1, "polygon vertex count", p1)]
        if c in INCLUSION_COMMANDS:
            checks.append(need(_whole(p2) and p2 >= 0, 2, "inclusion group", p2))
    elif c in CIRCLE_COMMANDS:
        checks = [need(math.isfinite(p1) and p1 >= 0, 1, "circle radius", p1)]
        if c in INCLUSION_COMMANDS:
            checks.append(need(_whole(p2) and p2 >= 0, 2, "inclusion group", p2))
    return next((r for r in checks if r is not None), None)


def _polygon_key(item: WireItem) -> tuple[int, int, int]:
    group = int(item.param2) if item.command in INCLUSION_COMMANDS else 0
    return item.command, int(item.param1), group


def _check_polygon(item: WireItem, previous: Sequence[WireItem], count: int) -> Rejection | None:
    """All vertices of a fence polygon come in a row, as many as each of them says."""
    key, remaining = None, 0
    for before in previous:
        if before.command in POLYGON_COMMANDS:
            if remaining == 0:
                key, remaining = _polygon_key(before), int(before.param1)
            remaining -= 1
    here = f"item {item.seq}"
    if remaining > 0:
        if item.command not in POLYGON_COMMANDS or _polygon_key(item) != key:
            return Rejection(
                mavlink.MAV_MISSION_INVALID_PARAM1,
                f"{here}: polygon needs {remaining} more vertices",
            )
    elif item.command in POLYGON_COMMANDS and item.seq + int(item.param1) > count:
        return Rejection(
            mavlink.MAV_MISSION_INVALID_PARAM1,
            f"{here}: {int(item.param1)}-vertex polygon does not fit the count",
        )
    return None


# --- conversion to and from the autopilot's mission ---------------------------------------------

_COMMAND_OF = {
    C.MAV_CMD_NAV_WAYPOINT: MissionCommand.WAYPOINT,
    C.MAV_CMD_NAV_LOITER_UNLIM: MissionCommand.LOITER_UNLIMITED,
    C.MAV_CMD_NAV_LOITER_TIME: MissionCommand.LOITER_TIME,
    C.MAV_CMD_NAV_LOITER_TURNS: MissionCommand.LOITER_TURNS,
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: MissionCommand.RETURN_TO_LAUNCH,
    C.MAV_CMD_NAV_TAKEOFF: MissionCommand.TAKEOFF,
    C.MAV_CMD_NAV_LAND: MissionCommand.LAND,
    C.MAV_CMD_NAV_DELAY: MissionCommand.LOITER_TIME,
    C.MAV_CMD_DO_CHANGE_SPEED: MissionCommand.CHANGE_SPEED,
    C.MAV_CMD_DO_JUMP: MissionCommand.JUMP,
}
_MAV_CMD_OF = {v: k for k, v in _COMMAND_OF.items() if k != C.MAV_CMD_NAV_DELAY}


def local_position(item: WireItem, home: Home) -> tuple[float, float, float]:
    """(north_m, east_m, down_m) of a positioned item; NaN where it has none ("here", NaN altitude)."""
    down = math.nan if math.isnan(item.z) else -(_altitude_amsl_m(item, home) - home.alt_amsl_m)
    if item.is_here:
        return math.nan, math.nan, down
    north, east, _ = geodetic_to_ned(e7_to_deg(item.x), e7_to_deg(item.y), home.alt_amsl_m, home)
    return north, east, down


def to_mission_item(
    item: WireItem,
    home: Home,
    *,
    acceptance_radius_m: float = PARAM_DEFS["GDN_ACC_RAD"].default,
    hover_radius_m: float = PARAM_DEFS["GDN_HOVER_RAD"].default,
) -> MissionItem:
    """A checked MISSION item as the autopilot's MissionItem (local NED, SI)."""
    c = item.command
    command = _COMMAND_OF[c]
    if c in (C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_CMD_DO_JUMP, C.MAV_CMD_NAV_RETURN_TO_LAUNCH):
        if c == C.MAV_CMD_DO_CHANGE_SPEED:
            speed = item.param2 if item.param2 > 0 else math.nan  # -1 / -2: keep the present speed
            return MissionItem(command, speed_mps=speed)
        if c == C.MAV_CMD_DO_JUMP:
            return MissionItem(command, jump_to=int(item.param1), repeat=int(item.param2))
        return MissionItem(command)
    if c == C.MAV_CMD_NAV_DELAY:
        return MissionItem(command, hold_s=item.param1)  # hover where the airship is
    north, east, down = local_position(item, home)
    if c == C.MAV_CMD_NAV_LAND:
        down = math.nan  # the ground; LAND descends to it
    radius = (
        abs(item.param3)
        if c in (C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LOITER_TURNS)
        else 0.0
    )
    extra: dict[str, float] = {}
    if c == C.MAV_CMD_NAV_WAYPOINT:
        extra = {
            "hold_s": item.param1,
            "acceptance_radius_m": item.param2 if item.param2 > 0 else acceptance_radius_m,
        }
    elif c == C.MAV_CMD_NAV_LOITER_TIME:
        extra = {"hold_s": item.param1}
    elif c == C.MAV_CMD_NAV_LOITER_TURNS:
        extra = {"turns": item.param1}
    return MissionItem(
        command, north, east, down, hover_radius_m=radius if radius > 0 else hover_radius_m, **extra
    )


def wire_items_from_mission(items: Sequence[MissionItem], home: Home) -> tuple[WireItem, ...]:
    """MAVLink items for a mission that did not come over MAVLink (a scenario's, the swarm's).

    Positions go out in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, as MAVSDK's download expects; a NaN
    position as latitude = longitude = 0 ("here"); DO_CHANGE_SPEED as MAVSDK writes it (ground
    speed type, throttle -1), so that MAVSDK can download the mission again.
    """
    out = []
    nan = math.nan
    for seq, it in enumerate(items):
        frame, x, y, z = mavlink.MAV_FRAME_MISSION, 0, 0, 0.0
        p = (0.0, 0.0, 0.0, 0.0)
        if it.is_nav and it.command is not MissionCommand.RETURN_TO_LAUNCH:
            frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            if not (math.isnan(it.north_m) or math.isnan(it.east_m)):
                lat_deg, lon_deg, _ = ned_to_geodetic(it.north_m, it.east_m, 0.0, home)
                x, y = deg_to_e7(lat_deg), deg_to_e7(lon_deg)
            z = -it.down_m if it.command is not MissionCommand.LAND else 0.0
            radius = it.hover_radius_m
            p = {
                MissionCommand.WAYPOINT: (it.hold_s, it.acceptance_radius_m, 0.0, nan),
                MissionCommand.LOITER_UNLIMITED: (0.0, 0.0, radius, nan),
                MissionCommand.LOITER_TIME: (it.hold_s, 0.0, radius, nan),
                MissionCommand.LOITER_TURNS: (it.turns, 0.0, radius, nan),
            }.get(it.command, (0.0, 0.0, 0.0, nan))
        elif it.command is MissionCommand.CHANGE_SPEED:
            speed = SPEED_NO_CHANGE if math.isnan(it.speed_mps) else it.speed_mps
            p = (1.0, speed, -1.0, 0.0)
        elif it.command is MissionCommand.JUMP:
            p = (float(it.jump_to), float(it.repeat), 0.0, 0.0)
        out.append(WireItem(seq, frame, _MAV_CMD_OF[it.command], int(seq == 0), 1, *p, x, y, z))
    return tuple(out)


# --- fence and rally, as the autopilot takes them (autopilot/geofence.py) -----------------------


def fence_zones(items: Sequence[WireItem], home: Home) -> tuple[FencePolygon | FenceCircle, ...]:
    zones: list[FencePolygon | FenceCircle] = []
    vertices: list[tuple[float, float]] = []
    for it in items:
        # a fence position is a place, also at 0, 0 (no "here" for a zone)
        north, east, _ = geodetic_to_ned(e7_to_deg(it.x), e7_to_deg(it.y), home.alt_amsl_m, home)
        inclusion = it.command in INCLUSION_COMMANDS
        group = int(it.param2) if inclusion else 0
        if it.command in CIRCLE_COMMANDS:
            zones.append(FenceCircle(inclusion, group, (north, east), it.param1))
            continue
        vertices.append((north, east))
        if len(vertices) == int(it.param1):
            zones.append(FencePolygon(inclusion, group, tuple(vertices)))
            vertices = []
    return tuple(zones)


def rally_points(items: Sequence[WireItem], home: Home) -> tuple[RallyPoint, ...]:
    return tuple(RallyPoint(*local_position(it, home)) for it in items)


# --- message builders ----------------------------------------------------------------------------


def mission_count_message(
    target: Address, count: int, mission_type: int = MISSION
) -> MAVLinkMessage:
    return mavlink.MAVLink_mission_count_message(
        target.system_id, target.component_id, count, mission_type
    )


def mission_request_int_message(
    target: Address, seq: int, mission_type: int = MISSION
) -> MAVLinkMessage:
    return mavlink.MAVLink_mission_request_int_message(
        target.system_id, target.component_id, seq, mission_type
    )


def mission_ack_message(
    target: Address, result: int, mission_type: int = MISSION
) -> MAVLinkMessage:
    return mavlink.MAVLink_mission_ack_message(
        target.system_id, target.component_id, result, mission_type
    )


def mission_current_message(
    seq: int, total: int, mission_state: int = mavlink.MISSION_STATE_UNKNOWN, mission_mode: int = 0
) -> MAVLinkMessage:
    """MISSION_CURRENT; ``total`` 65535 means no mission (MAVLink's convention)."""
    return mavlink.MAVLink_mission_current_message(seq, total, mission_state, mission_mode)


def mission_current_for(autopilot: Autopilot) -> MAVLinkMessage:
    """The MISSION_CURRENT the shell streams, from the autopilot's mission and progress."""
    items, progress = autopilot.mission, autopilot.progress
    in_mission = autopilot.mode is FlightMode.MISSION
    if not items:
        return mission_current_message(0, 65535, mavlink.MISSION_STATE_NO_MISSION, 2)
    if progress.finished:
        state = mavlink.MISSION_STATE_COMPLETE
    elif in_mission:
        state = mavlink.MISSION_STATE_ACTIVE
    elif progress.current == 0 and progress.dwell_elapsed_s == 0.0:
        state = mavlink.MISSION_STATE_NOT_STARTED
    else:
        state = mavlink.MISSION_STATE_PAUSED
    seq = min(progress.current, len(items))
    return mission_current_message(seq, len(items), state, 1 if in_mission else 2)


def mission_item_reached_message(seq: int) -> MAVLinkMessage:
    return mavlink.MAVLink_mission_item_reached_message(seq)


# --- the state machine ---------------------------------------------------------------------------


def _ack(partner: Address, result: int, mission_type: int) -> Outcome:
    return Outcome((mission_ack_message(partner, result, mission_type),))


@dataclass(slots=True)
class _Upload:
    partner: Address
    mission_type: int
    count: int
    items: list[WireItem] = field(default_factory=list)
    requested_s: float = 0.0
    retries: int = 0

    @property
    def next_seq(self) -> int:
        return len(self.items)


@dataclass(slots=True)
class _Download:
    items: tuple[WireItem, ...]
    active_s: float


class MissionProtocol:
    """The mission microservice of one airship: three stores and their transfers."""

    def __init__(
        self,
        own: Address = DEFAULT_ADDRESS,
        home: Home | None = None,
        *,
        timeout_s: float = 1.5,
        max_retries: int = 5,
        capacity: Mapping[int, int] | None = None,
        acceptance_radius_m: float = PARAM_DEFS["GDN_ACC_RAD"].default,
        hover_radius_m: float = PARAM_DEFS["GDN_HOVER_RAD"].default,
        download_idle_s: float = 10.0,
        legacy_item_replies: bool = False,
    ) -> None:
        """``legacy_item_replies``: answer a plain MISSION_REQUEST with MISSION_ITEM (as PX4 does)
        rather than MISSION_ITEM_INT (the default; MAVLink deprecates both legacy messages)."""
        self.own = own
        self.home = home or Home()
        self.timeout_s = timeout_s
        self.max_retries = max_retries
        self.capacity = dict(DEFAULT_CAPACITY if capacity is None else capacity)
        self.acceptance_radius_m = acceptance_radius_m
        self.hover_radius_m = hover_radius_m
        self.download_idle_s = download_idle_s
        self.legacy_item_replies = legacy_item_replies
        self._stores: dict[int, tuple[WireItem, ...]] = {t: () for t in STORE_TYPES}
        self._mission: tuple[MissionItem, ...] = ()
        self._fence: tuple[FencePolygon | FenceCircle, ...] = ()
        self._rally: tuple[RallyPoint, ...] = ()
        self._upload: _Upload | None = None
        self._downloads: dict[tuple[Address, int], _Download] = {}
        self._last_accepted: tuple[Address, int, int] | None = None  # partner, type, count

    # --- what is stored ---------------------------------------------------------------------------
    def items(self, mission_type: int = MISSION) -> tuple[WireItem, ...]:
        """The store's items exactly as uploaded (or as built by ``load_mission``)."""
        return self._stores[mission_type]

    @property
    def mission(self) -> tuple[MissionItem, ...]:
        return self._mission

    @property
    def fence(self) -> tuple[FencePolygon | FenceCircle, ...]:
        """The fence zones (a ``SetGeofence`` effect gives them to the autopilot)."""
        return self._fence

    @property
    def rally(self) -> tuple[RallyPoint, ...]:
        """The rally points (a ``SetRallyPoints`` effect gives them to the autopilot)."""
        return self._rally

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    def load_mission(self, items: Sequence[MissionItem]) -> None:
        """Keep a mission set outside MAVLink (the caller sets the autopilot) so a GCS can download it."""
        self._stores[MISSION] = wire_items_from_mission(items, self.home)
        self._mission = tuple(items)

    # --- the protocol ----------------------------------------------------------------------------
    def handle(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        handler = self._HANDLERS.get(msg.get_type())
        if handler is None or not is_for(msg, self.own):
            return NOTHING
        return handler(self, msg, now_s)

    def tick(self, now_s: float) -> Outcome:
        """Time passes: re-request a late item, give up an upload, expire idle downloads."""
        self._downloads = {
            k: d for k, d in self._downloads.items() if now_s - d.active_s < self.download_idle_s
        }
        up = self._upload
        if up is None or now_s - up.requested_s < self.timeout_s:
            return NOTHING
        if up.retries >= self.max_retries:
            self._upload = None
            text = f"Mission upload timed out at item {up.next_seq}"
            return Outcome(
                (
                    statustext(mavlink.MAV_SEVERITY_WARNING, text),
                    mission_ack_message(
                        up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type
                    ),
                )
            )
        up.retries += 1
        return self._request_next(up, now_s)

    def _request_next(self, up: _Upload, now_s: float) -> Outcome:
        up.requested_s = now_s
        return Outcome((mission_request_int_message(up.partner, up.next_seq, up.mission_type),))

    def _on_count(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        partner, mission_type, count = sender_of(msg), msg.mission_type, msg.count
        if mission_type not in self._stores:
            return self._refuse(
                partner,
                mission_type,
                mavlink.MAV_MISSION_UNSUPPORTED,
                f"mission type {mission_type} not supported",
            )
        up = self._upload
        if up is not None and up.partner != partner:
            return _ack(partner, mavlink.MAV_MISSION_DENIED, mission_type)
        self._upload = None
        if count > self.capacity[mission_type]:
            return self._refuse(
                partner,
                mission_type,
                mavlink.MAV_MISSION_NO_SPACE,
                f"{count} items; room for {self.capacity[mission_type]}",
            )
        if count == 0:
            return self._commit(partner, mission_type, ())
        self._upload = _Upload(partner, mission_type, count)
        return self._request_next(self._upload, now_s)

    def _on_item(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        partner, up = sender_of(msg), self._upload
        mission_type = getattr(msg, "mission_type", MISSION)
        if up is None or up.partner != partner or up.mission_type != mission_type:
            if self._last_accepted == (partner, mission_type, msg.seq + 1):
                # our ACK was lost and the GCS sent its last item again
                return _ack(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)
            return NOTHING
        if msg.seq != up.next_seq:
            if 0 <= msg.seq < up.count:
                return self._request_next(up, now_s)  # a duplicate or out of order: ask again
            return self._fail(
                up,
                Rejection(
                    mavlink.MAV_MISSION_INVALID_SEQUENCE,
                    f"item {msg.seq} of a {up.count}-item upload",
                ),
            )
        item = wire_item(msg)
        rejection = (
            item if isinstance(item, Rejection) else check_item(item, up.items, up.count, self.home)
        )
        if rejection is not None:
            return self._fail(up, rejection)
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            return self._request_next(up, now_s)
        self._upload = None
        return self._commit(partner, mission_type, tuple(up.items))

    def _commit(self, partner: Address, mission_type: int, items: tuple[WireItem, ...]) -> Outcome:
        """Replace a store at once with a complete, checked list."""
        self._stores[mission_type] = items
        self._last_accepted = (partner, mission_type, len(items)) if items else None
        effects: tuple = ()
        warnings: tuple = ()
        if mission_type == MISSION:
            self._mission = tuple(
                to_mission_item(
                    it,
                    self.home,
                    acceptance_radius_m=self.acceptance_radius_m,
                    hover_radius_m=self.hover_radius_m,
                )
                for it in items
            )
            effects = (SetMission(self._mission),)
        elif mission_type == FENCE:
            self._fence, dropped = usable_zones(fence_zones(items, self.home))
            effects = (SetGeofence(self._fence),)
            warnings = tuple(
                statustext(mavlink.MAV_SEVERITY_CRITICAL, PX4_FENCE_WITHOUT_HOME_TEXT)
                for _ in dropped
            )
        else:
            self._rally = rally_points(items, self.home)
            effects = (SetRallyPoints(self._rally),)
        ack = mission_ack_message(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return Outcome((ack, *warnings), effects)

    def _fail(self, up: _Upload, rejection: Rejection) -> Outcome:
        self._upload = None
        return self._refuse(up.partner, up.mission_type, rejection.result, rejection.reason)

    @staticmethod
    def _refuse(partner: Address, mission_type: int, result: int, reason: str) -> Outcome:
        text = statustext(mavlink.MAV_SEVERITY_WARNING, f"Mission rejected: {reason}")
        return Outcome((text, mission_ack_message(partner, result, mission_type)))

    def _on_request_list(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        partner, mission_type = sender_of(msg), msg.mission_type
        if mission_type not in self._stores:
            return _ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
        if self._upload is not None and self._upload.partner == partner:
            self._upload = None  # the GCS gave up its upload; the store is unchanged
        items = self._stores[mission_type]
        self._downloads[(partner, mission_type)] = _Download(items, now_s)
        return Outcome((mission_count_message(partner, len(items), mission_type),))

    def _on_request(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        partner, mission_type = sender_of(msg), msg.mission_type
        if mission_type not in self._stores:
            return _ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
        download = self._downloads.get((partner, mission_type))
        if download is not None:
            download.active_s = now_s
        items = download.items if download is not None else self._stores[mission_type]
        if not 0 <= msg.seq < len(items):
            return _ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
        item = items[msg.seq]
        legacy = self.legacy_item_replies and msg.get_type() == "MISSION_REQUEST"
        return Outcome((item.to_legacy_message(partner) if legacy else item.to_message(partner),))

    def _on_ack(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        partner, mission_type = sender_of(msg), msg.mission_type
        self._downloads.pop((partner, mission_type), None)
        up = self._upload
        if up is not None and up.partner == partner and up.mission_type == mission_type:
            self._upload = None  # the GCS cancelled its upload
        return NOTHING

    def _on_clear_all(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        partner, mission_type = sender_of(msg), msg.mission_type
        if mission_type != ALL_TYPES and mission_type not in self._stores:
            return _ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
        cleared = STORE_TYPES if mission_type == ALL_TYPES else (mission_type,)
        up = self._upload
        if up is not None and up.partner == partner and up.mission_type in cleared:
            self._upload = None
        effects: list = []
        for t in cleared:
            self._stores[t] = ()
            if t == MISSION:
                self._mission = ()
                effects.append(SetMission(()))
            elif t == FENCE:
                self._fence = ()
                effects.append(SetGeofence(()))
            else:
                self._rally = ()
                effects.append(SetRallyPoints(()))
        self._last_accepted = None
        ack = mission_ack_message(partner, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return Outcome((ack,), tuple(effects))

    def _on_set_current(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        total = len(self._stores[MISSION])
        if not 0 <= msg.seq < total:
            text = f"No mission item {msg.seq} (mission has {total})"
            return Outcome((statustext(mavlink.MAV_SEVERITY_WARNING, text),))
        return Outcome((mission_current_message(msg.seq, total),), (SetCurrentItem(msg.seq),))

    _HANDLERS: ClassVar[dict] = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_ACK": _on_ack,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_SET_CURRENT": _on_set_current,
    }


__all__ = [
    "ALL_TYPES",
    "DEFAULT_CAPACITY",
    "FENCE",
    "MISSION",
    "RALLY",
    "FenceCircle",
    "FencePolygon",
    "MissionProtocol",
    "RallyPoint",
    "Rejection",
    "WireItem",
    "check_item",
    "fence_zones",
    "local_position",
    "mission_ack_message",
    "mission_count_message",
    "mission_current_for",
    "mission_current_message",
    "mission_item_reached_message",
    "mission_request_int_message",
    "rally_points",
    "to_mission_item",
    "wire_item",
    "wire_items_from_mission",
]
