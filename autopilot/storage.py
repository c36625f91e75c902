"""What one autopilot writes to disk, written off its control thread: the tlog and the parameters.

A real autopilot keeps flying when its SD card fills or is pulled: PX4's logger stops logging and
says so, its parameters stay in force in memory. The same here. The control thread only hands
bytes and snapshots over (``log``, ``save_params``), which never block and never raise; one
writer thread does the disk work, coalesced:

* The tlog (MAVProxy's and QGroundControl's format: per message an 8-byte big-endian Unix time in
  microseconds, then the message's bytes) is appended once per ``FLUSH_EVERY_S``. It is bounded:
  past ``tlog_max_bytes`` the file is moved to ``NAME.1`` (replacing an older ``.1``) and a new one
  begins, so the two together never hold more than twice the bound. Should the writer fall behind,
  at most ``BACKLOG_MAX_BYTES`` wait in memory and the rest is dropped and counted.
* The parameter file is written (atomically, autopilot/files.py) with the newest snapshot only,
  however many PARAM_SETs came since the last write: a storm of PARAM_SETs costs one write per
  ``FLUSH_EVERY_S``.
* A write that fails stops what failed and says why, once: the tlog stops for good (``logging_ok``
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
        self._backlog: collections.deque[bytes] = collections.deque()
        self._backlog_bytes = 0
        self._params_text: str | None = None  # the newest snapshot not yet written
        self._params_due_s = 0.0  # monotonic time of the next try after a failure
        self._notices: collections.deque[Notice] = collections.deque(maxlen=32)
        self._closing = False
        self._thread: threading.Thread | None = None
        self._file = None
        self._file_bytes = 0
        self.logging_ok = self.tlog_path is not None  # SYS_STATUS: logging present and healthy
        self.params_saved = True
        self.dropped_bytes = 0  # tlog bytes dropped: the writer behind, or logging stopped
        self.rotations = 0

    # --- the control thread's side: never blocks on the disk, never raises ----------------------
    def log(self, raw: bytes) -> None:
        """Queue one message's bytes for the tlog (dropped and counted if logging has stopped)."""
        if self.tlog_path is None:
            return
        record = tlog_record(raw, self._wall())
        with self._lock:
            if not self.logging_ok or self._backlog_bytes + len(record) > BACKLOG_MAX_BYTES:
                self.dropped_bytes += len(record)
                return
            self._backlog.append(record)
            self._backlog_bytes += len(record)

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
        if self._thread is None and (self.tlog_path or self.params_path):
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
        self._close_file_quietly()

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
            records, self._backlog = self._backlog, collections.deque()
            self._backlog_bytes = 0
            text = self._params_text
            due = text is not None and time.monotonic() >= self._params_due_s
        if records:
            self._write_tlog(b"".join(records))
        if due:
            self._write_params(text)

    def _write_tlog(self, data: bytes) -> None:
        """Append whole records; a write the disk cut short is cut back to the last whole record
        (truncating frees what it took), so the tlog never ends in half a message."""
        kept = None
        try:
            if self._file is None:
                self.tlog_path.parent.mkdir(parents=True, exist_ok=True)
                self._file = open(self.tlog_path, "ab", buffering=0)  # noqa: SIM115  (held open)
                self._file_bytes = self._file.seek(0, os.SEEK_END)
            if self._file_bytes + len(data) > self.tlog_max_bytes and self._file_bytes > 0:
                self._rotate()
            kept = self._file_bytes
            view = memoryview(data)
            while view:
                view = view[self._file.write(view) :]
            self._file_bytes += len(data)
        except OSError as e:
            with self._lock:
                self.logging_ok = False
                self.dropped_bytes += len(data)
            if kept is not None:
                with contextlib.suppress(OSError):
                    os.truncate(self.tlog_path, kept)
            self._close_file_quietly()
            self._notice(
                2, f"logging stopped: {_reason(e)}", f"tlog {self.tlog_path}: {_reason(e)}"
            )

    def _rotate(self) -> None:
        self._file.close()
        self._file = None
        os.replace(self.tlog_path, self.tlog_path.with_name(self.tlog_path.name + ".1"))
        self._file = open(self.tlog_path, "ab", buffering=0)  # noqa: SIM115
        self._file_bytes = 0
        self.rotations += 1

    def _close_file_quietly(self) -> None:
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
            self._file = None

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
