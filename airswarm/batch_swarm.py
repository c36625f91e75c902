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
RPSO the distance of the swarm centre (mean position of the members flying the task) to the route
or to the target. The distance to the route is to its nearest point on the leg being flown or the
one before it (`path_distance_m`: segments, so the corner between them is on the route and a
centre past a waypoint is off it by its distance to the waypoint). Balch's hierarchic social
entropy of the members is recorded beside them.
"""

from __future__ import annotations

import math

import numpy as np

from airswarm.scenario import Controller, Scenario, Task
from autopilot.guidance import path_distance_m, slot_position
from autopilot.stack import GROUND_START_STEP
from sim_bridge.frames import quat_to_euler
from sim_bridge.world import World
from swarm.agent import AgentConfig, AgentOutput, SwarmAgent, SwarmController
from swarm.entropy import hierarchic_social_entropy
from swarm.formation import formation_slots
from swarm.mesh import LocalMesh, SwarmNode
from swarm.types import SwarmGoal


class SwarmFleet:
    """N airship stacks (autopilot/stack.py), each with its autopilot and swarm agent, on an
    in-process mesh (swarm/mesh.py's `LocalMesh`)."""

    def __init__(self, scenario: Scenario, world: World, fleet_class) -> None:
        self.scenario = scenario
        self.world = world
        self.sysids = [a.sysid for a in scenario.airships]
        self.mesh = LocalMesh(self.sysids)
        controller = SwarmController(scenario.controller.value)
        self.config: AgentConfig | None = None

        def swarm_port(sysid: int, autopilot) -> SwarmNode:
            if self.config is None:
                self.config = AgentConfig.from_params(controller, autopilot.params)
            agent = SwarmAgent(sysid, self.config, (scenario.seed, sysid))
            for j in self.sysids:
                agent.member_alive(j)
            return SwarmNode(self.mesh.port(sysid), agent)

        # the batch host's autopilot fleet: the stacks, their event log
        self.fleet = fleet_class(scenario, world, swarm_ports=swarm_port)
        self.dt_control = self.fleet.dt_control
        self._started = False
        self._start_centre: tuple[float, float] | None = None
        self._joined = False  # every live member has been in the task (its centre is the swarm's)

    @property
    def last(self) -> dict[int, AgentOutput]:
        """Each live member's last agent output (a killed one's is gone with it)."""
        return {s.sysid: s.last_agent for s in self.fleet.stacks
                if s.last_agent is not None and not s.killed}  # fmt: skip

    # --- the control frame -------------------------------------------------------------------------
    def control(self, frame: int) -> None:
        target = self._target()
        if target is not None:  # the target's reports come by radio: this frame's, heard now
            self.mesh.report_target(self.world.t_s, target)
        if not self._started and self.fleet.stacks[0].steps == GROUND_START_STEP:
            self._started = True  # the ground station starts the task now (airship 1's stack)
            positions = self.world.positions_ned_m()[:, :2]
            self._start_centre = tuple(np.mean(positions, axis=0).tolist())
        self.fleet.control(frame)
        self.mesh.end_frame()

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
        last = self.last  # once per sample: the helpers below read it many times
        flying = [i for i, s in enumerate(self.sysids) if self._flying(s, last)]
        data["error_m"][k, :] = np.nan
        if not self._started or not flying:
            return
        p = self.world.positions_ned_m()
        ne = p[flying, :2]
        if len(flying) >= 2:
            data["swarm_entropy_m"][k, 0] = hierarchic_social_entropy(ne)
        if self.scenario.controller is Controller.FORMATION:
            self._formation_errors(data, k, flying, p, last)
        else:
            # airship 1 is given the task a frame before the others hear it: until every live
            # member has joined, the centre of those in it is not the swarm's (one member 15 m
            # off the route, a sample of 15 m in every Boids and RPSO run)
            self._joined = self._joined or all(o.state.mission_seq >= 0 for o in last.values())
            if not self._joined:
                return
            centre = ne.mean(axis=0)
            err = self._centre_error(centre, flying, last)
            data["swarm_centre_error_m"][k, 0] = err
            data["error_m"][k, flying] = err

    def _flying(self, sysid: int, last: dict[int, AgentOutput]) -> bool:
        """In the task and not done with it (a finished route's hold is not the task)."""
        if sysid not in last:
            return False
        seq = last[sysid].state.mission_seq
        return seq >= 0 and (self.scenario.task is Task.TARGET or seq < len(self.scenario.mission))

    def _formation_errors(self, data, k: int, flying: list[int], p: np.ndarray, last) -> None:
        # the slots are laid out over every member in the task, finished or not (swarm/agent.py)
        members = [s for s in self.sysids if s in last and last[s].state.mission_seq >= 0]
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
            frame = last[sysid].frame_rad  # the way the formation faces, as this one sees it
            if math.isnan(frame):
                frame = quat_to_euler(self.world.sensors(j).q_wxyz)[2]
            sn, se = slot_position((p[j, 0], p[j, 1]), frame, slot.rho_d_m, slot.zeta_d_rad)
            data["error_m"][k, i] = math.hypot(p[i, 0] - sn, p[i, 1] - se)

    def _centre_error(self, centre: np.ndarray, flying: list[int], last) -> float:
        if self.scenario.task is Task.TARGET:
            t = self._target()
            return math.hypot(centre[0] - t.north_m, centre[1] - t.east_m)
        seq = max(last[self.sysids[i]].state.mission_seq for i in flying)
        if seq >= len(self.scenario.mission):
            return math.nan  # the route is done
        points = self._route_points(seq, self._start_centre)
        return path_distance_m((float(centre[0]), float(centre[1])), points)

    def _route_points(self, seq: int, start: tuple[float, float]) -> list[tuple[float, float]]:
        """Where the route began (``start``) and its items with a position up to item ``seq``."""
        items = self.scenario.mission[: seq + 1]
        return [start, *((it.north_m, it.east_m) for it in items if not math.isnan(it.north_m))]

    def notes(self) -> list[str]:
        return self.fleet.notes()
