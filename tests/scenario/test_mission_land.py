"""A mission that ends with a LAND item, flown in the 6-DOF world without wind: the airship flies
to the landing spot, lands there and disarms; and the mission should then be complete, as PX4
reports it (the LAND item reached, the mission finished: MAVSDK's ``is_mission_finished`` and
QGroundControl's mission progress wait for that).

The LAND item is flown in MISSION, as PX4 flies it: LAND's descent over the item's spot, and once
on the ground the item is reached and the mission complete.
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
    assert ap.mode in (FlightMode.MISSION, FlightMode.HOLD)  # flown in MISSION, as PX4
    off_m = math.hypot(m.p_ned_m[0] - LAND_SPOT_NE_M[0], m.p_ned_m[1] - LAND_SPOT_NE_M[1])
    assert off_m < LANDED_WITHIN_M and -m.p_ned_m[2] < 1.0


def test_the_mission_is_complete_once_the_land_item_has_landed(flown):
    ap, _, kinds = flown
    assert ap.progress.finished
    assert kinds.count("reached") == 2 and "finished" in kinds
    current = mission_current_for(ap)
    assert current.mission_state == mavlink.MISSION_STATE_COMPLETE
