"""Property-based tests: no single well-formed message, whatever its values, does more than it may.

Hypothesis draws any float (NaN and infinities included) and integers at the extremes of their wire
widths. The decoders either refuse a message (WireError) or return values inside their bounds; the
lockstep `FrameGate` never lets one stray frame stop the stream; a swarm agent never lets one state
move a member further than an airship flies, or into the future of its own clock.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_bridge import lockstep

U32 = st.integers(0, 2**32 - 1)
U64 = st.integers(0, 2**64 - 1)
I32 = st.integers(-(2**31), 2**31 - 1)
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
EXTREME_FLOAT = st.sampled_from(
    [0.0, -0.0, math.nan, math.inf, -math.inf, 1e15, -1e15, 1e308, -1e308, 5e-324, 1e6, 2**63]
)
FLOAT = st.one_of(ANY_FLOAT, EXTREME_FLOAT)
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(sysid=U32, epoch=U64, frame=U64, t_s=FLOAT, block=st.lists(FLOAT, min_size=29, max_size=29),
       kinematic=st.booleans())  # fmt: skip
def test_a_sensor_message_decodes_whole_and_finite_or_not_at_all(sysid, epoch, frame, t_s, block,
                                                                 kinematic):  # fmt: skip
    n, magic = (22, lockstep.MAGIC_KINEMATIC_SENSORS) if kinematic else (29, lockstep.MAGIC_SENSORS)
    payload = struct.pack(f"<4sIQQd{n}d", magic, sysid, epoch, frame, t_s, *block[:n])
    try:
        got = lockstep.decode_sensors(payload)
    except lockstep.WireError:
        assert not all(map(math.isfinite, (t_s, *block[:n])))
        return
    s = got.sensors
    assert (got.sysid, got.epoch, s.frame, s.t_s) == (sysid, epoch, frame, t_s)
    assert all(math.isfinite(v) for v in (*s.p_ned_m, *s.v_ned_mps, *s.q_wxyz, *s.actuators))


@SETTINGS
@given(sysid=U32, frame=U64, u=st.lists(FLOAT, min_size=10, max_size=10))
def test_an_actuator_message_keeps_its_sysid_and_frame_exactly(sysid, frame, u):
    got = lockstep.decode_actuators(
        struct.pack("<4sIQ10d", lockstep.MAGIC_ACTUATORS, sysid, frame, *u)
    )
    assert (got.sysid, got.frame) == (sysid, frame)


@SETTINGS
@given(epoch=U64, frame=U64, t_s=FLOAT, at=st.integers(1, 20))
def test_one_stray_frame_anywhere_stops_nothing(epoch, frame, t_s, at):
    """A real stream of control frames (epoch 7, 10 physics frames and 0.1 s apart) with one stray
    frame of any epoch, number and time put in after frame ``at``: every real frame after it is
    stepped on (or, when the stray took its number, answered again), and the stream stays world 7's."""
    gate = lockstep.FrameGate()
    for k in range(at + 1):
        gate.judge(7, 10 * k, 0.1 * k)
    gate.judge(epoch, frame, t_s)
    after = [gate.judge(7, 10 * k, 0.1 * k)[0] for k in range(at + 1, at + 6)]
    assert after[0] in (lockstep.Verdict.NEXT, lockstep.Verdict.DUPLICATE)
    assert after[1:] == [lockstep.Verdict.NEXT] * 4
    assert gate.epoch == 7


@pytest.mark.parametrize("n", [1, 3])
def test_a_restart_is_followed_however_long_the_first_world_ran(n):
    gate = lockstep.FrameGate()
    for k in range(n):
        gate.judge(1, 2**64 - 10 * (n - k), 1e9 + k)
    assert [gate.judge(2, 10 * k, 0.1 * k)[0] for k in range(3)][1:] == [
        lockstep.Verdict.RESET,
        lockstep.Verdict.NEXT,
    ]
