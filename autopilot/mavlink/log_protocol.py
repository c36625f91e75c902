"""The MAVLink log protocol (https://mavlink.io/en/services/log.html) over the ULog folder, sans I/O.

QGroundControl's log download page and MAVProxy's ``log list`` / ``log download`` fetch a
vehicle's onboard logs with it. The logs are the ULog files in the autopilot's log folder
(autopilot/ulog.py), oldest first, numbered from 0 as PX4 numbers them:

* LOG_REQUEST_LIST (start, end) -> a LOG_ENTRY for every log with an id in [start, end]: its id,
  the number of logs, the last id, its size now (the file being written grows) and the UTC time
  it began (from its name, else the file's time). With no logs, one LOG_ENTRY with num_logs 0 (the
  protocol's way to say so; MAVProxy prints "No logs").
* LOG_REQUEST_DATA (id, ofs, count) -> LOG_DATA of 90 bytes each (the last may be shorter) from
  ``ofs`` to ``ofs + count`` or the end the log had when this requester listed it or first asked
  for it (the log being written grows meanwhile: a download is of the log as the requester saw it,
  until its LOG_REQUEST_END), paced ``BURST`` messages per requester and poll
  (``drain``), so a 50 MB log does not stop the control loop. A request that reaches the end of
  the log ends with a LOG_DATA of count 0 at the end when the last one was a full 90 bytes (and
  a request at or past the end is answered with that alone), so a reader knows it is done.
  Requests of one requester for one log are served one after another, in the order they came
  (MAVProxy asks for up to 20 missing pieces at once); one for another log replaces them. An id
  that is not a log gets a STATUSTEXT, nothing else; ``count`` 0xFFFFFFFF means "to the end".
* LOG_REQUEST_END -> the requester's transfers stop, and the sizes it saw are forgotten.
* LOG_ERASE is honoured, as PX4 honours it: every log in the folder but the one being written
  is deleted, and a STATUSTEXT says how many (MAVLink has no acknowledgement for it).

The folder is read when asked, so a log that rotates into a new file, or one copied in by hand,
is listed at the next LOG_REQUEST_LIST.
"""

from __future__ import annotations

import calendar
import collections
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from autopilot.mavlink.effects import NOTHING, Outcome
from autopilot.mavlink.messages import Address, MAVLinkMessage, is_for, mavlink, statustext

CHUNK_BYTES = 90  # LOG_DATA.data is uint8_t[90]
# LOG_DATA messages per requester and poll: 1.4 kB, some 140 kB/s at 100 polls a second. More is
# lost at a ground station that cannot keep up (MAVProxy on a loaded machine) and asked again.
BURST = 16
QUEUE_MAX = 64  # pending data requests kept per requester; more are dropped (a client asks again)
TO_THE_END = 0xFFFFFFFF
_STAMP = re.compile(r"(\d{4}-\d{2}-\d{2}_\d{2}-\d{2}-\d{2})")
_PART = re.compile(r"(.*\d{2}-\d{2}-\d{2})_(\d+)")  # a run's later files: STEM_2, STEM_3, ...


def log_files(log_dir: Path) -> list[Path]:
    """The ULog files of the folder, oldest first (the order their ids follow)."""
    try:
        files = [p for p in log_dir.glob("*.ulg") if p.is_file() and not p.is_symlink()]
    except OSError:
        return []
    return sorted(files, key=lambda p: (_utc_of(p), *_part_of(p)))


def _part_of(path: Path) -> tuple[str, int]:
    """A run's file and its part: ``STEM.ulg`` is part 1, ``STEM_2.ulg`` part 2 (so that part 10
    comes after part 9, not after part 1)."""
    found = _PART.fullmatch(path.stem)
    return (found.group(1), int(found.group(2))) if found else (path.stem, 1)


def _utc_of(path: Path) -> int:
    """The UTC second a log began: the time in its name (autopilot files are named by it), else
    the file's modification time."""
    found = _STAMP.search(path.name)
    if found:
        try:
            return calendar.timegm(time.strptime(found.group(1), "%Y-%m-%d_%H-%M-%S"))
        except ValueError:
            pass
    try:
        return int(path.stat().st_mtime)
    except OSError:
        return 0


@dataclass(slots=True)
class _Transfer:
    path: Path
    log_id: int
    offset: int
    end: int  # the offset to stop at: the request's end, or the log's end when it came
    to_the_end: bool  # the request reached the log's end: its end is said
    last_full: bool = False  # the last LOG_DATA sent held 90 bytes
    sent: bool = False  # any data sent for this request


class LogProtocol:
    """The log service of one airship over the folder ``log_dir``; ``active()`` names the file
    being written (never erased)."""

    def __init__(self, log_dir: str | os.PathLike[str] | None, own: Address,
                 active: Callable[[], Path | None] = lambda: None) -> None:  # fmt: skip
        self.log_dir = Path(log_dir) if log_dir else None
        self.own = own
        self.active = active
        self._queues: dict[object, collections.deque[_Transfer]] = {}
        # the size each log had for each requester when it was listed or first asked for: the
        # log being written grows, and a download is of the log as the requester saw it
        self._sizes: dict[tuple[object, Path], int] = {}

    def logs(self) -> list[Path]:
        return log_files(self.log_dir) if self.log_dir is not None else []

    def handle(self, msg: MAVLinkMessage, now_s: float, client: object = None) -> Outcome:
        """``now_s`` is not needed (the protocol has no timers); ``client`` names the requester
        (the shell gives its link and address), whose transfers ``drain`` then sends."""
        kind = msg.get_type()
        if not kind.startswith("LOG_") or not is_for(msg, self.own):
            return NOTHING
        if kind == "LOG_REQUEST_LIST":
            return Outcome(self._entries(client, int(msg.start), int(msg.end)))
        if kind == "LOG_REQUEST_DATA":
            return self._request_data(client, int(msg.id), int(msg.ofs), int(msg.count))
        if kind == "LOG_REQUEST_END":
            self._queues.pop(client, None)
            self._forget(client)
            return NOTHING
        if kind == "LOG_ERASE":
            return Outcome((self._erase(),))
        return NOTHING

    def _forget(self, client) -> None:
        for key in [k for k in self._sizes if k[0] == client]:
            del self._sizes[key]

    def _entries(self, client, start: int, end: int) -> tuple:
        files = self.logs()
        if not files:
            return (mavlink.MAVLink_log_entry_message(0, 0, 0, 0, 0),)
        out = []
        last = len(files) - 1
        for log_id in range(max(0, start), min(end, last) + 1):
            path = files[log_id]
            try:
                size = path.stat().st_size
            except OSError:
                continue  # erased meanwhile
            self._sizes[(client, path)] = size
            out.append(mavlink.MAVLink_log_entry_message(
                log_id, len(files), last, _utc_of(path) & 0xFFFFFFFF, size & 0xFFFFFFFF))  # fmt: skip
        return tuple(out)

    def _request_data(self, client, log_id: int, ofs: int, count: int) -> Outcome:
        files = self.logs()
        if not 0 <= log_id < len(files):
            text = statustext(mavlink.MAV_SEVERITY_WARNING, f"no log {log_id}; logs 0 to "
                              f"{len(files) - 1}" if files else "no logs")  # fmt: skip
            return Outcome((text,))
        path = files[log_id]
        queue = self._queues.setdefault(client, collections.deque())
        if queue and queue[0].path != path:
            queue.clear()  # another log: what was asked of the last one is not wanted
        if len(queue) >= QUEUE_MAX:
            return NOTHING
        size = self._sizes.get((client, path))
        if size is None:
            try:
                size = self._sizes[(client, path)] = path.stat().st_size
            except OSError:
                size = 0
        asked_end = size if count == TO_THE_END else ofs + count
        queue.append(_Transfer(path, log_id, ofs, min(asked_end, size), asked_end >= size))
        return NOTHING

    def busy(self) -> bool:
        """LOG_DATA is waiting to go out (``drain`` has more to give)."""
        return bool(self._queues)

    def drain(self) -> list[tuple[object, list]]:
        """The LOG_DATA due now, by requester: up to ``BURST`` each."""
        out = []
        for client, queue in list(self._queues.items()):
            messages: list = []
            while queue and len(messages) < BURST:
                messages += self._serve(queue[0], BURST - len(messages))
                if queue[0].offset is None:
                    queue.popleft()
            if not queue:
                del self._queues[client]
            if messages:
                out.append((client, messages))
        return out

    def _serve(self, t: _Transfer, budget: int) -> list:
        """Up to ``budget`` LOG_DATA of transfer ``t``; ``t.offset`` None when it is done."""
        try:
            with open(t.path, "rb") as f:
                f.seek(t.offset)
                data = f.read(max(0, min(t.end - t.offset, budget * CHUNK_BYTES)))
        except OSError:  # erased meanwhile: what there was is all there is
            data = b""
        if len(data) < min(t.end - t.offset, budget * CHUNK_BYTES):
            t.end = t.offset + len(data)  # the file is shorter than it was: its end is here
        out = []
        for i in range(0, len(data), CHUNK_BYTES):
            piece = data[i : i + CHUNK_BYTES]
            out.append(_log_data(t.log_id, t.offset + i, piece))
        if data:
            t.last_full, t.sent = len(data) % CHUNK_BYTES == 0, True
        t.offset += len(data)
        if t.offset >= t.end:
            if t.to_the_end and (t.last_full or not t.sent):  # the end, said
                if len(out) >= budget:
                    return out  # at the next drain
                out.append(_log_data(t.log_id, t.offset, b""))
            t.offset = None
        return out

    def _erase(self):
        active = self.active()
        erased = 0
        for path in self.logs():
            if active is not None and path.resolve() == Path(active).resolve():
                continue
            try:
                path.unlink()
                erased += 1
            except OSError:
                pass
        self._queues.clear()
        self._sizes.clear()
        kept = " (the one being written kept)" if active is not None else ""
        return statustext(mavlink.MAV_SEVERITY_INFO, f"erased {erased} logs{kept}")


def _log_data(log_id: int, ofs: int, piece: bytes):
    return mavlink.MAVLink_log_data_message(
        log_id & 0xFFFF, ofs & 0xFFFFFFFF, len(piece), piece.ljust(CHUNK_BYTES, b"\0")
    )


__all__ = ["BURST", "CHUNK_BYTES", "LogProtocol", "log_files"]
