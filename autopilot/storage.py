"""What one autopilot writes to disk, written off its control thread: the logs and the parameters.

A real autopilot keeps flying when its SD card fills or is pulled: PX4's logger stops logging and
says so, its parameters stay in force in memory. The same here. The control thread only hands
bytes and snapshots over (``log``, ``save_params``), which never block and never raise; one
writer thread does the disk work, coalesced:

* The tlog (MAVProxy's and QGroundControl's format: per message an 8-byte big-endian Unix time in
  microseconds, then the message's bytes) is appended once per ``FLUSH_EVERY_S``. It is bounded:
  past ``tlog_max_bytes`` the file is moved to ``NAME.1`` (replacing an older ``.1``) and a new one
  begins, so the two together never hold more than twice the bound. Should the writer fall behind,
  at most ``BACKLOG_MAX_BYTES`` wait in memory and the rest is dropped and counted.
* The ULog file (PX4's log format, autopilot/ulog.py) is appended the same way, one ULog message a
  record. It is bounded too, but a full file is kept: the next one is a new file (its own header
  and definitions at its head, so each reads on its own), as PX4 starts a new log; nothing old
  is deleted, and a disk that fills stops it as below.
* The parameter file is written (atomically, autopilot/files.py) with the newest snapshot only,
  however many PARAM_SETs came since the last write: a storm of PARAM_SETs costs one write per
  ``FLUSH_EVERY_S``.
* A write that fails stops what failed and says why, once: a log stops for good (``logging_ok``
  false: SYS_STATUS's logging bit goes unhealthy), a parameter snapshot that cannot be written is
  kept and tried again every ``RETRY_S``, and until it is written ``params_saved`` is false. Each
  problem is one line on stderr and one ``Notice`` the endpoint sends as STATUSTEXT.

A failure of the writer thread itself (a defect, not a disk error) is left to the process's thread
hook: it ends the process with a non-zero status and a line saying why (airswarm/live.py).
"""

from __future__ import annotations

import collections
import contextlib
import os
import struct
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

FLUSH_EVERY_S = 1.0  # a SIGKILL loses at most about this much of the tlog
RETRY_S = 5.0  # a parameter file that could not be written is tried again this often
BACKLOG_MAX_BYTES = 8 * 1024 * 1024  # tlog bytes held in memory while the writer is behind
TLOG_MAX_BYTES_DEFAULT = 64 * 1024 * 1024  # one tlog file at most (about 2 h at today's rates)


@dataclass(frozen=True, slots=True)
class Notice:
    """A storage event for the ground stations: MAV_SEVERITY and a short text."""

    severity: int
    text: str


def tlog_record(raw: bytes, unix_s: float) -> bytes:
    """One tlog record: the 8-byte big-endian microsecond Unix time, then the message's bytes."""
    return struct.pack(">Q", int(unix_s * 1e6)) + raw


class AppendLog:
    """One log file appended with whole records, bounded, stopped for good by a failed write.

    ``rotate(path)`` moves a full file away and says which path the next file takes (the tlog
    moves to ``NAME.1`` and keeps its name; a ULog file is left as it is and the next one has a
    new name); ``preamble`` is written at the head of every file (a ULog file's header and
    definitions, so that each file reads on its own). Only the writer thread calls ``write``."""

    def __init__(self, path: Path, max_bytes: int, rotate: Callable[[Path], Path],
                 preamble: bytes = b"", what: str = "tlog") -> None:  # fmt: skip
        self.path = path
        self.max_bytes = int(max_bytes)
        self.rotate = rotate
        self.preamble = preamble
        self.what = what
        self.ok = True
        self.rotations = 0
        self.dropped_bytes = 0  # dropped: the writer behind, or logging stopped
        self.backlog: collections.deque[bytes] = collections.deque()
        self.backlog_bytes = 0
        self._file = None
        self._file_bytes = 0

    def queue(self, record: bytes) -> None:
        """Keep ``record`` for the writer (the caller holds the storage's lock)."""
        if not self.ok or self.backlog_bytes + len(record) > BACKLOG_MAX_BYTES:
            self.dropped_bytes += len(record)
            return
        self.backlog.append(record)
        self.backlog_bytes += len(record)

    def take(self) -> bytes:
        """The records waiting, joined (the caller holds the storage's lock)."""
        records, self.backlog = self.backlog, collections.deque()
        self.backlog_bytes = 0
        return b"".join(records)

    def write(self, data: bytes) -> OSError | None:
        """Append whole records; a write the disk cut short is cut back to the last whole record
        (truncating frees what it took), so the file never ends in half a record. The error that
        stopped the log, if one did (the caller tells it)."""
        kept = None
        try:
            if self._file is None:
                self._open()
            if self._file_bytes + len(data) > self.max_bytes and self._file_bytes > len(
                self.preamble
            ):
                self._file.close()
                self._file = None
                self.path = self.rotate(self.path)
                self.rotations += 1
                self._open()
            kept = self._file_bytes
            self._append(data)
        except OSError as e:
            self.ok = False
            self.dropped_bytes += len(data)
            if kept is not None:
                with contextlib.suppress(OSError):
                    os.truncate(self.path, kept)
            self.close()
            return e
        return None

    def _open(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab", buffering=0)  # noqa: SIM115  (held open)
        self._file_bytes = self._file.seek(0, os.SEEK_END)
        if self._file_bytes == 0 and self.preamble:
            self._append(self.preamble)

    def _append(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[self._file.write(view) :]
        self._file_bytes += len(data)

    def close(self) -> None:
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None


def _tlog_rotate(path: Path) -> Path:
    """The tlog's rotation: the full file becomes ``NAME.1`` (replacing an older one)."""
    os.replace(path, path.with_name(path.name + ".1"))
    return path


class Storage:
    """The disk writes of one autopilot: ``start()`` the writer, ``close()`` flushes and stops it."""

    def __init__(
        self,
        tlog_path: str | os.PathLike[str] | None = None,
        params_path: str | os.PathLike[str] | None = None,
        tlog_max_bytes: int = TLOG_MAX_BYTES_DEFAULT,
        name: str = "autopilot",
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.tlog_path = Path(tlog_path) if tlog_path else None
        self.params_path = Path(params_path) if params_path else None
        self.tlog_max_bytes = int(tlog_max_bytes)
        self.name = name  # who speaks on stderr ("airswarm autopilot 2")
        self._wall = wall_clock
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._tlog = (
            AppendLog(self.tlog_path, self.tlog_max_bytes, _tlog_rotate) if self.tlog_path else None
        )
        self._ulog: AppendLog | None = None  # open_ulog() adds it
        self._params_text: str | None = None  # the newest snapshot not yet written
        self._params_due_s = 0.0  # monotonic time of the next try after a failure
        self._notices: collections.deque[Notice] = collections.deque(maxlen=32)
        self._closing = False
        self._thread: threading.Thread | None = None
        self.params_saved = True

    @property
    def _logs(self) -> list[AppendLog]:
        return [log for log in (self._tlog, self._ulog) if log is not None]

    @property
    def logging_ok(self) -> bool:
        """SYS_STATUS's logging bit: a log is kept and every log kept is still being written."""
        logs = self._logs
        return bool(logs) and all(log.ok for log in logs)

    @property
    def dropped_bytes(self) -> int:
        return sum(log.dropped_bytes for log in self._logs)

    @property
    def rotations(self) -> int:
        return sum(log.rotations for log in self._logs)

    def open_ulog(self, path: str | os.PathLike[str], preamble: bytes, max_bytes: int,
                  rotate: Callable[[Path], Path]) -> None:  # fmt: skip
        """Keep a ULog file at ``path`` too: every file begins with ``preamble`` (header,
        definitions, subscriptions); past ``max_bytes`` the next one is at ``rotate(path)``."""
        with self._lock:
            self._ulog = AppendLog(Path(path), max_bytes, rotate, preamble, "ULog")
        self.start()

    @property
    def ulog_path(self) -> Path | None:
        """The ULog file being written (a rotation moves it on), or None."""
        return self._ulog.path if self._ulog is not None else None

    # --- the control thread's side: never blocks on the disk, never raises ----------------------
    def log(self, raw: bytes) -> None:
        """Queue one message's bytes for the tlog (dropped and counted if logging has stopped)."""
        if self._tlog is None:
            return
        record = tlog_record(raw, self._wall())
        with self._lock:
            self._tlog.queue(record)

    def ulog(self, record: bytes) -> None:
        """Queue one ULog message (header and payload) for the ULog file."""
        if self._ulog is None:
            return
        with self._lock:
            self._ulog.queue(record)

    def save_params(self, text: str) -> None:
        """Write ``text`` as the parameter file soon; a newer call before the write replaces it."""
        if self.params_path is None:
            return
        with self._lock:
            self._params_text = text
            self._params_due_s = 0.0
            self._wake.notify()

    def notices(self) -> list[Notice]:
        """The storage events since the last call, oldest first."""
        with self._lock:
            out = list(self._notices)
            self._notices.clear()
        return out

    # --- the writer thread ----------------------------------------------------------------------
    def start(self) -> Storage:
        if self._thread is None and (self._logs or self.params_path):
            self._thread = threading.Thread(target=self._run, name="storage", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Write what is pending (once) and stop the writer."""
        with self._lock:
            self._closing = True
            self._wake.notify()
        if self._thread is not None:
            self._thread.join(10.0)
        else:
            self._write_pending()
        for log in self._logs:
            log.close()

    def _run(self) -> None:
        while True:
            with self._lock:
                if not self._closing:
                    self._wake.wait(FLUSH_EVERY_S)
                closing = self._closing
            self._write_pending()
            if closing:
                return

    def _write_pending(self) -> None:
        with self._lock:
            pending = [(log, log.take()) for log in self._logs]
            text = self._params_text
            due = text is not None and time.monotonic() >= self._params_due_s
        for log, data in pending:
            if not data:
                continue
            error = log.write(data)
            if error is not None:
                self._notice(2, f"logging stopped: {_reason(error)}",
                             f"{log.what} {log.path}: {_reason(error)}")  # fmt: skip
        if due:
            self._write_params(text)

    def _write_params(self, text: str) -> None:
        from autopilot.files import write_atomically

        try:
            write_atomically(self.params_path, lambda f: f.write(text.encode("utf-8")))
        except OSError as e:
            with self._lock:
                self._params_due_s = time.monotonic() + RETRY_S
            if self.params_saved:  # said once per failure, not at every retry
                self.params_saved = False
                self._notice(2, f"params in memory only: {_reason(e)}",
                             f"parameters {self.params_path} not saved: {_reason(e)}; they are in "
                             f"force until a restart, and written when the disk allows")  # fmt: skip
            return
        with self._lock:
            if self._params_text is text:
                self._params_text = None
        if not self.params_saved:
            self.params_saved = True
            self._notice(5, "params saved again", f"parameters {self.params_path} saved again")

    def _notice(self, severity: int, text: str, line: str) -> None:
        print(f"{self.name}: {line}", file=sys.stderr, flush=True)
        with self._lock:
            self._notices.append(Notice(severity, text))


def _reason(e: OSError) -> str:
    """An OSError as a person reads it: 'No space left on device', with the file where known."""
    return e.strerror or str(e)
