"""The swarm mesh's codec: round trips, and every kind of bad payload refused with a reason."""

from __future__ import annotations

import math
import struct

import pytest

from autopilot.mission import MissionCommand, MissionItem
from swarm import wire
from swarm.agent import SwarmMission
from swarm.types import MemberState


def _state(**kw) -> MemberState:
    base = dict(sysid=3, t_s=12.5, p_ned_m=(100.0, -20.0, -150.0), v_ned_mps=(5.0, 1.0, 0.0),
                yaw_rad=0.3, mission_seq=2)  # fmt: skip
    base.update(kw)
    return MemberState(**base)


def _mission() -> SwarmMission:
    items = (
        MissionItem(MissionCommand.LOITER_TIME, 300.0, 0.0, -150.0, hold_s=20.0),
        MissionItem(MissionCommand.CHANGE_SPEED, speed_mps=8.0),
        MissionItem(MissionCommand.WAYPOINT, 500.0, 300.0, -150.0, acceptance_radius_m=15.0),
        MissionItem(MissionCommand.JUMP, jump_to=0, repeat=2),
        MissionItem(MissionCommand.RETURN_TO_LAUNCH),
    )
    return SwarmMission(7, 2, items, active=True, start_seq=1)


def test_member_state_round_trips_with_and_without_a_personal_best():
    s = _state()
    back = wire.decode_state(wire.encode_state(s), key_sysid=3)
    assert back.sysid == 3 and back.p_ned_m == s.p_ned_m and back.mission_seq == 2
    assert math.isnan(back.best_fitness)
    rpso = _state(best_north_m=10.0, best_east_m=5.0, best_fitness=0.7)
    assert wire.decode_state(wire.encode_state(rpso)) == rpso
    assert len(wire.encode_state(s)) == 100


def test_swarm_mission_round_trips_every_field():
    m = _mission()
    back = wire.decode_mission(wire.encode_mission(m))
    assert (back.version, back.origin_sysid, back.active, back.start_seq) == (7, 2, True, 1)
    for a, b in zip(back.items, m.items, strict=True):
        assert a.command is b.command and a.jump_to == b.jump_to and a.repeat == b.repeat
        for name in ("north_m", "east_m", "down_m", "hold_s", "speed_mps", "acceptance_radius_m"):
            x, y = getattr(a, name), getattr(b, name)
            assert x == y or (math.isnan(x) and math.isnan(y))


@pytest.mark.parametrize(
    ("payload", "why"),
    [
        (b"", "bytes"),
        (b"ASM1" + bytes(10), "bytes"),
        (b"XXXX" + wire.encode_state(_state())[4:], "magic"),
        (wire.encode_state(_state(p_ned_m=(math.nan, 0.0, -100.0))), "north"),
        (wire.encode_state(_state(p_ned_m=(5.0e6, 0.0, -100.0))), "north"),
        (wire.encode_state(_state(v_ned_mps=(300.0, 0.0, 0.0))), "speed"),
        (wire.encode_state(_state(t_s=math.inf)), "t_s"),
        (wire.encode_state(_state(mission_seq=-7)), "mission item"),
        (wire.encode_state(_state(best_fitness=math.inf)), "fitness"),
    ],
)
def test_a_bad_member_state_is_refused_with_a_reason(payload, why):
    with pytest.raises(wire.WireError, match=why):
        wire.decode_state(payload)


def test_a_state_on_another_airships_key_is_refused():
    with pytest.raises(wire.WireError, match="key"):
        wire.decode_state(wire.encode_state(_state(sysid=3)), key_sysid=1)
    out_of_range = struct.pack("<4sId3d3ddi3d", b"ASM1", 999, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    with pytest.raises(wire.WireError, match="system id"):
        wire.decode_state(out_of_range)


def test_a_bad_mission_is_refused_with_a_reason():
    good = wire.encode_mission(_mission())
    with pytest.raises(wire.WireError, match="items in"):
        wire.decode_mission(good[:-3])
    with pytest.raises(wire.WireError, match="magic"):
        wire.decode_mission(b"ASS1" + good[4:])
    bad_lat = SwarmMission(1, 1, (MissionItem(MissionCommand.WAYPOINT, math.inf, 0.0, -100.0),))
    with pytest.raises(wire.WireError, match="north"):
        wire.decode_mission(wire.encode_mission(bad_lat))
    bad_jump = SwarmMission(1, 1, (MissionItem(MissionCommand.JUMP, jump_to=5, repeat=1),))
    with pytest.raises(wire.WireError, match="jump"):
        wire.decode_mission(wire.encode_mission(bad_jump))
    with pytest.raises(wire.WireError, match="header"):
        wire.decode_mission(wire.encode_mission(SwarmMission(1, 1, (), start_seq=4)))


def test_keys_name_their_airship():
    assert wire.sysid_of_key(wire.state_key("default", 12)) == 12
    assert wire.sysid_of_key(wire.alive_key("w", 1)) == 1
    for bad in ("airswarm/default/swarm/state/x", "airswarm/default/swarm/state/0", "a/b/300"):
        with pytest.raises(wire.WireError):
            wire.sysid_of_key(bad)


def test_a_target_tracking_mission_keeps_its_task_across_the_wire():
    from swarm.agent import SwarmTask

    m = SwarmMission(4, 2, (), active=True, task=SwarmTask.TARGET)
    back = wire.decode_mission(wire.encode_mission(m))
    assert back == m and back.task is SwarmTask.TARGET
    flags_at = 4 + 8 + 8 + 4  # magic, sim time, version, origin
    bad = bytearray(wire.encode_mission(m))
    bad[flags_at] = 0x04  # a flag this format does not know
    with pytest.raises(wire.WireError, match="unknown flags 0x04"):
        wire.decode_mission(bytes(bad))


def test_a_mission_carries_the_sim_time_it_was_sent_at_and_a_bad_one_is_refused():
    m = SwarmMission(7, 1, (), active=True)
    t_s, back = wire.decode_stamped_mission(wire.encode_mission(m, 12.3))
    assert (t_s, back) == (12.3, m)
    bad = bytearray(wire.encode_mission(m, 12.3))
    bad[4:12] = struct.pack("<d", math.nan)
    with pytest.raises(wire.WireError, match="mission time"):
        wire.decode_mission(bytes(bad))
