"""Lockstep wire messages: round trips, and everything else refused."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from sim_bridge import lockstep
from sim_bridge.world import AirshipStart, World, WorldConfig


def _sensors():
    w = World(
        WorldConfig(
            starts=(AirshipStart((1.0, 2.0, -100.0), 0.3, 4.0),), mean_wind_ned_mps=(0.0, 3.0, 0.0)
        )
    )
    w.step(7)
    return w.sensors(0)


def test_sensor_message_round_trip():
    s = _sensors()
    got = lockstep.decode_sensors(lockstep.encode_sensors(3, s, epoch=2**64 - 1))
    back = got.sensors
    assert got.sysid == 3 and got.epoch == 2**64 - 1 and back.frame == 7 and back.t_s == s.t_s
    for name in (
        "p_ned_m",
        "v_ned_mps",
        "q_wxyz",
        "w_frd_radps",
        "v_air_frd_mps",
        "wind_ned_mps",
        "actuators",
    ):
        np.testing.assert_array_equal(getattr(back, name), getattr(s, name))
    with pytest.raises(ValueError):
        back.p_ned_m[0] = 0.0  # read-only like the world's own messages


def test_actuator_message_round_trip():
    frame = lockstep.decode_actuators(lockstep.encode_actuators(2, 99, range(10)))
    assert frame.sysid == 2 and frame.frame == 99 and frame.u == tuple(float(v) for v in range(10))


@pytest.mark.parametrize(
    "payload",
    [b"", b"junk", b"x" * 500, struct.pack("<4sIQ10d", b"NOPE", 1, 1, *range(10))],
    ids=["empty", "short", "long", "foreign-magic"],
)
def test_foreign_or_partial_payloads_are_refused(payload):
    with pytest.raises(lockstep.WireError):
        lockstep.decode_actuators(payload)
    with pytest.raises(lockstep.WireError):
        lockstep.decode_sensors(payload)


def test_sensor_message_with_nan_is_refused():
    good = bytearray(lockstep.encode_sensors(1, _sensors()))
    struct.pack_into("<d", good, 4 + 4 + 8 + 8 + 8, math.nan)  # the first position component
    with pytest.raises(lockstep.WireError, match="non-finite"):
        lockstep.decode_sensors(bytes(good))


def test_wrong_sized_commands_cannot_be_sent():
    with pytest.raises(lockstep.WireError):
        lockstep.encode_actuators(1, 0, [0.0] * 3)


def test_target_report_round_trip_and_refusals():
    r = lockstep.TargetReport(0, 42, 4.2, (10.0, -5.0, 0.0), (1.5, 0.5, 0.0))
    payload = lockstep.encode_target(r)
    assert lockstep.decode_target(payload) == r
    assert lockstep.target_key("w", 0) == "airswarm/w/target/0"
    nan = bytearray(payload)
    nan[-8:] = struct.pack("<d", math.nan)
    with pytest.raises(lockstep.WireError, match="non-finite"):
        lockstep.decode_target(bytes(nan))
    fast = lockstep.TargetReport(0, 1, 0.1, (0.0, 0.0, 0.0), (500.0, 0.0, 0.0))
    with pytest.raises(lockstep.WireError, match="out of range"):
        lockstep.decode_target(lockstep.encode_target(fast))
    with pytest.raises(lockstep.WireError, match="not an airswarm target"):
        lockstep.decode_target(b"XXXX" + payload[4:])


def _kinematic_sensors():
    from sim_bridge.world import AirshipModel

    w = World(
        WorldConfig(
            starts=(AirshipStart((1.0, 2.0, -100.0), 0.3, 4.0),),
            model=AirshipModel.KINEMATIC,
            mean_wind_ned_mps=(0.0, 3.0, 0.0),
        )
    )
    w.command(0, np.array([5.0, 0.01, 0.0]))
    w.step(7)
    return w.sensors(0)


def test_kinematic_sensor_message_round_trip():
    s = _kinematic_sensors()
    assert s.actuators.shape == (3,)  # the airship's (u, r, vd) commands, not 10 actuators
    got = lockstep.decode_sensors(lockstep.encode_sensors(4, s, epoch=5))
    back = got.sensors
    assert got.sysid == 4 and got.epoch == 5 and back.frame == s.frame and back.t_s == s.t_s
    for name in ("p_ned_m", "v_ned_mps", "q_wxyz", "w_frd_radps", "wind_ned_mps", "actuators"):
        np.testing.assert_array_equal(getattr(back, name), getattr(s, name))


def test_kinematic_command_round_trip_and_refusals():
    frame = lockstep.decode_actuators(lockstep.encode_kinematic_command(2, 5, (6.0, 0.02, -0.5)))
    assert frame.sysid == 2 and frame.frame == 5 and frame.u == (6.0, 0.02, -0.5)
    with pytest.raises(lockstep.WireError):
        lockstep.encode_kinematic_command(2, 5, [0.0] * 10)
    foreign = struct.pack("<4sIQ3d", b"ASA1", 2, 5, 1.0, 2.0, 3.0)  # a 6-DOF magic, 3 values
    with pytest.raises(lockstep.WireError, match="magic"):
        lockstep.decode_actuators(foreign)


def test_a_per_airship_key_names_its_airship():
    assert lockstep.sysid_of_key(lockstep.actuators_key("w", 3)) == 3
    assert lockstep.sysid_of_key(lockstep.sensors_key("w", 12)) == 12
    assert lockstep.sysid_of_key("airswarm/w/actuators/x") is None
    assert lockstep.sysid_of_key("airswarm/w/actuators/" + "9" * 40) is None


V = lockstep.Verdict


def _stream(gate, epoch, frames, dt_s=0.1, per_frame=10):
    """The verdicts on frames k (control frames: ``per_frame`` physics frames, ``dt_s`` apart)."""
    return [gate.judge(epoch, k * per_frame, k * dt_s)[0] for k in frames]


def test_frame_gate_steps_on_the_stream_and_answers_duplicates_again():
    gate = lockstep.FrameGate()
    assert _stream(gate, 7, range(4)) == [V.RESET, V.NEXT, V.NEXT, V.NEXT]
    assert gate.judge(7, 30, 0.3)[0] is V.DUPLICATE
    verdict, since_s = gate.judge(7, 60, 0.6)  # two control frames skipped: still the stream
    assert verdict is V.NEXT and since_s == pytest.approx(0.3)
    assert gate.judge(7, 20, 0.2)[0] is V.STALE  # behind the stream


@pytest.mark.parametrize(
    "stray",
    [(7, 2**64 - 1, 0.5), (7, 50, 1.0e15), (7, 2**64 - 1, 1.0e15), (8, 0, 0.0), (7, 5, 0.05),
     (7, 1040, 9.0)],
    ids=["frame-2^64-1", "time-1e15", "both", "another-epoch", "step-back", "ahead-in-bounds"],
)  # fmt: skip
def test_one_stray_frame_is_dropped_and_the_stream_goes_on(stray):
    gate = lockstep.FrameGate()
    _stream(gate, 7, range(5))
    gate.judge(*stray)
    assert _stream(gate, 7, range(5, 10)) == [V.NEXT] * 5
    assert gate.epoch == 7


def test_a_restarted_world_is_followed_from_its_second_frame():
    gate = lockstep.FrameGate()
    _stream(gate, 7, range(5000))  # 500 s of the first world
    assert _stream(gate, 8, range(4)) == [V.HELD, V.RESET, V.NEXT, V.NEXT]
    assert gate.epoch == 8
    assert gate.judge(7, 50000, 5000.0)[0] is V.HELD  # a late frame of the old world: not followed


def test_a_stream_resumed_after_a_long_stall_is_followed_from_its_second_frame():
    gate = lockstep.FrameGate()
    _stream(gate, 7, range(10))
    # the autopilot was stopped for 100 s of sim time: the world went on without it
    assert _stream(gate, 7, range(1010, 1013)) == [V.HELD, V.RESET, V.NEXT]
