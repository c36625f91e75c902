"""One airship's `ZenohPort` against a hostile sender on a real Zenoh session, in this process.

Two peer sessions on loopback: the port's, and the sender's, which publishes what a buggy or
compromised member would: a flood of states, payloads that do not decode, states on another
airship's key or on keys that name no airship. The port must neither raise nor grow, count what it
drops as malformed, and still hand over the newest good states. The test waits for messages to
arrive by watching what the port (or a subscriber of its own on the same session) has heard, with a
deadline; nothing waits on a fixed sleep.
"""

from __future__ import annotations

import collections
import contextlib
import math
import threading
import time

import pytest
import zenoh
from zenoh_helpers import free_port

from swarm import wire
from swarm.agent import AgentConfig, SwarmAgent, SwarmMission
from swarm.mesh import MAX_HELD, MAX_QUEUED_STATES, SwarmNode, ZenohPort
from swarm.mesh_config import peer_config_with_zenoh_timing
from swarm.types import MemberState

WORLD = "port-test"
ME = 9  # the port's airship
LATER_S = 1.0e4  # a step long after every stamp sent: everything is due (HOLD_AHEAD_S)
BLOCK = zenoh.CongestionControl.BLOCK  # the sender waits rather than drop (Zenoh's default) a burst


@pytest.fixture
def sessions():
    """(the port's session, the hostile sender's), meshed on loopback; closed at the end."""
    seed = f"tcp/127.0.0.1:{free_port()}"
    with contextlib.ExitStack() as stack:
        rx = stack.enter_context(zenoh.open(peer_config_with_zenoh_timing([seed], [])))
        tx = stack.enter_context(
            zenoh.open(peer_config_with_zenoh_timing(["tcp/127.0.0.1:0"], [seed]))
        )
        yield rx, tx


class Counter:
    """A subscriber of the test's own on the port's session: how many samples reached it."""

    def __init__(self, session, key: str) -> None:
        self.n = 0
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(key, self._on)

    def _on(self, sample) -> None:
        with self._lock:
            self.n += 1

    def wait(self, n: int, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.n < n:
            assert time.monotonic() < deadline, f"{self.n} of {n} samples arrived"
            time.sleep(0.002)


def _link_up(rx, tx, timeout_s: float = 10.0) -> None:
    """Wait until what ``rx`` declared so far is known to ``tx`` (else its first puts go nowhere).

    Declarations travel the link in order, so once a probe reaches a subscriber declared last,
    the ones before it are routed too.
    """
    probe = Counter(rx, f"airswarm/{WORLD}/probe")
    deadline = time.monotonic() + timeout_s
    while probe.n == 0:
        assert time.monotonic() < deadline, "the sessions did not link"
        tx.put(f"airswarm/{WORLD}/probe", b"")
        time.sleep(0.01)


def _state(sysid: int, t_s: float, north_m: float = 0.0) -> MemberState:
    return MemberState(sysid, t_s, (north_m, 40.0 * sysid, -150.0), (2.0, 0.0, 0.0), 0.0)


def _take_until(port: ZenohPort, done, now_s: float = LATER_S, timeout_s: float = 20.0) -> list:
    """Everything the port hands over at ``now_s`` until ``done(all taken so far)``."""
    taken: list = []
    deadline = time.monotonic() + timeout_s
    while not done(taken):
        assert time.monotonic() < deadline, f"timed out; took {len(taken)} messages"
        taken += port.take(now_s, None, listening=False)
        time.sleep(0.002)
    return taken


def _states(items) -> list[MemberState]:
    return [v for kind, v in items if kind == "state"]


def test_a_flood_of_states_is_bounded_and_the_newest_are_handed_over(sessions):
    """Three rings' worth of states before the port is next read: it hands over at most one
    ring's worth, the newest, ending with the last state each member sent; nothing piles up."""
    rx, tx = sessions
    port = ZenohPort(rx, ME, WORLD)
    counter = Counter(rx, wire.state_key(WORLD))
    _link_up(rx, tx)
    pubs = {
        k: tx.declare_publisher(wire.state_key(WORLD, k), congestion_control=BLOCK)
        for k in (1, 2, 3)
    }
    sent = 3 * MAX_QUEUED_STATES
    for n in range(sent):
        k = 1 + n % 3
        pubs[k].put(wire.encode_state(_state(k, 0.001 * n, 0.001 * n)))
    counter.wait(sent)
    first = port.take(LATER_S, None, listening=False)
    assert len(first) <= MAX_QUEUED_STATES
    assert port.pending() <= MAX_HELD
    oldest_kept = sent - MAX_QUEUED_STATES - 50  # a few may still have been on their way in
    assert min(s.t_s for s in _states(first)) >= 0.001 * oldest_kept
    newest = {k: 0.001 * (sent - 4 + k) for k in (1, 2, 3)}  # the last state each member sent

    def all_newest(got) -> bool:
        last = {s.sysid: s.t_s for s in _states(first + got)}  # in order: the last is the newest
        return all(last.get(k, -1.0) >= t - 1e-9 for k, t in newest.items())

    later = _take_until(port, all_newest)
    assert len(first) + len(later) < 2 * MAX_QUEUED_STATES
    assert port.stats.malformed == 0 and port.stats.overflow == 0
    assert port.pending() == 0


def test_bad_payloads_and_keys_are_counted_as_malformed_and_the_good_states_go_on(sessions):
    """Between good states of airship 1: payloads that do not decode, states on a key that is not
    their airship's, and keys naming no airship (a letter, a Unicode digit, a 5000-digit number,
    system id 0 and 256). Each is one malformed message; every good state reaches the agent."""
    rx, tx = sessions
    agent = SwarmAgent(ME, AgentConfig())
    node = SwarmNode.on_zenoh(rx, agent, WORLD)
    _link_up(rx, tx)
    token = tx.liveliness().declare_token(wire.alive_key(WORLD, 1))  # noqa: F841
    deadline = time.monotonic() + 10.0
    while 1 not in agent.members:
        assert time.monotonic() < deadline, "airship 1's token did not arrive"
        node.deliver(0.0)
        time.sleep(0.002)
    good = wire.encode_state(_state(1, 1.0))
    nan_north = wire.encode_state(_state(1, 1.0, math.nan))
    bad = [
        (wire.state_key(WORLD, 1), good[:-1]),
        (wire.state_key(WORLD, 1), b"XXXX" + good[4:]),
        (wire.state_key(WORLD, 1), nan_north),
        (wire.state_key(WORLD, 1), wire.encode_state(_state(1, math.inf))),
        (wire.state_key(WORLD, 2), good),  # airship 1's state on airship 2's key
        (wire.state_key(WORLD, "x"), good),
        (wire.state_key(WORLD, "\u00b2"), good),  # isdigit() but no int(): must not raise
        (wire.state_key(WORLD, "9" * 5000), good),
        (wire.state_key(WORLD, 0), good),
        (wire.state_key(WORLD, 256), good),
    ]
    rounds = 20
    pub = tx.declare_publisher(wire.state_key(WORLD, 1), congestion_control=BLOCK)
    for n in range(rounds):
        pub.put(wire.encode_state(_state(1, 0.1 * (n + 1), 0.2 * (n + 1))))
        for key, payload in bad:
            tx.put(key, payload, congestion_control=BLOCK)
    total = rounds * (1 + len(bad))
    deadline = time.monotonic() + 20.0
    while node.stats.states + node.stats.malformed < total:
        assert time.monotonic() < deadline, f"{node.stats} of {total} messages"
        node.deliver(LATER_S)
        time.sleep(0.002)
    assert node.stats.malformed == rounds * len(bad)
    assert node.stats.states == rounds
    assert agent.stats.states == rounds  # every good one accepted: in order, none stale
    assert node.port.pending() == 0


def test_a_state_is_heard_after_the_mission_sent_before_it(sessions):
    """The sender puts a mission and then its state, frame after frame: in what the port hands
    over, each state comes after the mission sent before it (the state's item refers to it)."""
    rx, tx = sessions
    port = ZenohPort(rx, ME, WORLD)
    _link_up(rx, tx)
    mission_pub = tx.declare_publisher(wire.mission_key(WORLD), congestion_control=BLOCK)
    state_pub = tx.declare_publisher(wire.state_key(WORLD, 1), congestion_control=BLOCK)
    frames = 200
    for n in range(frames):
        mission_pub.put(wire.encode_mission(SwarmMission(n + 1, 1, ()), 0.1 * n))
        state_pub.put(wire.encode_state(_state(1, 0.1 * n)))
    taken = _take_until(port, lambda got: len(_states(got)) >= frames)
    version = 0
    for kind, value in taken:
        if kind == "mission":
            version = value[1].version
        else:
            assert kind == "state"
            assert version >= round(value.t_s / 0.1) + 1, (value.t_s, version)


def test_a_state_of_this_frame_is_held_to_the_next_and_one_far_ahead_is_not(sessions):
    """What a member publishes at one frame is heard at the next; a stamp further ahead than
    HOLD_AHEAD_S is handed over at once, for the agent to judge."""
    rx, tx = sessions
    port = ZenohPort(rx, ME, WORLD)
    counter = Counter(rx, wire.state_key(WORLD))
    _link_up(rx, tx)
    pub = tx.declare_publisher(wire.state_key(WORLD, 1), congestion_control=BLOCK)
    pub.put(wire.encode_state(_state(1, 5.0)))  # this frame's
    pub.put(wire.encode_state(_state(1, 500.0)))  # far ahead
    counter.wait(2)
    now = _states(port.take(5.0, None, listening=False))
    assert [s.t_s for s in now] == [500.0]
    assert port.pending() == 1
    assert [s.t_s for s in _states(port.take(5.1, None, listening=False))] == [5.0]


@pytest.mark.parametrize("lockstep", [False, True])
def test_own_states_are_not_heard(sessions, lockstep):
    """This airship's own state, which its session also delivers to itself, is never handed over."""
    rx, _ = sessions
    port = ZenohPort(rx, ME, WORLD, lockstep_members=[ME, 1] if lockstep else None)
    counter = Counter(rx, wire.state_key(WORLD))
    port.publish(1.0, _state(ME, 1.0), None)
    counter.wait(1)
    assert port.take(LATER_S, None, listening=False) == []
    assert port.stats.malformed == 0


def test_a_member_not_near_is_heard_on_its_far_key_alone(sessions):
    """`set_near`: the state key of a member not near is not heard, its far key (the first state
    of every second) is. The port's session stops subscribing to it, so the sender's publisher
    has nobody to send to (Zenoh's matching status) and the port's process is sent nothing of
    it. (A lockstep port hears every state: `ZenohPort.publish`.)"""
    rx, tx = sessions
    port = ZenohPort(rx, ME, WORLD)
    port.set_near(frozenset({2}))
    _link_up(rx, tx)
    pubs = {(k, far): tx.declare_publisher((wire.far_key if far else wire.state_key)(WORLD, k),
                                           congestion_control=BLOCK)
            for k in (1, 2) for far in (False, True)}  # fmt: skip
    deadline = time.monotonic() + 10.0
    while pubs[(1, False)].matching_status.matching:
        assert time.monotonic() < deadline, "airship 1's state key is still subscribed"
        time.sleep(0.01)
    assert pubs[(2, False)].matching_status.matching and pubs[(1, True)].matching_status.matching
    for k in (1, 2):
        for i in range(10):  # one second at 10 Hz: the first on the far key
            pubs[(k, i == 0)].put(wire.encode_state(_state(k, 1.0 + i / 10)))
    heard = _take_until(port, lambda t: len(_states(t)) >= 11)
    by_sender = collections.Counter(s.sysid for s in _states(heard))
    assert by_sender == {1: 1, 2: 10}
    port.set_near(None)  # every member near again: airship 1's state key heard too
    _link_up(rx, tx)
    pubs[(1, False)].put(wire.encode_state(_state(1, 2.1)))
    assert [s.sysid for s in _states(_take_until(port, lambda t: len(_states(t)) >= 1))] == [1]
