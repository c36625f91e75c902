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


_GOOD_RANGE_M = 5000.0


@pytest.mark.parametrize(
    ("fields", "why"),
    [
        (dict(t_s=math.nan), "t_s nan"),
        (dict(t_s=-0.1), "t_s -0.1"),
        (dict(p_ned_m=(0.0, math.inf, -100.0)), "east inf"),
        (dict(p_ned_m=(0.0, 0.0, -math.inf)), "down -inf"),
        (dict(p_ned_m=(0.0, _GOOD_RANGE_M + 1.0, -100.0)), "east 5001.0"),
        (dict(v_ned_mps=(math.nan, 0.0, 0.0)), "speed nan"),
        (dict(v_ned_mps=(0.0, math.inf, 0.0)), "speed inf"),
        (dict(v_ned_mps=(1e200, 1e200, 0.0)), "speed"),
        (dict(yaw_rad=math.nan), "yaw nan"),
        (dict(yaw_rad=13.0), "yaw 13.0"),
        (dict(mission_seq=1001), "mission item 1001"),
        (dict(best_north_m=math.inf), "best north inf"),
        (dict(best_east_m=-_GOOD_RANGE_M - 1.0), "best east -5001.0"),
        (dict(best_fitness=-math.inf), "infinite fitness"),
    ],
)
def test_every_field_out_of_its_bounds_is_refused_with_its_name_and_value(fields, why):
    with pytest.raises(wire.WireError, match=why):
        wire.decode_state(wire.encode_state(_state(**fields)), 3, _GOOD_RANGE_M)


def test_the_bounds_themselves_are_accepted_and_a_hair_beyond_them_not():
    """Positions on the edge of the operating area, a speed of exactly MAX_SPEED_MPS (in one axis,
    and as 60-80-0), a personal best with no fitness yet: all accepted, as before the quick check."""
    r = _GOOD_RANGE_M
    for s in (
        _state(p_ned_m=(r, -r, r), best_north_m=-r, best_east_m=r),
        _state(v_ned_mps=(0.0, 0.0, -wire.MAX_SPEED_MPS)),
        _state(v_ned_mps=(60.0, 80.0, 0.0)),
        _state(yaw_rad=4 * math.pi, mission_seq=-2, t_s=0.0),
        _state(best_north_m=1.0, best_east_m=2.0),  # fitness NaN: none yet
    ):
        payload = wire.encode_state(s)
        assert wire.encode_state(wire.decode_state(payload, 3, r)) == payload  # NaN != NaN
    over = math.nextafter(wire.MAX_SPEED_MPS, math.inf)
    with pytest.raises(wire.WireError, match="speed"):
        wire.decode_state(wire.encode_state(_state(v_ned_mps=(over, 0.0, 0.0))), 3, r)
    with pytest.raises(wire.WireError, match="north"):
        wire.decode_state(wire.encode_state(_state(p_ned_m=(math.nextafter(r, 9e9), 0, 0))), 3, r)


def test_an_operating_area_without_bounds_still_refuses_an_infinite_position():
    s = wire.encode_state(_state(p_ned_m=(math.inf, 0.0, -100.0)))
    for range_m in (math.inf, math.nan):
        with pytest.raises(wire.WireError, match="north"):
            wire.decode_state(s, 3, range_m)


def test_a_key_naming_no_airship_is_refused_whatever_its_last_chunk():
    """Only ASCII digits of a value 1..255 name an airship (leading zeros allowed); a Unicode digit,
    which str.isdigit() takes and int() refuses, or a number of thousands of digits is a WireError,
    never another exception; asking again gives the same answer."""
    assert wire.sysid_of_key("airswarm/w/swarm/state/007") == 7
    for tail in ("\u00b2", "\u0665", "9" * 5000, "0" * 5000, "", "-1", "1.0", " 1", "256", "0000"):
        for _ in range(2):
            with pytest.raises(wire.WireError, match="system id"):
                wire.sysid_of_key(f"airswarm/w/swarm/state/{tail}")
    for k in (1, 255):
        assert [wire.sysid_of_key(wire.state_key("w", k)) for _ in range(2)] == [k, k]
