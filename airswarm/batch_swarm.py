"""The swarm in the fast batch loop: every airship's swarm agent and autopilot, in one process.

The agents are the live ones (swarm/agent.py); only their mesh differs. Here it is a set of
in-process inboxes: what an agent publishes at one control frame reaches every other agent at the
next, as Zenoh delivers it within a frame live (about 0.1 ms against a 100 ms frame). The ground
station is the scenario: at the second control frame it uploads the mission to airship 1 and
starts it there (MISSION for the waypoint task, FOLLOW_TARGET for the target task), exactly as a
MAVSDK script does live, and the agents replicate it. A ``kill`` fault stops an airship's autopilot
(its airship drifts, uncontrolled) and the others see its liveliness token go. The other faults
are the autopilot's injected failures (the batch host applies them to the commands); a
``radio_off`` airship sends and hears nothing, and after the swarm lease (``RADIO_LEASE_S``) it and
the others take each other as lost, as a live radio does (swarm/mesh.py); cleared, they join again.

The errors are those of docs/contracts.md, measured on the world's truth, not on the agents' views:
a follower's distance to its formation slot (kept on the truth of the member ahead of it), the
leader's distance to the target (target task) or off its leg (waypoint task), and for Boids and
RPSO the distance of the swarm centre (mean position of the members flying the task) to the path
or to the target. Balch's hierarchic social entropy of the members is recorded beside them.
"""

from __future__ import annotations

import math

import numpy as np

from airswarm.scenario import Controller, Fault, Scenario, Task
from autopilot.core import FlightMode, Measurement, TargetSetpoint
from autopilot.guidance import cross_track_error_m, slot_position
from sim_bridge.frames import quat_to_euler
from sim_bridge.world import World
from swarm.agent import AgentConfig, AgentOutput, SwarmAgent, SwarmController
from swarm.entropy import hierarchic_social_entropy
from swarm.formation import formation_slots
from swarm.mesh import RADIO_LEASE_S
from swarm.types import SwarmGoal

GROUND_START_FRAME = 1  # control frame at which the ground station uploads and starts the task


class SwarmFleet:
    """N airships, each with its autopilot and its swarm agent, on an in-process mesh."""

    def __init__(self, scenario: Scenario, world: World, fleet) -> None:
        self.scenario = scenario
        self.world = world
        self.fleet = fleet  # the batch host's autopilot fleet: autopilots, outputs, event log
        self.dt_control = fleet.dt_control
        controller = SwarmController(scenario.controller.value)
        params = fleet.autopilots[0].params
        self.config = AgentConfig.from_params(controller, params)
        self.sysids = [a.sysid for a in scenario.airships]
        self.agents = {
            k: SwarmAgent(k, self.config, np.random.default_rng([scenario.seed, k]))
            for k in self.sysids
        }
        for agent in self.agents.values():
            for j in self.sysids:
                agent.member_alive(j)
        self.killed: set[int] = set()
        self._radio_off_s: dict[int, float] = {}  # radios failed, until their lease runs out
        self._silent: set[int] = set()  # radios failed for longer than the lease
        self._faults: list[Fault] = list(scenario.faults)
        self._inbox: dict[int, list] = {k: [] for k in self.sysids}
        self.last: dict[int, AgentOutput] = {}
        self._control_count = 0
        self._started = False
        self._start_centre: tuple[float, float] | None = None

    # --- the control frame -------------------------------------------------------------------------
    def control(self, frame: int) -> None:
        t_s = frame * self.world.dt_s
        self._apply_faults(t_s)
        self.fleet.update_failures(t_s)
        self._radios(t_s)
        deaf = {k for i, k in enumerate(self.sysids) if self.fleet.failures[i].radio_off}
        target = self._target()
        outs: dict[int, AgentOutput] = {}
        for i, k in enumerate(self.sysids):
            if k in self.killed:
                self.world.command(i, np.zeros(self.world.U_cmd.shape[1]))
                continue
            agent, ap = self.agents[k], self.fleet.autopilots[i]
            for kind, value in self._inbox[k]:
                if kind == "state":
                    agent.receive_state(value, t_s)
                else:
                    agent.receive_mission(value)
            self._inbox[k].clear()
            if target is not None and k not in deaf:  # the target's reports come by radio too
                agent.receive_target(target, t_s)
            m = Measurement.from_sensors(self.world.sensors(i))
            out = agent.step(ap, m, t_s, self.dt_control)
            outs[k] = out
            for text in out.texts:
                self.fleet.event_log.append(f"t = {t_s:7.1f} s  airship {k}: {text}")
            self.fleet.apply(i, ap.update(m, self.dt_control), t_s, k)
        for k, out in outs.items():
            if k in deaf:
                continue
            for j in self.sysids:
                if j != k and j not in self.killed and j not in deaf:
                    self._inbox[j].append(("state", out.state))
                    if out.mission is not None:
                        self._inbox[j].append(("mission", out.mission))
        self.last = outs
        self._control_count += 1
        if self._control_count == GROUND_START_FRAME:
            self._ground_start()

    def _ground_start(self) -> None:
        """The ground station's part: upload to airship 1, start the task there."""
        ap = self.fleet.autopilots[0]
        ap.set_mission(self.scenario.mission)
        if self.scenario.task is Task.TARGET:
            t = self._target()
            ap.set_mode(
                FlightMode.TARGET, TargetSetpoint(t.north_m, t.east_m, t.v_north_mps, t.v_east_mps)
            )
        else:
            ap.set_mode(FlightMode.MISSION)
        self._started = True
        self._start_centre = tuple(np.mean(self.world.positions_ned_m()[:, :2], axis=0).tolist())

    def _apply_faults(self, t_s: float) -> None:
        while self._faults and self._faults[0].t_s <= t_s + 1e-9:
            fault = self._faults.pop(0)
            if fault.kind == "kill" and fault.sysid not in self.killed:
                self.killed.add(fault.sysid)
                self.fleet.event_log.append(f"t = {t_s:7.1f} s  airship {fault.sysid}: killed")
                for k, agent in self.agents.items():
                    if k not in self.killed:
                        agent.member_lost(fault.sysid)

    def _radios(self, t_s: float) -> None:
        """Failed radios: given up by both ends after the lease; joined again when cleared."""
        for i, k in enumerate(self.sysids):
            if k in self.killed:
                continue
            if self.fleet.failures[i].radio_off:
                since = self._radio_off_s.setdefault(k, t_s) if k not in self._silent else None
                if since is not None and t_s - since >= RADIO_LEASE_S - 1e-9:
                    del self._radio_off_s[k]
                    self._silent.add(k)
                    for j in self._reachable(k):
                        self.agents[j].member_lost(k)
                        self.agents[k].member_lost(j)
                continue
            self._radio_off_s.pop(k, None)
            if k in self._silent:
                self._silent.discard(k)
                for j in self._reachable(k):
                    self.agents[j].member_alive(k)
                    self.agents[k].member_alive(j)

    def _reachable(self, k: int) -> list[int]:
        """The members other than k whose radios are up (or not yet given up)."""
        return [j for j in self.sysids if j != k and j not in self.killed and j not in self._silent]

    def _target(self) -> SwarmGoal | None:
        if not self.world.targets:
            return None
        t = self.world.targets[0]
        return SwarmGoal(float(t.p_ned_m[0]), float(t.p_ned_m[1]), float(t.v_ned_mps[0]),
                         float(t.v_ned_mps[1]))  # fmt: skip

    # --- the sample ----------------------------------------------------------------------------------
    def record(self, data: dict[str, np.ndarray], modes, k: int) -> None:
        self.fleet.record(data, modes, k)
        if "swarm_centre_error_m" not in data:
            n_samples = data["error_m"].shape[0]
            data["swarm_centre_error_m"] = np.full((n_samples, 1), np.nan)
            data["swarm_entropy_m"] = np.full((n_samples, 1), np.nan)
        flying = [i for i, s in enumerate(self.sysids) if self._flying(s)]
        data["error_m"][k, :] = np.nan
        if not self._started or not flying:
            return
        p = self.world.positions_ned_m()
        ne = p[flying, :2]
        if len(flying) >= 2:
            data["swarm_entropy_m"][k, 0] = hierarchic_social_entropy(ne)
        if self.scenario.controller is Controller.FORMATION:
            self._formation_errors(data, k, flying, p)
        else:
            centre = ne.mean(axis=0)
            err = self._centre_error(centre, flying)
            data["swarm_centre_error_m"][k, 0] = err
            data["error_m"][k, flying] = err

    def _flying(self, sysid: int) -> bool:
        """In the task and not done with it (a finished route's hold is not the task)."""
        if sysid in self.killed or sysid not in self.last:
            return False
        seq = self.last[sysid].state.mission_seq
        return seq >= 0 and (self.scenario.task is Task.TARGET or seq < len(self.scenario.mission))

    def _formation_errors(self, data, k: int, flying: list[int], p: np.ndarray) -> None:
        # the slots are laid out over every member in the task, finished or not (swarm/agent.py)
        members = [s for s in self.sysids if s not in self.killed and s in self.last
                   and self.last[s].state.mission_seq >= 0]  # fmt: skip
        slots = formation_slots(self.config.shape, members, self.config.spacing_m)
        index = {s: i for i, s in enumerate(self.sysids)}
        for i in flying:
            sysid = self.sysids[i]
            if sysid == min(members):
                if self.scenario.task is Task.TARGET:
                    t = self._target()
                    data["error_m"][k, i] = math.hypot(p[i, 0] - t.north_m, p[i, 1] - t.east_m)
                else:
                    data["error_m"][k, i] = abs(data["xtrack_m"][k, i])
                continue
            slot = slots[sysid]
            j = index[slot.leader_sysid]
            frame = self.last[sysid].frame_rad  # the way the formation faces, as this one sees it
            if math.isnan(frame):
                frame = quat_to_euler(self.world.sensors(j).q_wxyz)[2]
            sn, se = slot_position((p[j, 0], p[j, 1]), frame, slot.rho_d_m, slot.zeta_d_rad)
            data["error_m"][k, i] = math.hypot(p[i, 0] - sn, p[i, 1] - se)

    def _centre_error(self, centre: np.ndarray, flying: list[int]) -> float:
        if self.scenario.task is Task.TARGET:
            t = self._target()
            return math.hypot(centre[0] - t.north_m, centre[1] - t.east_m)
        items = self.scenario.mission
        seq = max(self.last[self.sysids[i]].state.mission_seq for i in flying)
        if seq >= len(items):
            return math.nan  # the route is done
        prev = next(
            ((it.north_m, it.east_m) for it in items[seq - 1 :: -1] if not math.isnan(it.north_m)),
            self._start_centre,
        ) if seq > 0 else self._start_centre  # fmt: skip
        goal = (items[seq].north_m, items[seq].east_m)
        return abs(cross_track_error_m((centre[0], centre[1]), prev, goal))

    def notes(self) -> list[str]:
        return self.fleet.notes()
