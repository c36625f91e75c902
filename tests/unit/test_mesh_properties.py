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
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from sim_bridge import lockstep
from swarm import wire
from swarm.agent import (
    FUTURE_TOLERANCE_S,
    PLAUSIBLE_SLACK_M,
    PLAUSIBLE_SPEED_MPS,
    AgentConfig,
    SwarmAgent,
    SwarmMission,
)
from swarm.types import MemberState

U32 = st.integers(0, 2**32 - 1)
U64 = st.integers(0, 2**64 - 1)
I32 = st.integers(-(2**31), 2**31 - 1)
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
EXTREME_FLOAT = st.sampled_from(
    [0.0, -0.0, math.nan, math.inf, -math.inf, 1e15, -1e15, 1e308, -1e308, 5e-324, 1e6, 2**63]
)
FLOAT = st.one_of(ANY_FLOAT, EXTREME_FLOAT)
SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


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


# --- the swarm wire and the agent ---------------------------------------------------------------

RANGE_M = 20_000.0


@SETTINGS
@given(sysid=U32, t_s=FLOAT, p=st.lists(FLOAT, min_size=3, max_size=3),
       v=st.lists(FLOAT, min_size=3, max_size=3), yaw=FLOAT, seq=I32,
       best=st.lists(FLOAT, min_size=3, max_size=3))  # fmt: skip
def test_a_member_state_decodes_inside_its_bounds_or_not_at_all(sysid, t_s, p, v, yaw, seq, best):
    payload = struct.pack("<4sId3d3ddi3d", wire.MAGIC_STATE, sysid, t_s, *p, *v, yaw, seq, *best)
    try:
        s = wire.decode_state(payload, key_sysid=sysid if sysid % 2 else None, range_m=RANGE_M)
    except wire.WireError:
        return
    assert 1 <= s.sysid <= 255 and math.isfinite(s.t_s) and s.t_s >= 0.0
    assert all(math.isfinite(x) and abs(x) <= RANGE_M for x in s.p_ned_m)
    assert math.hypot(*s.v_ned_mps) <= wire.MAX_SPEED_MPS and math.isfinite(s.yaw_rad)
    assert -2 <= s.mission_seq <= wire.MAX_ITEMS


@SETTINGS
@given(version=U64, origin=U32, flags=st.integers(0, 255), start=I32,
       n=FLOAT, e=FLOAT, d=FLOAT, speed=FLOAT, jump=I32, repeat=I32)  # fmt: skip
def test_a_mission_decodes_inside_the_operating_area_or_not_at_all(version, origin, flags, start,
                                                                   n, e, d, speed, jump, repeat):  # fmt: skip
    head = struct.pack("<4sQIBiH", wire.MAGIC_MISSION, version, origin, flags, start, 1)
    item = struct.pack("<B8dii", 0, n, e, d, 20.0, 0.0, 20.0, speed, 0.0, jump, repeat)
    try:
        m = wire.decode_mission(head + item, range_m=RANGE_M)
    except wire.WireError:
        return
    (it,) = m.items
    assert m.version == version and 1 <= m.origin_sysid <= 255
    assert all(math.isnan(x) or abs(x) <= RANGE_M for x in (it.north_m, it.east_m, it.down_m))
    # whatever version it had, the next one made after it is on the wire and supersedes it
    nxt = SwarmMission((version + 1) % 2**64, 1, m.items)
    assert nxt.supersedes(m)
    wire.encode_mission(nxt)


@SETTINGS
@given(t_s=FLOAT, dn=FLOAT, de=FLOAT, dd=FLOAT, now=st.floats(0.0, 1e6))
@example(t_s=0.0, dn=0.0, de=0.0, dd=1.0, now=0.0625)  # between the two: judged on the one before
def test_one_state_moves_a_member_no_further_than_an_airship_flies(t_s, dn, de, dd, now):
    """A member heard twice, last at ``now`` at the origin; one more state of any time and place
    (that the decoder lets through): if taken, it is no further in the future than the tolerance and no
    further away than an airship flies since the state it was judged against: the last one, or for
    a state stamped between the two, the one before (the agent then takes the last for a stray,
    swarm/agent.py)."""
    agent = SwarmAgent(1, AgentConfig())
    agent.member_alive(2)
    agent.advance_clock(now)
    for t in (now - 0.1, now):  # a history of two states: the second confirms the first
        agent.receive_state(MemberState(2, t, (0.0, 0.0, -150.0), (0.0, 0.0, 0.0), 0.0), 0.0)
    state = MemberState(2, t_s, (dn, de, -150.0 + dd), (0.0, 0.0, 0.0), 0.0)
    try:
        state = wire.decode_state(wire.encode_state(state), 2, RANGE_M)
    except wire.WireError:
        return
    if agent.receive_state(state, 0.1):
        (heard,) = agent.others(0.1)
        assert heard.t_s <= now + FUTURE_TOLERANCE_S
        moved = math.dist(heard.p_ned_m, (0.0, 0.0, -150.0))
        judged_against_s = now if heard.t_s >= now else now - 0.1
        assert heard.t_s >= now - 0.1  # never older than the history it was judged against
        assert (
            moved <= PLAUSIBLE_SPEED_MPS * (heard.t_s - judged_against_s) + PLAUSIBLE_SLACK_M + 1e-9
        )
