"""The swarm agent's I/O shell: the Zenoh mesh in, the agent's step, the mesh out.

Zenoh's callbacks run on Zenoh's threads; they only decode and queue. The autopilot's control thread
calls `SwarmNode.step` once per control frame: it drains the queue into the agent (liveliness
first, so a state from a member whose token just arrived is not taken for a foreign one), steps the
agent with the monotonic wall clock for staleness (a frozen peer is silent in wall time, whatever
the sim does), and publishes this airship's state and, when due, the swarm mission. A payload that
does not decode is counted in `MeshStats` and dropped; nothing a peer sends can raise in the control
thread. A log of the agent's view (role, leader, item, error) is kept as CSV when asked for.

The radio can be failed on purpose (`set_radio`, from MAV_CMD_INJECT_FAILURE): the airship then
publishes nothing and hears nothing, and after the swarm lease (`RADIO_LEASE_S`) it gives up its
liveliness token and takes every member as lost, as Zenoh does on both ends of a link that went
silent; so the others notice it when they would notice a cut link, and it flies on alone. When the
radio comes back the token is declared again (the others see it join) and the members the mesh
still knows alive join this agent again.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass
from pathlib import Path

from autopilot.core import Autopilot, Measurement, TargetSetpoint
from sim_bridge import lockstep
from swarm import wire
from swarm.agent import AgentOutput, SwarmAgent
from swarm.mesh_config import DEFAULT_LEASE_S
from swarm.types import SwarmGoal

LOG_FLUSH_S = 1.0
TRACKED_TARGET = 0  # the world's target the TARGET task tracks (the first one)
LOG_COLUMNS = "t_s,sysid,role,leader,mission_seq,north_m,east_m,down_m,error_m\n"
RADIO_LEASE_S = DEFAULT_LEASE_S  # a silent radio's link is given up after the swarm's lease


@dataclass
class MeshStats:
    states: int = 0
    missions: int = 0
    targets: int = 0
    malformed: int = 0  # did not decode: wrong size, magic, NaN or absurd value, id off its key
    unheard: int = 0  # arrived while the radio was failed: dropped
    last_error: str = ""


class SwarmNode:
    """One airship's swarm agent on the mesh; `step` from the control thread."""

    def __init__(self, session, agent: SwarmAgent, world_id: str = "default",
                 log_path: str | Path | None = None, clock=time.monotonic) -> None:  # fmt: skip
        self.agent = agent
        self.world_id = world_id
        self.stats = MeshStats()
        self._clock = clock
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        sysid = agent.sysid
        self._state_pub = session.declare_publisher(wire.state_key(world_id, sysid))
        self._mission_pub = session.declare_publisher(wire.mission_key(world_id))
        liveliness = session.liveliness()
        self._liveliness = liveliness
        self._token = liveliness.declare_token(wire.alive_key(world_id, sysid))  # keep a reference
        self._mesh_alive: set[int] = set()  # the tokens the mesh shows, heard or not
        self._radio_on = True
        self._radio_off_s: float | None = None  # when the radio failed, until its lease ran out
        self._alive_sub = liveliness.declare_subscriber(
            wire.alive_key(world_id), self._on_alive, history=True
        )
        self._state_sub = session.declare_subscriber(wire.state_key(world_id), self._on_state)
        self._mission_sub = session.declare_subscriber(wire.mission_key(world_id), self._on_mission)
        self._target_sub = session.declare_subscriber(
            lockstep.target_key(world_id, TRACKED_TARGET), self._on_target
        )
        self._log = None
        self._log_flushed = 0.0
        if log_path is not None:
            path = Path(log_path)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._log = path.open("w", encoding="utf-8")
            self._log.write(LOG_COLUMNS)

    # --- Zenoh's threads --------------------------------------------------------------------------
    def _on_alive(self, sample) -> None:
        import zenoh

        try:
            sysid = wire.sysid_of_key(str(sample.key_expr))
        except wire.WireError as e:
            self._inbox.put(("bad", str(e)))
            return
        self._inbox.put(("alive" if sample.kind == zenoh.SampleKind.PUT else "lost", sysid))

    def _on_state(self, sample) -> None:
        try:
            key_sysid = wire.sysid_of_key(str(sample.key_expr))
            state = wire.decode_state(
                bytes(sample.payload.to_bytes()), key_sysid, self.agent.config.range_m
            )
            self._inbox.put(("state", state))
        except wire.WireError as e:
            self._inbox.put(("bad", str(e)))

    def _on_mission(self, sample) -> None:
        try:
            mission = wire.decode_mission(
                bytes(sample.payload.to_bytes()), self.agent.config.range_m
            )
            self._inbox.put(("mission", mission))
        except wire.WireError as e:
            self._inbox.put(("bad", str(e)))

    def _on_target(self, sample) -> None:
        try:
            r = lockstep.decode_target(bytes(sample.payload.to_bytes()))
        except lockstep.WireError as e:
            self._inbox.put(("bad", str(e)))
            return
        if max(map(abs, r.p_ned_m)) > self.agent.config.range_m:
            self._inbox.put(("bad", f"target report {r.p_ned_m} outside the operating area"))
            return
        goal = SwarmGoal(r.p_ned_m[0], r.p_ned_m[1], r.v_ned_mps[0], r.v_ned_mps[1])
        self._inbox.put(("target", (goal, r.t_s)))

    # --- the control thread -----------------------------------------------------------------------
    def deliver(self, now_s: float) -> None:
        """Hand everything that arrived to the agent, in order of arrival."""
        agent = self.agent
        while True:
            try:
                kind, value = self._inbox.get_nowait()
            except queue.Empty:
                return
            if kind == "alive":
                self._mesh_alive.add(value)
            elif kind == "lost":
                self._mesh_alive.discard(value)
            if not self._radio_on:
                self.stats.unheard += 1
                continue
            if kind == "alive":
                agent.member_alive(value)
            elif kind == "lost":
                agent.member_lost(value)
            elif kind == "state":
                self.stats.states += 1
                agent.receive_state(value, now_s)
            elif kind == "target":
                self.stats.targets += 1
                goal, report_t_s = value
                agent.receive_target(goal, now_s, report_t_s)
            elif kind == "mission":
                self.stats.missions += 1
                agent.receive_mission(value)
            else:
                self.stats.malformed += 1
                self.stats.last_error = value

    def set_radio(self, on: bool) -> None:
        """Switch the radio on or off (a failure injected on purpose); see the module docstring."""
        if on == self._radio_on:
            return
        self._radio_on = on
        if not on:
            self._radio_off_s = self._clock()
            return
        self._radio_off_s = None
        if self._token is None:
            self._token = self._liveliness.declare_token(
                wire.alive_key(self.world_id, self.agent.sysid)
            )
        for sysid in sorted(self._mesh_alive):
            self.agent.member_alive(sysid)

    def _radio_lease(self, now: float) -> None:
        """The failed radio's lease ran out: the token goes, and every member with it."""
        if self._radio_off_s is None or now - self._radio_off_s < RADIO_LEASE_S:
            return
        self._radio_off_s = None
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        for sysid in sorted(self.agent.members):
            self.agent.member_lost(sysid)

    def step(self, autopilot: Autopilot, m: Measurement, dt_s: float) -> AgentOutput:
        now = self._clock()
        self.agent.advance_clock(m.t_s)  # the states delivered are judged against this frame's time
        self.deliver(now)
        if not self._radio_on:
            self._radio_lease(now)
        out = self.agent.step(autopilot, m, now, dt_s)
        if self._radio_on:
            self._state_pub.put(wire.encode_state(out.state))
            if out.mission is not None:
                self._mission_pub.put(wire.encode_mission(out.mission))
        if self._log is not None:
            p = m.p_ned_m
            row = (f"{m.t_s:.2f},{self.agent.sysid},{out.role.value},{out.leader_sysid},"
                   f"{out.state.mission_seq},{p[0]:.2f},{p[1]:.2f},{p[2]:.2f},{out.error_m:.3f}\n")  # fmt: skip
            self._log.write(row)
            if now - self._log_flushed >= LOG_FLUSH_S:
                self._log.flush()
                self._log_flushed = now
        return out

    def target_setpoint(self) -> TargetSetpoint | None:
        """The target as the mesh last reported it (None: none within SWM_STALE), for FOLLOW_TARGET."""
        t = self.agent.target(self._clock())
        return (
            None if t is None else TargetSetpoint(t.north_m, t.east_m, t.v_north_mps, t.v_east_mps)
        )

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None
