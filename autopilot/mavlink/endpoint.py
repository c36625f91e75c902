"""The MAVLink I/O shell of one airship: UDP links, parsing, dispatch to the protocols, telemetry.

As PX4's SITL does, the airship sends to fixed ground ports on loopback, the API port 14540 + k - 1
(MAVSDK listens there with ``udpin://0.0.0.0:14540``) and the GCS port 14550 (QGroundControl), from
a socket of its own, and answers on the link each request came from. With ``host`` another machine
(PX4's ``mavlink start -t``) the ground ports are that host's, and the sockets take every interface.
The TCP server port listens on the same side: loopback, or every interface. Bytes that are not MAVLink, or
fail their checksum, are dropped and counted; nothing a ground station sends can stop the loop.

Injected failures (MAV_CMD_INJECT_FAILURE, autopilot/failures.py) are kept here as ``failures``,
the way in for every ground tool: the shell mutes its links while the ground links are failed
(it still listens, and the ACKs of INJECT_FAILURE always go out, so an OK brings them back), and
the autopilot node reads the rest (thrusters, surfaces, the swarm radio) every frame.

The shell is polled from the autopilot's own thread between control steps, so protocol effects are
applied to the ``Autopilot`` without locks.

Two clocks. Telemetry is scheduled on the sim time of each measurement, so a ground station sees a
consistent vehicle at any speed-up; but the heartbeat also goes out at least once a second of wall
time (`heartbeat_if_quiet`), so that a world running slower than real time, or stalled, does not
make the ground stations drop the airship (MAVSDK gives up after 3 s without one). The
protocols' timers (a mission upload's retries and timeout, an idle download, the offboard stream's
loss, a stale follow target) run on ``clock``, a monotonic wall clock (injectable for tests): they
are conversations with ground stations, which keep wall time, and at a 20x speed-up a 1.5 s
timeout in sim time would give a ground station 75 ms. The parameter and command protocols have
no timers.
"""

from __future__ import annotations

import contextlib
import hashlib
import socket
import struct
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.core import Autopilot, FlightMode, Measurement, TargetSetpoint
from autopilot.failures import Failures
from autopilot.mavlink import command_protocol as cp
from autopilot.mavlink.effects import (
    EngageFollowTarget,
    EngageOffboard,
    Outcome,
    RequestMessage,
    SetFailures,
    SetMessageInterval,
    SetMode,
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
from autopilot.mavlink.offboard_protocol import OffboardProtocol
from autopilot.mavlink.param_protocol import ParamProtocol, ParamStore
from autopilot.mavlink.telemetry import TelemetryBuilder, TelemetrySchedule
from autopilot.params import PX4_ALIASES, PX4_FIXED

API_BASE_PORT = 14540
GCS_PORT = 14550
HEARTBEAT_WALL_S = 1.0  # the longest wall time between two heartbeats, whatever the sim does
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


def _gets_through(msg) -> bool:
    """What a muted link still sends: the answers to failure injection, so it can be undone."""
    return msg.get_type() == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_INJECT_FAILURE


def bind_address(host: str) -> str:
    """Where our sockets bind to reach ``host``: loopback for loopback, else every interface."""
    return "127.0.0.1" if host.startswith("127.") or host == "localhost" else "0.0.0.0"


class UdpLink:
    """One UDP conversation with a ground port: a socket of ours, sending to ``remote``."""

    muted = False  # the ground links are failed on purpose: nothing goes out but _gets_through

    def __init__(self, remote: tuple[str, int], sysid: int, tlog: Tlog | None = None) -> None:
        self.remote = remote
        self.tlog = tlog
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((bind_address(remote[0]), 0))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=AUTOPILOT_COMPONENT)
        self.mav.robust_parsing = True
        self.peer: tuple[str, int] | None = None  # where replies go: the last sender, else remote

    def send(self, msg) -> None:
        if self.muted and not _gets_through(msg):
            return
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
        if self.closed or (self.muted and not _gets_through(msg)):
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
    """A listening TCP port (on loopback, or ``address``); every accepted connection is a link."""

    def __init__(self, port: int, address: str = "127.0.0.1") -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((address, port))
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
    # the process's own target (a swarm agent's, from the mesh), or None: AUTO.FOLLOW_TARGET tracks
    # it when no FOLLOW_TARGET stream gives one (the process then moves it, not the endpoint)
    target_source: Callable[[], TargetSetpoint | None] | None = None
    clock: Callable[[], float] = time.monotonic  # the protocols' timers: wall seconds
    host: str = "127.0.0.1"  # the ground station's machine: its API and GCS ports get the links

    def __post_init__(self) -> None:
        self.own = Address(self.sysid, AUTOPILOT_COMPONENT)
        api = self.api_port if self.api_port is not None else API_BASE_PORT + self.sysid - 1
        self.tlog = Tlog(self.tlog_path) if self.tlog_path else None
        host = socket.gethostbyname(self.host)  # once: a name would be looked up at every send
        self.links = [UdpLink((host, api), self.sysid, self.tlog)]
        if self.gcs_port:
            self.links.append(UdpLink((host, self.gcs_port), self.sysid))
        self.stats = EndpointStats()
        tcp_address = bind_address(self.host)
        self.tcp = TcpServer(self.tcp_port, tcp_address) if self.tcp_port is not None else None
        if self.signing is not None:
            for link_id, link in enumerate(self.links):
                enable_signing(link.mav, self.signing, link_id)
        self.commands = cp.CommandProtocol(self.own, self.home)
        self.missions = MissionProtocol(self.own, self.home)
        self.offboard = OffboardProtocol(self.own, self.home)
        self._last_m: Measurement | None = None  # the latest measurement (heading for body frames)
        self.param_store = ParamStore.load(self.params_path) if self.params_path else ParamStore()
        px4 = self.autopilot_type == mavlink.MAV_AUTOPILOT_PX4  # PX4's names are looked for
        self.params = ParamProtocol(self.param_store, self.own, PX4_ALIASES if px4 else (),
                                    PX4_FIXED if px4 else ())  # fmt: skip
        self._mission_seq: tuple[int, bool] | None = None  # progress of the last MISSION_CURRENT
        self.schedule = TelemetrySchedule()
        self.telemetry = TelemetryBuilder(self.home, self.autopilot_type, self._heartbeat_modes)
        self.telemetry.uid = self.sysid
        self._requested: list[int] = []  # REQUEST_MESSAGE ids to send once
        self.failures = Failures()  # injected on purpose; the node applies all but the links'
        self._heartbeat_wall_s = -float("inf")  # when the last heartbeat went out (``clock``)

    def close(self) -> None:
        if self.tcp is not None:
            self.tcp.close()
        for link in self.links:
            link.close()
        if self.tlog is not None:
            self.tlog.close()

    def _heartbeat_modes(self, mode: FlightMode, armed: bool) -> tuple[int, int]:
        return cp.heartbeat_modes(mode, armed, self.offboard.shows_offboard(mode))

    def _vehicle(self, wall_s: float, autopilot: Autopilot, p_ned_m) -> cp.VehicleState:
        """What the commands are judged against: the autopilot, the live offboard setpoint and
        the target there is (the FOLLOW_TARGET stream's, else the process's)."""
        loss_s = autopilot.params["COM_OF_LOSS_T"]
        target = self.offboard.follow_target(wall_s) or self._source_target()
        yaw = self._last_m.yaw_rad if self._last_m is not None else float("nan")
        return cp.VehicleState.of(autopilot, p_ned_m, self.offboard.offboard_setpoint(wall_s, loss_s),
                                  target, yaw, self.failures)  # fmt: skip

    def _source_target(self) -> TargetSetpoint | None:
        if self.target_source is None:
            return None
        try:
            return self.target_source()
        except Exception:  # the process's hook failing must not stop the MAVLink loop
            traceback.print_exc()
            return None

    def poll(self, now_s: float, autopilot: Autopilot, p_ned_m) -> None:
        """Read every pending message, answer it, and apply what it asks of the autopilot; then
        the offboard watchdogs. ``now_s`` is the sim time, which the protocols do not use: they run
        on the wall clock (``clock``, see the module's docstring)."""
        if self.tcp is not None:
            for conn in self.tcp.accept():
                link = TcpClientLink(conn, self.sysid)
                link.muted = self.failures.mavlink_off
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
                outcome = self._dispatch(msg, self.clock(), autopilot, p_ned_m)
                for reply in outcome.messages:
                    link.send(reply)
                    self.stats.sent += 1
                self._apply(outcome, autopilot, link)
        watched = cp.VehicleState(mode=autopilot.mode, params=autopilot.params)  # all they read
        outcome = self.offboard.tick(self.clock(), watched)
        self._send_all(outcome)
        self._apply(outcome, autopilot, None)

    def _dispatch(self, msg, wall_s: float, autopilot: Autopilot, p_ned_m) -> Outcome:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"):
            return self.commands.handle(msg, wall_s, self._vehicle(wall_s, autopilot, p_ned_m))
        if kind.startswith("MISSION_"):
            return self.missions.handle(msg, wall_s)
        if kind.startswith("PARAM_"):
            return self.params.handle(msg, wall_s)
        if kind.startswith("SET_POSITION_TARGET_") or kind == "FOLLOW_TARGET":
            return self.offboard.handle(msg, wall_s, self._vehicle(wall_s, autopilot, p_ned_m))
        return Outcome()

    def tick(self, now_s: float) -> None:
        """Timers of the mission protocol (an upload's retries), on the wall clock (``now_s``,
        the sim time, is not used), answered on every link."""
        self._send_all(self.missions.tick(self.clock()))

    def _send_all(self, outcome: Outcome) -> None:
        for link in self.links:
            for msg in outcome.messages:
                link.send(msg)
                self.stats.sent += 1

    def _apply(self, outcome: Outcome, autopilot: Autopilot, link: UdpLink | None) -> None:
        """Apply the effects in order; a refusal is told on ``link`` (None: on every link)."""
        for effect in outcome.effects:
            if isinstance(effect, SetMessageInterval):
                self.schedule.set_interval(effect.msg_id, effect.interval_us)
            elif isinstance(effect, RequestMessage):
                self._requested.append(effect.msg_id)
            elif isinstance(effect, EngageOffboard):
                if autopilot.mode is effect.mode:  # the mode change before it was applied
                    self.offboard.engage_offboard(effect.mode)
            elif isinstance(effect, EngageFollowTarget):
                if autopilot.mode is FlightMode.TARGET:
                    self.offboard.engage_follow_target()
            elif isinstance(effect, SetFailures):
                self.set_failures(effect.failures)
            elif not (
                self._set_mode(autopilot, effect)
                if isinstance(effect, SetMode)
                else apply_effect(autopilot, effect)
            ):
                self._refused(effect, link)
            elif isinstance(effect, SetParams) and self.params_path:
                self.param_store.save(self.params_path)  # a restart keeps them

    def set_failures(self, failures: Failures) -> None:
        """Put ``failures`` in force and say so on every link (before a mute, after an unmute)."""
        if failures == self.failures:
            return
        self.failures = failures
        self.telemetry.failures = failures
        text = statustext(mavlink.MAV_SEVERITY_WARNING, f"failure injection: {failures.describe()}")
        if not failures.mavlink_off:
            for link in self.links:
                link.muted = False
        for link in self.links:
            link.send(text)
            link.muted = failures.mavlink_off

    def _set_mode(self, autopilot: Autopilot, effect: SetMode) -> bool:
        """A mode change ends OFFBOARD and FOLLOW_TARGET (an Engage effect after it renews them);
        a refused one leaves them as they were."""
        applied = apply_effect(autopilot, effect)
        if applied:
            self.offboard.release()
        return applied

    def _refused(self, effect, link: UdpLink | None) -> None:
        text = statustext(mavlink.MAV_SEVERITY_WARNING, f"refused: {type(effect).__name__}")
        for target in [link] if link is not None else self.links:
            target.send(text)

    def send_telemetry(self, m: Measurement, autopilot: Autopilot) -> None:
        """Every stream due at the measurement's sim time, and any one-off requested messages."""
        self._last_m = m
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
            if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                self._heartbeat_wall_s = self.clock()
            for link in self.links:
                link.send(msg)
                self.stats.sent += 1

    def heartbeat_if_quiet(self, autopilot: Autopilot) -> None:
        """A heartbeat now if none went out for `HEARTBEAT_WALL_S` of wall time (and there has
        been a measurement to describe the airship with)."""
        if self._last_m is None or self.clock() - self._heartbeat_wall_s < HEARTBEAT_WALL_S:
            return
        self._heartbeat_wall_s = self.clock()
        self._send_all(Outcome((self.telemetry.heartbeat(self._last_m, autopilot),)))

    def send_event(self, severity: int, text: str, kind: str = "", seq: int = -1) -> None:
        """An autopilot event as STATUSTEXT (and MISSION_ITEM_REACHED for a reached item)."""
        for link in self.links:
            link.send(statustext(severity, text))
            if kind == "reached" and seq >= 0:
                link.send(mission_item_reached_message(seq))
