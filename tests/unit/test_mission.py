"""The mission executor: reach, dwell, move on; DO_CHANGE_SPEED and DO_JUMP."""

from __future__ import annotations

import math

from autopilot.mission import ItemPhase, MissionCommand, MissionItem, MissionProgress, mission_step

WP = MissionCommand.WAYPOINT


def _items():
    return (
        MissionItem(WP, 100.0, 0.0, acceptance_radius_m=10.0),
        MissionItem(MissionCommand.CHANGE_SPEED, speed_mps=9.0),
        MissionItem(MissionCommand.LOITER_TIME, 200.0, 0.0, hold_s=5.0, hover_radius_m=20.0),
        MissionItem(MissionCommand.JUMP, jump_to=0, repeat=1),
        MissionItem(WP, 0.0, 0.0),
    )


def test_waypoint_reached_inside_its_acceptance_radius_then_speed_change_applies():
    items = _items()
    p = MissionProgress.start(items, 6.0)
    p, ev = mission_step(items, p, 50.0, 0.1)
    assert p.current == 0 and not ev
    p, ev = mission_step(items, p, 9.0, 0.1)
    assert [e.kind for e in ev] == ["reached", "current", "current"]
    assert p.current == 2 and p.cruise_speed_mps == 9.0


def test_loiter_time_dwells_for_its_hold_then_the_jump_repeats_once():
    items = _items()
    p = MissionProgress(current=2, jumps_done=(0,) * len(items), cruise_speed_mps=6.0)
    p, _ = mission_step(items, p, 15.0, 0.1)  # inside the hover radius
    assert p.phase is ItemPhase.DWELL
    for _ in range(49):
        p, _ = mission_step(items, p, 15.0, 0.1)
    assert p.current == 2
    p, ev = mission_step(items, p, 15.0, 0.1)
    assert p.current == 0 and "current" in [e.kind for e in ev]  # jumped back
    # second time round the jump is not taken
    p = MissionProgress(current=2, jumps_done=p.jumps_done, cruise_speed_mps=6.0, phase=ItemPhase.DWELL,
                        dwell_elapsed_s=5.0)  # fmt: skip
    p, _ = mission_step(items, p, 0.0, 0.1)
    assert p.current == 4


def test_the_mission_finishes_after_its_last_item():
    items = (MissionItem(WP, 10.0, 0.0),)
    p = MissionProgress.start(items, 6.0)
    p, ev = mission_step(items, p, 0.0, 0.1)
    assert p.finished and ev[-1].kind == "finished"


def test_loiter_unlimited_never_ends():
    items = (MissionItem(MissionCommand.LOITER_UNLIMITED, 0.0, 0.0), MissionItem(WP, 1.0, 1.0))
    p = MissionProgress.start(items, 6.0)
    for _ in range(1000):
        p, _ = mission_step(items, p, 0.0, 1.0)
    assert p.current == 0 and p.phase is ItemPhase.DWELL and math.isinf(items[0].dwell_s)
