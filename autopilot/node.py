"""One autopilot's I/O shell toward the world: lockstep sensor frames in, actuator frames out.

The node holds a liveliness token (the world's sign that this airship is controlled), takes the
newest sensor frame from its Zenoh callback through a one-slot hand-over, steps the airship's stack
(autopilot/stack.py: the autopilot, its swarm agent, injected failures, the scenario's schedule, on
the frames' sim time) and answers with the command stamped with the frame it answers. Which frames
it steps on is `lockstep.FrameGate`'s to say: a duplicate frame is answered again without stepping;
a frame that does not continue the stream followed (older, far ahead, another world's epoch) is
dropped and counted, and adopted only when the next frame continues from it, so one stray frame
(numbered 2^64-1, say) stops nothing and a restarted world is followed from its second frame; a
payload that is not a sensor message is counted and dropped.

The MAVLink endpoint (autopilot/mavlink/endpoint.py), when given, is polled from this thread; it
holds the failures in force (its MAV_CMD_INJECT_FAILURE and the scenario's schedule both set them),
gets the telemetry of every frame and the stack's events as STATUSTEXT. The world's reports of its
target (`TargetFeed`) are what a TARGET airship tracks. A scenario's kill of this airship is a
SIGKILL of this process: nothing is closed, the peers see its sockets go.
"""

from __future__ import annotations

import collections
import contextlib
import os
import select
import signal
import threading
import time
from dataclasses import dataclass

from autopilot.core import AutopilotOutput, InnerLoop, Measurement, TargetSetpoint
from autopilot.stack import AirshipStack
from sim_bridge import lockstep

WORLD_LOST_WALL_S = 3.0  # no sensor frame for this long (wall time): the world is gone or stalled
# Between frames the thread sleeps until a sensor frame or a MAVLink message comes, or a timer is
# due: the endpoint's timers (the offboard watchdog, a quiet world's heartbeat, a mission upload's
# retries) are looked at every IDLE_WAIT_S, its paced replies (a parameter list, a log download)
# every BUSY_WAIT_S. Waking every 10 ms instead cost an idle autopilot 1.3 % of a core (25 airships).
IDLE_WAIT_S = 0.1
BUSY_WAIT_S = 0.01
TARGET_REPORTS_KEPT = 32  # the world's recent target reports, so a frame takes its own


def kill_this_process() -> None:
    """The scenario's kill of a live airship: SIGKILL, nothing closed (the peers see it go)."""
    os.kill(os.getpid(), signal.SIGKILL)


class TargetFeed:
    """The world's reports of its target (lockstep.target_key), for the stack: at a frame's sim time,
    the newest report made at or before it (the world sends a frame's report before its sensors)."""

    def __init__(self, session, world_id: str, index: int = 0) -> None:
        self._lock = threading.Lock()
        self._reports: collections.deque[lockstep.TargetReport] = collections.deque(
            maxlen=TARGET_REPORTS_KEPT
        )
        self.malformed = 0
        self._sub = session.declare_subscriber(
            lockstep.target_key(world_id, index), self._on_report
        )

    def _on_report(self, sample) -> None:
        try:
            report = lockstep.decode_target(bytes(sample.payload.to_bytes()))
        except lockstep.WireError:
            with self._lock:
                self.malformed += 1
            return
        with self._lock:
            self._reports.append(report)

    def __call__(self, t_s: float) -> TargetSetpoint | None:
        with self._lock:
            made = [r for r in self._reports if r.t_s <= t_s + 1e-6]
        if not made:
            return None
        r = max(made, key=lambda r: r.t_s)
        return TargetSetpoint(r.p_ned_m[0], r.p_ned_m[1], r.v_ned_mps[0], r.v_ned_mps[1])


@dataclass
class NodeStats:
    frames: int = 0
    duplicates: int = 0
    stale: int = 0  # behind the stream followed
    held: int = 0  # another world's or a jump, not (yet) continued by the next frame
    resets: int = 0  # a new stream followed (the first frame, a restarted world, after a stall)
    malformed: int = 0


class AutopilotNode:
    """Connects an airship's stack to the world server; ``run()`` blocks until ``stop()``."""

    def __init__(self, stack: AirshipStack, session, world_id: str = "default", mavlink=None,
                 on_ready=None, wall_clock=time.monotonic) -> None:  # fmt: skip
        self.stack = stack
        self.autopilot = stack.autopilot
        self.sysid = stack.sysid
        self.on_ready = (
            on_ready  # called once, after the first frame is answered and MAVLink polled
        )
        self.failure: BaseException | None = None  # what ended ``run`` other than ``stop()``
        self._wall = (
            wall_clock  # only to notice the world's frames stopping (the transport's clock)
        )
        self._frame_wall_s: float | None = None  # when the last sensor frame was handled
        self.mavlink = mavlink  # a MavlinkEndpoint, polled from this thread between control steps
        self._last_p_ned = (float("nan"),) * 3
        self.world_id = world_id
        self.stats = NodeStats()
        self.last_output: AutopilotOutput | None = None
        self._slot = None  # newest sensor frame not yet processed
        self._lock = threading.Lock()
        # a byte on this pipe wakes the control thread: a sensor frame came, or stop() was called
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._stop = threading.Event()
        self._gate = lockstep.FrameGate()
        self._last_answer: bytes | None = None
        sysid = self.sysid
        self._pub = session.declare_publisher(lockstep.actuators_key(world_id, sysid))
        self._sub = session.declare_subscriber(
            lockstep.sensors_key(world_id, sysid), self._on_sensors
        )
        self._token = session.liveliness().declare_token(
            lockstep.autopilot_token_key(world_id, sysid)
        )

    @property
    def swarm(self):
        return self.stack.swarm

    def _on_sensors(self, sample) -> None:
        try:
            frame = lockstep.decode_sensors(bytes(sample.payload.to_bytes()))
        except lockstep.WireError:
            frame = None
        if frame is None or frame.sysid != self.sysid:  # garbage, or another airship's sensors
            with self._lock:
                self.stats.malformed += 1
            return
        with self._lock:
            self._slot = frame  # latest wins: a controller late by a frame skips, never queues
        self._wake()

    def _wake(self) -> None:
        # a full pipe holds wake-ups not read yet (the thread is awake); a closed one, a node gone
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"\0")

    def _take_slot(self):
        with self._lock:
            sensors, self._slot = self._slot, None
        return sensors

    def _sleep(self) -> None:
        """Until a frame or a MAVLink message comes, or the endpoint's next timer (see IDLE_WAIT_S)."""
        if self.mavlink is None:
            waits, timeout_s = [self._wake_r], 0.5
        else:
            waits = [self._wake_r, *self.mavlink.wait_sockets()]
            timeout_s = BUSY_WAIT_S if self.mavlink.busy() else IDLE_WAIT_S
        try:
            ready, _, _ = select.select(waits, [], [], timeout_s)
        except (OSError, ValueError):  # a link closed meanwhile: the poll drops it
            return
        if self._wake_r in ready:
            with contextlib.suppress(BlockingIOError):
                while os.read(self._wake_r, 4096):
                    pass

    def stop(self) -> None:
        self._stop.set()
        self._wake()

    def close(self) -> None:
        """The wake-up pipe's two ends (after ``run`` has returned)."""
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)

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
            sensors = self._take_slot()
            if sensors is None:
                self._sleep()
                sensors = self._take_slot()
            if self.mavlink is not None:
                t_s = self.stack.last_t_s or 0.0  # the sim time of the last frame stepped
                self.mavlink.poll(t_s, self.autopilot, self._last_p_ned)
                self.mavlink.tick(t_s)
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
        verdict, _ = self._gate.judge(frame.epoch, sensors.frame, sensors.t_s)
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
        m = Measurement.from_sensors(sensors)
        out = self.stack.step(m, reset=verdict is lockstep.Verdict.RESET)
        if out.command is None:  # killed (the stack's on_kill ends the process), or it will be
            return None
        self.last_output = out.autopilot
        self._last_p_ned = m.p_ned_m
        if self.autopilot.inner_loop is InnerLoop.KINEMATIC:
            answer = lockstep.encode_kinematic_command(self.sysid, sensors.frame, out.command)
        else:
            answer = lockstep.encode_actuators(self.sysid, sensors.frame, out.command)
        # the answer first: the world steps once every airship has answered, so what only the
        # ground stations wait for (telemetry, the ULog, events) is done while it steps
        self._pub.put(answer)
        self._last_answer = answer
        self.stats.frames += 1
        if self.mavlink is not None:
            self.mavlink.send_telemetry(m, self.autopilot)
            if out.mission_changed:  # the swarm's mission: downloadable here too
                self.mavlink.missions.load_mission(self.autopilot.mission)
            for event in out.events:
                if event.kind != "failure":  # the endpoint tells its failures itself
                    self.mavlink.send_event(event.severity, event.text, event.kind, event.seq)
        return answer
