"""The separation layer (swarm/separation.py): hull centres never closer than 15 m.

The layer's velocities are flown by real airships in the world (pseudo-kinematic, in moderate
turbulence, seeded), commanded as the swarm agents' VELOCITY mode commands them
(sim_bridge/kinematic.py, ground_velocity_to_command). The swarm controllers' own runs are in
tests/scenario/test_separation_runs.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge import kinematic
from sim_bridge.frames import quat_to_euler
from sim_bridge.turbulence import TurbulenceSeverity, w20_for
from sim_bridge.world import AirshipModel, AirshipStart, World, WorldConfig
from swarm.separation import (
    DEFAULT_PARAMS,
    MIN_SEPARATION_M,
    Neighbour,
    ghost_neighbours,
    separation_velocity,
)

WIND_NED_MPS = (0.0, 3.0, 0.0)  # 3 m/s from the west
CONTROL_DT_S = 0.1


def _world(starts, seed=1):
    return World(WorldConfig(starts=tuple(starts), model=AirshipModel.KINEMATIC, dt_s=0.1,
                             mean_wind_ned_mps=WIND_NED_MPS,
                             w20_mps=w20_for(TurbulenceSeverity.MODERATE), seed=seed))  # fmt: skip


def _ground_velocity(world, i):
    return tuple(world.sensors(i).v_ned_mps[:2])


def _command(world, i, v_ne):
    s = world.sensors(i)
    yaw = quat_to_euler(s.q_wxyz)[2]
    u = kinematic.ground_velocity_to_command(
        np.array([[v_ne[0], v_ne[1], 0.0]]), np.array([yaw]), s.wind_ned_mps
    )[0]
    world.command(i, u)


def test_a_head_on_pair_never_comes_closer_than_15_m():
    """Two airships told to fly through each other at 7 m/s each (14 m/s of closing)."""
    world = _world([
        AirshipStart(p_ned_m=(0.0, 0.0, -120.0), yaw_rad=0.0, airspeed_mps=7.0),
        AirshipStart(p_ned_m=(400.0, 0.0, -120.0), yaw_rad=math.pi, airspeed_mps=7.0),
    ])  # fmt: skip
    wanted = [(7.0, 0.0), (-7.0, 0.0)]
    closest, acted = math.inf, 0
    for _ in range(round(60.0 / CONTROL_DT_S)):
        p = world.positions_ned_m()
        for i in range(2):
            j = 1 - i
            other = Neighbour(tuple(p[j]), _ground_velocity(world, j))
            v, acting = separation_velocity(p[i], wanted[i], [other])
            acted += acting
            _command(world, i, v)
        world.step(round(CONTROL_DT_S / world.dt_s))
        closest = min(closest, float(np.linalg.norm(np.diff(world.positions_ned_m(), axis=0))))
    assert acted > 0
    assert closest >= MIN_SEPARATION_M, f"closest approach {closest:.1f} m"


def test_an_airship_keeps_clear_of_a_killed_one_drifting_where_it_flies():
    """Airship 2 is killed at t = 0 flying east at 7 m/s, 120 m ahead of airship 1 on the same
    line; it is lost to the mesh (only its last state is known) and drifts, uncontrolled, with the
    wind and the gusts. Airship 1 is told to fly east through where it went, at 7 m/s."""
    world = _world([
        AirshipStart(p_ned_m=(0.0, 0.0, -120.0), yaw_rad=math.pi / 2, airspeed_mps=7.0),
        AirshipStart(p_ned_m=(0.0, 120.0, -120.0), yaw_rad=math.pi / 2, airspeed_mps=7.0),
    ], seed=4)  # fmt: skip
    last = world.sensors(1)
    last_p, last_v = tuple(last.p_ned_m), tuple(last.v_ned_mps[:2])
    world.command(1, np.zeros(kinematic.COMMAND_SIZE))  # killed: no command any more
    closest, acted = math.inf, 0
    for k in range(round(100.0 / CONTROL_DT_S)):
        s = world.sensors(0)
        ghosts = ghost_neighbours(last_p, last_v, s.wind_ned_mps[:2], k * CONTROL_DT_S)
        v, acting = separation_velocity(world.positions_ned_m()[0], (0.0, 7.0), ghosts)
        acted += acting
        _command(world, 0, v)
        world.step(round(CONTROL_DT_S / world.dt_s))
        closest = min(closest, float(np.linalg.norm(np.diff(world.positions_ned_m(), axis=0))))
    assert acted > 0
    assert closest >= MIN_SEPARATION_M, f"closest approach {closest:.1f} m"


def test_the_layer_lets_a_velocity_that_opens_or_holds_the_gap_through():
    own = (0.0, 0.0, -100.0)
    other = Neighbour((0.0, 30.0, -100.0), (0.0, 0.0))  # 30 m east of this airship
    # flying away, or along the gap: untouched
    assert separation_velocity(own, (0.0, -5.0), [other]) == ((0.0, -5.0), False)
    assert separation_velocity(own, (5.0, 0.0), [other]) == ((5.0, 0.0), False)
    # closing at up to gain x (30 - 20) m = 2 m/s is allowed; faster is cut, each taking half
    assert separation_velocity(own, (0.0, 1.9), [other]) == ((0.0, 1.9), False)
    (vn, ve), acting = separation_velocity(own, (0.0, 7.0), [other])
    assert acting and vn == 0.0 and ve == pytest.approx(2.0 + 0.5 * 5.0)
    # a ghost does not answer: the whole closing is this airship's
    ghost = Neighbour(other.p_ned_m, other.v_ne_mps, share=1.0)
    assert separation_velocity(own, (0.0, 7.0), [ghost])[0][1] == pytest.approx(2.0)


def test_inside_the_barrier_the_layer_opens_the_gap_and_ignores_the_far_and_the_high():
    own = (0.0, 0.0, -100.0)
    close = Neighbour((0.0, 10.0, -100.0), (0.0, 0.0), share=1.0)
    (vn, ve), acting = separation_velocity(own, (0.0, 0.0), [close])
    assert acting and vn == 0.0 and ve == pytest.approx(-DEFAULT_PARAMS.gain_per_s * 10.0)
    far = Neighbour((0.0, 500.0, -100.0), (0.0, 0.0))
    high = Neighbour((0.0, 10.0, -150.0), (0.0, 0.0))
    assert separation_velocity(own, (0.0, 7.0), [far, high]) == ((0.0, 7.0), False)
    # coincident, or NaN: still an answer, no crash
    same = Neighbour(own, (0.0, 0.0), share=1.0)
    assert separation_velocity(own, (0.0, 0.0), [same])[1]
    assert separation_velocity(own, (math.nan, 1.0), [])[0] == (0.0, 0.0)


def test_a_ghost_stretches_from_stopped_to_coasting_and_drifts_with_the_wind():
    points = ghost_neighbours((0.0, 0.0, -100.0), (0.0, 10.0), (0.0, 3.0), 60.0)
    # carried 180 m east by the wind; coasting 7 m/s of airspeed against the drag adds
    # ln(1 + 7 k 60) / k = 217 m (k = 0.00550 1/m)
    assert points[0].p_ned_m[1] == pytest.approx(180.0)
    assert points[-1].p_ned_m[1] == pytest.approx(180.0 + 217.0, abs=1.0)
    gaps = np.diff([p.p_ned_m[1] for p in points])
    assert np.all(gaps <= 8.0 + 1e-9)
    assert all(p.margin_m == pytest.approx(15.0) and p.share == 1.0 for p in points)
