"""The mission microservice: uploads item by item with MISSION_REQUEST_INT, checks that keep the old
mission, retries, downloads that give back what was uploaded, and the FENCE and RALLY stores.

Every message goes over the wire format: the GCS's are packed and parsed back before the protocol
sees them, and every reply is packed and parsed as the GCS would receive it.
"""

from __future__ import annotations

import math

import pytest

from autopilot.core import Autopilot, FlightMode
from autopilot.mavlink.effects import (
    SetCurrentItem,
    SetGeofence,
    SetMission,
    SetRallyPoints,
    apply_effect,
)
from autopilot.mavlink.geo import Home, deg_to_e7, ned_to_geodetic
from autopilot.mavlink.messages import mavlink
from autopilot.mavlink.mission_protocol import (
    FENCE,
    MISSION,
    RALLY,
    FenceCircle,
    FencePolygon,
    MissionProtocol,
    RallyPoint,
    mission_current_for,
    to_mission_item,
    wire_item,
)
from autopilot.mission import MissionCommand, MissionItem
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params

HOME = Home()
NAN = math.nan
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
AMSL = mavlink.MAV_FRAME_GLOBAL_INT
FRAME_MISSION = mavlink.MAV_FRAME_MISSION
GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
OTHER_GCS = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
VEHICLE = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
R = mavlink  # MAV_MISSION_RESULT values


def wire(msg, sender=GCS):
    """``msg`` as the airship receives it: packed by ``sender``, parsed back."""
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(sender)))


def received(outcome):
    """The outcome's messages as the GCS receives them (which also proves they pack)."""
    return [mavlink.MAVLink(None).decode(bytearray(m.pack(VEHICLE))) for m in outcome.messages]


def latlon_e7(north_m, east_m):
    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, HOME)
    return deg_to_e7(lat), deg_to_e7(lon)


def item(
    seq, command, ne=None, z=0.0, frame=REL, p=(0.0, 0.0, 0.0, NAN), mission_type=MISSION, xy=None
):
    """A MISSION_ITEM_INT to airship 1 at ``ne`` metres from home (None: latitude = longitude = 0)."""
    if xy is None:
        xy = latlon_e7(*ne) if ne is not None else (0, 0)
    return mavlink.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, int(seq == 0), 1, *p, *xy, z, mission_type
    )


def five_item_mission():
    """Takeoff here, a waypoint 300 m north, speed 8 m/s, a 60 s loiter, return."""
    return [
        item(0, R.MAV_CMD_NAV_TAKEOFF, None, 50.0),
        item(1, R.MAV_CMD_NAV_WAYPOINT, (300.0, 0.0), 80.0, p=(0.0, 15.0, 0.0, NAN)),
        item(2, R.MAV_CMD_DO_CHANGE_SPEED, None, NAN, FRAME_MISSION, (1.0, 8.0, -1.0, 0.0)),
        item(3, R.MAV_CMD_NAV_LOITER_TIME, (300.0, 300.0), 680.0, AMSL, (60.0, 0.0, 25.0, NAN)),
        item(4, R.MAV_CMD_NAV_RETURN_TO_LAUNCH, None, 0.0, FRAME_MISSION, (NAN,) * 4),
    ]


def count_msg(n, mission_type=MISSION):
    return mavlink.MAVLink_mission_count_message(1, 1, n, mission_type)


def upload(proto, items, mission_type=MISSION, t_s=0.0, sender=GCS):
    """Run an upload to its end; returns (requested seqs, final outcome)."""
    out = proto.handle(wire(count_msg(len(items), mission_type), sender), t_s)
    requested = []
    while True:
        replies = received(out)
        request = replies[-1]
        if request.get_type() != "MISSION_REQUEST_INT":
            return requested, out
        assert (request.target_system, request.target_component) == (
            sender.srcSystem,
            sender.srcComponent,
        )
        assert request.mission_type == mission_type
        requested.append(request.seq)
        out = proto.handle(wire(items[request.seq], sender), t_s)


def ack_of(outcome):
    acks = [m for m in received(outcome) if m.get_type() == "MISSION_ACK"]
    assert len(acks) == 1, received(outcome)
    return acks[0]


def texts(outcome):
    return [m.text for m in received(outcome) if m.get_type() == "STATUSTEXT"]


@pytest.fixture
def proto():
    return MissionProtocol(home=HOME)


@pytest.fixture
def loaded(proto):
    """A protocol holding the five-item mission."""
    upload(proto, five_item_mission())
    return proto


# --- upload ---------------------------------------------------------------------------------------


def test_full_upload_asks_for_every_item_with_mission_request_int(proto):
    requested, out = upload(proto, five_item_mission())
    assert requested == [0, 1, 2, 3, 4]
    ack = ack_of(out)
    assert (ack.type, ack.mission_type, ack.target_system) == (R.MAV_MISSION_ACCEPTED, MISSION, 255)
    (effect,) = out.effects
    assert isinstance(effect, SetMission) and effect.items == proto.mission
    assert len(proto.items()) == 5 and not proto.uploading


def test_upload_converts_to_local_ned(proto):
    upload(proto, five_item_mission())
    takeoff, waypoint, speed, loiter, rtl = proto.mission
    assert takeoff.command is MissionCommand.TAKEOFF
    assert math.isnan(takeoff.north_m) and takeoff.down_m == pytest.approx(-50.0)
    assert waypoint.command is MissionCommand.WAYPOINT
    assert waypoint.north_m == pytest.approx(300.0, abs=0.02)  # degE7 is about 1.1 cm
    assert waypoint.east_m == pytest.approx(0.0, abs=0.02)
    assert waypoint.down_m == pytest.approx(-80.0)  # relative frame: down = -alt
    assert waypoint.acceptance_radius_m == pytest.approx(15.0)
    assert speed == MissionItem(MissionCommand.CHANGE_SPEED, speed_mps=8.0)
    assert loiter.command is MissionCommand.LOITER_TIME
    assert (loiter.north_m, loiter.east_m) == (pytest.approx(300.0, abs=0.02),) * 2
    assert loiter.down_m == pytest.approx(-80.0)  # AMSL frame: -(680 - 600)
    assert (loiter.hold_s, loiter.hover_radius_m) == (60.0, 25.0)
    assert rtl.command is MissionCommand.RETURN_TO_LAUNCH


def test_mavsdk_style_mission_is_accepted(proto):
    """What MAVSDK's upload_mission sends: yaw NaN, DO_CHANGE_SPEED with z NaN, RTL with NaN params,
    a NAV_DELAY for a loiter time."""
    items = [
        item(0, R.MAV_CMD_NAV_WAYPOINT, (100.0, 0.0), 30.0, p=(0.5, 1.0, 0.0, NAN)),
        item(1, R.MAV_CMD_DO_CHANGE_SPEED, None, NAN, FRAME_MISSION, (1.0, 5.0, -1.0, 0.0)),
        item(2, R.MAV_CMD_NAV_DELAY, None, 0.0, FRAME_MISSION, (10.0, -1.0, -1.0, -1.0)),
        item(3, R.MAV_CMD_NAV_RETURN_TO_LAUNCH, None, 0.0, FRAME_MISSION, (NAN,) * 4),
    ]
    _, out = upload(proto, items)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    delay = proto.mission[2]
    assert delay.command is MissionCommand.LOITER_TIME and delay.hold_s == 10.0
    assert math.isnan(delay.north_m)  # a hover where the airship is


def test_legacy_mission_item_is_converted(proto):
    lat, lon, _ = ned_to_geodetic(200.0, -100.0, 0.0, HOME)
    legacy = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, R.MAV_CMD_NAV_WAYPOINT, 1, 1,
        0.0, 0.0, 0.0, NAN, lat, lon, 60.0,
    )  # fmt: skip
    _, out = upload(proto, [legacy])
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    (wp,) = proto.mission
    # float32 degrees on the wire: about 0.5 m of resolution at this longitude
    assert (wp.north_m, wp.east_m) == (
        pytest.approx(200.0, abs=1.0),
        pytest.approx(-100.0, abs=1.0),
    )
    assert wp.acceptance_radius_m == 10.0  # param2 0: the GDN_ACC_RAD default


def wp(p=(0.0, 0.0, 0.0, NAN), z=50.0, frame=REL, xy=None, command=R.MAV_CMD_NAV_WAYPOINT):
    return item(1, command, (10.0, 0.0), z, frame, p, xy=xy)


def do(command, *p):
    return item(1, command, None, 0.0, FRAME_MISSION, p)


BAD_ITEMS = {
    "hold time NaN": (wp(p=(NAN, 0, 0, NAN)), R.MAV_MISSION_INVALID_PARAM1),
    "negative acceptance radius": (wp(p=(0, -1, 0, 0)), R.MAV_MISSION_INVALID_PARAM2),
    "loiter radius NaN": (
        wp(p=(0, 0, NAN, 0), command=R.MAV_CMD_NAV_LOITER_UNLIM),
        R.MAV_MISSION_INVALID_PARAM3,
    ),
    "negative turns": (
        wp(p=(-2, 0, 20, 0), command=R.MAV_CMD_NAV_LOITER_TURNS),
        R.MAV_MISSION_INVALID_PARAM1,
    ),
    "latitude 91": (wp(xy=(910_000_000, 0)), R.MAV_MISSION_INVALID_PARAM5_X),
    "longitude -181": (wp(xy=(1, -1_810_000_000)), R.MAV_MISSION_INVALID_PARAM6_Y),
    "altitude infinite": (wp(z=math.inf), R.MAV_MISSION_INVALID_PARAM7),
    "below home": (wp(z=-5.0), R.MAV_MISSION_INVALID_PARAM7),
    "AMSL below home": (wp(z=590.0, frame=AMSL), R.MAV_MISSION_INVALID_PARAM7),
    "takeoff to the ground": (
        wp(z=0.0, command=R.MAV_CMD_NAV_TAKEOFF),
        R.MAV_MISSION_INVALID_PARAM7,
    ),
    "unsupported command": (do(R.MAV_CMD_DO_SET_SERVO, 1, 1500, 0, 0), R.MAV_MISSION_UNSUPPORTED),
    "fence item in a mission": (
        wp(p=(50, 0, 0, 0), command=R.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION),
        R.MAV_MISSION_UNSUPPORTED,
    ),
    "local frame": (wp(frame=mavlink.MAV_FRAME_LOCAL_NED), R.MAV_MISSION_UNSUPPORTED_FRAME),
    "terrain frame": (
        wp(frame=mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT),
        R.MAV_MISSION_UNSUPPORTED_FRAME,
    ),
    "waypoint in the mission frame": (wp(frame=FRAME_MISSION), R.MAV_MISSION_UNSUPPORTED_FRAME),
    "jump out of the mission": (do(R.MAV_CMD_DO_JUMP, 9, 1, 0, 0), R.MAV_MISSION_INVALID_PARAM1),
    "jump repeat -1": (do(R.MAV_CMD_DO_JUMP, 0, -1, 0, 0), R.MAV_MISSION_INVALID_PARAM2),
    "speed 50 m/s": (do(R.MAV_CMD_DO_CHANGE_SPEED, 1, 50, -1, 0), R.MAV_MISSION_INVALID_PARAM2),
    "climb speed": (do(R.MAV_CMD_DO_CHANGE_SPEED, 2, 5, -1, 0), R.MAV_MISSION_INVALID_PARAM1),
    "delay to a time of day": (do(R.MAV_CMD_NAV_DELAY, -1, 12, 0, 0), R.MAV_MISSION_INVALID_PARAM1),
}


@pytest.mark.parametrize("name", BAD_ITEMS)
def test_bad_item_ends_the_upload_and_keeps_the_old_mission(loaded, name):
    bad, result = BAD_ITEMS[name]
    old_items, old_mission = loaded.items(), loaded.mission
    items = [item(0, R.MAV_CMD_NAV_WAYPOINT, (50, 50), 40), bad, item(2, R.MAV_CMD_NAV_LAND)]
    requested, out = upload(loaded, items)
    assert requested == [0, 1]  # the upload stops at the bad item
    assert ack_of(out).type == result
    assert texts(out) and texts(out)[0].startswith("Mission rejected: item 1")
    assert out.effects == ()
    assert loaded.items() == old_items and loaded.mission == old_mission
    assert not loaded.uploading


def test_legacy_item_with_infinite_latitude_is_refused(loaded):
    legacy = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, R.MAV_CMD_NAV_WAYPOINT, 1, 1,
        0.0, 0.0, 0.0, NAN, math.inf, 0.0, 60.0,
    )  # fmt: skip
    _, out = upload(loaded, [legacy])
    assert ack_of(out).type == R.MAV_MISSION_INVALID_PARAM5_X
    assert len(loaded.mission) == 5


def test_count_above_capacity_is_no_space(loaded):
    out = loaded.handle(wire(count_msg(1001)), 0.0)
    assert ack_of(out).type == R.MAV_MISSION_NO_SPACE
    assert len(loaded.mission) == 5 and not loaded.uploading


def test_wrong_seq_is_ignored_and_the_request_sent_again(proto):
    items = five_item_mission()
    proto.handle(wire(count_msg(5)), 0.0)
    proto.handle(wire(items[0]), 0.1)  # -> request 1
    for stray in (items[0], items[3]):  # a duplicate, one from the future
        (again,) = received(proto.handle(wire(stray), 0.2))
        assert (again.get_type(), again.seq) == ("MISSION_REQUEST_INT", 1)
    assert proto.uploading


def test_seq_beyond_the_count_is_invalid_sequence(loaded):
    loaded.handle(wire(count_msg(2)), 0.0)
    out = loaded.handle(wire(item(7, R.MAV_CMD_NAV_LAND)), 0.1)
    assert ack_of(out).type == R.MAV_MISSION_INVALID_SEQUENCE
    assert len(loaded.mission) == 5


def test_timeout_asks_again_five_times_then_gives_up(loaded):
    loaded.handle(wire(count_msg(3)), 0.0)
    assert loaded.tick(1.4).messages == ()  # not yet 1.5 s
    t = 0.0
    for _ in range(5):
        t += 1.5
        (again,) = received(loaded.tick(t))
        assert (again.get_type(), again.seq) == ("MISSION_REQUEST_INT", 0)
    out = loaded.tick(t + 1.5)
    assert ack_of(out).type == R.MAV_MISSION_OPERATION_CANCELLED
    assert not loaded.uploading and len(loaded.mission) == 5
    late = loaded.handle(wire(item(0, R.MAV_CMD_NAV_LAND)), t + 2.0)
    assert late.messages == () and len(loaded.mission) == 5


def test_an_item_in_time_resets_the_retries(proto):
    items = five_item_mission()
    proto.handle(wire(count_msg(5)), 0.0)
    t = 0.0
    for seq in range(5):
        for _ in range(4):  # four timeouts at every item: never five in a row
            t += 1.5
            assert received(proto.tick(t))[0].seq == seq
        out = proto.handle(wire(items[seq]), t)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED


def test_a_new_count_restarts_the_upload(proto):
    items = five_item_mission()
    proto.handle(wire(count_msg(5)), 0.0)
    proto.handle(wire(items[0]), 0.1)
    (request,) = received(proto.handle(wire(count_msg(2)), 0.2))
    assert request.seq == 0
    short = [item(0, R.MAV_CMD_NAV_WAYPOINT, (10, 10), 30), item(1, R.MAV_CMD_NAV_LAND)]
    proto.handle(wire(short[0]), 0.3)
    out = proto.handle(wire(short[1]), 0.4)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED and len(proto.mission) == 2


def test_count_from_another_gcs_during_an_upload_is_denied(proto):
    proto.handle(wire(count_msg(5)), 0.0)
    out = proto.handle(wire(count_msg(2), OTHER_GCS), 0.1)
    ack = ack_of(out)
    assert (ack.type, ack.target_system) == (R.MAV_MISSION_DENIED, 254)
    _, done = upload(proto, five_item_mission())  # the first GCS carries on (restarting is fine)
    assert ack_of(done).type == R.MAV_MISSION_ACCEPTED


def test_items_from_another_gcs_are_ignored(proto):
    proto.handle(wire(count_msg(1)), 0.0)
    out = proto.handle(wire(item(0, R.MAV_CMD_NAV_LAND), OTHER_GCS), 0.1)
    assert out.messages == () and proto.uploading


def test_lost_final_ack_is_sent_again(loaded):
    last = five_item_mission()[-1]
    out = loaded.handle(wire(last), 5.0)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED and out.effects == ()


def test_gcs_ack_cancels_its_upload(loaded):
    loaded.handle(wire(count_msg(3)), 0.0)
    cancel = mavlink.MAVLink_mission_ack_message(1, 1, R.MAV_MISSION_OPERATION_CANCELLED, MISSION)
    assert loaded.handle(wire(cancel), 0.1).messages == ()
    assert not loaded.uploading and len(loaded.mission) == 5


def test_count_of_zero_clears(loaded):
    out = loaded.handle(wire(count_msg(0)), 0.0)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    assert out.effects == (SetMission(()),)
    assert loaded.items() == () and loaded.mission == ()


# --- download -------------------------------------------------------------------------------------


def download(proto, mission_type=MISSION, request=mavlink.MAVLink_mission_request_int_message):
    request_list = mavlink.MAVLink_mission_request_list_message(1, 1, mission_type)
    (count,) = received(proto.handle(wire(request_list), 0.0))
    assert count.get_type() == "MISSION_COUNT" and count.mission_type == mission_type
    got = []
    for seq in range(count.count):
        (reply,) = received(proto.handle(wire(request(1, 1, seq, mission_type)), 0.1))
        got.append(reply)
    done = mavlink.MAVLink_mission_ack_message(1, 1, R.MAV_MISSION_ACCEPTED, mission_type)
    proto.handle(wire(done), 0.2)
    return got


def fields(msg):
    d = msg.to_dict()
    return {k: v for k, v in d.items() if k not in ("target_system", "target_component")}


def test_download_gives_back_exactly_what_was_uploaded(loaded):
    got = download(loaded)
    assert [m.get_type() for m in got] == ["MISSION_ITEM_INT"] * 5
    assert all((m.target_system, m.target_component) == (255, 190) for m in got)
    sent = [fields(wire(m)) for m in five_item_mission()]

    def same(a, b):  # NaN == NaN for this purpose
        return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))

    for d, s in zip((fields(m) for m in got), sent, strict=True):
        assert d.keys() == s.keys() and all(same(d[k], s[k]) for k in d), (d, s)


def test_plain_mission_request_is_answered_with_mission_item_int(loaded):
    got = download(loaded, request=mavlink.MAVLink_mission_request_message)
    assert [m.get_type() for m in got] == ["MISSION_ITEM_INT"] * 5


def test_request_beyond_the_list_is_invalid_sequence(loaded):
    out = loaded.handle(wire(mavlink.MAVLink_mission_request_int_message(1, 1, 5, MISSION)), 0.0)
    assert ack_of(out).type == R.MAV_MISSION_INVALID_SEQUENCE


def test_a_download_is_served_from_its_snapshot(loaded):
    list_msg = mavlink.MAVLink_mission_request_list_message(1, 1, MISSION)
    loaded.handle(wire(list_msg), 0.0)
    upload(loaded, [item(0, R.MAV_CMD_NAV_LAND)], sender=OTHER_GCS)  # meanwhile
    assert len(loaded.items()) == 1
    req = mavlink.MAVLink_mission_request_int_message(1, 1, 4, MISSION)
    (reply,) = received(loaded.handle(wire(req), 0.5))
    assert reply.command == R.MAV_CMD_NAV_RETURN_TO_LAUNCH  # item 4 of the list it was promised


def test_a_mission_from_elsewhere_can_be_downloaded(proto):
    mission = (
        MissionItem(MissionCommand.TAKEOFF, down_m=-40.0),
        MissionItem(
            MissionCommand.WAYPOINT, 250.0, -120.0, -60.0, acceptance_radius_m=12.0, hold_s=3.0
        ),
        MissionItem(MissionCommand.CHANGE_SPEED, speed_mps=7.0),
        MissionItem(MissionCommand.LOITER_TURNS, 0.0, 400.0, -60.0, hover_radius_m=30.0, turns=2.0),
        MissionItem(MissionCommand.JUMP, jump_to=1, repeat=2),
        MissionItem(MissionCommand.LAND, 10.0, 10.0),
    )
    proto.load_mission(mission)
    got = download(proto)
    back = [to_mission_item(wire_item(m), HOME) for m in got]
    assert [b.command for b in back] == [m.command for m in mission]
    for b, m in zip(back, mission, strict=True):
        for name in ("north_m", "east_m", "down_m"):
            x, y = getattr(b, name), getattr(m, name)
            assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, abs=0.02), name
        assert (b.hold_s, b.turns, b.repeat, b.jump_to) == (m.hold_s, m.turns, m.repeat, m.jump_to)
    assert back[1].acceptance_radius_m == 12.0 and back[3].hover_radius_m == 30.0
    assert back[2].speed_mps == 7.0
    assert got[1].frame == REL  # what MAVSDK's download insists on


# --- clear, current -------------------------------------------------------------------------------


def test_clear_all_clears_the_mission(loaded):
    out = loaded.handle(wire(mavlink.MAVLink_mission_clear_all_message(1, 1, MISSION)), 0.0)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    assert out.effects == (SetMission(()),) and loaded.mission == ()


def test_clear_all_types_clears_fence_and_rally_too(loaded):
    upload(loaded, [item(0, R.MAV_CMD_NAV_RALLY_POINT, (10, 10), 50, mission_type=RALLY)], RALLY)
    assert loaded.rally
    all_types = mavlink.MAVLink_mission_clear_all_message(1, 1, mavlink.MAV_MISSION_TYPE_ALL)
    out = loaded.handle(wire(all_types), 0.0)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    assert loaded.mission == () and loaded.rally == () and loaded.items(RALLY) == ()
    assert out.effects == (SetMission(()), SetGeofence(()), SetRallyPoints(()))


def test_set_current(loaded):
    out = loaded.handle(wire(mavlink.MAVLink_mission_set_current_message(1, 1, 3)), 0.0)
    (current,) = received(out)
    assert (current.get_type(), current.seq, current.total) == ("MISSION_CURRENT", 3, 5)
    assert out.effects == (SetCurrentItem(3),)
    out = loaded.handle(wire(mavlink.MAVLink_mission_set_current_message(1, 1, 9)), 0.0)
    assert out.effects == () and texts(out) == ["No mission item 9 (mission has 5)"]


def test_effects_reach_the_autopilot_and_mission_current_follows():
    P = noamay_params()
    autopilot = Autopilot(P, load_trim_table(P))
    proto = MissionProtocol(home=HOME)
    _, out = upload(proto, five_item_mission())
    assert all(apply_effect(autopilot, e) for e in out.effects)
    assert autopilot.mission == proto.mission
    current = mission_current_for(autopilot)
    assert (current.total, current.mission_state) == (5, mavlink.MISSION_STATE_NOT_STARTED)
    assert autopilot.set_mode(FlightMode.MISSION)
    assert mission_current_for(autopilot).mission_state == mavlink.MISSION_STATE_ACTIVE
    apply_effect(autopilot, SetMission(()))
    assert mission_current_for(autopilot).total == 65535  # MAVLink: no mission


def test_messages_for_another_system_or_component_are_ignored(loaded):
    for target in ((2, 1), (1, 2)):
        msg = mavlink.MAVLink_mission_request_list_message(*target, MISSION)
        assert loaded.handle(wire(msg), 0.0).messages == ()
    broadcast = mavlink.MAVLink_mission_request_list_message(0, 0, MISSION)
    assert received(loaded.handle(wire(broadcast), 0.0))[0].count == 5


# --- fence and rally ------------------------------------------------------------------------------


def fence(seq, command, ne, p1, p2=0.0):
    return item(seq, command, ne, 0.0, REL, (p1, p2, 0.0, 0.0), FENCE)


POLY_IN = R.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLY_OUT = R.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_OUT = R.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
CIRCLE_IN = R.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION


def test_fence_upload_keeps_polygons_and_circles_and_leaves_the_mission(loaded):
    square = [(-500, -500), (-500, 500), (500, 500), (500, -500)]
    items = [fence(i, POLY_IN, ne, 4, 1) for i, ne in enumerate(square)]
    items.append(fence(4, CIRCLE_OUT, (100, 100), 30.0))
    requested, out = upload(loaded, items, FENCE)
    assert requested == [0, 1, 2, 3, 4]
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    assert out.effects == (SetGeofence(loaded.fence),)  # the autopilot enforces it
    polygon, circle = loaded.fence
    assert isinstance(polygon, FencePolygon) and polygon.inclusion and polygon.group == 1
    assert [(round(n), round(e)) for n, e in polygon.vertices_ne_m] == square
    assert isinstance(circle, FenceCircle) and not circle.inclusion and circle.radius_m == 30.0
    assert len(loaded.mission) == 5
    assert [m.command for m in download(loaded, FENCE)] == [POLY_IN] * 4 + [CIRCLE_OUT]


@pytest.mark.parametrize(
    "items",
    [
        [
            fence(0, POLY_IN, (0, 10), 4),
            fence(1, POLY_IN, (9, 9), 4),
            fence(2, CIRCLE_OUT, (5, 5), 3),
        ],
        [fence(0, POLY_IN, (0, 10), 2), fence(1, POLY_IN, (10, 10), 2)],
        [fence(0, POLY_OUT, (0, 10), 3), fence(1, POLY_OUT, (10, 10), 3)],
        [fence(0, CIRCLE_OUT, (5, 5), -1.0)],
    ],
    ids=["interrupted polygon", "two vertices", "polygon past the count", "negative radius"],
)
def test_bad_fence_is_refused_with_param1(proto, items):
    _, out = upload(proto, items, FENCE)
    assert ack_of(out).type == R.MAV_MISSION_INVALID_PARAM1
    assert proto.fence == () and proto.items(FENCE) == ()


def test_a_radius_0_circle_at_0_0_is_stored_but_not_enforced_as_px4_does(loaded):
    """MAVSDK-Python's geofence example: its polygon with the "no circle" placeholder, an
    inclusion circle of radius 0 at latitude = longitude = 0. PX4 accepts the upload and drops
    the circle from its fence (it does not contain home) with a critical STATUSTEXT."""
    square = [(-11, -8), (11, -8), (11, 8), (-11, 8)]
    items = [fence(i, POLY_IN, ne, 4) for i, ne in enumerate(square)]
    items.append(item(4, CIRCLE_IN, None, 0.0, REL, (0.0, 0.0, 0.0, 0.0), FENCE))  # at 0, 0
    _, out = upload(loaded, items, FENCE)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    warnings = [m for m in received(out) if m.get_type() == "STATUSTEXT"]
    assert [(t.severity, t.text) for t in warnings] == [
        (R.MAV_SEVERITY_CRITICAL, "Geofence invalid, doesn't contain Home position")
    ]
    (polygon,) = loaded.fence  # only the polygon is enforced
    assert isinstance(polygon, FencePolygon) and polygon.inclusion
    assert out.effects == (SetGeofence(loaded.fence),)
    back = download(loaded, FENCE)  # the store keeps what was uploaded
    assert [m.command for m in back] == [POLY_IN] * 4 + [CIRCLE_IN]
    assert (back[4].x, back[4].y, back[4].param1) == (0, 0, 0.0)


def test_rally_points_are_kept_in_local_ned(loaded):
    items = [
        item(0, R.MAV_CMD_NAV_RALLY_POINT, (200, 0), 50, mission_type=RALLY),
        item(1, R.MAV_CMD_NAV_RALLY_POINT, (0, -300), 700, AMSL, mission_type=RALLY),
    ]
    _, out = upload(loaded, items, RALLY)
    assert ack_of(out).type == R.MAV_MISSION_ACCEPTED
    assert out.effects == (SetRallyPoints(loaded.rally),)  # RETURN may fly to them
    a, b = loaded.rally
    assert isinstance(a, RallyPoint)
    assert (a.north_m, a.down_m) == (pytest.approx(200.0, abs=0.02), pytest.approx(-50.0))
    assert (b.east_m, b.down_m) == (pytest.approx(-300.0, abs=0.02), pytest.approx(-100.0))
    assert len(loaded.mission) == 5
    no_altitude = [item(0, R.MAV_CMD_NAV_RALLY_POINT, (200, 0), NAN, mission_type=RALLY)]
    _, out = upload(loaded, no_altitude, RALLY)
    assert ack_of(out).type == R.MAV_MISSION_INVALID_PARAM7 and len(loaded.rally) == 2


def test_unknown_mission_type_is_unsupported(proto):
    out = proto.handle(wire(count_msg(2, mission_type=7)), 0.0)
    assert ack_of(out).type == R.MAV_MISSION_UNSUPPORTED
