"""The log protocol and FTP through the endpoint's UDP link, with pymavlink as the ground station:
a log listed, downloaded in 90-byte LOG_DATA paced over polls, its end said, pieces asked for
again in MAVProxy's way, erase honoured but for the log being written, and the ULog file the
endpoint writes read back over FTP byte for byte."""

from __future__ import annotations

import struct
import time

import pytest

from autopilot.core import Autopilot, Measurement
from autopilot.mavlink import ftp_protocol as ftp
from autopilot.mavlink import log_protocol as lp
from autopilot.mavlink.endpoint import MavlinkEndpoint
from autopilot.mavlink.messages import mavlink
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from tests.integration.ground_socket import GroundSocket

M = mavlink
P = noamay_params()
HERE = (0.0, 0.0, -150.0)


def _measurement(k: int) -> Measurement:
    return Measurement(k * 0.1, HERE, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, (0.0, 0.0, 0.0),
                       (3.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 4)  # fmt: skip


@pytest.fixture
def rig(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    old = bytes(range(256)) * 40 + b"tail"  # 10244 bytes: not a multiple of 90
    (logs / "airship1_2026-01-02_03-04-05.ulg").write_bytes(old)
    gcs = GroundSocket(src_system=255)
    endpoint = MavlinkEndpoint(1, api_port=gcs.sock.getsockname()[1], gcs_port=None,
                               log_dir=str(logs))  # fmt: skip
    gcs.airship = endpoint.links[0].sock.getsockname()
    autopilot = Autopilot(P, load_trim_table(P))
    for k in range(20):  # twenty frames: this run's ULog file is begun
        m = _measurement(k)
        autopilot.update(m, 0.1)
        endpoint.send_telemetry(m, autopilot)
    endpoint.storage._write_pending()
    try:
        yield gcs, endpoint, autopilot, old
    finally:
        endpoint.close()
        gcs.sock.close()


def polls(endpoint, autopilot, gcs, n: int = 1) -> list:
    out = []
    for _ in range(n):
        time.sleep(0.01)
        endpoint.poll(0.0, autopilot, HERE)
        out += gcs.received()
    return out


def of(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def test_list_names_both_logs_oldest_first(rig):
    gcs, endpoint, ap, old = rig
    gcs.send(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    entries = of(polls(endpoint, ap, gcs), "LOG_ENTRY")
    assert [(e.id, e.num_logs, e.last_log_num) for e in entries] == [(0, 2, 1), (1, 2, 1)]
    assert entries[0].size == len(old)
    assert entries[0].time_utc == 1767323045  # 2026-01-02 03:04:05 UTC, from the name
    assert entries[1].size == endpoint.storage.ulog_path.stat().st_size > 0


def test_a_download_is_paced_in_90_byte_pieces_and_ends_with_a_short_one(rig):
    gcs, endpoint, ap, old = rig
    gcs.send(M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    got: dict[int, bytes] = {}
    per_poll = []
    for _ in range(20):
        data = of(polls(endpoint, ap, gcs), "LOG_DATA")
        per_poll.append(len(data))
        got.update({d.ofs: bytes(d.data[: d.count]) for d in data})
        if data and data[-1].count < lp.CHUNK_BYTES:
            break
    assert max(per_poll) <= lp.BURST and sum(per_poll) == -(-len(old) // 90)
    assert b"".join(got[k] for k in sorted(got)) == old


def test_a_log_of_whole_pieces_ends_with_a_zero_count_and_gaps_are_asked_again(rig, tmp_path):
    gcs, endpoint, ap, _ = rig
    whole = bytes(range(180)) * 3  # 540 bytes: six whole pieces
    (tmp_path / "logs" / "airship1_2025-01-01_00-00-00.ulg").write_bytes(whole)  # now id 0
    gcs.send(M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    data = of(polls(endpoint, ap, gcs, 2), "LOG_DATA")
    assert [(d.ofs, d.count) for d in data] == [(k * 90, 90) for k in range(6)] + [(540, 0)]
    # MAVProxy asks for missing pieces in a row of requests: each is answered, in order
    for ofs in (90, 270):
        gcs.send(M.MAVLink_log_request_data_message(1, 1, 0, ofs, 90))
    data = of(polls(endpoint, ap, gcs, 2), "LOG_DATA")
    assert [(d.ofs, bytes(d.data)) for d in data] == [(90, whole[90:180]), (270, whole[270:360])]


def test_unknown_logs_and_the_end_of_a_request(rig):
    gcs, endpoint, ap, _ = rig
    gcs.send(M.MAVLink_log_request_data_message(1, 1, 7, 0, 100))
    msgs = polls(endpoint, ap, gcs)
    assert of(msgs, "LOG_DATA") == [] and "no log 7" in of(msgs, "STATUSTEXT")[0].text
    gcs.send(M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    gcs.send(M.MAVLink_log_request_end_message(1, 1))
    assert of(polls(endpoint, ap, gcs, 3), "LOG_DATA") == []
    gcs.send(M.MAVLink_log_request_data_message(1, 1, 0, 10**9, 90))  # past the end
    assert [(d.ofs, d.count) for d in of(polls(endpoint, ap, gcs), "LOG_DATA")] == [(10**9, 0)]


def test_erase_keeps_only_the_log_being_written(rig):
    gcs, endpoint, ap, _ = rig
    gcs.send(M.MAVLink_log_erase_message(1, 1))
    (text,) = of(polls(endpoint, ap, gcs), "STATUSTEXT")
    assert text.text == "erased 1 logs (the one being written kept)"
    gcs.send(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    (entry,) = of(polls(endpoint, ap, gcs), "LOG_ENTRY")
    assert (entry.id, entry.num_logs) == (0, 1)
    assert endpoint.storage.ulog_path.exists()


def _ftp(gcs, endpoint, ap, seq, opcode, data=b"", session=0, offset=0, size=None):
    header = ftp.HEADER.pack(seq, session, opcode, len(data) if size is None else size, 0, 0, 0,
                             offset)  # fmt: skip
    gcs.send(
        M.MAVLink_file_transfer_protocol_message(0, 1, 1, list((header + data).ljust(251, b"\0")))
    )
    out = []
    for reply in of(polls(endpoint, ap, gcs), "FILE_TRANSFER_PROTOCOL"):
        raw = bytes(reply.payload)
        seq_r, _, op, size_r, _, burst, _, ofs = ftp.HEADER.unpack_from(raw)
        out.append((seq_r, op, ofs, burst, raw[12 : 12 + size_r]))
    return out


def test_the_ulog_being_written_reads_back_over_ftp(rig):
    gcs, endpoint, ap, _ = rig
    name = endpoint.storage.ulog_path.name
    ((_, op, _, _, listing),) = _ftp(gcs, endpoint, ap, 1, ftp.Op.LIST_DIRECTORY, b"log")
    assert op == ftp.Op.ACK and f"F{name}\t".encode() in listing
    ((_, op, _, _, size),) = _ftp(gcs, endpoint, ap, 2, ftp.Op.OPEN_FILE_RO, f"log/{name}".encode())
    (size,) = struct.unpack("<I", size)
    got, offset, seq = b"", 0, 3
    while offset < size:
        burst = _ftp(gcs, endpoint, ap, seq, ftp.Op.BURST_READ_FILE, offset=offset, size=239)
        got += b"".join(r[4] for r in burst)
        offset, seq = offset + sum(len(r[4]) for r in burst), seq + 1 + len(burst)
    assert got == endpoint.storage.ulog_path.read_bytes()[:size] and got.startswith(b"ULog")
    ((_, op, _, _, crc),) = _ftp(
        gcs, endpoint, ap, seq, ftp.Op.CALC_FILE_CRC32, f"log/{name}".encode()
    )
    assert struct.unpack("<I", crc)[0] == ftp.vehicle_crc32(endpoint.storage.ulog_path.read_bytes())
    gcs.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 397, 0, 0, 0, 0,
                                            0, 0))  # fmt: skip
    polls(endpoint, ap, gcs)
    m = _measurement(21)
    ap.update(m, 0.1)
    endpoint.send_telemetry(m, ap)
    (meta,) = of(gcs.received(), "COMPONENT_METADATA")
    assert meta.uri == f"mftp://{ftp.GENERAL_METADATA}"


def test_the_log_being_written_downloads_as_it_was_listed(rig):
    gcs, endpoint, ap, _ = rig
    gcs.send(M.MAVLink_log_request_list_message(1, 1, 1, 1))
    (entry,) = of(polls(endpoint, ap, gcs), "LOG_ENTRY")
    for k in range(20, 60):  # the log grows while it is downloaded
        m = _measurement(k)
        ap.update(m, 0.1)
        endpoint.send_telemetry(m, ap)
    endpoint.storage._write_pending()
    assert endpoint.storage.ulog_path.stat().st_size > entry.size
    gcs.send(M.MAVLink_log_request_data_message(1, 1, 1, 0, 0xFFFFFFFF))
    data = of(polls(endpoint, ap, gcs, 30), "LOG_DATA")
    assert sum(d.count for d in data) == entry.size
    assert (
        bytes(b for d in data for b in d.data[: d.count])
        == (endpoint.storage.ulog_path.read_bytes()[: entry.size])
    )
    gcs.send(M.MAVLink_log_request_end_message(1, 1))  # done: the next listing sees it grown
    polls(endpoint, ap, gcs)
    gcs.send(M.MAVLink_log_request_data_message(1, 1, 1, entry.size, 0xFFFFFFFF))
    assert sum(d.count for d in of(polls(endpoint, ap, gcs, 30), "LOG_DATA")) > 0


def test_a_parameter_set_in_flight_is_in_the_ulog(rig):
    pyulog = pytest.importorskip("pyulog")
    gcs, endpoint, ap, _ = rig
    gcs.send(M.MAVLink_param_set_message(1, 1, b"SMC_K_U", 0.75, M.MAV_PARAM_TYPE_REAL32))
    (echo,) = of(polls(endpoint, ap, gcs), "PARAM_VALUE")
    assert echo.param_value == pytest.approx(0.75)
    m = _measurement(20)
    ap.update(m, 0.1)
    endpoint.send_telemetry(m, ap)
    endpoint.storage._write_pending()
    log = pyulog.ULog(str(endpoint.storage.ulog_path))
    assert log.initial_parameters["SMC_K_U"] == pytest.approx(0.6)
    assert [(name, round(value, 6)) for _t, name, value in log.changed_parameters] == [
        ("SMC_K_U", 0.75)
    ]


def test_a_runs_parts_are_listed_in_order(tmp_path):
    names = (
        ["airship1_2026-01-01_00-00-00.ulg"]
        + [f"airship1_2026-01-01_00-00-00_{k}.ulg" for k in (10, 2, 9)]
        + ["airship1_2025-12-31_23-59-59.ulg"]
    )
    for n in names:
        (tmp_path / n).write_bytes(b"ULog")
    assert [p.name for p in lp.log_files(tmp_path)] == [
        "airship1_2025-12-31_23-59-59.ulg", "airship1_2026-01-01_00-00-00.ulg",
        "airship1_2026-01-01_00-00-00_2.ulg", "airship1_2026-01-01_00-00-00_9.ulg",
        "airship1_2026-01-01_00-00-00_10.ulg",
    ]  # fmt: skip
