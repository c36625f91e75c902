"""Mission items in the autopilot's own terms (local NED, SI), and the executor's pure step.

The MAVLink shell converts MISSION_ITEM_INT (geodetic, MAV_CMD) to these and back; here an item is a
typed record. The executor walks the items: a waypoint is reached inside its acceptance radius or,
when the caller says so, once the airship has passed it (its finish line; then its hold time is spent
hovering), a loiter item hovers inside its radius for its time (or forever),
DO_CHANGE_SPEED sets the cruise speed, DO_JUMP repeats a range a number of times, RETURN_TO_LAUNCH
and LAND end the mission in those modes.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace


class MissionCommand(enum.Enum):
    """The mission commands the autopilot flies (MAV_CMD numbers in the MAVLink shell)."""

    WAYPOINT = "waypoint"  # MAV_CMD_NAV_WAYPOINT
    LOITER_UNLIMITED = "loiter_unlimited"  # MAV_CMD_NAV_LOITER_UNLIM: hover until told otherwise
    LOITER_TIME = "loiter_time"  # MAV_CMD_NAV_LOITER_TIME: hover for hold_s
    LOITER_TURNS = "loiter_turns"  # MAV_CMD_NAV_LOITER_TURNS: an airship hovers; turns x 60 s
    RETURN_TO_LAUNCH = "return_to_launch"  # MAV_CMD_NAV_RETURN_TO_LAUNCH
    TAKEOFF = "takeoff"  # MAV_CMD_NAV_TAKEOFF: climb over the present position
    LAND = "land"  # MAV_CMD_NAV_LAND
    CHANGE_SPEED = "change_speed"  # MAV_CMD_DO_CHANGE_SPEED
    JUMP = "jump"  # MAV_CMD_DO_JUMP


NAV_COMMANDS = {
    MissionCommand.WAYPOINT,
    MissionCommand.LOITER_UNLIMITED,
    MissionCommand.LOITER_TIME,
    MissionCommand.LOITER_TURNS,
    MissionCommand.RETURN_TO_LAUNCH,
    MissionCommand.TAKEOFF,
    MissionCommand.LAND,
}
HOVER_COMMANDS = {
    MissionCommand.LOITER_UNLIMITED,
    MissionCommand.LOITER_TIME,
    MissionCommand.LOITER_TURNS,
}
SECONDS_PER_LOITER_TURN = (
    60.0  # an airship does not circle a point: each "turn" is a minute of hover
)


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item, local NED from home. NaN coordinates mean "where the airship is"."""

    command: MissionCommand
    north_m: float = math.nan
    east_m: float = math.nan
    down_m: float = math.nan
    acceptance_radius_m: float = 10.0  # waypoint reached inside this horizontal distance
    hold_s: float = 0.0  # time to stay once reached (loiter time, waypoint hold)
    hover_radius_m: float = 20.0  # station-keeping circle (the paper's hover radius)
    speed_mps: float = math.nan  # DO_CHANGE_SPEED; NaN keeps the present speed
    jump_to: int = -1  # DO_JUMP target index
    repeat: int = 0  # DO_JUMP repetitions
    turns: float = 0.0  # LOITER_TURNS

    @property
    def is_nav(self) -> bool:
        return self.command in NAV_COMMANDS

    @property
    def reached_radius_m(self) -> float:
        """Horizontal distance inside which the item counts as reached (hover circle or acceptance)."""
        return self.hover_radius_m if self.command in HOVER_COMMANDS else self.acceptance_radius_m

    @property
    def dwell_s(self) -> float:
        """How long the item holds once reached (inf for an unlimited loiter)."""
        if self.command is MissionCommand.LOITER_UNLIMITED:
            return math.inf
        if self.command is MissionCommand.LOITER_TURNS:
            return self.turns * SECONDS_PER_LOITER_TURN
        return self.hold_s


class ItemPhase(enum.Enum):
    APPROACH = "approach"  # flying toward the item
    DWELL = "dwell"  # reached; hovering out its hold time


@dataclass(frozen=True, slots=True)
class MissionProgress:
    """Where the executor is: the current item, its phase, time spent, jumps taken, cruise speed."""

    current: int = 0
    phase: ItemPhase = ItemPhase.APPROACH
    dwell_elapsed_s: float = 0.0
    jumps_done: tuple[int, ...] = ()  # per item index, how often its DO_JUMP was taken
    cruise_speed_mps: float = 6.0
    finished: bool = False

    @classmethod
    def start(
        cls, items: tuple[MissionItem, ...], cruise_speed_mps: float, current: int = 0
    ) -> MissionProgress:
        """Progress at the start of a mission (or from item ``current``), DO_ items at it executed."""
        progress = cls(
            current=current, jumps_done=(0,) * len(items), cruise_speed_mps=cruise_speed_mps
        )
        return advance_non_nav(items, progress)[0]


@dataclass(frozen=True, slots=True)
class MissionEvent:
    """Something the ground station hears about: an item reached, the current item changed, done."""

    kind: str  # "reached", "current", "finished"
    seq: int


def advance_non_nav(
    items: tuple[MissionItem, ...], progress: MissionProgress
) -> tuple[MissionProgress, list[MissionEvent]]:
    """Execute DO_ items at the current index until a NAV item (or the end) is current."""
    events: list[MissionEvent] = []
    guard = 0
    while (
        not progress.finished
        and progress.current < len(items)
        and not items[progress.current].is_nav
    ):
        guard += 1
        if guard > 10 * len(items) + 10:
            break  # a jump loop without repeat count limit: stop here rather than spin
        item = items[progress.current]
        if item.command is MissionCommand.CHANGE_SPEED:
            speed = progress.cruise_speed_mps if math.isnan(item.speed_mps) else item.speed_mps
            progress = replace(progress, cruise_speed_mps=speed, current=progress.current + 1)
        elif item.command is MissionCommand.JUMP:
            done = progress.jumps_done[progress.current]
            if done < item.repeat and 0 <= item.jump_to < len(items):
                jumps = list(progress.jumps_done)
                jumps[progress.current] = done + 1
                progress = replace(progress, current=item.jump_to, jumps_done=tuple(jumps))
            else:
                progress = replace(progress, current=progress.current + 1)
        events.append(MissionEvent("current", progress.current))
    if progress.current >= len(items) and not progress.finished:
        progress = replace(progress, finished=True)
        events.append(MissionEvent("finished", len(items) - 1))
    return progress, events


def mission_step(items: tuple[MissionItem, ...], progress: MissionProgress, horizontal_distance_m: float,
                 dt_s: float, passed: bool = False) -> tuple[MissionProgress, list[MissionEvent]]:  # fmt: skip
    """Advance the executor: reach, dwell, move on. ``horizontal_distance_m`` is to the current item;
    ``passed`` says the airship has flown past it (the guidance's finish-line test), which reaches a
    waypoint however far off its radius the airship went by (a loiter item needs its radius)."""
    if progress.finished or not items:
        return progress, []
    events: list[MissionEvent] = []
    item = items[progress.current]
    if progress.phase is ItemPhase.APPROACH:
        radius = item.reached_radius_m
        if item.command in (MissionCommand.RETURN_TO_LAUNCH, MissionCommand.LAND):
            return progress, events  # the mode that follows takes over; the mission ends there
        passed = passed and item.command is MissionCommand.WAYPOINT
        if horizontal_distance_m <= radius or passed:
            events.append(MissionEvent("reached", progress.current))
            progress = replace(progress, phase=ItemPhase.DWELL, dwell_elapsed_s=0.0)
    else:
        progress = replace(progress, dwell_elapsed_s=progress.dwell_elapsed_s + dt_s)
    if (
        progress.phase is ItemPhase.DWELL and progress.dwell_elapsed_s >= item.dwell_s - 1e-9
    ):  # float sums of dt
        progress = replace(
            progress, current=progress.current + 1, phase=ItemPhase.APPROACH, dwell_elapsed_s=0.0
        )
        events.append(MissionEvent("current", progress.current))
        progress, more = advance_non_nav(items, progress)
        events += more
    return progress, events
