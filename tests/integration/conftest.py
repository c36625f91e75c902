"""One live airship that the MAVLink ground-tool tests share (tests/integration/live_px4.py).

Starting a world and an autopilot process is most of a short MAVLink test's time on a loaded
machine, so the tests that only talk to an airship and fly it (modes, missions, offboard, follow
me) share one, at 20 times the wall clock. Sharing is sound because each of them starts from what
telemetry shows, never from where the airship was at start-up, and the ``shared_airship`` fixture
gives it to every test in HOLD (AUTO.LOITER in PX4 terms), alive, with no mission stored and no
longer climbing or sinking: it sends DO_SET_MODE and MISSION_CLEAR_ALL as QGroundControl would and
waits for the heartbeat, the MISSION_ACK and the vertical speed to show it. Tests that change what
the next test would see (parameters that persist, a fence, failures, restarts, signing) start
their own processes. The shared processes are stopped once the next test does not use them, and at
the end of the session, also when a test fails.
"""

from __future__ import annotations

import contextlib
import time

import pytest
from live_px4 import LiveAirship, live_airship

SHARED_SPEEDUP = 20.0
HOLD_MAIN, HOLD_SUB = 4, 3  # PX4's AUTO main mode and its LOITER sub mode (HOLD)
SETTLED_VZ_MPS = 0.25  # settled: climbing or sinking slower than this ...
SETTLED_S = 20.0  # ... for this long in sim time (time_boot_ms), 1 s of wall time at 20x


class _Shared:
    """The shared airship's processes, started when a test first asks for them and stopped as
    soon as the next test does not (the tests that share it run one after another; a world at 20x
    left running would take CPU from every test after them). Asked for again, they start anew."""

    def __init__(self, tmp_path_factory) -> None:
        self._tmp = tmp_path_factory
        self._stack: contextlib.ExitStack | None = None
        self.airship: LiveAirship | None = None

    def get(self) -> LiveAirship:
        if self.airship is None:
            self._stack = contextlib.ExitStack()
            log_dir = self._tmp.mktemp("shared-airship")
            self.airship = self._stack.enter_context(live_airship(log_dir, SHARED_SPEEDUP))
        return self.airship

    def stop(self) -> None:
        if self._stack is not None:
            stack, self._stack, self.airship = self._stack, None, None
            stack.close()  # live_airship stops both processes (terminate, then kill)


_SHARED_KEY = pytest.StashKey[_Shared]()


@pytest.fixture(scope="session")
def _shared_airship_processes(request, tmp_path_factory) -> _Shared:
    shared = _Shared(tmp_path_factory)
    request.config.stash[_SHARED_KEY] = shared
    try:
        yield shared
    finally:
        shared.stop()


@pytest.hookimpl(trylast=True)  # after the test's own fixtures (the reset) are torn down
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> None:
    shared = item.config.stash.get(_SHARED_KEY, None)
    if shared is not None and (nextitem is None or "shared_airship" not in nextitem.fixturenames):
        shared.stop()


def _reset(airship: LiveAirship, timeout_s: float = 60.0) -> None:
    """HOLD, no mission stored, and settled: climbing or sinking under SETTLED_VZ_MPS for SETTLED_S
    of sim time (an airship keeps its vertical momentum for tens of seconds, which the next test
    would read as its own doing)."""
    from pymavlink import mavutil

    M = mavutil.mavlink
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{airship.api_port}", source_system=254)

    def from_airship(kind: str):
        msg = gcs.recv_match(type=kind, blocking=True, timeout=1.0)
        while msg is not None and msg.get_srcSystem() != 1:
            msg = gcs.recv_match(type=kind, blocking=True, timeout=1.0)
        return msg

    try:
        deadline = time.monotonic() + timeout_s
        assert gcs.wait_heartbeat(timeout=timeout_s) is not None, airship.logs()
        in_hold = cleared = False
        while time.monotonic() < deadline and not in_hold:
            gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                      M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, HOLD_MAIN, HOLD_SUB,
                                      0, 0, 0, 0)  # fmt: skip
            hb = from_airship("HEARTBEAT")
            in_hold = hb is not None and ((hb.custom_mode >> 16) & 0xFF, hb.custom_mode >> 24) == (
                HOLD_MAIN,
                HOLD_SUB,
            )
        while time.monotonic() < deadline and not cleared:
            gcs.mav.mission_clear_all_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
            ack = from_airship("MISSION_ACK")
            cleared = ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
        settled, calm_since_ms = False, None  # calm: |vz| under the limit for SETTLED_S of sim time
        while time.monotonic() < deadline and not settled:
            p = from_airship("LOCAL_POSITION_NED")
            if p is None:
                continue
            if abs(p.vz) >= SETTLED_VZ_MPS:
                calm_since_ms = None
            elif calm_since_ms is None:
                calm_since_ms = p.time_boot_ms
            settled = (
                calm_since_ms is not None and p.time_boot_ms - calm_since_ms >= SETTLED_S * 1e3
            )
        assert in_hold and cleared and settled, (
            f"the shared airship: HOLD {in_hold}, mission cleared {cleared}, settled {settled} "
            f"within {timeout_s} s: {airship.logs()}"
        )
    finally:
        gcs.close()


@pytest.fixture
def shared_airship(_shared_airship_processes: _Shared) -> LiveAirship:
    """The shared live airship (sysid 1, 20x), alive, in HOLD, settled, no mission stored."""
    airship = _shared_airship_processes.get()
    assert airship.alive(), airship.logs()
    _reset(airship)
    yield airship
    assert airship.alive(), airship.logs()
