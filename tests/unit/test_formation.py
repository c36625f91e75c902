"""Formation geometry (swarm/formation.py): slots, chains, shapes, yaw, re-forming after a loss.

Positions are checked against hand values in guidance.slot_position's convention (zeta_d = 0
straight behind, positive to the leader's left), and every shape for N = 1, 2, 3, 7, 10 against
the invariants: one slot per follower, each at the spacing from its own leader, no two members
closer than the spacing, chains that end at the formation leader.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from autopilot.guidance import slot_position
from swarm.formation import (
    OBLIQUE_ANGLE_RAD,
    V_HALF_ANGLE_RAD,
    Shape,
    Slot,
    formation_leader,
    formation_slots,
    parse_shape,
    slot_positions,
)

S = 30.0  # spacing (m)
SIZES = (1, 2, 3, 7, 10)
C30, S30 = math.cos(math.radians(30.0)), 0.5


def _ids(n: int) -> list[int]:
    return [10 + 3 * k for k in range(n)]  # not 1..n, and not contiguous


def _chain_depth(slots: dict[int, Slot], k: int, leader: int) -> int:
    depth = 0
    while k != leader:
        k = slots[k].leader_sysid
        depth += 1
        assert depth <= len(slots), "chain loops"
    return depth


# --- parse_shape and the enum --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "shape"),
    [
        ("v", Shape.V),
        ("V", Shape.V),
        ("line", Shape.LINE),
        (" Column ", Shape.COLUMN),
        ("OBLIQUE", Shape.OBLIQUE),
        ("hexagon", Shape.HEXAGON),
    ],
)
def test_parse_shape_accepts_names_in_any_case(text, shape):
    assert parse_shape(text) is shape


def test_parse_shape_refuses_unknown_names_listing_the_choices():
    with pytest.raises(ValueError, match="v, line, column, oblique, hexagon"):
        parse_shape("diamond")


def test_shape_order_is_the_swm_shape_parameter_order():
    # SWM_SHAPE (autopilot/params.py, docs/parameters.md): 0 V, 1 line, 2 column, 3 oblique, 4 hex
    assert list(Shape) == [Shape.V, Shape.LINE, Shape.COLUMN, Shape.OBLIQUE, Shape.HEXAGON]


# --- invariants over every shape and size ---------------------------------------------------------


@pytest.mark.parametrize("shape", list(Shape))
@pytest.mark.parametrize("n", SIZES)
def test_every_follower_has_one_slot_at_the_spacing_from_its_own_leader(shape, n):
    ids = _ids(n)
    slots = formation_slots(shape, ids, S)
    assert set(slots) == set(ids[1:])  # the formation leader (lowest id) has none
    pos = slot_positions(shape, ids, S, (100.0, -50.0), 0.3)
    assert set(pos) == set(ids)
    assert pos[ids[0]] == (100.0, -50.0)
    for k, slot in slots.items():
        assert slot.leader_sysid in ids and slot.leader_sysid != k
        assert slot.rho_d_m == pytest.approx(S)
        assert -math.pi <= slot.zeta_d_rad <= math.pi
        # the chain is resolved: the slot sits at the spacing from its own leader's slot
        assert math.dist(pos[k], pos[slot.leader_sysid]) == pytest.approx(S)
        _chain_depth(slots, k, ids[0])


@pytest.mark.parametrize("shape", list(Shape))
@pytest.mark.parametrize("n", SIZES)
def test_slots_are_distinct_and_never_closer_than_the_spacing(shape, n):
    pos = slot_positions(shape, _ids(n), S, (0.0, 0.0), -1.1)
    for a, b in itertools.combinations(pos.values(), 2):
        assert math.dist(a, b) >= S - 1e-9


@pytest.mark.parametrize("shape", list(Shape))
def test_positions_turn_with_the_leader_yaw(shape):
    ids = _ids(10)
    leader = (40.0, 25.0)
    at_north = slot_positions(shape, ids, S, leader, 0.0)
    for yaw in (0.7, math.pi / 2, -2.5):
        turned = slot_positions(shape, ids, S, leader, yaw)
        c, s = math.cos(yaw), math.sin(yaw)
        for k in ids:
            f, r = at_north[k][0] - leader[0], at_north[k][1] - leader[1]  # forward, right
            expect = (leader[0] + f * c - r * s, leader[1] + f * s + r * c)
            assert turned[k] == pytest.approx(expect, abs=1e-9)


def test_empty_and_single_member_formations():
    for shape in Shape:
        assert formation_slots(shape, [], S) == {}
        assert formation_slots(shape, [7], S) == {}
        assert slot_positions(shape, [], S, (0.0, 0.0), 0.0) == {}
        assert slot_positions(shape, [7], S, (1.0, 2.0), 0.4) == {7: (1.0, 2.0)}


def test_members_are_taken_in_ascending_id_order_once():
    slots = formation_slots(Shape.COLUMN, [9, 2, 5, 2, 9], S)
    assert slots == {5: Slot(2, S, 0.0), 9: Slot(5, S, 0.0)}
    assert formation_leader([9, 2, 5]) == 2
    with pytest.raises(ValueError, match="at least one"):
        formation_leader([])


@pytest.mark.parametrize("spacing", [0.0, -5.0, math.nan, math.inf])
def test_spacing_must_be_positive_and_finite(spacing):
    with pytest.raises(ValueError, match="spacing_m"):
        formation_slots(Shape.V, [1, 2, 3], spacing)


# --- hand values per shape (leader at the origin heading north: left is west, -east) --------------


def _rel(shape: Shape, n: int, yaw: float = 0.0) -> dict[int, tuple[float, float]]:
    return slot_positions(shape, list(range(1, n + 1)), S, (0.0, 0.0), yaw)


def test_column_is_in_trail_each_behind_the_one_ahead():
    slots = formation_slots(Shape.COLUMN, [1, 2, 3, 4], S)
    assert slots == {2: Slot(1, S, 0.0), 3: Slot(2, S, 0.0), 4: Slot(3, S, 0.0)}
    pos = _rel(Shape.COLUMN, 4)
    for k in (2, 3, 4):
        assert pos[k] == pytest.approx((-S * (k - 1), 0.0))


def test_v_arms_alternate_left_and_right_each_chained_to_the_one_ahead():
    slots = formation_slots(Shape.V, [1, 2, 3, 4, 5], S)
    assert slots[2] == Slot(1, S, V_HALF_ANGLE_RAD)  # left arm
    assert slots[3] == Slot(1, S, -V_HALF_ANGLE_RAD)  # right arm
    assert slots[4] == Slot(2, S, V_HALF_ANGLE_RAD)
    assert slots[5] == Slot(3, S, -V_HALF_ANGLE_RAD)
    pos = _rel(Shape.V, 5)
    assert pos[2] == pytest.approx((-S * C30, -S * S30))
    assert pos[3] == pytest.approx((-S * C30, S * S30))
    assert pos[4] == pytest.approx((-2 * S * C30, -2 * S * S30))
    assert pos[5] == pytest.approx((-2 * S * C30, 2 * S * S30))
    # the paper's three-airship V: an equilateral triangle
    assert math.dist(pos[2], pos[3]) == pytest.approx(S)


def test_line_abreast_is_chained_sideways():
    slots = formation_slots(Shape.LINE, [1, 2, 3, 4, 5], S)
    assert slots[4].leader_sysid == 2 and slots[5].leader_sysid == 3
    pos = _rel(Shape.LINE, 5)
    assert pos[2] == pytest.approx((0.0, -S), abs=1e-9)
    assert pos[3] == pytest.approx((0.0, S), abs=1e-9)
    assert pos[4] == pytest.approx((0.0, -2 * S), abs=1e-9)
    assert pos[5] == pytest.approx((0.0, 2 * S), abs=1e-9)
    # heading east, the leader's left is north
    east = _rel(Shape.LINE, 3, math.pi / 2)
    assert east[2] == pytest.approx((S, 0.0), abs=1e-9)


def test_oblique_is_one_echelon_back_and_to_the_right():
    pos = _rel(Shape.OBLIQUE, 4)
    step = (-S * math.cos(OBLIQUE_ANGLE_RAD), S * math.sin(OBLIQUE_ANGLE_RAD))
    for k in (2, 3, 4):
        assert pos[k] == pytest.approx(((k - 1) * step[0], (k - 1) * step[1]))
    assert formation_slots(Shape.OBLIQUE, [1, 2, 3], S)[3].leader_sysid == 2


def test_hexagon_ring_one_surrounds_the_leader_filled_from_behind():
    slots = formation_slots(Shape.HEXAGON, list(range(1, 8)), S)
    assert all(s.leader_sysid == 1 for s in slots.values())
    zeta_deg = [round(math.degrees(slots[k].zeta_d_rad)) for k in range(2, 8)]
    assert zeta_deg == [30, -30, 90, -90, 150, -150]  # behind first, left before right
    pos = _rel(Shape.HEXAGON, 7)
    bearings = sorted(math.degrees(math.atan2(p[1], p[0])) % 360.0 for p in list(pos.values())[1:])
    assert bearings == pytest.approx([30.0, 90.0, 150.0, 210.0, 270.0, 330.0], abs=1e-9)
    assert all(math.hypot(*pos[k]) == pytest.approx(S) for k in range(2, 8))
    assert pos[6][0] > 0.0 and pos[7][0] > 0.0  # zeta_d near pi: ahead of the leader
    # three members: a symmetric triangle behind the leader
    three = _rel(Shape.HEXAGON, 3)
    assert three[2] == pytest.approx((-S * C30, -S * S30))
    assert three[3] == pytest.approx((-S * C30, S * S30))


def test_hexagon_ring_two_is_the_lattice_at_two_spacings_chained_to_ring_one():
    n = 19  # the leader, ring 1 (6) and ring 2 (12)
    ids = list(range(1, n + 1))
    slots = formation_slots(Shape.HEXAGON, ids, S)
    pos = _rel(Shape.HEXAGON, n)
    ring2 = ids[7:]
    radii = sorted(round(math.hypot(*pos[k]) / S, 6) for k in ring2)
    assert radii == [round(math.sqrt(3.0), 6)] * 6 + [2.0] * 6  # edge points, then corners
    for k in ring2:
        assert 2 <= slots[k].leader_sysid <= 7  # kept on a ring-1 member
        assert _chain_depth(slots, k, 1) == 2
    assert pos[8] == pytest.approx((-S * math.sqrt(3.0), 0.0), abs=1e-9)  # first: straight behind
    # ring 3 starts once ring 2 is full; its members chain back through ring 2
    slots22 = formation_slots(Shape.HEXAGON, list(range(1, 23)), S)
    assert all(_chain_depth(slots22, k, 1) == 3 for k in range(20, 23))


def test_slot_positions_use_guidance_slot_position():
    ids = [4, 8, 15]
    slots = formation_slots(Shape.V, ids, S)
    pos = slot_positions(Shape.V, ids, S, (12.0, -7.0), 2.0)
    for k in (8, 15):
        s = slots[k]
        assert pos[k] == slot_position(pos[s.leader_sysid], 2.0, s.rho_d_m, s.zeta_d_rad)


# --- re-forming after a loss ----------------------------------------------------------------------


@pytest.mark.parametrize("shape", list(Shape))
def test_losing_the_leader_makes_the_next_lowest_id_lead(shape):
    ids = [3, 5, 7, 9, 11, 13, 17]
    before = formation_slots(shape, ids, S)
    assert 3 not in before
    survivors = [k for k in ids if k != 3]
    after = formation_slots(shape, survivors, S)
    assert formation_leader(survivors) == 5
    assert set(after) == set(survivors) - {5}
    for slot in after.values():
        assert slot.leader_sysid in survivors
    pos = slot_positions(shape, survivors, S, (0.0, 0.0), 1.0)
    assert pos[5] == (0.0, 0.0)
    for a, b in itertools.combinations(pos.values(), 2):
        assert math.dist(a, b) >= S - 1e-9


def test_losing_a_member_in_a_chain_closes_the_chain():
    after = formation_slots(Shape.COLUMN, [1, 3, 4], S)  # 2 was lost
    assert after == {3: Slot(1, S, 0.0), 4: Slot(3, S, 0.0)}
    v = formation_slots(Shape.V, [1, 2, 4, 5], S)  # 3 (right arm, first) lost: 4 takes its place
    assert v[4] == Slot(1, S, -V_HALF_ANGLE_RAD)


# --- the way a formation faces -----------------------------------------------------------------


def test_the_formation_frame_starts_at_the_leaders_yaw_and_holds_while_it_is_slow():
    from swarm.formation import CourseFilter

    f = CourseFilter()
    assert f.update((0.0, 2.0), yaw_rad=0.3, dt_s=0.1) == pytest.approx(0.3)  # drifting at 2 m/s
    for _ in range(100):
        f.update((0.0, 2.0), 0.3, 0.1)  # 10 s more below COURSE_MIN_SPEED_MPS: held
    assert f.angle_rad == pytest.approx(0.3)


def test_the_formation_frame_given_a_start_starts_there_whatever_the_nose():
    from swarm.formation import COURSE_RATE_MAX_RADPS, CourseFilter

    f = CourseFilter(start_rad=1.2)  # the way to the leader's goal
    assert f.update((0.0, 1.0), yaw_rad=-1.5, dt_s=0.1) == pytest.approx(1.2)  # nose in the wind
    for _ in range(100):
        f.update((0.0, 1.0), -1.5, 0.1)  # slow: held there, not at the nose
    assert f.angle_rad == pytest.approx(1.2)
    # a leader already under way (a new one taking over in flight) gives its nose, as before,
    # and the frame turns from there toward its course (north) at the rate limit
    under_way = CourseFilter(start_rad=1.2).update((6.0, 0.0), yaw_rad=0.1, dt_s=0.1)
    assert under_way == pytest.approx(0.1 - COURSE_RATE_MAX_RADPS * 0.1)


def test_the_formation_frame_turns_to_the_course_no_faster_than_its_rate_limit():
    from swarm.formation import COURSE_RATE_MAX_RADPS, CourseFilter

    f = CourseFilter()
    f.update((7.0, 0.0), yaw_rad=0.0, dt_s=0.1)  # flying north
    quarter_s = (math.pi / 2) / COURSE_RATE_MAX_RADPS  # 90 deg at the rate limit
    steps_n = round(10 * (quarter_s + 15.0))
    angles = [f.update((0.0, 7.0), 0.0, 0.1) for _ in range(steps_n)]  # turned east at once
    steps = np.diff([0.0, *angles])
    assert steps.max() <= COURSE_RATE_MAX_RADPS * 0.1 + 1e-12
    assert angles[-1] == pytest.approx(math.pi / 2, abs=1e-4)  # there 15 s after the least time
    assert angles[round(10 * quarter_s) - 5] < math.pi / 2 - 1e-3  # not before it


def test_the_formation_frame_is_the_course_not_the_crabbed_nose():
    from swarm.formation import CourseFilter

    f = CourseFilter()
    for _ in range(100):  # flying north over the ground, nose 25 deg into a wind from the west
        angle = f.update((7.0, 0.0), yaw_rad=math.radians(-25.0), dt_s=0.1)
    assert angle == pytest.approx(0.0, abs=1e-3)


def test_only_a_hexagon_of_full_rings_looks_the_same_turned_by_60_degrees():
    from swarm.formation import frame_symmetry_rad

    for members in (7, 19, 37):  # the leader and rings of 6, 6 + 12, 6 + 12 + 18
        assert frame_symmetry_rad(Shape.HEXAGON, members) == pytest.approx(math.pi / 3)
    for members in (1, 2, 6, 8, 18):  # partial rings are filled from behind: they have a front
        assert frame_symmetry_rad(Shape.HEXAGON, members) == math.tau
    for shape in (Shape.V, Shape.LINE, Shape.COLUMN, Shape.OBLIQUE):
        assert frame_symmetry_rad(shape, 7) == math.tau
    # and the claim itself: the full hexagon's slots turned by 60 deg are the same points
    ids = list(range(1, 20))
    for yaw in (0.0, 0.4):
        a = slot_positions(Shape.HEXAGON, ids, S, (0.0, 0.0), yaw)
        b = slot_positions(Shape.HEXAGON, ids, S, (0.0, 0.0), yaw + math.pi / 3)
        pa = sorted((round(n, 6), round(e, 6)) for n, e in a.values())
        pb = sorted((round(n, 6), round(e, 6)) for n, e in b.values())
        assert pa == pb


def test_a_full_hexagon_turns_its_frame_only_to_the_course_modulo_60_degrees():
    """Flying north, then any new course: the frame ends at the course modulo 60 deg, never more
    than 60 deg from north (a reversal not at all), at the rate limit; without the symmetry it
    goes all the way round to the course."""
    from swarm.formation import COURSE_RATE_MAX_RADPS, CourseFilter

    for course_deg in (180.0, 100.0, -150.0, 25.0, -95.0):
        f = CourseFilter()
        f.update((7.0, 0.0), yaw_rad=0.0, dt_s=0.1, symmetry_rad=math.pi / 3)  # north
        c = math.radians(course_deg)
        v = (7.0 * math.cos(c), 7.0 * math.sin(c))
        angles = [f.update(v, 0.0, 0.1, symmetry_rad=math.pi / 3) for _ in range(800)]
        assert np.abs(np.diff(angles)).max() <= COURSE_RATE_MAX_RADPS * 0.1 + 1e-12
        assert math.remainder(angles[-1] - c, math.pi / 3) == pytest.approx(0.0, abs=1e-4)
        assert abs(angles[-1]) <= math.pi / 3 + 1e-9
        if course_deg == 180.0:
            assert angles[-1] == pytest.approx(0.0, abs=1e-9)
        # without the symmetry the frame goes all the way to the course
        g = CourseFilter()
        g.update((7.0, 0.0), yaw_rad=0.0, dt_s=0.1)
        for _ in range(1000):
            last = g.update(v, 0.0, 0.1)
        assert math.remainder(last - c, math.tau) == pytest.approx(0.0, abs=1e-4)
