"""A mission that ends with a LAND item, flown in the 6-DOF world without wind: the airship flies
to the landing spot, lands there and disarms; and the mission should then be complete, as PX4
reports it (the LAND item reached, the mission finished: MAVSDK's ``is_mission_finished`` and
QGroundControl's mission progress wait for that).

The landing works today; the completion does not. The mission executor hands a LAND item to the
LAND mode and never comes back to it, so the mission stays at the LAND item for good:
``progress.finished`` false, MISSION_CURRENT at item 1 of 2 in state PAUSED (measured: landed
0.7 m from the spot 62 s into the flight). The fix belongs to the MISSION mode's hand-over to LAND
(autopilot/modes.py, as RETURN's hand-over already completes the mission) and LAND's landing,
which are being rewritten elsewhere; the completion is marked as a known defect, strict, so that
the fix shows.
"""

from __future__ import annotations

import math

import pytest

from autopilot.core import Autopilot, FlightMode, Measurement
from autopilot.mavlink.messages import mavlink
from autopilot.mavlink.mission_protocol import mission_current_for
from autopilot.mission import MissionCommand, MissionItem
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from sim_bridge.world import AirshipStart, World, WorldConfig

P = noamay_params()
LAND_SPOT_NE_M = (200.0, 0.0)
LANDED_WITHIN_M = 5.0  # LAND hovers over its spot within 5 m while it descends (modes.py)
SIM_LIMIT_S = 300.0


def _fly_mission_to_land() -> tuple[Autopilot, Measurement, list[str]]:
    world = World(WorldConfig(starts=(AirshipStart((0.0, 0.0, -30.0), 0.0, 3.0),),
                              mean_wind_ned_mps=(0.0, 0.0, 0.0), w20_mps=0.0, seed=3))  # fmt: skip
    ap = Autopilot(P, load_trim_table(P))
    ap.set_mission((MissionItem(MissionCommand.WAYPOINT, 120.0, 0.0, -30.0),
                    MissionItem(MissionCommand.LAND, *LAND_SPOT_NE_M)))  # fmt: skip
    ap.set_mode(FlightMode.MISSION)
    kinds: list[str] = []
    m = Measurement.from_sensors(world.sensors(0))
    while ap.armed and m.t_s < SIM_LIMIT_S:
        out = ap.update(m, 0.1)
        kinds += [e.kind for e in out.events]
        world.command(0, out.command.to_array())
        world.step(round(0.1 / world.dt_s))
        m = Measurement.from_sensors(world.sensors(0))
    return ap, m, kinds


@pytest.fixture(scope="module")
def flown():
    return _fly_mission_to_land()


def test_a_land_item_is_flown_to_and_landed_on(flown):
    ap, m, kinds = flown
    assert not ap.armed and "landed" in kinds, f"still flying at {m.t_s:.0f} s"
    assert ap.mode is FlightMode.LAND
    off_m = math.hypot(m.p_ned_m[0] - LAND_SPOT_NE_M[0], m.p_ned_m[1] - LAND_SPOT_NE_M[1])
    assert off_m < LANDED_WITHIN_M and -m.p_ned_m[2] < 1.0


@pytest.mark.xfail(strict=True, reason="autopilot/modes.py: a mission's LAND item hands over to "
                   "LAND and the mission never completes (stays at item 1 of 2, PAUSED)")  # fmt: skip
def test_the_mission_is_complete_once_the_land_item_has_landed(flown):
    ap, _, kinds = flown
    assert ap.progress.finished
    assert kinds.count("reached") == 2 and "finished" in kinds
    current = mission_current_for(ap)
    assert current.mission_state == mavlink.MISSION_STATE_COMPLETE
