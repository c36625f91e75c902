"""Geofence and rally points in the autopilot's own terms (local NED, metres): pure geometry.

A ground station uploads the zones with the MAVLink mission protocol's FENCE store and the rally
points with its RALLY store (the MAVLink shell converts them to these records). MAVLink's rules:

* The airship must be inside **every** inclusion zone of **one** inclusion group at least (a group
  is the ``group`` number the zones were uploaded with); with no inclusion zone there is no such
  constraint.
* It must be outside **every** exclusion zone.
* A zone is a closed set: its boundary belongs to it, so a point on an inclusion boundary is inside
  (allowed) and a point on an exclusion boundary is inside (a breach). Within ``BOUNDARY_EPS_M``
  of an edge counts as on it.

PX4's cylinder around home adds two limits (its GF_MAX_HOR_DIST and GF_MAX_VER_DIST parameters):
the horizontal distance from home and the height above home, each off when 0. Zones are
horizontal shapes, unlimited in height (MAVLink's fence items carry no altitude).

Polygons may be concave and given in either winding; the point-in-polygon test is the even-odd
crossing rule (W. R. Franklin's PNPOLY) after an on-the-boundary test. A self-intersecting polygon
therefore has the even-odd interior. Everything here is pure: no pymavlink, no clock.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

BOUNDARY_EPS_M = 1e-6  # closer than this to an edge is on it


@dataclass(frozen=True, slots=True)
class FencePolygon:
    inclusion: bool
    group: int  # inclusion group (MAVLink: inside all zones of one group, one group at least)
    vertices_ne_m: tuple[tuple[float, float], ...]


@dataclass(frozen=True, slots=True)
class FenceCircle:
    inclusion: bool
    group: int
    centre_ne_m: tuple[float, float]
    radius_m: float


FenceZone = FencePolygon | FenceCircle


@dataclass(frozen=True, slots=True)
class RallyPoint:
    """A safe place to return to, local NED from home (``down_m`` NaN: no height given)."""

    north_m: float
    east_m: float
    down_m: float


class FenceAction(enum.IntEnum):
    """What a breach does: PX4's GF_ACTION values (4, flight termination, is not offered)."""

    NONE = 0
    WARNING = 1
    HOLD = 2
    RETURN = 3
    LAND = 5


class BreachKind(enum.Enum):
    """Which rule a position breaks; the value is the words a ground station shows."""

    INCLUSION = "outside the fence"
    EXCLUSION = "in an exclusion zone"
    MAX_DISTANCE = "too far from home"
    MAX_HEIGHT = "too high"


@dataclass(frozen=True, slots=True)
class Breach:
    kind: BreachKind
    zone: int = -1  # index of the zone broken (an exclusion zone), -1 for the others


@dataclass(frozen=True, slots=True)
class FenceStatus:
    """What the autopilot knows of its fence: the present breach, how many began, when the last did."""

    breach: Breach | None = None
    breach_count: int = 0
    last_breach_t_s: float = math.nan  # sim time the last breach began


# --- geometry -------------------------------------------------------------------------------------


def distance_to_segment_m(
    p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]
) -> float:
    """Distance from ``p`` to the segment ``a``-``b`` (a point if a == b)."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2
    t = min(1.0, max(0.0, t))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def on_polygon_boundary(p: tuple[float, float], vertices: Sequence[tuple[float, float]]) -> bool:
    n = len(vertices)
    return any(
        distance_to_segment_m(p, vertices[i], vertices[(i + 1) % n]) <= BOUNDARY_EPS_M
        for i in range(n)
    )


def point_in_polygon(p: tuple[float, float], vertices: Sequence[tuple[float, float]]) -> bool:
    """True if ``p`` is inside the polygon or on its boundary (even-odd rule, any winding)."""
    if len(vertices) < 3:
        return False
    if on_polygon_boundary(p, vertices):
        return True
    x, y = p
    inside = False
    j = len(vertices) - 1
    for i in range(len(vertices)):
        xi, yi = vertices[i]
        xj, yj = vertices[j]
        # the edge straddles the horizontal line through p (half-open: a vertex counts once)
        if (yi > y) != (yj > y):
            x_cross = xi + (y - yi) * (xj - xi) / (yj - yi)
            if x < x_cross:
                inside = not inside
        j = i
    return inside


def point_in_zone(p: tuple[float, float], zone: FenceZone) -> bool:
    """True if ``p`` (north, east) is inside the zone or on its boundary."""
    if isinstance(zone, FenceCircle):
        c = zone.centre_ne_m
        return math.hypot(p[0] - c[0], p[1] - c[1]) <= zone.radius_m + BOUNDARY_EPS_M
    return point_in_polygon(p, zone.vertices_ne_m)


def is_empty_zone(zone: FenceZone) -> bool:
    """A zone no point is inside of: a circle of radius 0 (or a polygon whose vertices coincide).

    MAVSDK-Python's geofence example sends an inclusion circle of radius 0 at 0, 0 as "no circle".
    PX4 stores such an item as it comes (mavlink_mission.cpp takes param1 as the radius unchecked)
    and, building its fence, drops every zone home does not satisfy ("Geofence invalid, doesn't
    contain Home position", navigator/geofence.cpp, checkHomeRequirementsForGeofence); its circle
    test is strict (``d^2 < r^2``), so a radius-0 circle contains nothing and is always dropped.
    The shell does the same with empty zones (`usable_zones`)."""
    if isinstance(zone, FenceCircle):
        return zone.radius_m <= 0.0
    first = zone.vertices_ne_m[0]
    return all(math.dist(first, v) <= BOUNDARY_EPS_M for v in zone.vertices_ne_m)


def usable_zones(zones: Sequence[FenceZone]) -> tuple[tuple[FenceZone, ...], tuple[FenceZone, ...]]:
    """(the zones the autopilot enforces, the empty ones it drops, as PX4 drops them)."""
    kept = tuple(z for z in zones if not is_empty_zone(z))
    return kept, tuple(z for z in zones if is_empty_zone(z))


def fence_breach(
    zones: Sequence[FenceZone],
    p_ned_m: tuple[float, float, float],
    max_distance_m: float = 0.0,
    max_height_m: float = 0.0,
) -> Breach | None:
    """The first rule ``p_ned_m`` breaks (None if none): exclusion zones, then the inclusion
    groups, then the distance and height limits around home (each off when 0)."""
    p = (p_ned_m[0], p_ned_m[1])
    for k, zone in enumerate(zones):
        if not zone.inclusion and point_in_zone(p, zone):
            return Breach(BreachKind.EXCLUSION, k)
    groups: dict[int, bool] = {}
    for zone in zones:
        if zone.inclusion:
            groups[zone.group] = groups.get(zone.group, True) and point_in_zone(p, zone)
    if groups and not any(groups.values()):
        return Breach(BreachKind.INCLUSION)
    if max_distance_m > 0.0 and math.hypot(*p) > max_distance_m:
        return Breach(BreachKind.MAX_DISTANCE)
    if max_height_m > 0.0 and -p_ned_m[2] > max_height_m:
        return Breach(BreachKind.MAX_HEIGHT)
    return None


# --- where RETURN goes ----------------------------------------------------------------------------

RTL_NEAREST_SAFE_POINT = 0  # RTL_TYPE 0: the nearest of home and the rally points (PX4's type 0)
RTL_NEAREST_RALLY_POINT = 1  # RTL_TYPE 1: the nearest rally point, home if there is none


def return_destination(
    rally_points: Sequence[RallyPoint], p_ne_m: tuple[float, float], rtl_type: int
) -> RallyPoint | None:
    """Where RETURN flies from ``p_ne_m``: a rally point, or None for home (0, 0).

    Nearest is horizontal distance; a tie goes to home, then to the rally point uploaded first.
    """
    if not rally_points:
        return None

    def distance(r: RallyPoint) -> float:
        return math.hypot(r.north_m - p_ne_m[0], r.east_m - p_ne_m[1])

    nearest = min(rally_points, key=distance)  # min keeps the first of equals
    if rtl_type == RTL_NEAREST_SAFE_POINT and math.hypot(*p_ne_m) <= distance(nearest):
        return None
    return nearest


__all__ = [
    "BOUNDARY_EPS_M",
    "RTL_NEAREST_RALLY_POINT",
    "RTL_NEAREST_SAFE_POINT",
    "Breach",
    "BreachKind",
    "FenceAction",
    "FenceCircle",
    "FencePolygon",
    "FenceStatus",
    "FenceZone",
    "RallyPoint",
    "distance_to_segment_m",
    "fence_breach",
    "on_polygon_boundary",
    "point_in_polygon",
    "point_in_zone",
    "return_destination",
]
