"""The autopilot's disk writes: coalesced, bounded, and failing without taking anything down.

Disks that fail for real: /dev/full answers every write with ENOSPC, a path under a regular file
cannot be a folder (ENOTDIR), and a folder is made read-only by a read-only bind of a tmpfs where
the machine lets the test mount one.
"""

from __future__ import annotations

import contextlib
import os
import struct
import subprocess
import uuid
from pathlib import Path

import pytest

from autopilot.mavlink.param_protocol import ParamStore
from autopilot.storage import Storage


def _records(path: Path) -> list[bytes]:
    data, out, at = path.read_bytes(), [], 0
    while at < len(data):
        (_t_us,) = struct.unpack_from(">Q", data, at)
        length = data[at + 9] + 12  # a MAVLink 2 frame: 10 header bytes, payload, 2 CRC bytes
        out.append(data[at + 8 : at + 8 + length])
        at += 8 + length
    return out


def _frame(n: int) -> bytes:
    payload = bytes([n % 251]) * 9
    return bytes([0xFD, len(payload), 0, 0, n % 256, 1, 1, 0, 0, 0]) + payload + b"\0\0"


def test_the_tlog_is_written_off_the_caller_and_reads_back_in_order(tmp_path):
    storage = Storage(tmp_path / "a.tlog").start()
    frames = [_frame(n) for n in range(500)]
    for f in frames:
        storage.log(f)
    storage.close()
    assert _records(tmp_path / "a.tlog") == frames
    assert storage.logging_ok and storage.dropped_bytes == 0


def test_the_tlog_rotates_at_its_bound_and_two_files_hold_the_newest(tmp_path):
    path = tmp_path / "a.tlog"
    storage = Storage(path, tlog_max_bytes=4000)
    frames = [_frame(n) for n in range(1000)]  # 29 bytes a record: 29 kB in all
    for k, f in enumerate(frames):
        storage.log(f)
        if k % 50 == 49:
            storage._write_pending()  # as the writer thread does once a second
    storage.close()
    older, newer = _records(path.with_name("a.tlog.1")), _records(path)
    assert path.stat().st_size <= 4000 and path.with_name("a.tlog.1").stat().st_size <= 4000
    assert storage.rotations >= 6
    assert older + newer == frames[-len(older) - len(newer) :]  # the newest, in order, no gap


def test_a_full_disk_stops_logging_says_so_once_and_drops_the_rest(tmp_path, capsys):
    storage = Storage("/dev/full").start()
    for n in range(50):
        storage.log(_frame(n))
    storage.close()
    assert not storage.logging_ok
    notices = storage.notices()
    assert len(notices) == 1 and notices[0].text.startswith("logging stopped: No space left")
    assert "No space left on device" in capsys.readouterr().err
    storage.log(_frame(0))  # after it stopped: counted, not queued, not raised
    assert storage.dropped_bytes > 0


def test_parameters_are_written_coalesced_the_newest_snapshot_only(tmp_path):
    path = tmp_path / "params.json"
    storage = Storage(params_path=path)  # not started: the test writes as the thread would
    store = ParamStore()
    for k in range(1000):
        store.set("GDN_HOVER_RAD", 20.0 + (k % 100))
        storage.save_params(store.file_text())
    storage._write_pending()
    assert ParamStore.load(path)["GDN_HOVER_RAD"] == 20.0 + 999 % 100
    storage.close()
    assert storage.params_saved


def test_parameters_that_cannot_be_saved_stay_in_force_and_are_told(tmp_path, capsys):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    storage = Storage(params_path=blocker / "params.json")
    store = ParamStore()
    store.set("GDN_HOVER_RAD", 42.0)
    storage.save_params(store.file_text())
    storage._write_pending()
    assert not storage.params_saved
    (notice,) = storage.notices()
    assert notice.text.startswith("params in memory only")
    assert "not saved" in capsys.readouterr().err
    assert store["GDN_HOVER_RAD"] == 42.0  # the value is kept, in force


@contextlib.contextmanager
def _small_filesystem(tmp_path: Path, size: str):
    """A tmpfs of ``size`` mounted at a fresh folder (root, Linux), unmounted afterwards."""
    mount = tmp_path / f"fs-{uuid.uuid4().hex[:8]}"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mount)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_disk_that_fills_in_flight_keeps_the_first_part_and_stops_cleanly(tmp_path):
    with _small_filesystem(tmp_path, "64k") as fs:
        storage = Storage(fs / "a.tlog", params_path=fs / "params.json")
        store = ParamStore()
        n = 0
        while storage.logging_ok and n < 20000:
            storage.log(_frame(n))
            n += 1
            if n % 100 == 0:
                storage._write_pending()
        assert not storage.logging_ok, "a 64 KiB disk took every record"
        kept = _records(fs / "a.tlog")
        assert kept and kept == [_frame(k) for k in range(len(kept))]  # whole records, in order
        store.set("GDN_HOVER_RAD", 33.0)
        storage.save_params(store.file_text())
        storage._write_pending()
        if storage.params_saved:  # written whole, or told as not written: never lost unsaid
            assert ParamStore.load(fs / "params.json")["GDN_HOVER_RAD"] == 33.0
        else:
            assert any(n.text.startswith("params in memory only") for n in storage.notices())
        storage.close()


def test_a_read_only_folder_is_reported_with_its_path_and_reason(tmp_path, capsys):
    with _small_filesystem(tmp_path, "64k") as fs:
        if subprocess.run(["mount", "-o", "remount,ro", str(fs)], check=False).returncode != 0:
            pytest.skip("cannot remount read-only here")
        storage = Storage(fs / "a.tlog", params_path=fs / "params.json").start()
        storage.log(_frame(1))
        storage.save_params(ParamStore().file_text())
        storage.close()
        err = capsys.readouterr().err
        assert f"tlog {fs / 'a.tlog'}: Read-only file system" in err
        assert f"parameters {fs / 'params.json'} not saved: Read-only file system" in err
        assert not storage.logging_ok and not storage.params_saved
        assert os.path.ismount(fs)
