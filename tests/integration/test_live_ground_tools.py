"""MAVProxy and MAVSDK's ftp plugin against a live airship, as a user runs them: MAVProxy's
parameter download over MAVLink FTP (its automatic ``@PARAM/param.pck`` fetch), ``ftp list``,
``log list`` and ``log download``; MAVSDK's list_directory, download (plain and burst) and
are_files_identical. The logs they fetch are the airship's own ULog, read back with pyulog."""

from __future__ import annotations

import asyncio
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from live_px4 import first, live_airship, mavsdk_system

from autopilot.mavlink.param_protocol import ParamProtocol, ParamStore
from autopilot.params import PX4_ALIASES, PX4_FIXED

pytestmark = [pytest.mark.live, pytest.mark.slow]  # the full set
SPEEDUP = 20.0
# MAVProxy is one Python thread: at 20x it is sent 20 times the telemetry of a real airship, falls
# behind and loses LOG_DATA (measured: 93 pieces asked again, 2.9 kB/s); at 5x it keeps up
MAVPROXY_SPEEDUP = 5.0
SERVED_PARAMS = len(ParamProtocol(ParamStore(), aliases=PX4_ALIASES, fixed=PX4_FIXED))


class MavProxy:
    """mavproxy.py on a UDP port, driven through its console: a command is sent once the line
    that the one before waits for has been printed (wall-clock guards only: these are
    conversations with a ground station)."""

    def __init__(self, api_port: int, cwd: Path) -> None:
        exe = Path(sys.executable).with_name("mavproxy.py")
        if not exe.exists():
            pytest.skip("MAVProxy is not installed (pip install -c constraints.txt -e .[gcs])")
        self.proc = subprocess.Popen(
            [sys.executable, str(exe), f"--master=udpin:127.0.0.1:{api_port}", "--nowait"],
            cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, bufsize=1,
        )  # fmt: skip
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 60.0) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                continue
            self.seen.append(line)
            found = re.search(pattern, line)
            if found:
                return found
        tail = "\n".join(self.seen[-30:])
        raise AssertionError(f"MAVProxy printed no {pattern!r} in {timeout_s} s:\n{tail}")

    def close(self) -> None:
        """SIGTERM, and SIGKILL after 2 s: its "exit" and its SIGTERM wait 10-15 s on the threads
        of its modules, and nothing it writes then is looked at."""
        self.proc.terminate()
        try:
            self.proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)


def test_mavproxy_fetches_parameters_over_ftp_and_downloads_the_ulog(tmp_path):
    pyulog = pytest.importorskip("pyulog")
    logs = tmp_path / "logs"
    with live_airship(tmp_path, MAVPROXY_SPEEDUP, "--log-dir", str(logs)) as airship:
        mavproxy = MavProxy(airship.api_port, tmp_path)
        try:
            # MAVProxy fetches once for the target it starts with (0, saved to mav_0_1.parm) when
            # its first idle task runs before the first HEARTBEAT, and again for airship 1 (saved to
            # mav.parm); an ftp command sent while that fetch runs shares its session and is lost
            count = mavproxy.expect(r"Saved (\d+) parameters to mav\.parm", 120.0)
            assert int(count.group(1)) == SERVED_PARAMS
            mavproxy.send("ftp list log")
            name = mavproxy.expect(r"^\s+(airship1_\S+\.ulg)\t(\d+)").group(1)
            mavproxy.send("log list")
            entry = mavproxy.expect(r"Log 0\s+numLogs 1 lastLog 0 size (\d+)")
            listed = int(entry.group(1))
            mavproxy.send(f"log download 0 {tmp_path / 'downloaded.ulg'}")
            done = mavproxy.expect(r"Finished downloading \S+ \((\d+) bytes", 120.0)
            assert int(done.group(1)) == listed
            mavproxy.send("param ftp")  # the parameters again, over FTP on request
            again = mavproxy.expect(r"Received (\d+) parameters \(ftp\)", 60.0)
            assert int(again.group(1)) == SERVED_PARAMS
        finally:
            mavproxy.close()
        served = (logs / name).read_bytes()
    downloaded = (tmp_path / "downloaded.ulg").read_bytes()
    assert downloaded == served[:listed]  # the log as it was listed, byte for byte
    log = pyulog.ULog(str(tmp_path / "downloaded.ulg"))
    assert len(log.get_dataset("vehicle_local_position").data["timestamp"]) > 10
    assert (tmp_path / "mav.parm").read_text().count("\n") == SERVED_PARAMS


def test_mavsdk_ftp_lists_downloads_and_compares_the_airships_files(tmp_path):
    pyulog = pytest.importorskip("pyulog")
    from mavsdk.asyncio.plugins.ftp import FtpAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.ftp import FtpError

    logs, local = tmp_path / "logs", tmp_path / "downloads"
    local.mkdir()  # MAVSDK makes the folder for a plain download, not for a burst one

    async def run(api_port: int) -> dict:
        async with mavsdk_system(api_port) as system:
            ftp, telemetry = FtpAsync(system), TelemetryAsync(system)
            out = {}
            gps = telemetry.subscribe_raw_gps()
            while not (await ftp.list_directory("log")).entries:  # its first log not written yet
                await first(gps, lambda g: True, "a GPS_RAW_INT")
            for folder in ("/", "log", "etc/extras", "@PARAM"):
                listing = await asyncio.wait_for(ftp.list_directory(folder), 60)
                out[folder] = {e.name: e.size_bytes for e in listing.entries}
            (name,) = out["log"]
            for remote, burst in ((f"log/{name}", True), ("etc/extras/parameters.json.xz", False),
                                  ("@PARAM/param.pck", True)):  # fmt: skip
                async for _result, _progress in ftp.download(remote, str(local), burst):
                    pass
                out[f"same {remote}"] = await ftp.are_files_identical(
                    str(local / Path(remote).name), remote
                )
            for bad in ("../../etc", "log/../../.."):
                with pytest.raises(FtpError):
                    await ftp.list_directory(bad)
            with pytest.raises(FtpError, match="PROTECTED"):
                await ftp.remove_file(f"log/{name}")
            return out

    with live_airship(tmp_path, SPEEDUP, "--log-dir", str(logs)) as airship:
        out = asyncio.run(asyncio.wait_for(run(airship.api_port), 240))
        assert airship.alive(), airship.logs()
    assert set(out["/"]) == {"@PARAM", "etc", "log"}
    assert set(out["etc/extras"]) == {"component_general.json.xz", "parameters.json.xz"}
    (name,) = out["log"]
    # the ULog file downloaded while it grows: its first part, and the part is a readable log
    assert (logs / name).read_bytes().startswith((local / name).read_bytes())
    assert pyulog.ULog(str(local / name)).get_dataset("vehicle_attitude") is not None
    assert out["same etc/extras/parameters.json.xz"] and out["same @PARAM/param.pck"]
    param_ftp = pytest.importorskip("MAVProxy.modules.lib.param_ftp")
    decoded = param_ftp.ftp_param_decode((local / "param.pck").read_bytes())
    assert len(decoded.params) == SERVED_PARAMS
