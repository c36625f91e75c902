"""The live table ``airswarm up`` shows at a terminal: one row per airship, redrawn in place.

Its figures come from MAVLink, as a ground station sees them: ``up`` connects to each airship's
TCP server port (``--tcp-base-port``; ArduPilot SITL's habit), a link the airship streams all its
telemetry to, so nothing is asked of the airship and the ground stations' UDP ports stay theirs.
A row holds the PX4 mode the heartbeat shows, the position (GLOBAL_POSITION_INT: latitude,
longitude, height above home), the mission item (MISSION_CURRENT: the item and the count, "done"
when finished), the battery (SYS_STATUS: percent remaining) and the link: "ok" while heartbeats
come, "lost Ns" once none came for ``LINK_LOST_S`` of wall time, "waiting" before the first.

The children's lines are printed above the table (the table is erased, the line printed, the table
drawn again), so nothing they say is lost under it. :func:`render` is the pure part: rows in, text
lines out.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

LINK_LOST_S = 3.0  # MAVSDK's heartbeat timeout: no heartbeat for this long is a lost link
REFRESH_S = 0.5  # how often the table is drawn again
RECONNECT_S = 1.0  # a TCP port that refused is tried again this often
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
            7: "STABILIZED"}  # fmt: skip
PX4_AUTO = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
            8: "FOLLOW_TARGET"}  # fmt: skip
MAV_MODE_FLAG_SAFETY_ARMED = 128
MISSION_STATE_COMPLETE = 5  # MISSION_STATE (MISSION_CURRENT.mission_state)
NO_MISSION = 65535  # MISSION_CURRENT.total when there is no mission


def px4_mode_name(custom_mode: int) -> str:
    """The PX4 mode a heartbeat's custom_mode names ("AUTO.LOITER", "OFFBOARD")."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    name = PX4_MAIN.get(main, f"MODE{main}")
    if main == 4:
        name += "." + PX4_AUTO.get(sub, str(sub))
    return name


@dataclass
class Row:
    """What the table shows of one airship (None: not heard yet)."""

    sysid: int
    mode: str | None = None
    armed: bool = False
    lat_deg: float | None = None
    lon_deg: float | None = None
    height_m: float | None = None  # above home
    mission_seq: int | None = None
    mission_total: int | None = None
    mission_done: bool = False
    battery_pct: int | None = None
    heartbeat_wall_s: float | None = None  # when the last heartbeat came (monotonic)
    process: str = ""  # the supervisor's word on the process ("restarting", "exited 1")

    def take(self, msg, now_s: float) -> None:
        """Update from one decoded MAVLink message of this airship."""
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.mode = px4_mode_name(msg.custom_mode)
            self.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            self.heartbeat_wall_s = now_s
        elif kind == "GLOBAL_POSITION_INT":
            self.lat_deg, self.lon_deg = msg.lat * 1e-7, msg.lon * 1e-7
            self.height_m = msg.relative_alt * 1e-3
        elif kind == "MISSION_CURRENT":
            self.mission_seq = msg.seq
            self.mission_total = getattr(msg, "total", None)
            self.mission_done = getattr(msg, "mission_state", 0) == MISSION_STATE_COMPLETE
        elif kind == "SYS_STATUS" and msg.battery_remaining >= 0:
            self.battery_pct = msg.battery_remaining


COLUMNS = ("airship", "mode", "latitude", "longitude", "height", "item", "battery", "link")


def _cells(row: Row, now_s: float) -> tuple[str, ...]:
    if row.heartbeat_wall_s is None:
        link = "waiting"
    elif now_s - row.heartbeat_wall_s >= LINK_LOST_S:
        link = f"lost {now_s - row.heartbeat_wall_s:.0f}s"
    else:
        link = "ok"
    if row.process:
        link = f"{link} ({row.process})"
    if row.mission_seq is None or row.mission_total in (None, 0, NO_MISSION):
        item = "-"
    else:
        item = "done" if row.mission_done else f"{row.mission_seq + 1}/{row.mission_total}"
    mode = "-" if row.mode is None else row.mode + ("" if row.armed else " (disarmed)")
    return (
        str(row.sysid),
        mode,
        "-" if row.lat_deg is None else f"{row.lat_deg:.6f}",
        "-" if row.lon_deg is None else f"{row.lon_deg:.6f}",
        "-" if row.height_m is None else f"{row.height_m:.1f} m",
        item,
        "-" if row.battery_pct is None else f"{row.battery_pct}%",
        link,
    )


def render(rows: list[Row], now_s: float) -> list[str]:
    """The table's lines: a header, then one line per airship, columns aligned."""
    table = [COLUMNS, *(_cells(r, now_s) for r in rows)]
    widths = [max(len(line[i]) for line in table) for i in range(len(COLUMNS))]
    return ["  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
            for line in table]  # fmt: skip


@dataclass
class Board:
    """The table and the terminal it is drawn on; ``say`` prints a child's line above it."""

    rows: list[Row]
    out: object = field(default_factory=lambda: sys.stdout)
    clock: Callable[[], float] = time.monotonic
    _drawn: int = 0  # lines of the table on the terminal now
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def say(self, line: str) -> None:
        with self._lock:
            self._erase()
            self.out.write(line + "\n")
            self._draw()

    def refresh(self) -> None:
        with self._lock:
            self._erase()
            self._draw()

    def _erase(self) -> None:
        if self._drawn:  # to the start of the table's first line, and clear to the end
            self.out.write(f"\x1b[{self._drawn}F\x1b[J")
        self._drawn = 0

    def _draw(self) -> None:
        lines = render(self.rows, self.clock())
        self.out.write("\n".join(lines) + "\n")
        self.out.flush()
        self._drawn = len(lines)


class TcpTelemetry:
    """One airship's telemetry over its TCP server port, read on a thread into its ``Row``."""

    def __init__(self, row: Row, address: tuple[str, int], stop: threading.Event,
                 clock: Callable[[], float] = time.monotonic) -> None:  # fmt: skip
        self.row, self.address, self.stop, self.clock = row, address, stop, clock
        self.thread = threading.Thread(target=self._run, daemon=True,
                                       name=f"airship {row.sysid} telemetry")  # fmt: skip

    def start(self) -> TcpTelemetry:
        self.thread.start()
        return self

    def _run(self) -> None:
        from pymavlink.dialects.v20 import common as mavlink

        while not self.stop.is_set():
            try:
                with socket.create_connection(self.address, timeout=RECONNECT_S) as s:
                    s.settimeout(0.5)
                    parser = mavlink.MAVLink(None)
                    parser.robust_parsing = True
                    while not self.stop.is_set():
                        try:
                            data = s.recv(65535)
                        except TimeoutError:
                            continue
                        if not data:
                            break
                        with contextlib.suppress(Exception):  # a garbled frame is skipped
                            for msg in parser.parse_buffer(data) or []:
                                if msg.get_srcSystem() == self.row.sysid:
                                    self.row.take(msg, self.clock())
            except OSError:
                pass
            self.stop.wait(RECONNECT_S)


__all__ = ["Board", "Row", "TcpTelemetry", "px4_mode_name", "render"]
