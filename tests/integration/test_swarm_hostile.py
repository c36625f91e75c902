"""The swarm mesh against a hostile peer: each case of well-formed but absurd or forged messages.

Three swarm members run in this process, each a real `SwarmNode` on its own real Zenoh session
(peers on loopback, meshed through a seed), with its own autopilot; a fourth session, the hostile
peer, joins the same mesh and publishes what a buggy or compromised member would. The members are
stepped on simulated time (their clock is the fleet's sim time, 0.1 s a step); after each step the
test waits until every message published has reached every member, never on wall-clock sleeps. A
frozen member (SIGSTOP in the live swarm) is a member that is not stepped: its session stays up and
its mail piles up, as in a stopped process, and it resumes with the backlog. Every session is
closed when a test ends, also when it fails.
"""

from __future__ import annotations

import contextlib
import math
import time

import pytest
import zenoh
from zenoh_helpers import free_port

from autopilot.core import Autopilot, FlightMode, InnerLoop, Measurement
from autopilot.mission import MissionCommand, MissionItem
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params
from swarm import wire
from swarm.agent import AgentConfig, Role, SwarmAgent, SwarmMission
from swarm.mesh import SwarmNode
from swarm.mesh_config import peer_config_with_zenoh_timing
from swarm.types import MemberState

PARAMS = noamay_params()
TABLE = load_trim_table(PARAMS)
DT_S = 0.1
SPEED_MPS = 2.0  # every member flies north at this speed (the measurements the test makes up)
WORLD = "hostile"


def _waypoint(n: float, e: float) -> MissionItem:
    return MissionItem(MissionCommand.WAYPOINT, n, e, -150.0, acceptance_radius_m=20.0)


ROUTE = tuple(_waypoint(300.0 * k, 0.0) for k in range(1, 5))
OTHER_ROUTE = tuple(_waypoint(0.0, 300.0 * k) for k in range(1, 4))


class MeshFleet:
    """N members on real Zenoh sessions, stepped together on sim time, and a hostile session."""

    def __init__(self, stack: contextlib.ExitStack, n: int = 3) -> None:
        port = free_port()
        seed = f"tcp/127.0.0.1:{port}"
        self.t = 0.0
        self.ids = list(range(1, n + 1))
        self.frozen: set[int] = set()
        self.aps = {k: Autopilot(PARAMS, TABLE, inner_loop=InnerLoop.KINEMATIC) for k in self.ids}
        self.nodes: dict[int, SwarmNode] = {}
        for k in self.ids:
            listen = [seed] if k == 1 else ["tcp/127.0.0.1:0"]
            session = stack.enter_context(
                zenoh.open(peer_config_with_zenoh_timing(listen, [] if k == 1 else [seed]))
            )
            node = SwarmNode.on_zenoh(session, SwarmAgent(k, AgentConfig()), WORLD)
            stack.callback(node.close)
            self.nodes[k] = node
        self.hostile = stack.enter_context(
            zenoh.open(peer_config_with_zenoh_timing(["tcp/127.0.0.1:0"], [seed]))
        )
        self.outputs: dict = {}
        self.history: list[dict] = []  # every step's outputs
        self._wait(lambda: all(len(self.nodes[k].agent.members) == n - 1 for k in self.ids) or None,
                   "every member to see the others' tokens", deliver=True)  # fmt: skip

    def measurement(self, k: int) -> Measurement:
        return Measurement(self.t, (SPEED_MPS * self.t, 40.0 * k, -150.0), (SPEED_MPS, 0.0, 0.0), 0.0, 0.0, 0.0,
                           (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 4)  # fmt: skip

    def _wait(self, done, what: str, timeout_s: float = 10.0, deliver: bool = False) -> None:
        deadline = time.monotonic() + timeout_s
        while not done():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            if deliver:
                for node in self.nodes.values():
                    node.deliver(self.t)
            time.sleep(0.005)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.t = round(self.t + DT_S, 9)
            before = {k: self._received(k) for k in self.ids}
            outs = {}
            for k in self.ids:
                if k not in self.frozen:
                    outs[k] = self.nodes[k].step(self.aps[k], self.measurement(k), DT_S)
            # every live member's state (and mission) reaches every other member, frozen ones too
            expected = {
                k: sum(1 + (o.mission is not None) for j, o in outs.items() if j != k)
                for k in self.ids
            }
            self._wait(lambda b=before, x=expected: all(self._received(k) - b[k] >= x[k] for k in self.ids),
                       "this step's messages to arrive")  # fmt: skip
            self.outputs = outs
            self.history.append(outs)

    def _received(self, k: int) -> int:
        return self.nodes[k].port.pending() + self._delivered(k)

    def _delivered(self, k: int) -> int:
        s = self.nodes[k].stats
        return s.states + s.missions + s.malformed

    def put(self, key: str, payload: bytes, reaches: tuple[int, ...] = ()) -> None:
        """Publish as the hostile peer; wait until it reached the members in ``reaches``."""
        before = {k: self._received(k) for k in reaches}
        self.hostile.put(key, payload)
        self._wait(lambda: all(self._received(k) > before[k] for k in reaches), f"{key} to arrive")

    def start_formation(self, route=ROUTE) -> None:
        self.aps[1].set_mission(route)  # what a MAVLink upload to airship 1 does
        self.step()
        self.aps[1].set_mode(FlightMode.MISSION)  # MISSION_START from its ground station
        self.step(5)
        assert {k: o.role for k, o in self.outputs.items()} == {1: Role.LEADER, 2: Role.FOLLOWER,
                                                                3: Role.FOLLOWER}  # fmt: skip

    def real_state(self, k: int) -> MemberState:
        m = self.measurement(k)
        return MemberState(
            k, m.t_s, m.p_ned_m, m.v_ned_mps, m.yaw_rad, self.aps[k].progress.current
        )


@pytest.fixture
def fleet():
    with contextlib.ExitStack() as stack:
        yield MeshFleet(stack)


def _holds(ap: Autopilot, items) -> bool:
    """The autopilot holds these items (compared on the wire: a NaN field equals a NaN)."""
    return wire.encode_mission(SwarmMission(1, 1, tuple(ap.mission))) == wire.encode_mission(
        SwarmMission(1, 1, tuple(items))
    )


def _leaders(history) -> set[int]:
    return {o.leader_sysid for outs in history for o in outs.values()}


def test_one_leader_state_from_the_future_blinds_no_follower(fleet):
    """The issue: one state of the leader stamped t_s = 1e15 made every follower drop all later
    real states from it as stale, for good, and a follower declared itself leader."""
    fleet.start_formation()
    forged = fleet.real_state(1)
    forged = MemberState(1, 1.0e15, forged.p_ned_m, forged.v_ned_mps, 0.0, 0)
    fleet.put(wire.state_key(WORLD, 1), wire.encode_state(forged), reaches=(2, 3))
    mark = len(fleet.history)
    fleet.step(40)  # 4 s of sim time, beyond SWM_STALE
    after = fleet.history[mark:]
    for k in (2, 3):
        agent = fleet.nodes[k].agent
        print(f"airship {k}: dropped_future {agent.stats.dropped_future}, leader changes "
              f"{agent.stats.leader_changes}")  # fmt: skip
        assert agent.stats.dropped_future == 1
        assert agent.stats.leader_changes == 0
        assert [s.sysid for s in agent.others(fleet.t)] == [j for j in (1, 2, 3) if j != k]
    assert _leaders(after) == {1}
    assert all(outs[k].role is Role.FOLLOWER for outs in after for k in (2, 3))


def test_a_forged_leader_400_m_away_at_10_hz_is_not_followed(fleet):
    fleet.start_formation()
    mark = len(fleet.history)
    seen_off = []
    for _ in range(30):  # 3 s at 10 Hz, each forged state stamped with the real one's time
        real = fleet.real_state(1)
        n, e, d = real.p_ned_m
        forged = MemberState(1, real.t_s + DT_S, (n + 400.0, e, d), real.v_ned_mps, 0.0, 0)
        fleet.put(wire.state_key(WORLD, 1), wire.encode_state(forged), reaches=(2, 3))
        fleet.step()
        for k in (2, 3):
            leader = next(s for s in fleet.nodes[k].agent.others(fleet.t) if s.sysid == 1)
            seen_off.append(math.dist(leader.p_ned_m, fleet.measurement(1).p_ned_m))
    dropped = [fleet.nodes[k].agent.stats.dropped_implausible for k in (2, 3)]
    print(f"dropped as implausible {dropped}; the leader as followers see it, off by at most "
          f"{max(seen_off):.2f} m")  # fmt: skip
    assert min(dropped) >= 29  # the first may arrive before the first real one it is judged by
    assert max(seen_off) <= SPEED_MPS * DT_S + 1e-6  # the real leader, at most a frame old
    assert _leaders(fleet.history[mark:]) == {1}


def test_an_idle_mission_of_version_2_64_minus_1_does_not_stop_the_next_upload(fleet):
    """The issue: after it, an upload was ACKed but never replicated, and the agent failed
    (struct.error: version + 1 no longer fits the wire) and held."""
    fleet.step(2)
    forged = SwarmMission(2**64 - 1, 9, OTHER_ROUTE)
    fleet.put(wire.mission_key(WORLD), wire.encode_mission(forged), reaches=(1, 2, 3))
    fleet.step(2)
    assert all(fleet.nodes[k].agent.mission.version == 2**64 - 1 for k in fleet.ids)
    fleet.aps[2].set_mission(ROUTE)  # a MAVLink upload to airship 2
    fleet.step(3)
    versions = {k: (fleet.nodes[k].agent.mission.version, fleet.nodes[k].agent.mission.origin_sysid)
                for k in fleet.ids}  # fmt: skip
    print(f"after the upload: (version, origin) {versions}")
    assert all(_holds(ap, ROUTE) for ap in fleet.aps.values())
    assert set(versions.values()) == {(0, 2)}  # wrapped, and newer than 2^64-1
    # and a forged version far "ahead" of the one held is older in serial order: dropped
    fleet.put(wire.mission_key(WORLD), wire.encode_mission(SwarmMission(2**63 + 5, 9, OTHER_ROUTE)),
              reaches=(1, 2, 3))  # fmt: skip
    fleet.step(2)
    assert all(_holds(ap, ROUTE) for ap in fleet.aps.values())


def test_a_forged_active_mission_900_km_away_is_refused(fleet):
    fleet.step(2)
    far = tuple(_waypoint(900_000.0, 0.0) for _ in range(2))
    forged = SwarmMission(50, 1, far, active=True)
    fleet.put(wire.mission_key(WORLD), wire.encode_mission(forged), reaches=(1, 2, 3))
    fleet.step(3)
    malformed = [fleet.nodes[k].stats.malformed for k in fleet.ids]
    print(f"refused by every member: malformed {malformed}; {fleet.nodes[1].stats.last_error}")
    assert malformed == [1, 1, 1]
    assert "900000" in fleet.nodes[1].stats.last_error
    assert all(fleet.nodes[k].agent.mission is None for k in fleet.ids)
    assert all(ap.mode is FlightMode.HOLD for ap in fleet.aps.values())


def test_a_frozen_leader_that_returns_adopts_the_swarms_item(fleet):
    """The issue: a leader frozen for 10 s came back on its own stale item 1 while its successor
    had reached item 2, and the swarm went back an item (three of three runs)."""
    fleet.start_formation()
    fleet.aps[1].set_current_item(1)
    fleet.step(3)
    fleet.frozen.add(1)
    fleet.step(30)  # 3 s, beyond SWM_STALE: airship 2 leads
    assert fleet.outputs[2].role is Role.LEADER
    fleet.aps[2].set_current_item(2)  # the successor reached item 2
    fleet.step(5)
    assert fleet.outputs[3].state.mission_seq == 2
    fleet.frozen.clear()  # SIGCONT
    mark = len(fleet.history)
    fleet.step(20)
    after = fleet.history[mark:]
    published = sorted({o.state.mission_seq for outs in after for o in outs.values()})
    print(f"after the return: items published {published}, leaders {_leaders(after)}, "
          f"airship 1 on item {fleet.aps[1].progress.current}")  # fmt: skip
    assert min(published) >= 2
    assert fleet.outputs[1].role is Role.LEADER and fleet.aps[1].progress.current == 2
    assert fleet.aps[1].mode is FlightMode.MISSION


def test_a_ground_station_whose_upload_was_superseded_is_told(fleet):
    fleet.step(2)
    fleet.aps[1].set_mission(OTHER_ROUTE)  # two ground stations upload at once, to 1 and to 3
    fleet.aps[3].set_mission(ROUTE)
    fleet.step(3)
    warnings = {k: [w for outs in fleet.history for w in outs[k].warnings] for k in fleet.ids}
    print(f"warnings: {warnings}")
    assert all(_holds(ap, ROUTE) for ap in fleet.aps.values())  # the higher origin wins
    assert len(warnings[1]) == 1 and "superseded by airship 3" in warnings[1][0]
    assert warnings[2] == warnings[3] == []
