"""The MAVLink I/O shell of one airship: UDP links, parsing, dispatch to the protocols, telemetry.

As PX4's SITL does, the airship sends to fixed ground ports on loopback, the API port 14540 + k - 1
(MAVSDK listens there with ``udpin://0.0.0.0:14540``) and the GCS port 14550 (QGroundControl), from
a socket of its own, and answers on the link each request came from. Bytes that are not MAVLink, or
fail their checksum, are dropped and counted; nothing a ground station sends can stop the loop.

The shell is polled from the autopilot's own thread between control steps, so protocol effects are
applied to the ``Autopilot`` without locks.
"""

from __future__ import annotations

import contextlib
import hashlib
import socket
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.core import Autopilot, Measurement
from autopilot.mavlink import command_protocol as cp
from autopilot.mavlink.effects import (
    Outcome,
    RequestMessage,
    SetMessageInterval,
    SetParams,
    apply_effect,
)
from autopilot.mavlink.geo import Home
from autopilot.mavlink.messages import AUTOPILOT_COMPONENT, Address, is_for, mavlink, statustext
from autopilot.mavlink.mission_protocol import (
    MissionProtocol,
    mission_current_for,
    mission_item_reached_message,
)
from autopilot.mavlink.param_protocol import ParamProtocol, ParamStore
from autopilot.mavlink.telemetry import TelemetryBuilder, TelemetrySchedule

API_BASE_PORT = 14540
GCS_PORT = 14550
MAX_DATAGRAM = 65535


@dataclass
class EndpointStats:
    received: int = 0
    sent: int = 0
    malformed_bytes: int = 0  # bytes pymavlink could not make a message of
    not_for_us: int = 0


class Tlog:
    """A telemetry log as MAVProxy and QGroundControl write it: per message, an 8-byte big-endian
    Unix time in microseconds, then the message's bytes. Flushed at least once a second, so a
    SIGKILL loses at most the last second."""

    FLUSH_EVERY_S = 1.0

    def __init__(self, path: str) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self._file = open(path, "ab")  # noqa: SIM115  (held open for the process's life)
        self._last_flush = time.monotonic()

    def write(self, raw: bytes) -> None:
        self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + raw)
        now = time.monotonic()
        if now - self._last_flush >= self.FLUSH_EVERY_S:
            self._file.flush()
            self._last_flush = now

    def close(self) -> None:
        self._file.close()


SIGNING_EPOCH_S = 1420070400  # MAVLink 2 signing timestamps count 10 us from 2015-01-01
UNSIGNED_ALLOWED = frozenset(
    {mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS}
)


def signing_key(passphrase: str) -> bytes:
    """The 32-byte secret key of a passphrase, as MAVProxy's ``signing setup`` derives it (SHA-256)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def enable_signing(mav, key: bytes, link_id: int) -> None:
    """Sign everything sent on ``mav`` and accept only signed messages (but heartbeats, radio status)."""
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = int((time.time() - SIGNING_EPOCH_S) * 1e5)
    mav.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED


class UdpLink:
    """One UDP conversation with a ground port: a socket of ours, sending to ``remote``."""

    def __init__(self, remote: tuple[str, int], sysid: int, tlog: Tlog | None = None) -> None:
        self.remote = remote
        self.tlog = tlog
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=AUTOPILOT_COMPONENT)
        self.mav.robust_parsing = True
        self.peer: tuple[str, int] | None = None  # where replies go: the last sender, else remote

    def send(self, msg) -> None:
        raw = msg.pack(self.mav)
        if self.tlog is not None:
            self.tlog.write(raw)
        with contextlib.suppress(OSError):  # nobody listening yet is not an error on a UDP link
            self.sock.sendto(raw, self.peer or self.remote)

    def receive(self, stats: EndpointStats) -> list:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                return out  # ICMP port unreachable from an earlier send, and the like
            self.peer = addr
            try:
                msgs = self.mav.parse_buffer(data) or []
            except Exception:  # pymavlink raises a variety of errors on hostile input
                stats.malformed_bytes += len(data)
                continue
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    stats.malformed_bytes += len(getattr(msg, "data", b""))
                    continue
                if self.tlog is not None:
                    self.tlog.write(bytes(msg.get_msgbuf()))
                out.append(msg)

    def close(self) -> None:
        self.sock.close()


class TcpClientLink(UdpLink):
    """One ground tool connected to the airship's TCP server port (ArduPilot's SITL habit)."""

    def __init__(self, conn: socket.socket, sysid: int, tlog: Tlog | None = None) -> None:
        self.remote = conn.getpeername()
        self.tlog = tlog
        self.sock = conn
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=AUTOPILOT_COMPONENT)
        self.mav.robust_parsing = True
        self.peer = None
        self.closed = False

    def send(self, msg) -> None:
        if self.closed:
            return
        raw = msg.pack(self.mav)
        if self.tlog is not None:
            self.tlog.write(raw)
        try:
            self.sock.sendall(raw)
        except (BlockingIOError, InterruptedError):
            pass  # a client that does not read loses telemetry, not the airship's loop
        except OSError:
            self.closed = True

    def receive(self, stats: EndpointStats) -> list:
        out = []
        while not self.closed:
            try:
                data = self.sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.closed = True
                break
            if not data:
                self.closed = True
                break
            try:
                msgs = self.mav.parse_buffer(data) or []
            except Exception:
                stats.malformed_bytes += len(data)
                continue
            out += [m for m in msgs if m.get_type() != "BAD_DATA"]
        return out


class TcpServer:
    """A listening TCP port on loopback; every accepted connection becomes a link."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", port))
        self.sock.listen(4)
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]

    def accept(self) -> list[socket.socket]:
        conns = []
        while True:
            try:
                conn, _ = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                return conns
            conns.append(conn)

    def close(self) -> None:
        self.sock.close()


@dataclass
class MavlinkEndpoint:
    """All MAVLink of one airship: links, protocols, telemetry."""

    sysid: int
    home: Home = field(default_factory=Home)
    api_port: int | None = None  # default API_BASE_PORT + sysid - 1
    gcs_port: int | None = GCS_PORT
    autopilot_type: int = mavlink.MAV_AUTOPILOT_PX4
    params_path: str | None = None  # where PARAM_SETs persist (JSON); None keeps them in memory
    tlog_path: str | None = None  # telemetry log of the API link (every message in and out)
    tcp_port: int | None = None  # a TCP server port as well (None: none; 0: any free one)
    signing: bytes | None = (
        None  # MAVLink 2 secret key: unsigned commands are refused, all sent is signed
    )

    def __post_init__(self) -> None:
        self.own = Address(self.sysid, AUTOPILOT_COMPONENT)
        api = self.api_port if self.api_port is not None else API_BASE_PORT + self.sysid - 1
        self.tlog = Tlog(self.tlog_path) if self.tlog_path else None
        self.links = [UdpLink(("127.0.0.1", api), self.sysid, self.tlog)]
        if self.gcs_port:
            self.links.append(UdpLink(("127.0.0.1", self.gcs_port), self.sysid))
        self.stats = EndpointStats()
        self.tcp = TcpServer(self.tcp_port) if self.tcp_port is not None else None
        if self.signing is not None:
            for link_id, link in enumerate(self.links):
                enable_signing(link.mav, self.signing, link_id)
        self.commands = cp.CommandProtocol(self.own, self.home)
        self.missions = MissionProtocol(self.own, self.home)
        self.param_store = ParamStore.load(self.params_path) if self.params_path else ParamStore()
        self.params = ParamProtocol(self.param_store, self.own)
        self._mission_seq: tuple[int, bool] | None = None  # progress of the last MISSION_CURRENT
        self.schedule = TelemetrySchedule()
        self.telemetry = TelemetryBuilder(self.home, self.autopilot_type, cp.heartbeat_modes)
        self.telemetry.uid = self.sysid
        self._requested: list[int] = []  # REQUEST_MESSAGE ids to send once

    def close(self) -> None:
        if self.tcp is not None:
            self.tcp.close()
        for link in self.links:
            link.close()
        if self.tlog is not None:
            self.tlog.close()

    def poll(self, now_s: float, autopilot: Autopilot, p_ned_m) -> None:
        """Read every pending message, answer it, and apply what it asks of the autopilot."""
        if self.tcp is not None:
            for conn in self.tcp.accept():
                link = TcpClientLink(conn, self.sysid)
                if self.signing is not None:
                    enable_signing(link.mav, self.signing, len(self.links))
                self.links.append(link)
            gone = [link for link in self.links if getattr(link, "closed", False)]
            for link in gone:
                link.close()
                self.links.remove(link)
        for link in self.links:
            for msg in link.receive(self.stats):
                self.stats.received += 1
                if not is_for(msg, self.own):
                    self.stats.not_for_us += 1
                    continue
                outcome = self._dispatch(msg, now_s, autopilot, p_ned_m)
                for reply in outcome.messages:
                    link.send(reply)
                    self.stats.sent += 1
                self._apply(outcome, autopilot, link)

    def _dispatch(self, msg, now_s: float, autopilot: Autopilot, p_ned_m) -> Outcome:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"):
            return self.commands.handle(msg, now_s, cp.VehicleState.of(autopilot, p_ned_m))
        if kind.startswith("MISSION_"):
            return self.missions.handle(msg, now_s)
        if kind.startswith("PARAM_"):
            return self.params.handle(msg, now_s)
        return Outcome()

    def tick(self, now_s: float) -> None:
        """Timers of the protocols (a mission upload's retries), answered on every link."""
        outcome = self.missions.tick(now_s)
        for link in self.links:
            for msg in outcome.messages:
                link.send(msg)

    def _apply(self, outcome: Outcome, autopilot: Autopilot, link: UdpLink) -> None:
        for effect in outcome.effects:
            if isinstance(effect, SetMessageInterval):
                self.schedule.set_interval(effect.msg_id, effect.interval_us)
            elif isinstance(effect, RequestMessage):
                self._requested.append(effect.msg_id)
            elif not apply_effect(autopilot, effect):
                link.send(
                    statustext(mavlink.MAV_SEVERITY_WARNING, f"refused: {type(effect).__name__}")
                )
            elif isinstance(effect, SetParams) and self.params_path:
                self.param_store.save(self.params_path)  # a restart keeps them

    def send_telemetry(self, m: Measurement, autopilot: Autopilot) -> None:
        """Every stream due at the measurement's sim time, and any one-off requested messages."""
        due = self.schedule.due(m.t_s) + self._requested
        self._requested = []
        # progress is news in any mode: a swarm follower's mirrors its leader's mission
        progress = (autopilot.progress.current, autopilot.progress.finished)
        if autopilot.mission and progress != self._mission_seq:
            self._mission_seq = progress
            due.append(mavlink.MAVLINK_MSG_ID_MISSION_CURRENT)
        for msg_id in due:
            if msg_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
                msg = mission_current_for(autopilot)
            else:
                msg = self.telemetry.build(msg_id, m, autopilot)
            if msg is None:
                continue
            for link in self.links:
                link.send(msg)
                self.stats.sent += 1

    def send_event(self, severity: int, text: str, kind: str = "", seq: int = -1) -> None:
        """An autopilot event as STATUSTEXT (and MISSION_ITEM_REACHED for a reached item)."""
        for link in self.links:
            link.send(statustext(severity, text))
            if kind == "reached" and seq >= 0:
                link.send(mission_item_reached_message(seq))
