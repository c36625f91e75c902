"""Fast-time batch host: flies a scenario in-process, as fast as the machine allows.

The loop advances the world frame by frame to the next event (a telemetry sample or a change of
command) and records every airship's truth at each sample. Nothing here reads the wall clock except
to report the real-time factor.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from airswarm.scenario import Scenario
from sim_bridge.frames import quat_to_euler
from sim_bridge.world import AirshipModel, World

TELEMETRY_COLUMNS = (
    "t_s", "sysid", "role",
    "north_m", "east_m", "down_m", "roll_rad", "pitch_rad", "yaw_rad",
    "v_north_mps", "v_east_mps", "v_down_mps", "p_radps", "q_radps", "r_radps",
    "airspeed_mps", "sideslip_rad", "aoa_rad",
    "wind_north_mps", "wind_east_mps", "wind_down_mps", "error_m",
    "elevator_rad", "rudder_rad",
    "thrust1_n", "thrust2_n", "thrust3_n", "thrust4_n",
    "tilt1_rad", "tilt2_rad", "tilt3_rad", "tilt4_rad",
    "cmd_airspeed_mps", "cmd_yaw_rate_radps", "cmd_vd_mps",
)  # fmt: skip
_NUMERIC = TELEMETRY_COLUMNS[3:]


@dataclass
class RunResult:
    """What a run produced: telemetry as arrays, plus run facts."""

    scenario: Scenario
    controller: str
    task: str
    t_s: np.ndarray  # (T,) sample times
    data: dict[str, np.ndarray]  # column name -> (T, N) array, NaN where not applicable
    target_ned_m: np.ndarray  # (T, n_targets, 3)
    wall_s: float
    seed: int
    notes: list[str] = field(default_factory=list)

    @property
    def sysids(self) -> list[int]:
        return [a.sysid for a in self.scenario.airships]

    @property
    def roles(self) -> list[str]:
        return [a.role for a in self.scenario.airships]

    @property
    def real_time_factor(self) -> float:
        return self.scenario.duration_s / self.wall_s if self.wall_s > 0 else math.inf


class Progress:
    """One line of progress on stderr: rewritten in place on a terminal, every 10 % otherwise."""

    def __init__(self, total_s: float, label: str, enabled: bool = True) -> None:
        self.total_s = total_s
        self.label = label
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()
        self._next_decile = 1
        self._last_draw = 0.0

    def update(self, t_s: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        fraction = min(1.0, t_s / self.total_s) if self.total_s > 0 else 1.0
        elapsed = now - self.start
        rtf = t_s / elapsed if elapsed > 0 else 0.0
        text = f"{self.label}: {t_s:7.1f} / {self.total_s:.0f} s sim ({fraction:4.0%}), {rtf:6.1f}x real time"
        if self.tty:
            if now - self._last_draw > 0.2 or fraction >= 1.0:
                sys.stderr.write("\r" + text)
                sys.stderr.flush()
                self._last_draw = now
        elif fraction * 10 >= self._next_decile:
            sys.stderr.write(text + "\n")
            self._next_decile = int(fraction * 10) + 1

    def done(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


def run_open_loop(
    scenario: Scenario,
    seed: int | None = None,
    progress: bool = True,
    on_sample: Callable[[float], None] | None = None,
) -> RunResult:
    """Fly a scenario whose airships follow their open-loop command schedules."""
    seed = scenario.seed if seed is None else seed
    world = World(scenario.world_config(seed))
    dt = world.dt_s
    n = world.n_airships
    end_frame = round(scenario.duration_s / dt)
    log_every = max(1, round(1.0 / (scenario.log_rate_hz * dt)))
    schedule = sorted({round(c.t_s / dt) for a in scenario.airships for c in a.commands} | {0})
    samples = list(range(0, end_frame + 1, log_every))
    n_samples = len(samples)
    data = {name: np.full((n_samples, n), np.nan) for name in _NUMERIC}
    target_ned = np.zeros((n_samples, len(scenario.targets), 3))
    bar = Progress(scenario.duration_s, scenario.name, progress)

    def apply_commands(frame: int) -> None:
        t = frame * dt
        for i, spec in enumerate(scenario.airships):
            active = [c for c in spec.commands if round(c.t_s / dt) <= frame]
            if active:
                world.command(i, np.asarray(active[-1].u))
            elif t == 0.0 and world.model is AirshipModel.KINEMATIC:
                pass  # keep the start airspeed command set by the world

    wall0 = time.perf_counter()
    events = sorted(set(samples) | set(schedule))
    sample_index = {frame: k for k, frame in enumerate(samples)}
    schedule_set = set(schedule)
    for frame in events:
        if frame > end_frame:
            break
        world.step(frame - world.frame)
        if frame in schedule_set:
            apply_commands(frame)
        k = sample_index.get(frame)
        if k is not None:
            _record(world, data, k)
            for j, target in enumerate(world.targets):
                target_ned[k, j] = target.p_ned_m
            bar.update(world.t_s)
            if on_sample is not None:
                on_sample(world.t_s)
    bar.done()
    wall = time.perf_counter() - wall0
    return RunResult(
        scenario=scenario, controller="open_loop", task="open_loop",
        t_s=np.array(samples, dtype=float) * dt, data=data, target_ned_m=target_ned,
        wall_s=wall, seed=seed,
        notes=["Open-loop run: airships follow their command schedules, so there is no reference and "
               "error_m is empty."],
    )  # fmt: skip


def _record(world: World, data: dict[str, np.ndarray], k: int) -> None:
    for i in range(world.n_airships):
        s = world.sensors(i)
        roll, pitch, yaw = quat_to_euler(s.q_wxyz)
        row = data
        row["north_m"][k, i], row["east_m"][k, i], row["down_m"][k, i] = s.p_ned_m
        row["roll_rad"][k, i], row["pitch_rad"][k, i], row["yaw_rad"][k, i] = roll, pitch, yaw
        row["v_north_mps"][k, i], row["v_east_mps"][k, i], row["v_down_mps"][k, i] = s.v_ned_mps
        row["p_radps"][k, i], row["q_radps"][k, i], row["r_radps"][k, i] = s.w_frd_radps
        row["airspeed_mps"][k, i] = s.airspeed_mps
        row["sideslip_rad"][k, i] = s.sideslip_rad
        row["aoa_rad"][k, i] = s.angle_of_attack_rad
        row["wind_north_mps"][k, i], row["wind_east_mps"][k, i], row["wind_down_mps"][k, i] = (
            s.wind_ned_mps
        )
        if world.model is AirshipModel.SIX_DOF:
            a = s.actuators
            row["elevator_rad"][k, i], row["rudder_rad"][k, i] = a[0], a[1]
            for j in range(4):
                row[f"thrust{j + 1}_n"][k, i] = a[2 + j]
                row[f"tilt{j + 1}_rad"][k, i] = a[6 + j]
        else:
            c = s.actuators
            (
                row["cmd_airspeed_mps"][k, i],
                row["cmd_yaw_rate_radps"][k, i],
                row["cmd_vd_mps"][k, i],
            ) = c
