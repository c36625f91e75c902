"""Leader/follower formation geometry: each follower's slot behind its own leader.

A slot is the paper's (rho_d, zeta_d) relative to the follower's leader, in
`autopilot.guidance.slot_position`'s convention: ``slot = leader - rho_d [cos(psi + zeta_d),
sin(psi + zeta_d)]``, so zeta_d = 0 is straight behind, zeta_d > 0 behind and to the leader's left
(psi the leader's yaw, NED). A follower's leader may itself be a follower (the paper's chains): the
V's arms and the column are chains, so each airship keeps station on the one ahead of it, and a
lateral error of the formation leader reaches the tail through the chain rather than at once.

The first of the members, by ascending system id, is the formation leader and has no slot. Re-forming
after a loss is calling `formation_slots` again with the survivors.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from autopilot.guidance import slot_position

HEX_DIRECTIONS = 6


class Shape(enum.Enum):
    V = "v"  # two arms back from the leader, each a chain
    LINE = "line"  # abreast: a chain out to each side of the leader
    COLUMN = "column"  # in trail: each behind the one ahead
    OBLIQUE = "oblique"  # echelon: a chain back and to the right
    HEXAGON = "hexagon"  # the leader at the centre, rings of six around it


@dataclass(frozen=True, slots=True)
class Slot:
    leader_sysid: int  # the member this slot is kept on
    rho_d_m: float  # distance from that member (m)
    zeta_d_rad: float  # bearing off straight behind it, positive to its left (rad)


V_HALF_ANGLE_RAD = math.radians(45.0)  # each arm 45 deg off the leader's track


def parse_shape(text: str) -> Shape:
    try:
        return Shape(text.strip().lower())
    except ValueError:
        choices = ", ".join(s.value for s in Shape)
        raise ValueError(f"unknown formation shape {text!r}; choose one of {choices}") from None


def formation_slots(
    shape: Shape, member_sysids: Sequence[int], spacing_m: float
) -> dict[int, Slot]:
    """Slots of every member but the leader (the lowest id), for any number of members."""
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ValueError(f"spacing_m must be positive, got {spacing_m}")
    ids = sorted(set(member_sysids))
    if len(ids) < 2:
        return {}
    leader, followers = ids[0], ids[1:]
    slots: dict[int, Slot] = {}
    if shape is Shape.COLUMN:
        for ahead, k in zip(ids, followers, strict=False):
            slots[k] = Slot(ahead, spacing_m, 0.0)
    elif shape is Shape.OBLIQUE:
        for ahead, k in zip(ids, followers, strict=False):
            slots[k] = Slot(ahead, spacing_m, -V_HALF_ANGLE_RAD)
    elif shape in (Shape.V, Shape.LINE):
        zeta = V_HALF_ANGLE_RAD if shape is Shape.V else math.pi / 2
        tail = {+1: leader, -1: leader}  # the last member of each arm
        for j, k in enumerate(followers):
            side = +1 if j % 2 == 0 else -1  # alternate left and right
            slots[k] = Slot(tail[side], spacing_m, side * zeta)
            tail[side] = k
    else:  # HEXAGON: ring r holds 6 r slots at radius r * spacing, all kept on the leader
        j = 0
        ring = 1
        while j < len(followers):
            count = HEX_DIRECTIONS * ring
            for s in range(count):
                if j >= len(followers):
                    break
                # points of a hexagonal ring: corners and the points between them, bearing from behind
                corner, step = divmod(s, ring)
                a0 = corner * math.tau / HEX_DIRECTIONS
                a1 = (corner + 1) * math.tau / HEX_DIRECTIONS
                x = (ring - step) * math.cos(a0) + step * math.cos(a1)
                y = (ring - step) * math.sin(a0) + step * math.sin(a1)
                slots[followers[j]] = Slot(leader, spacing_m * math.hypot(x, y), math.atan2(y, x))
                j += 1
            ring += 1
    return slots


def slot_positions(
    shape: Shape,
    member_sysids: Sequence[int],
    spacing_m: float,
    leader_ne_m: tuple[float, float],
    leader_yaw_rad: float,
) -> dict[int, tuple[float, float]]:
    """Where every member should be (the leader where it is), chains resolved, one shared yaw."""
    slots = formation_slots(shape, member_sysids, spacing_m)
    ids = sorted(set(member_sysids))
    out: dict[int, tuple[float, float]] = {ids[0]: leader_ne_m} if ids else {}
    pending = [k for k in ids[1:]]
    while pending:
        progressed = False
        for k in list(pending):
            slot = slots[k]
            if slot.leader_sysid in out:
                out[k] = slot_position(
                    out[slot.leader_sysid], leader_yaw_rad, slot.rho_d_m, slot.zeta_d_rad
                )
                pending.remove(k)
                progressed = True
        if not progressed:
            raise RuntimeError(f"formation chain has a loop among {pending}")
    return out
