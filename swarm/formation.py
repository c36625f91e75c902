"""Leader/follower formation geometry (the paper's "Formation Flight"): which member each
follower keeps station on, and where.

A follower's `Slot` is the paper's (rho_d, zeta_d) relative to ITS leader, in
`autopilot.guidance.slot_position`'s convention::

    slot = leader - rho_d [cos(psi + zeta_d), sin(psi + zeta_d)]       (NED, psi the leader's yaw)

so zeta_d = 0 is straight behind, zeta_d = +pi/2 abeam on the leader's left, -pi/2 abeam on its
right, and zeta_d = pi straight ahead. The paper composes larger formations from its two-airship
configurations (column, line, oblique), so a follower's leader may itself be a follower: the V's
arms, the column, the line and the echelon are chains, each airship keeping station on its
neighbour toward the formation leader, and every slot is ``spacing_m`` from its own leader.

Members are taken by ascending system id (duplicates once); the first is the formation leader and
has no entry in `formation_slots`. The others are laid out in that order:

* `Shape.COLUMN` (in trail): each follows the one before it, straight behind (zeta_d = 0).
* `Shape.V`: two arms, alternating left (odd followers: 1st, 3rd, ...) and right; each follows the
  one ahead of it on its arm at ``zeta_d = +-V_HALF_ANGLE_RAD`` (30 deg), so the paper's
  three-airship V is an equilateral triangle and the two arms' k-th members are k spacings apart.
* `Shape.LINE` (abreast): chained sideways, alternating left and right, each abeam of its
  neighbour toward the leader (zeta_d = +-pi/2).
* `Shape.OBLIQUE` (echelon): one chain back and to the right, ``zeta_d = -OBLIQUE_ANGLE_RAD``
  (45 deg).
* `Shape.HEXAGON`: the leader at the centre of a hexagonal lattice of pitch ``spacing_m``: ring 1
  holds 6 slots at the spacing, ring 2 the 12 of the hexagon of corner radius 2 spacings (corners
  at 2 spacings, the points between at sqrt(3)), ring k 6k. Ring 1 keeps station on the leader;
  a slot of ring k on its lattice neighbour in ring k - 1 (the corner's radial neighbour, an edge
  point's neighbour one step back along the edge), at the spacing. Ring 1's corners are at
  zeta_d = +-30, +-90 and +-150 deg (the last two ahead of the leader), filled from behind, left
  before right, so a partial ring stays symmetric; each ring is filled before the next.

Re-forming after a loss is calling `formation_slots` again with the survivors: the lowest
surviving id leads, and the chains close up.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from autopilot.guidance import slot_position

__all__ = [
    "COURSE_TIME_CONSTANT_S",
    "OBLIQUE_ANGLE_RAD",
    "V_HALF_ANGLE_RAD",
    "CourseFilter",
    "Shape",
    "Slot",
    "formation_leader",
    "formation_slots",
    "frame_symmetry_rad",
    "parse_shape",
    "slot_positions",
]

# Each V arm 30 deg off the leader's track: the leader and the first two followers form an
# equilateral triangle, and no two members of the V are closer than the spacing.
V_HALF_ANGLE_RAD = math.radians(30.0)
# The echelon's bearing off straight behind (the paper's "oblique" two-airship configuration).
OBLIQUE_ANGLE_RAD = math.radians(45.0)
# Ring 1 of the hexagon: the zeta_d of its corners going round (each side of a ring starts at
# one); filled from behind, left before right: +30, -30, +90, -90, +150, -150 deg.
_HEX_RING1_ZETA_DEG_BY_SIDE = (30.0, 90.0, 150.0, -150.0, -90.0, -30.0)

# The formation faces its leader's course over the ground (CourseFilter): the velocity low-passed
# over COURSE_TIME_CONSTANT_S (at 7 m/s a 1 m/s lateral gust turns the raw course by 8 deg), taken
# only while the leader makes COURSE_MIN_SPEED_MPS over the ground (slower, in a hover or drifting
# before the start, the course is the gusts' and the wind's, so the frame is held), and turned at
# most COURSE_RATE_MAX_RADPS, so the slots never swing faster than the followers can follow: 30 m
# slots at 0.05 rad/s move 1.5 m/s about the leader. At 0.1 rad/s (about the NOAMAY's sustained
# turn rate in the 6-DOF model, the first choice) the slots swung at 3 m/s on top of the leader's
# own motion: where the paper's route turns back, each follower of the V had 94 m to go round the
# leader in 31 s, into the 3 m/s wind for part of it, and one could be held behind the other by
# the separation layer (40 m off its slot, seed 1). The paper formation waypoint cell, followers:
# seeds 1-4 3.69 / 4.27 m at 0.1 rad/s, 3.58 / 3.97 at 0.07, 2.94 / 3.33 at 0.05, 3.49 / 4.37 at
# 0.03, 8.31 / 11.46 at 0.2; held out (seeds 11-19) 4.61 / 5.51 at 0.1, 3.18 / 3.64 at 0.05.
COURSE_TIME_CONSTANT_S = 3.0
COURSE_MIN_SPEED_MPS = 3.5
COURSE_RATE_MAX_RADPS = 0.05


@dataclass(slots=True)
class CourseFilter:
    """The direction a formation faces: its leader's course, filtered, gated and rate-limited.

    Starts at the leader's yaw (a formation under way faces about the way its leader's nose
    points), or, while the leader is slower than ``min_speed_mps``, at ``start_rad`` if given (the
    way the formation is about to go: the agent gives the bearing from the leader to its goal).
    Why a goal's bearing: a task started from a hover finds the leader's nose in the wind's eye;
    a V laid out about it sent the paper's followers (the main job, the wind from the west, the
    route north) 53 m round their leader to slots on its other side once it set off.
    Why not the leader's yaw throughout (the paper's psi_j): in a crosswind the leader crabs, in a
    hover it turns its nose into the wind, and slots laid out about the yaw swing with it (30 m
    slots turned 90 degrees sweep 47 m) while the formation's track has not changed at all.
    """

    time_constant_s: float = COURSE_TIME_CONSTANT_S
    min_speed_mps: float = COURSE_MIN_SPEED_MPS
    rate_max_radps: float = COURSE_RATE_MAX_RADPS
    v_ne_mps: tuple[float, float] = (0.0, 0.0)  # the low-passed ground velocity
    angle_rad: float = math.nan  # the frame; NaN until the first update
    start_rad: float = math.nan  # the frame to start at from a slow leader (NaN: its yaw)

    def update(self, v_ne_mps: tuple[float, float], yaw_rad: float, dt_s: float,
               symmetry_rad: float = math.tau) -> float:  # fmt: skip
        """Take the leader's ground velocity and yaw at this step; returns the frame angle (rad).

        ``symmetry_rad``: the layout looks the same turned by this (`frame_symmetry_rad`), so the
        frame turns only to the nearest angle that faces the course modulo it (at most half of it)
        instead of all the way round.
        """
        dt = max(dt_s, 0.0)
        if math.isnan(self.angle_rad):
            n, e = float(v_ne_mps[0]), float(v_ne_mps[1])
            slow = math.hypot(n, e) < self.min_speed_mps
            self.angle_rad = yaw_rad if math.isnan(self.start_rad) or not slow else self.start_rad
            self.v_ne_mps = (n, e)
        a = -math.expm1(-dt / self.time_constant_s)
        n, e = self.v_ne_mps
        n, e = n + a * (v_ne_mps[0] - n), e + a * (v_ne_mps[1] - e)
        self.v_ne_mps = (n, e)
        if math.hypot(n, e) >= self.min_speed_mps:
            turn = math.remainder(math.atan2(e, n) - self.angle_rad, symmetry_rad)
            step = self.rate_max_radps * dt
            self.angle_rad = math.remainder(self.angle_rad + min(max(turn, -step), step), math.tau)
        return self.angle_rad


class Shape(enum.Enum):
    """Formation shapes; the declaration order is the SWM_SHAPE parameter's (0 V ... 4 hexagon)."""

    V = "v"  # two arms back from the leader, each a chain
    LINE = "line"  # abreast: a chain out to each side of the leader
    COLUMN = "column"  # in trail: each behind the one ahead
    OBLIQUE = "oblique"  # echelon: a chain back and to the right
    HEXAGON = "hexagon"  # the leader at the centre of rings of 6, 12, 18 ...


@dataclass(frozen=True, slots=True)
class Slot:
    """A follower's place relative to its own leader (guidance.slot_position's convention)."""

    leader_sysid: int  # the member this slot is kept on (the formation leader or a follower)
    rho_d_m: float  # distance from that member (m)
    zeta_d_rad: float  # bearing off straight behind it, positive to its left (rad)


def parse_shape(text: str) -> Shape:
    """The shape named by ``text`` ("v", "line", "column", "oblique", "hexagon"; any case)."""
    try:
        return Shape(text.strip().lower())
    except (ValueError, AttributeError):
        choices = ", ".join(s.value for s in Shape)
        raise ValueError(f"unknown formation shape {text!r}; choose one of: {choices}") from None


def frame_symmetry_rad(shape: Shape, member_count: int) -> float:
    """The turn that maps a formation's layout onto itself: 60 deg for a hexagon whose occupied
    rings are all full (6, 18, 36 ... followers: the lattice about the leader is the same turned by
    60 deg, only which member holds which slot changes), else a full turn (V, line, column and
    echelon have a front; a partial ring is filled from behind).

    Why it matters: the frame follows the leader's course (`CourseFilter`), and a hexagon tracking
    a target that wanders turned with it, a 180 deg reversal sweeping every slot half round the
    leader at the filter's rate (0.1 rad/s then), 60 m for ring 1; the outer members fell 50-77 m
    off their slots (the paper formation target cell, seed 4, t = 200-250 s). Modulo 60 deg the
    frame turns at each step toward the nearest orientation that faces the course, never more
    than 30 deg from where it is."""
    followers = member_count - 1
    if shape is Shape.HEXAGON and followers > 0:
        rings = 1
        while 3 * rings * (rings + 1) < followers:
            rings += 1
        if 3 * rings * (rings + 1) == followers:
            return math.tau / 6.0
    return math.tau


def formation_leader(member_sysids: Sequence[int]) -> int:
    """The formation leader: the lowest system id."""
    if not member_sysids:
        raise ValueError("a formation needs at least one member")
    return min(member_sysids)


def _members(member_sysids: Sequence[int]) -> list[int]:
    return sorted(set(member_sysids))


def _check_spacing(spacing_m: float) -> None:
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ValueError(f"spacing_m must be finite and > 0, got {spacing_m}")


def _offset_fr(zeta_rad: float) -> tuple[float, float]:
    """The unit offset (forward, right) of a slot at zeta from its leader, in the leader's frame."""
    return (-math.cos(zeta_rad), -math.sin(zeta_rad))


def _zeta_of(forward: float, right: float) -> float:
    """The zeta_d of an offset (forward, right) from the leader: the inverse of `_offset_fr`."""
    return math.atan2(-right, -forward)


def _hex_lattice(count: int) -> list[tuple[tuple[int, int, int], tuple[int, int, int] | None]]:
    """The first ``count`` hexagon slots in filling order, as (point, parent) lattice keys.

    A key (ring, side, step) is the point ``ring u_side + step (u_side+1 - u_side)`` of ring
    ``ring``, u_m being ring 1's unit offsets; the parent is None for ring 1 (the leader).
    """
    out: list[tuple[tuple[int, int, int], tuple[int, int, int] | None]] = []
    ring = 1
    while len(out) < count:
        points = []
        for side in range(6):
            for step in range(ring):
                f, r = _hex_point_fr((ring, side, step))
                zeta = _zeta_of(f, r)
                # behind first, then left before right; rounded so symmetric pairs tie exactly
                key = (round(abs(zeta), 9), -round(zeta, 9))
                if ring == 1:
                    parent = None
                elif step == 0:
                    parent = (ring - 1, side, 0)  # a corner: its radial neighbour
                else:
                    parent = (ring - 1, side, step - 1)  # an edge point: one step back
                points.append((key, (ring, side, step), parent))
        points.sort()
        out.extend((p, parent) for _, p, parent in points)
        ring += 1
    return out[:count]


def _hex_point_fr(point: tuple[int, int, int]) -> tuple[float, float]:
    """The (forward, right) offset of a lattice point from the leader, in spacings."""
    ring, side, step = point
    a = _offset_fr(math.radians(_HEX_RING1_ZETA_DEG_BY_SIDE[side]))
    b = _offset_fr(math.radians(_HEX_RING1_ZETA_DEG_BY_SIDE[(side + 1) % 6]))
    return (ring * a[0] + step * (b[0] - a[0]), ring * a[1] + step * (b[1] - a[1]))


def _hexagon_slots(ids: list[int], spacing_m: float) -> dict[int, Slot]:
    followers = ids[1:]
    layout = _hex_lattice(len(followers))
    owner = {point: k for (point, _), k in zip(layout, followers, strict=True)}
    slots = {}
    for (point, parent), k in zip(layout, followers, strict=True):
        f, r = _hex_point_fr(point)
        if parent is None:
            slots[k] = Slot(ids[0], spacing_m, _zeta_of(f, r))
        else:
            pf, pr = _hex_point_fr(parent)
            slots[k] = Slot(owner[parent], spacing_m, _zeta_of(f - pf, r - pr))
    return slots


def formation_slots(
    shape: Shape, member_sysids: Sequence[int], spacing_m: float
) -> dict[int, Slot]:
    """The slot of every member but the formation leader (the lowest id), for any number of
    members (none or one: no slots). The module docstring describes each shape."""
    _check_spacing(spacing_m)
    ids = _members(member_sysids)
    if len(ids) < 2:
        return {}
    leader, followers = ids[0], ids[1:]
    slots: dict[int, Slot] = {}
    if shape is Shape.COLUMN:
        for ahead, k in zip(ids, followers, strict=False):
            slots[k] = Slot(ahead, spacing_m, 0.0)
    elif shape is Shape.OBLIQUE:
        for ahead, k in zip(ids, followers, strict=False):
            slots[k] = Slot(ahead, spacing_m, -OBLIQUE_ANGLE_RAD)
    elif shape in (Shape.V, Shape.LINE):
        zeta = V_HALF_ANGLE_RAD if shape is Shape.V else math.pi / 2.0
        tail = {+1: leader, -1: leader}  # the last member on each side so far
        for j, k in enumerate(followers):
            side = +1 if j % 2 == 0 else -1  # left, right, left, ...
            slots[k] = Slot(tail[side], spacing_m, side * zeta)
            tail[side] = k
    elif shape is Shape.HEXAGON:
        slots = _hexagon_slots(ids, spacing_m)
    else:  # pragma: no cover - every Shape is handled above
        raise ValueError(f"unknown formation shape {shape!r}")
    return slots


def slot_positions(
    shape: Shape,
    member_sysids: Sequence[int],
    spacing_m: float,
    leader_ne_m: tuple[float, float],
    leader_yaw_rad: float,
) -> dict[int, tuple[float, float]]:
    """Where every member should be, ``(north_m, east_m)``, the leader at ``leader_ne_m``.

    The chains are resolved geometrically: each slot from its own leader's slot, all with the
    formation leader's yaw (the formation as drawn, for the error metric and the tests; in flight
    each follower keeps station on its leader's actual position and heading).
    """
    ids = _members(member_sysids)
    if not ids:
        return {}
    slots = formation_slots(shape, ids, spacing_m)
    out: dict[int, tuple[float, float]] = {ids[0]: (float(leader_ne_m[0]), float(leader_ne_m[1]))}

    def resolve(k: int, depth: int) -> tuple[float, float]:
        if k in out:
            return out[k]
        if depth > len(ids):
            raise RuntimeError(f"formation chain has a loop through member {k}")
        slot = slots[k]
        ahead = resolve(slot.leader_sysid, depth + 1)
        out[k] = slot_position(ahead, leader_yaw_rad, slot.rho_d_m, slot.zeta_d_rad)
        return out[k]

    for k in ids[1:]:
        resolve(k, 0)
    return {k: out[k] for k in ids}
