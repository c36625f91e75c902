"""A hostile or careless ground side against one airship's MAVLink endpoint, over loopback UDP.

What PX4 and ArduPilot promise, held here: a malformed message gets the protocol's error and ends
nothing; a stray packet from another port does not take a link's telemetry away; a storm of
parameter-list requests is answered by one list at a time. And a fuzzer (hypothesis): frames of
every message of the common dialect with arbitrary payloads (NaN and infinite floats, non-ASCII and
unterminated strings, out-of-range enums and indices), addressed to the airship or to anyone,
sent by the link's own ground station: no handler fails, the heartbeat goes on, and neither the
mission nor the parameters change but through a complete valid transaction.
"""

from __future__ import annotations

import math
import os
import re
import struct
import time
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.generator.mavcrc import x25crc

from autopilot.core import Autopilot, Measurement
from autopilot.mavlink.effects import Outcome
from autopilot.mavlink.endpoint import LIST_BURST, MavlinkEndpoint
from autopilot.mavlink.messages import mavlink
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from tests.integration.ground_socket import GroundSocket

M = mavlink
P = noamay_params()
HERE = (0.0, 0.0, -150.0)
AT_REST = Measurement(0.0, HERE, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (3.0, 0.0, 0.0),
                      (0.0, 0.0, 0.0), (0.0,) * 4)  # fmt: skip
SYSID = 1


class Rig:
    def __init__(self) -> None:
        self.ground = GroundSocket(read_timeout_s=0.02)
        self.endpoint = MavlinkEndpoint(SYSID, api_port=self.ground.port, gcs_port=None)
        self.ground.airship = self.endpoint.links[0].local
        self.autopilot = Autopilot(P, load_trim_table(P))
        self.t_s = 0.0

    def settle(self, polls: int = 3) -> list:
        """Let datagrams cross loopback and the endpoint answer; one telemetry step; what came back."""
        out = []
        for _ in range(polls):
            time.sleep(0.005)
            self.endpoint.poll(self.t_s, self.autopilot, HERE)
            self.endpoint.tick(self.t_s)
            self.t_s += 0.1
            self.endpoint.send_telemetry(replace(AT_REST, t_s=self.t_s), self.autopilot)
            out += self.ground.received()
        return out

    def drain(self, count: int, safety_s: float = 30.0) -> list:
        """Poll until the endpoint has read ``count`` more messages (its CPU budget per poll may
        leave some in the socket for the next), and return what came back."""
        target, out = self.endpoint.stats.received + count, []
        deadline = time.monotonic() + safety_s
        while self.endpoint.stats.received < target and time.monotonic() < deadline:
            out += self.settle(polls=1)
        return out

    def close(self) -> None:
        self.endpoint.close()
        self.ground.close()


@pytest.fixture
def rig():
    r = Rig()
    try:
        yield r
    finally:
        r.close()


def kinds(msgs, kind: str) -> list:
    return [m for m in msgs if m.get_type() == kind]


# --- one malformed message ------------------------------------------------------------------------
def test_a_param_set_with_a_non_ascii_name_gets_param_error_and_the_loop_goes_on(rig):
    rig.ground.send(M.MAVLink_param_set_message(SYSID, 1, b"\xff\xfeABC\xe9", 1.0, 9))
    out = rig.settle()
    (error,) = kinds(out, "PARAM_ERROR")
    assert error.error == M.MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert rig.endpoint.faults.total == 0  # handled as an unknown name, not caught as a failure
    rig.ground.send(M.MAVLink_param_request_read_message(SYSID, 1, b"NAV_LOITER_RAD", -1))
    assert [v.param_id for v in kinds(rig.settle(), "PARAM_VALUE")] == ["NAV_LOITER_RAD"]


@pytest.mark.parametrize(
    ("make", "reply", "check"),
    [
        (lambda: M.MAVLink_command_long_message(SYSID, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), "COMMAND_ACK",
         lambda r: r.command == 400 and r.result == M.MAV_RESULT_FAILED),
        (lambda: M.MAVLink_mission_count_message(SYSID, 1, 3, 0), "MISSION_ACK",
         lambda r: r.type == M.MAV_MISSION_ERROR),
        (lambda: M.MAVLink_param_set_message(SYSID, 1, b"NAV_LOITER_RAD", 5.0, 9), "PARAM_ERROR",
         lambda r: r.param_id == "NAV_LOITER_RAD"),
    ],
    ids=["command", "mission", "param"],
)  # fmt: skip
def test_a_handler_that_fails_is_answered_with_the_protocol_error_and_told_once(
    rig, capsys, make, reply, check
):
    """A defect in a handler (here: one made to fail) costs that request, not the airship."""

    def broken(*_args, **_kw):
        raise RuntimeError("a defect in the handler")

    for protocol in (rig.endpoint.commands, rig.endpoint.missions, rig.endpoint.params):
        protocol.handle = broken
    for _ in range(5):
        rig.ground.send(make())
    out = rig.drain(5) + rig.settle()
    replies = kinds(out, reply)
    assert len(replies) == 5 and all(check(r) for r in replies)
    assert kinds(out, "HEARTBEAT"), "telemetry stopped"
    assert rig.endpoint.faults.total == 5
    told = [line for line in capsys.readouterr().err.splitlines() if "failed: RuntimeError" in line]
    assert len(told) == 1, told  # once per kind, not once per message


def test_a_message_that_cannot_be_packed_is_counted_not_raised(rig):
    bad = M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"x")
    bad.severity = 999  # not a uint8: packing it raises struct.error
    rig.endpoint._send_all(Outcome((bad,)))
    assert rig.endpoint.faults.total == 1
    assert kinds(rig.settle(), "HEARTBEAT")


# --- links that stay put --------------------------------------------------------------------------
def test_a_stray_packet_from_another_port_does_not_take_the_telemetry(rig):
    stray = GroundSocket(read_timeout_s=0.02)
    stray.airship = rig.ground.airship
    try:
        assert kinds(rig.settle(), "HEARTBEAT")
        stray.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        rig.settle()
        beats = 0
        for _ in range(5):
            beats += len(kinds(rig.settle(polls=10), "HEARTBEAT"))
        assert beats >= 4, "the ground station lost its telemetry to a stray heartbeat"
        assert kinds(stray.received(), "HEARTBEAT") == []
        # a request from elsewhere is answered there, and still moves nothing
        stray.send(M.MAVLink_param_request_read_message(SYSID, 1, b"", 0))
        rig.settle()
        assert len(kinds(stray.received(), "PARAM_VALUE")) == 1
        assert kinds(rig.settle(polls=10), "HEARTBEAT")
    finally:
        stray.close()


def test_a_storm_of_parameter_list_requests_gets_whole_lists_one_at_a_time(rig):
    n = len(rig.endpoint.params)
    for _ in range(200):
        rig.ground.send(M.MAVLink_param_request_list_message(SYSID, 1))
    out = rig.drain(200) + rig.settle(polls=3 * math.ceil(n / LIST_BURST) + 10)
    values = kinds(out, "PARAM_VALUE")
    lists = sum(v.param_index == 0 for v in values)
    assert sorted(v.param_index for v in values) == sorted(list(range(n)) * lists)  # whole lists
    assert lists <= 20 and rig.endpoint.stats.coalesced == 200 - lists  # not 200 of them
    assert kinds(out, "HEARTBEAT")


# --- the fuzzer -----------------------------------------------------------------------------------
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


def _field_offsets(cls) -> dict[str, int]:
    """Byte offset of each field in a message's wire payload."""
    offsets, at = {}, 0
    tokens = _TOKEN.findall(cls.unpacker.format.lstrip("<"))
    for name, (count, code) in zip(cls.ordered_fieldnames, tokens, strict=True):
        offsets[name] = at
        at += struct.calcsize("<" + (count or "1") + code)
    return offsets


def frame(msg_id: int, payload: bytes, seq: int = 0) -> bytes:
    """A MAVLink 2 frame of ``payload`` (trailing zeros cut, as MAVLink 2 sends) with a good CRC."""
    cls = M.mavlink_map[msg_id]
    payload = payload[: cls.unpacker.size].rstrip(b"\0") or b"\0"
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq & 0xFF, 245, 190,
                         msg_id & 0xFFFF, msg_id >> 16)  # fmt: skip
    crc = x25crc(header[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    return header + payload + struct.pack("<H", crc.crc)


MESSAGE_IDS = sorted(M.mavlink_map)
CHANGE_PARAMS = {M.MAVLINK_MSG_ID_PARAM_SET}
CHANGE_MISSION = {M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL, M.MAVLINK_MSG_ID_MISSION_COUNT}


@st.composite
def hostile_frames(draw):
    msg_id = draw(st.sampled_from(MESSAGE_IDS))
    cls = M.mavlink_map[msg_id]
    payload = bytearray(draw(st.binary(min_size=0, max_size=cls.unpacker.size)))
    payload += bytes(cls.unpacker.size - len(payload))
    offsets = _field_offsets(cls)
    if draw(st.booleans()):  # addressed to this airship, so that its handlers see it
        for name, value in (("target_system", SYSID), ("target_component", 1)):
            if name in offsets:
                payload[offsets[name]] = value
    return msg_id, bytes(payload)


def _snapshot(rig: Rig):
    return dict(rig.endpoint.param_store.params.values), tuple(rig.autopilot.mission)


@pytest.fixture(scope="module")
def fuzz_rig():
    r = Rig()
    try:
        yield r
    finally:
        r.close()


FUZZ_EXAMPLES = int(
    os.environ.get("AIRSWARM_FUZZ_EXAMPLES", "30")
)  # more: AIRSWARM_FUZZ_EXAMPLES=1000
FUZZ_FRAMES_MAX = 40


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])  # fmt: skip
@given(frames=st.lists(hostile_frames(), min_size=1, max_size=FUZZ_FRAMES_MAX))
def test_no_frame_of_any_message_fails_a_handler_or_changes_state_by_itself(fuzz_rig, frames):
    rig = fuzz_rig
    rig.endpoint.set_failures(
        type(rig.endpoint.failures)()
    )  # a link muted by a fuzzed INJECT_FAILURE
    rig.settle()
    params, mission = _snapshot(rig)
    faults = rig.endpoint.faults.total
    for seq, (msg_id, payload) in enumerate(frames):
        rig.ground.send_raw(frame(msg_id, payload, seq))
    out = rig.drain(len(frames)) + rig.settle(polls=12)  # 1.2 s of sim time: a heartbeat is due
    sent = {msg_id for msg_id, _ in frames}
    assert rig.endpoint.faults.total == faults, rig.endpoint.faults.counts
    assert kinds(out, "HEARTBEAT") or rig.endpoint.failures.mavlink_off, "the heartbeat stopped"
    new_params, new_mission = _snapshot(rig)
    if not sent & CHANGE_PARAMS:
        assert new_params == params
    if not sent & CHANGE_MISSION:
        assert new_mission == mission
    # and a valid transaction still goes through after it
    rig.endpoint.set_failures(type(rig.endpoint.failures)())
    rig.settle()
    value = 30.0 if rig.endpoint.param_store["GDN_HOVER_RAD"] != 30.0 else 35.0
    rig.ground.send(M.MAVLink_param_set_message(SYSID, 1, b"NAV_LOITER_RAD", value, 9))
    rig.settle()
    assert rig.endpoint.param_store["GDN_HOVER_RAD"] == value


def test_after_the_fuzz_a_whole_mission_upload_completes(rig):
    """The mission upload itself, after a burst of hostile mission frames from the same station."""
    for seq in range(200):
        payload = bytes([seq % 256]) * 40
        rig.ground.send_raw(frame(M.MAVLINK_MSG_ID_MISSION_ITEM_INT, payload, seq))
    rig.drain(200)
    rig.ground.send(M.MAVLink_mission_count_message(SYSID, 1, 2, 0))
    lat, lon = int(-22.8184e7), int(-47.0647e7)
    for _ in range(2):
        out = rig.settle()
        for request in kinds(out, "MISSION_REQUEST_INT"):
            rig.ground.send(M.MAVLink_mission_item_int_message(
                SYSID, 1, request.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                0, 1, 0, 0, 0, math.nan, lat + 1000 * (request.seq + 1), lon, 50.0, 0))  # fmt: skip
    out = rig.settle()
    acks = kinds(out, "MISSION_ACK")
    assert acks and acks[-1].type == M.MAV_MISSION_ACCEPTED
    assert len(rig.autopilot.mission) == 2
