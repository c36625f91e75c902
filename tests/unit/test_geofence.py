"""Geofence geometry against hand-worked cases: polygons (convex, concave, either winding, rays
through vertices), circles, MAVLink's inclusion groups, exclusion zones, PX4's limits around home,
and where RETURN goes."""

from __future__ import annotations

import math

import pytest

from autopilot.geofence import (
    BOUNDARY_EPS_M,
    RTL_NEAREST_RALLY_POINT,
    RTL_NEAREST_SAFE_POINT,
    Breach,
    BreachKind,
    FenceCircle,
    FencePolygon,
    RallyPoint,
    distance_to_segment_m,
    fence_breach,
    point_in_polygon,
    point_in_zone,
    return_destination,
)

SQUARE = ((0.0, 0.0), (0.0, 10.0), (10.0, 10.0), (10.0, 0.0))
# A "C": the 30 m square less the notch north 10..30, east 10..20, open to the north:
#   (0,0)-(0,30)-(30,30)-(30,20)-(10,20)-(10,10)-(30,10)-(30,0), as (north, east)
C_SHAPE = (
    (0.0, 0.0),
    (0.0, 30.0),
    (30.0, 30.0),
    (30.0, 20.0),
    (10.0, 20.0),
    (10.0, 10.0),
    (30.0, 10.0),
    (30.0, 0.0),
)
DIAMOND = ((0.0, 5.0), (5.0, 10.0), (10.0, 5.0), (5.0, 0.0))


def circle(n, e, r, inclusion=True, group=0):
    return FenceCircle(inclusion, group, (n, e), r)


def polygon(vertices, inclusion=True, group=0):
    return FencePolygon(inclusion, group, tuple(vertices))


# --- distance to a segment ------------------------------------------------------------------------


def test_distance_to_segment_perpendicular_endpoint_and_degenerate():
    assert distance_to_segment_m((3.0, 4.0), (0.0, 0.0), (0.0, 10.0)) == pytest.approx(3.0)
    assert distance_to_segment_m((-3.0, -4.0), (0.0, 0.0), (0.0, 10.0)) == pytest.approx(5.0)
    assert distance_to_segment_m((3.0, 4.0), (0.0, 0.0), (0.0, 0.0)) == pytest.approx(5.0)


# --- polygons -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("p", "inside"),
    [
        ((5.0, 5.0), True),
        ((15.0, 5.0), False),
        ((-0.1, 5.0), False),
        ((5.0, 10.0 + 1e-3), False),
        ((10.0, 5.0), True),  # on an edge: the boundary belongs to the zone
        ((0.0, 0.0), True),  # on a vertex
        ((10.0, 10.0 + 0.5 * BOUNDARY_EPS_M), True),  # within the boundary tolerance
    ],
    ids=["centre", "north of it", "south of it", "just east", "edge", "vertex", "tolerance"],
)
def test_square(p, inside):
    assert point_in_polygon(p, SQUARE) is inside
    assert point_in_polygon(p, SQUARE[::-1]) is inside  # the winding does not matter


@pytest.mark.parametrize(
    ("p", "inside"),
    [
        ((5.0, 15.0), True),  # the back of the C
        ((20.0, 5.0), True),  # its lower arm
        ((20.0, 25.0), True),  # its upper arm
        ((20.0, 15.0), False),  # in the notch: outside, though inside the bounding box
        ((10.0, 15.0), True),  # on the notch's bottom edge
        ((35.0, 15.0), False),
    ],
    ids=["back", "lower arm", "upper arm", "notch", "notch edge", "beyond"],
)
def test_concave_polygon(p, inside):
    assert point_in_polygon(p, C_SHAPE) is inside
    assert point_in_polygon(p, C_SHAPE[::-1]) is inside


@pytest.mark.parametrize(
    ("p", "inside"),
    [((5.0, 5.0), True), ((-5.0, 5.0), False), ((15.0, 5.0), False), ((5.0, -1.0), False)],
    ids=["centre", "ray through both side vertices", "beyond them", "below the bottom vertex"],
)
def test_rays_through_vertices_count_once(p, inside):
    # the horizontal line through the diamond's centre passes through two of its vertices
    assert point_in_polygon(p, DIAMOND) is inside


def test_degenerate_polygons_contain_nothing():
    assert not point_in_polygon((0.0, 0.0), ())
    assert not point_in_polygon((0.0, 0.0), ((0.0, 0.0), (1.0, 1.0)))


# --- circles --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("p", "inside"),
    [
        ((100.0, 29.9), True),
        ((100.0, 30.0), True),  # on the circle
        ((124.0, 18.0), True),  # 24, 18 from the centre: 30 m, a 3-4-5 triangle, on the circle
        ((100.0, 30.01), False),
        ((0.0, 0.0), False),
    ],
)
def test_circle(p, inside):
    assert point_in_zone(p, circle(100.0, 0.0, 30.0)) is inside


# --- the rules together ---------------------------------------------------------------------------


def test_no_fence_no_breach():
    assert fence_breach((), (1e4, -1e4, -5000.0)) is None


def test_inclusion_zone():
    zones = (polygon(SQUARE),)
    assert fence_breach(zones, (5.0, 5.0, -100.0)) is None
    assert fence_breach(zones, (5.0, 11.0, -100.0)) == Breach(BreachKind.INCLUSION)


def test_inside_all_zones_of_one_group_at_least():
    # group 1: two circles 10 m apart, radius 8 (they overlap between east 2 and east 8);
    # group 2: a circle far away
    zones = (
        circle(0.0, 0.0, 8.0, group=1),
        circle(0.0, 10.0, 8.0, group=1),
        circle(500.0, 0.0, 20.0, group=2),
    )
    assert fence_breach(zones, (0.0, 5.0, -50.0)) is None  # in both circles of group 1
    assert fence_breach(zones, (0.0, -5.0, -50.0)) == Breach(BreachKind.INCLUSION)  # only one
    assert fence_breach(zones, (505.0, 0.0, -50.0)) is None  # in all (one) of group 2


def test_exclusion_zone_inside_an_inclusion_zone():
    zones = (polygon(C_SHAPE), circle(20.0, 5.0, 3.0, inclusion=False))
    assert fence_breach(zones, (5.0, 15.0, -80.0)) is None
    assert fence_breach(zones, (20.0, 6.0, -80.0)) == Breach(BreachKind.EXCLUSION, 1)
    assert fence_breach(zones, (20.0, 15.0, -80.0)) == Breach(BreachKind.INCLUSION)  # the notch


def test_exclusion_polygon_boundary_is_a_breach():
    zones = (polygon(SQUARE, inclusion=False),)
    assert fence_breach(zones, (10.0, 5.0, -10.0)) == Breach(BreachKind.EXCLUSION, 0)
    assert fence_breach(zones, (10.1, 5.0, -10.0)) is None


def test_limits_around_home():
    p = (30.0, 40.0, -120.0)  # 50 m from home, 120 m up
    assert fence_breach((), p, max_distance_m=50.0) is None  # on the limit is allowed
    assert fence_breach((), p, max_distance_m=49.9) == Breach(BreachKind.MAX_DISTANCE)
    assert fence_breach((), p, max_height_m=100.0) == Breach(BreachKind.MAX_HEIGHT)
    assert fence_breach((), p, max_distance_m=0.0, max_height_m=0.0) is None  # 0: off


# --- where RETURN goes ----------------------------------------------------------------------------

A = RallyPoint(300.0, 0.0, -80.0)
B = RallyPoint(0.0, -100.0, -60.0)


def test_no_rally_point_returns_home():
    for rtl_type in (RTL_NEAREST_SAFE_POINT, RTL_NEAREST_RALLY_POINT):
        assert return_destination((), (500.0, 500.0), rtl_type) is None


@pytest.mark.parametrize(
    ("p", "rtl_type", "expected"),
    [
        ((0.0, -150.0), RTL_NEAREST_RALLY_POINT, B),  # B is 50 m away, A 335 m
        ((0.0, -150.0), RTL_NEAREST_SAFE_POINT, B),  # home is 150 m away
        ((10.0, 10.0), RTL_NEAREST_RALLY_POINT, B),  # B 110.5 m, A 290.2 m; home not a choice
        ((10.0, 10.0), RTL_NEAREST_SAFE_POINT, None),  # home 14.1 m
        ((250.0, 0.0), RTL_NEAREST_SAFE_POINT, A),
    ],
)
def test_nearest_destination(p, rtl_type, expected):
    assert return_destination((A, B), p, rtl_type) == expected


def test_ties_go_to_home_then_to_the_first_uploaded():
    east, west = RallyPoint(0.0, 100.0, -50.0), RallyPoint(0.0, -100.0, -50.0)
    assert return_destination((east, west), (0.0, 0.0), RTL_NEAREST_RALLY_POINT) == east
    assert return_destination((west, east), (0.0, 0.0), RTL_NEAREST_RALLY_POINT) == west
    here = RallyPoint(50.0, 0.0, -50.0)
    p = (25.0, math.sqrt(50.0**2 - 25.0**2))  # 50 m from home and 50 m from the rally point
    assert return_destination((here,), p, RTL_NEAREST_SAFE_POINT) is None


def test_the_geometry_is_pure():
    import subprocess
    import sys

    code = "import sys, autopilot.geofence; print(sorted({'pymavlink', 'zenoh', 'asyncio'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_radius_0_circle_is_empty_and_dropped_as_px4_drops_it():
    from autopilot.geofence import is_empty_zone, usable_zones

    placeholder = FenceCircle(True, 0, (0.0, 0.0), 0.0)
    square = FencePolygon(True, 0, ((-10.0, -10.0), (-10.0, 10.0), (10.0, 10.0), (10.0, -10.0)))
    assert is_empty_zone(placeholder) and not is_empty_zone(square)
    assert is_empty_zone(FencePolygon(False, 0, ((5.0, 5.0),) * 3))
    assert usable_zones((square, placeholder)) == ((square,), (placeholder,))
