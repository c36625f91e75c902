"""One autopilot's I/O shell toward the world: lockstep sensor frames in, actuator frames out.

The node holds a liveliness token (the world's sign that this airship is controlled), takes the
newest sensor frame from its Zenoh callback through a one-slot hand-over, runs ``Autopilot.update``
with a dt computed from the frames' sim times (clamped, as PX4's modules clamp theirs), and answers
with the command stamped with the frame it answers. Which frames it steps on is
`lockstep.FrameGate`'s to say: a duplicate frame is answered again without stepping the controller;
a frame that does not continue the stream followed (older, far ahead, another world's epoch) is
dropped and counted, and adopted only when the next frame continues from it, so one stray frame
(numbered 2^64-1, say) stops nothing and a restarted world is followed from its second frame; a
payload that is not a sensor message is counted and dropped.

The MAVLink endpoint (autopilot/mavlink/endpoint.py), when given, is polled from this thread. The
failures injected through it (autopilot/failures.py) are applied here, after the controller: a
failed thruster or surface changes what the world gets, not what the controller asked for, and a
failed swarm radio is switched off in the swarm node before its step. A scenario's ``[[fault]]``
entries for this airship (``schedule``, ``kill_at_s``) are given here on the sim time of the frames:
a failure as the endpoint's own INJECT_FAILURE would set it, a kill as a SIGKILL of this process.
"""

from __future__ import annotations

import os
import signal
import threading
import time
import traceback
from dataclasses import dataclass

from autopilot.core import Autopilot, AutopilotOutput, FlightMode, InnerLoop, Measurement
from autopilot.failures import HEALTHY, FailureSchedule
from sim_bridge import lockstep

WORLD_LOST_WALL_S = 3.0  # no sensor frame for this long (wall time): the world is gone or stalled
DT_DEFAULT_S = 0.1  # the first frame, or a reset, has no previous frame to take dt from
DT_MAX_S = 1.0  # a longer gap between frames of one stream (frames skipped) is stepped as this
MAVLINK_POLL_S = 0.01  # between frames the MAVLink links are read at least this often
SWARM_SEVERITY = 5  # MAV_SEVERITY_NOTICE: a member lost, a new leader, the task started
SWARM_WARNING_SEVERITY = 4  # MAV_SEVERITY_WARNING: the mission uploaded here was superseded
# STATUSTEXT severities of the autopilot's events (MAV_SEVERITY: 2 critical, 4 warning, 5 notice,
# 6 info)
EVENT_SEVERITY = {
    "fence": 2,  # a geofence breach (PX4 reports its geofence violation as critical)
    "fence_ok": 6,
    "refused": 4,
    "landed": 5,
    "mode": 6,
    "reached": 6,
    "finished": 5,
    "armed": 5,
    "disarmed": 5,
}


@dataclass
class NodeStats:
    frames: int = 0
    duplicates: int = 0
    stale: int = 0  # behind the stream followed
    held: int = 0  # another world's or a jump, not (yet) continued by the next frame
    resets: int = 0  # a new stream followed (the first frame, a restarted world, after a stall)
    malformed: int = 0


class AutopilotNode:
    """Connects an ``Autopilot`` to the world server; ``run()`` blocks until ``stop()``."""

    def __init__(self, autopilot: Autopilot, session, sysid: int, world_id: str = "default", mavlink=None,
                 swarm=None, schedule: FailureSchedule | None = None,
                 kill_at_s: float | None = None, on_ready=None,
                 wall_clock=time.monotonic) -> None:  # fmt: skip
        self.autopilot = autopilot
        self.on_ready = (
            on_ready  # called once, after the first frame is answered and MAVLink polled
        )
        self.failure: BaseException | None = None  # what ended ``run`` other than ``stop()``
        self._wall = (
            wall_clock  # only to notice the world's frames stopping (the transport's clock)
        )
        self._frame_wall_s: float | None = None  # when the last sensor frame was handled
        self.schedule = schedule  # scenario failures, on the frames' sim time (needs ``mavlink``)
        self.kill_at_s = kill_at_s  # the scenario's kill of this autopilot (sim time)
        self.mavlink = mavlink  # a MavlinkEndpoint, polled from this thread between control steps
        self.swarm = swarm  # a swarm.mesh.SwarmNode, stepped before the autopilot every frame
        self._last_p_ned = (float("nan"),) * 3
        self.sysid = sysid
        self.world_id = world_id
        self.stats = NodeStats()
        self.last_output: AutopilotOutput | None = None
        self._slot = None  # newest sensor frame not yet processed
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._gate = lockstep.FrameGate()
        self._last_t = None
        self._last_answer: bytes | None = None
        self._held: dict[int, float] = {}  # stuck surfaces' deflections (Failures.apply_actuators)
        self._pub = session.declare_publisher(lockstep.actuators_key(world_id, sysid))
        self._sub = session.declare_subscriber(
            lockstep.sensors_key(world_id, sysid), self._on_sensors
        )
        self._token = session.liveliness().declare_token(
            lockstep.autopilot_token_key(world_id, sysid)
        )

    def _on_sensors(self, sample) -> None:
        try:
            frame = lockstep.decode_sensors(bytes(sample.payload.to_bytes()))
        except lockstep.WireError:
            frame = None
        if frame is None or frame.sysid != self.sysid:  # garbage, or another airship's sensors
            with self._cond:
                self.stats.malformed += 1
            return
        with self._cond:
            self._slot = frame  # latest wins: a controller late by a frame skips, never queues
            self._cond.notify()

    def stop(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()

    def run(self) -> None:
        """The control loop, until ``stop()``. Whatever else ends it is kept in ``failure`` and
        raised on, so that the process's thread hook ends the process saying why (airswarm/live.py)."""
        try:
            self._run()
        except BaseException as e:
            self.failure = e
            raise

    def _run(self) -> None:
        ready = self.on_ready is None
        while not self._stop.is_set():
            with self._cond:
                if self._slot is None and not self._stop.is_set():
                    self._cond.wait(MAVLINK_POLL_S if self.mavlink else 0.5)
                sensors, self._slot = self._slot, None
            if self.mavlink is not None:
                self.mavlink.poll(self._last_t or 0.0, self.autopilot, self._last_p_ned)
                self.mavlink.tick(self._last_t or 0.0)
                self.mavlink.heartbeat_if_quiet(self.autopilot)
            if sensors is not None and self.handle(sensors) is not None:
                self._frame_wall_s = self._wall()
                if self.mavlink is not None:
                    self.mavlink.set_world_lost(False)
            self._watch_world()
            if not ready and self.stats.frames > 0:
                ready = True
                self.on_ready()

    def _watch_world(self) -> None:
        """Tell the ground stations when the world's frames stop (after the first one came)."""
        if self.mavlink is None or self._frame_wall_s is None:
            return
        quiet_s = self._wall() - self._frame_wall_s
        if quiet_s >= WORLD_LOST_WALL_S:
            self.mavlink.set_world_lost(True, quiet_s)

    def handle(self, frame: lockstep.SensorFrame) -> bytes | None:
        """Process one sensor frame; returns the answer sent (None if the frame was dropped)."""
        sensors = frame.sensors
        verdict, since_s = self._gate.judge(frame.epoch, sensors.frame, sensors.t_s)
        if verdict is lockstep.Verdict.DUPLICATE:
            self.stats.duplicates += 1
            if self._last_answer is not None:
                self._pub.put(self._last_answer)
            return self._last_answer
        if verdict is lockstep.Verdict.STALE:
            self.stats.stale += 1
            return None
        if verdict is lockstep.Verdict.HELD:
            self.stats.held += 1
            return None
        if verdict is lockstep.Verdict.RESET:
            self.stats.resets += 1  # a new stream: no previous frame to take dt from
        dt = DT_DEFAULT_S if verdict is lockstep.Verdict.RESET else min(since_s, DT_MAX_S)
        m = Measurement.from_sensors(sensors)
        if self.kill_at_s is not None and m.t_s >= self.kill_at_s:
            os.kill(os.getpid(), signal.SIGKILL)  # nothing closed: the peers see the sockets go
        if self.schedule and self.mavlink is not None:
            kinematic = self.autopilot.inner_loop is InnerLoop.KINEMATIC
            self.mavlink.set_failures(self.schedule.due(m.t_s, self.mavlink.failures,
                                                        kinematic=kinematic))  # fmt: skip
        failures = self.mavlink.failures if self.mavlink is not None else HEALTHY
        if self.swarm is not None:
            self.swarm.set_radio(not failures.radio_off)
            self._step_swarm(m, dt)
        out = self.autopilot.update(m, dt)
        self.last_output = out
        self._last_p_ned = m.p_ned_m
        if self.mavlink is not None:
            self.mavlink.send_telemetry(m, self.autopilot)
            for event in out.events:
                self.mavlink.send_event(
                    EVENT_SEVERITY.get(event.kind, 6), event.text, event.kind, event.seq
                )
        if out.command is not None:
            u = failures.apply_actuators(out.command.to_array(), self._held)
            answer = lockstep.encode_actuators(self.sysid, sensors.frame, u)
        else:  # the pseudo-kinematic airship: the references are its commands
            command = failures.apply_kinematic(out.kinematic_command)
            answer = lockstep.encode_kinematic_command(self.sysid, sensors.frame, command)
        self._pub.put(answer)
        self._last_t, self._last_answer = sensors.t_s, answer
        self.stats.frames += 1
        return answer

    def _step_swarm(self, m: Measurement, dt: float) -> None:
        """The swarm agent sets this frame's setpoint; its news goes to the ground stations.

        A fault in the swarm layer must not take the autopilot down with it: the agent is switched
        off, the airship holds where it is, and the ground stations and stderr are told why.
        """
        try:
            swarm_out = self.swarm.step(self.autopilot, m, dt)
        except Exception as e:  # the autopilot flies on without its swarm agent
            traceback.print_exc()
            self.swarm = None
            self.autopilot.set_mode(FlightMode.HOLD)
            if self.mavlink is not None:
                self.mavlink.send_event(
                    2, f"swarm agent failed ({type(e).__name__}); holding", "swarm"
                )
            return
        if self.mavlink is None:
            return
        if swarm_out.mission_changed:
            self.mavlink.missions.load_mission(self.autopilot.mission)  # downloadable here too
        for text in swarm_out.texts:
            self.mavlink.send_event(SWARM_SEVERITY, text, "swarm")
        for text in swarm_out.warnings:  # e.g. this airship's upload superseded by another's
            self.mavlink.send_event(SWARM_WARNING_SEVERITY, text, "swarm")
