"""The world stepper: frames, seeds, independence of airships, ground, both models."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.world import PARALLEL_MIN_AIRSHIPS, AirshipModel, AirshipStart, World, WorldConfig


def _config(n=3, model=AirshipModel.SIX_DOF, seed=1, w20=15.4, **kw):
    starts = tuple(
        AirshipStart(p_ned_m=(50.0 * i, 0.0, -100.0), airspeed_mps=4.0) for i in range(n)
    )
    return WorldConfig(
        starts=starts, model=model, mean_wind_ned_mps=(0.0, 3.0, 0.0), w20_mps=w20, seed=seed, **kw
    )


def _fly(world, seconds, command=None):
    if command is not None:
        for i in range(world.n_airships):
            world.command(i, command)
    world.step(round(seconds / world.dt_s))
    return world.positions_ned_m()


CRUISE = np.array([0, 0, 5, 5, 5, 5, 0, 0, 0, 0], dtype=float)


def test_frames_count_and_time_follows_the_frame_counter():
    w = World(_config())
    w.step(7)
    w.step(3)
    assert w.frame == 10 and w.t_s == pytest.approx(0.1)
    assert w.sensors(0).frame == 10


def test_same_seed_same_trajectory_other_seed_other_trajectory():
    a = _fly(World(_config(seed=5)), 30.0, CRUISE)
    b = _fly(World(_config(seed=5)), 30.0, CRUISE)
    c = _fly(World(_config(seed=6)), 30.0, CRUISE)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.1


def test_stepping_in_chunks_equals_stepping_frame_by_frame():
    a = World(_config(seed=2))
    b = World(_config(seed=2))
    for w in (a, b):
        for i in range(w.n_airships):
            w.command(i, CRUISE)
    a.step(200)
    for _ in range(200):
        b.step(1)
    # the noise is drawn per call in (frames, airships, 5) order, so chunking changes the draw order;
    # without turbulence the two must agree to the bit
    a0, b0 = World(_config(seed=2, w20=0.0)), World(_config(seed=2, w20=0.0))
    for w in (a0, b0):
        for i in range(w.n_airships):
            w.command(i, CRUISE)
    a0.step(200)
    for _ in range(200):
        b0.step(1)
    np.testing.assert_array_equal(a0.positions_ned_m(), b0.positions_ned_m())


def test_turbulence_is_independent_per_airship():
    """The gusts are slow (L/V ~ 30 s), so compare their innovations, which are nearly white."""
    w = World(_config(n=2))
    gusts = []
    for _ in range(6000):
        w.step(10)
        gusts.append(w.wind_ned_mps.copy())
    innovations = np.diff(np.array(gusts), axis=0)
    corr = np.corrcoef(innovations[:, 0, 0], innovations[:, 1, 0])[0, 1]
    assert abs(corr) < 0.1
    assert np.array(gusts)[:, 0, 0].std() > 0.5


def test_turbulence_starts_stationary():
    """No calm-air transient: the first frames already have gusts of the full intensity."""
    firsts = []
    for seed in range(40):
        w = World(_config(n=1, seed=seed))
        w.step(1)
        firsts.append(w.wind_ned_mps[0, 2])
    assert 0.5 < np.std(firsts) < 3.0


def test_serial_and_parallel_drivers_agree():
    n = PARALLEL_MIN_AIRSHIPS
    big = World(_config(n=n, w20=0.0))
    _fly(big, 5.0, CRUISE)
    small = World(
        WorldConfig(starts=big.config.starts[:3], mean_wind_ned_mps=(0.0, 3.0, 0.0), seed=1)
    )
    _fly(small, 5.0, CRUISE)
    np.testing.assert_allclose(big.positions_ned_m()[:3], small.positions_ned_m(), atol=1e-12)


def test_a_world_told_not_to_run_parallel_flies_a_big_fleet_the_same():
    """The live world server steps its fleet serially (it shares the cores with the autopilots):
    the same airships as the parallel loop gives them, to the last bit."""
    config = _config(n=PARALLEL_MIN_AIRSHIPS, w20=0.0)
    parallel, serial = World(config), World(config, parallel=False)
    for w in (parallel, serial):
        _fly(w, 5.0, CRUISE)
    np.testing.assert_array_equal(parallel.positions_ned_m(), serial.positions_ned_m())


def test_a_heavy_airship_settles_on_the_ground_and_stays_there():
    from sim_bridge.noamay import NoamayDesign, noamay_params

    heavy = noamay_params(NoamayDesign(static_heaviness_kg=3.0))
    w = World(WorldConfig(starts=(AirshipStart(p_ned_m=(0.0, 0.0, -5.0)),), params=heavy, seed=0))
    _fly(w, 60.0)
    s = w.sensors(0)
    assert s.p_ned_m[2] == 0.0 and s.v_ned_mps[2] <= 1e-12


def test_kinematic_world_drifts_with_the_wind_and_flies_its_commands():
    w = World(_config(n=2, model=AirshipModel.KINEMATIC, w20=0.0))
    w.command(0, np.array([0.0, 0.0, 0.0]))
    w.command(1, np.array([5.0, 0.0, 0.0]))
    p0 = w.positions_ned_m()
    p = _fly(w, 100.0)
    drift = p - p0
    assert drift[0, 1] == pytest.approx(300.0, rel=0.02)  # 3 m/s east, slowing from 4 m/s start
    assert drift[1, 0] > 400.0  # 5 m/s north on top of the drift
    assert w.sensors(1).airspeed_mps == pytest.approx(5.0, abs=1e-3)


def test_bad_configs_are_refused():
    with pytest.raises(ValueError, match="at least one airship"):
        World(WorldConfig(starts=()))
    with pytest.raises(ValueError, match="physics step"):
        World(_config(dt_s=0.5))
    with pytest.raises(ValueError, match="needs 10 values"):
        World(_config()).command(0, np.zeros(3))


def test_sensors_are_read_only_copies():
    w = World(_config())
    s = w.sensors(0)
    with pytest.raises(ValueError):
        s.p_ned_m[0] = 1.0
    before = s.p_ned_m.copy()
    _fly(w, 10.0, CRUISE)
    np.testing.assert_array_equal(s.p_ned_m, before)  # the old message did not move with the world
    assert s.frame == 0 and not np.array_equal(w.sensors(0).p_ned_m, before)


def test_every_airships_sensors_of_a_frame_come_from_the_same_state():
    w = World(_config(n=3))
    _fly(w, 2.0, CRUISE)
    first = [w.sensors(i) for i in range(3)]
    assert [s.frame for s in first] == [w.frame] * 3
    for i, s in enumerate(first):
        np.testing.assert_array_equal(s.p_ned_m, w.X[i, 10:13])
        np.testing.assert_array_equal(s.actuators, w.A[i])
        assert w.sensors(i) is s  # built once per frame
    _fly(w, 0.5)
    assert w.sensors(1).frame == w.frame and w.sensors(1) is not first[1]
    np.testing.assert_array_equal(w.sensors(2).p_ned_m, w.X[2, 10:13])


def test_an_actuator_command_from_a_frozen_row_shares_it_and_needs_it_read_only():
    from sim_bridge.messages import ActuatorCommand

    row = np.arange(10, dtype=float)
    with pytest.raises(ValueError, match="read-only"):
        ActuatorCommand.from_frozen_row(row)
    row.setflags(write=False)
    cmd = ActuatorCommand.from_frozen_row(row)
    np.testing.assert_array_equal(cmd.to_array(), row)
    assert cmd.elevator_rad == 0.0 and type(cmd.rudder_rad) is float
    with pytest.raises(ValueError):
        cmd.thrust_n[0] = 5.0
