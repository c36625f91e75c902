"""What swarm members know of each other, and what a swarm controller is asked to reach.

These are the seam between the swarm algorithms (pure: boids, rpso, formation, entropy) and their
hosts (the live agent over the Zenoh mesh, and the fast batch loop). NED earth frame, SI units; a
member's state is what it last published, stamped with the sim time it was sampled at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

NAN = math.nan


@dataclass(frozen=True, slots=True)
class MemberState:
    """One swarm member as the others see it (the mesh's per-airship state message)."""

    sysid: int
    t_s: float  # sim time of the sample (s)
    p_ned_m: tuple[float, float, float]  # position, NED from home (m)
    v_ned_mps: tuple[float, float, float]  # ground velocity, NED (m/s)
    yaw_rad: float  # heading, NED (rad, 0 north, positive east)
    mission_seq: int = -1  # the swarm mission item this member is flying (-1: none)
    best_north_m: float = NAN  # RPSO personal best position (NaN: none yet)
    best_east_m: float = NAN
    best_fitness: float = NAN  # RPSO fitness at the personal best (higher is better)

    @property
    def ne_m(self) -> tuple[float, float]:
        return (self.p_ned_m[0], self.p_ned_m[1])

    @property
    def v_ne_mps(self) -> tuple[float, float]:
        return (self.v_ned_mps[0], self.v_ned_mps[1])


@dataclass(frozen=True, slots=True)
class SwarmGoal:
    """Where the swarm is going: the current waypoint, or the moving target."""

    north_m: float
    east_m: float
    v_north_mps: float = 0.0  # the goal's own ground velocity (a target's; 0 for a waypoint)
    v_east_mps: float = 0.0
    down_m: float = NAN  # the height to fly at (NaN: keep the present)
    radius_m: float = 0.0  # acceptance or hover radius around the goal (m)
    # the goal's ground acceleration (m/s^2): a target's as its host estimates it from the reports
    # (swarm/agent.py, TargetTrack); 0 for a waypoint, and for a target reported only once
    a_north_mps2: float = 0.0
    a_east_mps2: float = 0.0

    @property
    def ne_m(self) -> tuple[float, float]:
        return (self.north_m, self.east_m)
