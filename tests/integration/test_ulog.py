"""The autopilot's ULog file, read by pyulog's own tools (``ulog_info``, ``ulog_messages``,
``ulog2csv``, run as a user runs them) and by its library: the topics hold what the endpoint was
given frame by frame, the events are logged strings, a full file goes on in a new one that reads
on its own, and a full disk stops the log without stopping the airship."""

from __future__ import annotations

import csv
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from autopilot.core import Autopilot, Measurement
from autopilot.mavlink.endpoint import MavlinkEndpoint
from autopilot.smc import SmcGains
from autopilot.storage import Storage
from autopilot.trim import load_trim_table
from autopilot.ulog import TOPICS
from sim_bridge.noamay import noamay_params

pyulog = pytest.importorskip("pyulog")
P = noamay_params()
FRAMES = 60
DT_S = 0.1


def _tool(name: str) -> str:
    """A pyulog console script of the interpreter running the tests (its venv's bin)."""
    path = Path(sys.executable).with_name(name)
    found = str(path) if path.exists() else shutil.which(name)
    if found is None:
        pytest.skip(f"{name} (pyulog) is not installed")
    return found


def _measurement(k: int) -> Measurement:
    t = k * DT_S
    return Measurement(t, (2.0 * t, -1.0 * t, -150.0 - 0.1 * t), (2.0, -1.0, -0.1), 0.01, 0.02,
                       0.3, (0.0, 0.0, 0.02), (3.0, 0.0, 0.0), (1.0, 0.5, 0.0), (0.0,) * 4)  # fmt: skip


def _fly(log_dir: Path, frames: int = FRAMES, **endpoint_args) -> MavlinkEndpoint:
    """The endpoint given ``frames`` control frames, as the node gives them, and two events."""
    endpoint = MavlinkEndpoint(1, api_port=0, gcs_port=None, log_dir=str(log_dir), **endpoint_args)
    autopilot = Autopilot(P, load_trim_table(P))
    try:
        for k in range(frames):
            m = _measurement(k)
            out = autopilot.update(m, DT_S)
            endpoint.send_telemetry(m, autopilot)
            for event in out.events:
                endpoint.send_event(6, event.text, event.kind, event.seq)
            if k == 10:
                endpoint.send_event(5, "Mode: MISSION", "mode")
            if k == 20:
                endpoint.send_event(4, "member 3 lost; 2 in the swarm", "swarm")
    finally:
        endpoint.close()
    return endpoint


def test_ulog_info_and_messages_read_the_log(tmp_path):
    endpoint = _fly(tmp_path / "logs")
    path = endpoint.storage.ulog_path
    assert path is not None and path.parent == tmp_path / "logs" and path.suffix == ".ulg"
    info = subprocess.run([_tool("ulog_info"), str(path)], capture_output=True, text=True,
                          timeout=60, check=True).stdout  # fmt: skip
    for topic in TOPICS:
        assert f" {topic.name} (0, " in info, info
    assert f"vehicle_local_position (0, 36)                {FRAMES}" in " ".join(info.split("\n"))
    assert "sys_name: airswarm" in info
    messages = subprocess.run([_tool("ulog_messages"), str(path)], capture_output=True,
                              text=True, timeout=60, check=True).stdout  # fmt: skip
    assert "0:00:01.000 NOTICE: [mode] Mode: MISSION" in messages
    assert "0:00:02.000 WARNING: [swarm] member 3 lost; 2 in the swarm" in messages


def test_ulog2csv_gives_back_what_the_endpoint_was_given(tmp_path):
    endpoint = _fly(tmp_path / "logs")
    out = tmp_path / "csv"
    subprocess.run([_tool("ulog2csv"), "-o", str(out), str(endpoint.storage.ulog_path)],
                   capture_output=True, timeout=60, check=True)  # fmt: skip
    (position,) = out.glob("*_vehicle_local_position_0.csv")
    rows = list(csv.DictReader(position.open()))
    assert len(rows) == FRAMES
    for k, row in enumerate(rows):
        m = _measurement(k)
        assert int(row["timestamp"]) == round(m.t_s * 1e6)
        assert float(row["x"]) == pytest.approx(m.p_ned_m[0], abs=1e-4)
        assert float(row["y"]) == pytest.approx(m.p_ned_m[1], abs=1e-4)
        assert float(row["z"]) == pytest.approx(m.p_ned_m[2], abs=1e-3)
        assert float(row["heading"]) == pytest.approx(0.3, abs=1e-6)
    (attitude,) = out.glob("*_vehicle_attitude_0.csv")
    q = [float(v) for v in next(csv.DictReader(attitude.open())).values()][1:]
    assert math.sqrt(sum(x * x for x in q)) == pytest.approx(1.0, abs=1e-6)
    (surfaces,) = out.glob("*_smc_status_0.csv")
    first = next(csv.DictReader(surfaces.open()))
    assert set(first) == {"timestamp", "s_u", "s_r", "s_z", "s_q", "x", "z", "m", "n", "trim_index"}
    # the first step's yaw-rate surface, by hand: e_r = r - r_ref, and its integral after one step
    # is k_i_r e_r dt, so s_r = e_r (1 + k_i_r dt) (autopilot/smc.py)
    (reference,) = out.glob("*_airship_reference_0.csv")
    e_r = 0.02 - float(next(csv.DictReader(reference.open()))["yaw_rate"])
    k_i_r = SmcGains().k_i_r_per_s
    assert float(first["s_r"]) == pytest.approx(e_r * (1 + k_i_r * DT_S), abs=1e-5)


def test_the_library_reads_parameters_and_actuators(tmp_path):
    endpoint = _fly(tmp_path / "logs", frames=5)
    log = pyulog.ULog(str(endpoint.storage.ulog_path))
    assert log.initial_parameters["SMC_K_U"] == pytest.approx(0.6)
    outputs = log.get_dataset("actuator_outputs").data
    assert list(outputs["noutputs"]) == [10] * 5
    assert all(outputs["output[12]"] == 0.0)  # slots past the ten actuators are zero
    assert set(log.get_dataset("vehicle_status").data["arming_state"]) == {2}
    battery = log.get_dataset("battery_status").data
    assert all(0.9 < r <= 1.0 for r in battery["remaining"])  # a fraction, a full pack at start
    assert all(42.0 <= v <= 50.4 for v in battery["voltage_v"])  # the 12S pack's range


def test_topics_are_logged_at_the_rates_of_px4s_logger(tmp_path):
    """Every frame (100 ms) the attitude and position; every 200 ms the global position and the
    battery, every second the wind; the vehicle status twice a second and when it changes."""
    endpoint = MavlinkEndpoint(1, api_port=0, gcs_port=None, log_dir=str(tmp_path / "logs"))
    autopilot = Autopilot(P, load_trim_table(P))
    try:
        for k in range(FRAMES):
            m = _measurement(k)
            autopilot.update(m, DT_S)
            if k == 13:
                autopilot.armed = False  # a change between two of its 2 Hz records
            endpoint.send_telemetry(m, autopilot)
    finally:
        endpoint.close()
    log = pyulog.ULog(str(endpoint.storage.ulog_path))

    def times_s(topic: str) -> list[float]:
        return [round(t * 1e-6, 3) for t in log.get_dataset(topic).data["timestamp"]]

    every = [round(k * DT_S, 3) for k in range(FRAMES)]
    assert times_s("vehicle_local_position") == every
    assert times_s("vehicle_attitude") == every
    assert times_s("vehicle_global_position") == every[::2]
    assert times_s("battery_status") == every[::2]
    assert times_s("wind") == every[::10]
    status = log.get_dataset("vehicle_status").data
    assert times_s("vehicle_status")[:4] == [0.0, 0.5, 1.0, 1.3]  # and then 2 Hz from the change
    assert list(status["arming_state"][:4]) == [2, 2, 2, 1]
    assert len(status["timestamp"]) == 1 + 12


def test_a_full_file_goes_on_in_a_new_one_that_reads_on_its_own(tmp_path):
    bound = 30_000
    endpoint = MavlinkEndpoint(1, api_port=0, gcs_port=None, log_dir=str(tmp_path / "logs"),
                               ulog_max_bytes=bound)  # fmt: skip
    autopilot = Autopilot(P, load_trim_table(P))
    try:
        for k in range(300):
            m = _measurement(k)
            autopilot.update(m, DT_S)
            endpoint.send_telemetry(m, autopilot)
            if k % 10 == 9:
                endpoint.storage._write_pending()  # as the writer thread does once a second
    finally:
        endpoint.close()
    files = sorted((tmp_path / "logs").glob("*.ulg"), key=lambda f: f.stat().st_mtime_ns)
    assert len(files) >= 3 and endpoint.storage.rotations == len(files) - 1
    assert files[1].name == files[0].name.replace(".ulg", "_2.ulg")
    times = []
    for f in files:
        assert f.stat().st_size <= bound
        log = pyulog.ULog(str(f))  # each file parses alone: its own header and definitions
        assert log.initial_parameters["SMC_K_U"] == pytest.approx(0.6)
        times += list(log.get_dataset("vehicle_local_position").data["timestamp"])
    assert times == [round(k * DT_S * 1e6) for k in range(300)]  # every frame once, in order


def test_a_full_disk_stops_the_ulog_and_says_so(tmp_path, capsys):
    storage = Storage(name="airswarm autopilot 1")
    storage.open_ulog("/dev/full", b"ULog", 1 << 20, lambda p: p)
    storage.ulog(b"x" * 100)
    storage.close()
    assert not storage.logging_ok and storage.dropped_bytes == 100
    assert [n.text for n in storage.notices()] == ["logging stopped: No space left on device"]
    assert "ULog /dev/full: No space left on device" in capsys.readouterr().err
