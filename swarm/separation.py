"""The separation layer: hull centres at least 15 m apart, whatever the swarm controller asks.

NOAMAY hulls are 10 m long; two airships whose centres come within 15 m are touching or about
to. The formation, Boids and RPSO laws each keep some distance of their own, but none of them
promises it (Boids' separation is one weighted term among four; a formation slot is where the
leader was a second ago; a killed neighbour is no member of any law at all). This layer sits under
all three, in the swarm agent (swarm/agent.py), on what the mesh reports of the others: it sees the
ground velocity the controller asks for (or, in the modes where the autopilot flies its own
guidance, the airship's own velocity) and, when that would close on a neighbour faster than the
barrier allows, replaces it with the nearest velocity that does not; the agent then flies that in
VELOCITY mode until the barrier lets the controller's own command through again. The controllers
cannot override it: they never see the autopilot while it acts.

The barrier (a control-barrier-function filter, Ames et al., "Control barrier functions: theory
and applications", ECC 2019). For a neighbour j at horizontal distance d along the unit vector n
from j to this airship, with velocities v and v_j:

    h = d - keep_m - margin_j >= 0,   and   dh/dt = (v - v_j) . n >= -gain_per_s * h

i.e. the closing speed may be at most ``gain_per_s`` per metre of room left; at the edge it is
zero and inside it the airship must open up. The velocity closest to the one asked for that meets
every neighbour's constraint is found by cyclic projection onto the half-planes (a few sweeps; the
exact answer for one neighbour, close enough for several). Why the numbers:

* ``keep_m`` = 20 m: 15 m plus what the airship overshoots while its velocity catches up with the
  command (the slowest response is the pseudo-kinematic one, 1/e in tau_u = 4 s,
  sim_bridge/kinematic.py). 22 m with a gain of 0.1 1/s held 18.7 m in the paper's Boids target
  run but doubled its tracking error; 18 m with 0.3 1/s came down to 15.0 m.
* ``gain_per_s`` = 0.2 1/s: an approach slows as e^{-0.2 t}: at 2 m/s of closing that is a
  deceleration of 0.4 m/s^2 (a_brake is 0.8 m/s^2), and formation members 30 m apart may close at
  up to 2 m/s before the layer acts.
* Reciprocity: a live neighbour runs this layer too, so each of two equals (Boids, RPSO) answers
  half of a closing (``reciprocal_share``, as reciprocal velocity obstacles share it); a ghost
  answers nothing, so its whole closing is this airship's. In a formation the follower answers
  all of a closing on an airship of a lower id (the leader side) and the leader none, until the
  follower is inside the barrier's edge: a leader that made way for its followers stopped
  tracking its target (60 m off, against 20 m). Sharing halved the Boids target run's added
  error (10.8 m against 9.5 m without the layer, 15.9 m answering it all).
* A neighbour the mesh has lost (killed, or its radio gone) is still there: the agent keeps it as
  a ghost, the stretch it can have reached since (carried by the wind, between stopped and
  coasting on against its drag: ``ghost_neighbours``), with a margin growing at
  ``ghost_growth_mps`` up to ``ghost_margin_max_m``, and keeps clear of all of it.
* Neighbours more than ``keep_m`` apart in height are no conflict; those beyond ``range_m`` are
  left out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

MIN_SEPARATION_M = 15.0  # the guarantee: hull centres never closer (10 m hulls)


@dataclass(frozen=True, slots=True)
class SeparationParams:
    keep_m: float = 20.0  # the barrier's edge (MIN_SEPARATION_M plus the response overshoot)
    gain_per_s: float = 0.2  # closing speed allowed per metre of room left
    range_m: float = 200.0  # neighbours farther than this are left out
    sweeps: int = 8  # cyclic projections over the neighbours
    ghost_growth_mps: float = 0.25  # how fast a ghost's margin grows with the time since heard
    ghost_margin_max_m: float = 25.0
    reciprocal_share: float = 0.5  # of a closing between equals, this one's share


DEFAULT_PARAMS = SeparationParams()


@dataclass(frozen=True, slots=True)
class Neighbour:
    """What the layer knows of another airship: where, how fast, and how unsure (m)."""

    p_ned_m: tuple[float, float, float]
    v_ne_mps: tuple[float, float]
    margin_m: float = 0.0
    # the share of a closing on it that this airship answers: 1 for a ghost (it answers nothing),
    # 0.5 between equals (both run this layer); a formation follower answers all of it on its
    # leader, the leader none on its follower until the follower is inside the barrier's edge
    share: float = 0.5


# How far a lost airship coasts through the air before it stops, at most and at least. At most: the
# 6-DOF NOAMAY with its thrusters off, against its axial drag alone, 0.5 rho S C_X0 v^2 on a mass of
# m + X_udot (1.1448 kg/m^3, 10.23 m^2, 0.038, 37.46 + 3.06 kg: sim_bridge/noamay.py), which
# integrates to s(t) = ln(1 + v0 k t) / k with k = 0.00550 1/m: from 7 m/s it coasts 217 m in a
# minute. At least: stopped at once (the pseudo-kinematic airship brakes in a few seconds).
GHOST_DRAG_PER_M = 0.5 * 1.1448 * 10.23 * 0.038 / (37.46 + 3.06)  # 1/m
GHOST_POINT_SPACING_M = 8.0  # the ghost's keep-out is a row of points this far apart at most


def ghost_neighbours(
    p_ned_m: Sequence[float],
    v_ne_mps: Sequence[float],
    wind_ne_mps: Sequence[float],
    age_s: float,
    params: SeparationParams = DEFAULT_PARAMS,
    brake_mps2: float | None = None,
) -> list[Neighbour]:
    """Where a lost airship can be ``age_s`` after it was last heard (at p_ned_m, moving at
    v_ne_mps over the ground): carried by the wind, and somewhere between stopped in the air and
    coasting on at its last airspeed against its drag (GHOST_DRAG_PER_M), or, given
    ``brake_mps2`` (a pseudo-kinematic swarm, whose members brake at that), braking to a stop.
    A swarm's members are of one kind, the agent's own. A row of points along
    that stretch, each with a margin growing with the age for the gusts that push it off."""
    age = max(age_s, 0.0)
    drift = (p_ned_m[0] + wind_ne_mps[0] * age, p_ned_m[1] + wind_ne_mps[1] * age)
    va = (v_ne_mps[0] - wind_ne_mps[0], v_ne_mps[1] - wind_ne_mps[1])
    speed = math.hypot(*va)
    k = GHOST_DRAG_PER_M
    if brake_mps2 is None:  # a 6-DOF airship, its thrusters off: only its drag stops it
        coast_m = math.log1p(speed * k * age) / k
        coast_speed = speed / (1.0 + speed * k * age)
    else:  # a pseudo-kinematic one brakes to a stop at its braking limit
        t_stop = speed / brake_mps2
        t = min(age, t_stop)
        coast_m = speed * t - 0.5 * brake_mps2 * t * t
        coast_speed = speed - brake_mps2 * t
    unit = (va[0] / speed, va[1] / speed) if speed > 1e-6 else (0.0, 0.0)
    margin = min(params.ghost_growth_mps * age, params.ghost_margin_max_m)
    n_points = 1 + math.ceil(coast_m / GHOST_POINT_SPACING_M)
    out = []
    for i in range(n_points):
        f = i / (n_points - 1) if n_points > 1 else 0.0
        s, v = f * coast_m, f * coast_speed
        out.append(Neighbour(
            (drift[0] + unit[0] * s, drift[1] + unit[1] * s, float(p_ned_m[2])),
            (wind_ne_mps[0] + unit[0] * v, wind_ne_mps[1] + unit[1] * v), margin, share=1.0,
        ))  # fmt: skip
    return out


def separation_velocity(
    p_ned_m: Sequence[float],
    v_ne_mps: Sequence[float],
    neighbours: Sequence[Neighbour],
    params: SeparationParams = DEFAULT_PARAMS,
) -> tuple[tuple[float, float], bool]:
    """(velocity, acting): the ground velocity (north, east) nearest ``v_ne_mps`` that closes on
    no neighbour faster than the barrier allows, and whether it differs from the one asked for."""
    v = [float(v_ne_mps[0]), float(v_ne_mps[1])]
    if not all(math.isfinite(c) for c in v):
        v = [0.0, 0.0]
    constraints = []
    for j in neighbours:
        dn, de = p_ned_m[0] - j.p_ned_m[0], p_ned_m[1] - j.p_ned_m[1]
        if not (math.isfinite(dn) and math.isfinite(de)):
            continue
        d = math.hypot(dn, de)
        if d > params.range_m or abs(p_ned_m[2] - j.p_ned_m[2]) > params.keep_m:
            continue
        n = (dn / d, de / d) if d > 1e-6 else (1.0, 0.0)  # coincident: part along north
        room = d - params.keep_m - j.margin_m
        # (v - v_j) . n >= -gain room, i.e. v . n >= bound
        bound = n[0] * j.v_ne_mps[0] + n[1] * j.v_ne_mps[1] - params.gain_per_s * room
        # this one answers its share of the shortfall of the velocity it asks for; inside the
        # barrier's edge at least an equal's share
        share = j.share if room > 0.0 else max(j.share, params.reciprocal_share)
        short = bound - (v[0] * n[0] + v[1] * n[1])
        bound -= (1.0 - share) * max(short, 0.0)
        constraints.append((n, bound))
    acting = False
    for _ in range(params.sweeps if len(constraints) > 1 else 1):
        moved = False
        for n, bound in constraints:
            short = bound - (v[0] * n[0] + v[1] * n[1])
            if short > 1e-9:
                v[0] += short * n[0]
                v[1] += short * n[1]
                moved = acting = True
        if not moved:
            break
    return (v[0], v[1]), acting
