"""The world as a process: steps in lockstep with the autopilot processes over Zenoh.

Each control frame: publish the targets' reports and every airship's sensors stamped with the
frame, wait until every live autopilot has answered that frame (or the wait times out), apply the
commands, step the physics to the next control frame, and hold the pace of sim time to
``speedup`` times the wall clock. The world learns who is alive from the autopilots' liveliness
tokens. An airship whose autopilot is gone is uncontrolled (thrust off, surfaces neutral) and
drifts; one whose autopilot is alive but late keeps its last command. The world never hangs on a missing answer.

Every sensor frame carries this world's epoch, drawn at random when the server starts, so an
autopilot that outlives a world follows the next one, whose frames count from 0 again. A command
is flown only from the key of the airship it names: a command for airship 3 published on another
airship's key is dropped and counted (``wrong_key``), whatever its payload says.

This module is the world's I/O shell; it knows airships only by system id and by the lockstep
messages (sim_bridge.lockstep). It is given an open Zenoh session (``airswarm/live.py`` opens it
with a configuration from ``swarm/mesh_config.py``) and uses only the session's methods, so the
physics package imports nothing of Zenoh (tests/unit/test_layering.py).
"""

from __future__ import annotations

import json
import secrets
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim_bridge import lockstep
from sim_bridge.world import World

TRACE_COLUMNS = (
    "frame,t_s,sysid,north_m,east_m,down_m,v_north_mps,v_east_mps,v_down_mps,qw,qx,qy,qz\n"
)
PACE_SLACK_S = 0.25  # wall time the world may fall behind its pace and still make it up


@dataclass
class WorldServerStats:
    """What the server counts, for its status line and for tests."""

    frames: int = 0
    answered: int = 0  # commands applied for the frame they answered
    timeouts: int = 0  # frames stepped without an answer from a live autopilot
    stale_or_duplicate: int = 0  # answers for another frame, dropped
    malformed: int = 0  # payloads that were not airswarm actuator messages
    wrong_key: int = 0  # a command on a key that names another airship (or none), dropped
    uncontrolled: list[int] = field(default_factory=list)  # sysids with no live autopilot
    pace_resets: int = 0  # times the world fell behind its pace by more than PACE_SLACK_S


class WorldServer:
    """Lockstep host for one world. ``run()`` blocks until ``stop()``."""

    def __init__(self, world: World, session, world_id: str = "default", speedup: float = 1.0,
                 control_rate_hz: float = 10.0, answer_timeout_s: float = 0.5,
                 status: Callable[[dict], None] | None = None, status_every_s: float = 1.0,
                 trace=None) -> None:  # fmt: skip
        if not speedup > 0.0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.world = world
        self.session = session
        self.world_id = world_id
        self.speedup = speedup
        self.control_every = max(1, round(1.0 / (control_rate_hz * world.dt_s)))
        self.answer_timeout_s = answer_timeout_s
        self.status = status
        self.status_every_s = status_every_s
        self.trace = trace  # a text file: every airship's truth at every control frame (CSV)
        if trace is not None:
            trace.write(TRACE_COLUMNS)
        self.sysids = list(range(1, world.n_airships + 1))
        self.epoch = secrets.randbits(64)  # this world's run: frames count from 0 in each
        self.stats = WorldServerStats()
        self._cond = threading.Condition()
        self._answers: dict[int, lockstep.ActuatorFrame] = {}
        self._alive: set[int] = set()
        self._stop = threading.Event()
        self._publishers = {
            k: session.declare_publisher(lockstep.sensors_key(world_id, k)) for k in self.sysids
        }
        self._status_pub = session.declare_publisher(lockstep.status_key(world_id))
        self._target_pubs = [
            session.declare_publisher(lockstep.target_key(world_id, j))
            for j in range(len(world.targets))
        ]
        self._sub = session.declare_subscriber(lockstep.actuators_key(world_id), self._on_actuators)
        self._live_sub = session.liveliness().declare_subscriber(
            lockstep.autopilot_token_key(world_id), self._on_liveliness, history=True
        )

    # --- Zenoh callbacks (Zenoh's threads): hand over under the lock, nothing else ------------
    def _on_actuators(self, sample) -> None:
        try:
            msg = lockstep.decode_actuators(bytes(sample.payload.to_bytes()))
        except lockstep.WireError:
            msg = None
        if msg is None or len(msg.u) != self.world.U_cmd.shape[1]:  # not this world's model
            with self._cond:
                self.stats.malformed += 1
            return
        if lockstep.sysid_of_key(str(sample.key_expr)) != msg.sysid:
            # only airship k's autopilot publishes on airship k's key (and an access list can
            # hold each member to its own keys); a command naming another airship is not flown
            with self._cond:
                self.stats.wrong_key += 1
            return
        with self._cond:
            if msg.sysid not in self.sysids or msg.frame != self.world.frame:
                self.stats.stale_or_duplicate += 1
                return
            self._answers[msg.sysid] = msg
            self._cond.notify_all()

    def _on_liveliness(self, sample) -> None:
        try:
            sysid = int(str(sample.key_expr).rsplit("/", 1)[1])
        except ValueError:
            return
        with self._cond:
            if str(sample.kind).endswith("PUT"):
                self._alive.add(sysid)
            else:
                self._alive.discard(sysid)
            self._cond.notify_all()

    # --- the loop ----------------------------------------------------------------------------------
    def stop(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()

    def wait_for_autopilots(self, timeout_s: float) -> bool:
        """Before the first frame: wait (wall time) until every airship's autopilot holds its
        token, as a lockstep simulator waits for its autopilots; False if some did not come."""
        with self._cond:
            return self._cond.wait_for(
                lambda: self._stop.is_set() or set(self.sysids) <= self._alive, timeout_s
            )

    def alive(self) -> set[int]:
        """The airships whose autopilot holds its token now."""
        with self._cond:
            return set(self._alive)

    def run(self, max_frames: int | None = None) -> None:
        world = self.world
        wall0 = time.monotonic()
        sim0 = world.t_s
        next_status = 0.0
        while not self._stop.is_set():
            if max_frames is not None and world.frame >= max_frames:
                break
            frame = world.frame
            if self.trace is not None:
                self._trace(frame)
            # the targets first: an autopilot that has a frame's sensors has its target reports
            for j, (pub, target) in enumerate(zip(self._target_pubs, world.targets, strict=True)):
                report = lockstep.TargetReport(j, frame, world.t_s, tuple(map(float, target.p_ned_m)),
                                               tuple(map(float, target.v_ned_mps)))  # fmt: skip
                pub.put(lockstep.encode_target(report))
            for sysid in self.sysids:
                self._publishers[sysid].put(
                    lockstep.encode_sensors(sysid, world.sensors(sysid - 1), self.epoch)
                )
            self._wait_for_answers(frame)
            with self._cond:
                answers, self._answers = self._answers, {}
                alive = set(self._alive)
            for sysid in self.sysids:
                i = sysid - 1
                if sysid in answers:
                    world.command(i, np.asarray(answers[sysid].u))
                    self.stats.answered += 1
                elif sysid not in alive:
                    world.command(i, np.zeros(world.U_cmd.shape[1]))  # uncontrolled: it drifts
                else:
                    self.stats.timeouts += 1  # alive but late: the last command holds
            self.stats.uncontrolled = [k for k in self.sysids if k not in alive]
            world.step(self.control_every)
            self.stats.frames = world.frame
            # pace: sim time runs at speedup x wall time, never ahead of it; time lost to a slow
            # frame is lost (the pace restarts from now), never made up by running faster after
            target_wall = wall0 + (world.t_s - sim0) / self.speedup
            delay = target_wall - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            elif delay < -PACE_SLACK_S:
                wall0, sim0 = time.monotonic(), world.t_s
                self.stats.pace_resets += 1
            if self.status is not None and world.t_s >= next_status:
                next_status = world.t_s + self.status_every_s * self.speedup
                self.status(self.snapshot())

    def _trace(self, frame: int) -> None:
        """Every airship's truth at this frame, every digit kept (repr): what a lockstep run can be
        compared with, number for number (tests/integration/test_lockstep_determinism.py)."""
        rows = []
        for sysid in self.sysids:
            s = self.world.sensors(sysid - 1)
            values = (*s.p_ned_m, *s.v_ned_mps, *s.q_wxyz)
            rows.append(f"{frame},{s.t_s!r},{sysid}," + ",".join(repr(float(v)) for v in values))
        self.trace.write("\n".join(rows) + "\n")

    def _wait_for_answers(self, frame: int) -> None:
        deadline = time.monotonic() + self.answer_timeout_s
        with self._cond:
            while not self._stop.is_set():
                missing = [k for k in self._alive if k in self.sysids and k not in self._answers]
                if not missing:
                    return
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return
                self._cond.wait(remaining)

    def snapshot(self) -> dict:
        w = self.world
        snap = {
            "frame": w.frame,
            "t_s": round(w.t_s, 3),
            "positions_ned_m": [[round(v, 2) for v in p] for p in w.positions_ned_m().tolist()],
            "uncontrolled": self.stats.uncontrolled,
            "answered": self.stats.answered,
            "timeouts": self.stats.timeouts,
            "stale_or_duplicate": self.stats.stale_or_duplicate,
            "malformed": self.stats.malformed,
            "wrong_key": self.stats.wrong_key,
            "pace_resets": self.stats.pace_resets,
        }
        self._status_pub.put(json.dumps(snap).encode())
        return snap


def print_status(snapshot: dict) -> None:
    """One JSON line per status on stdout, flushed (tests and people read it)."""
    sys.stdout.write(json.dumps({"world": snapshot}) + "\n")
    sys.stdout.flush()
