"""What hearing the swarm costs an autopilot process: CPU per member state received.

Two Zenoh peer sessions in this process on loopback: one plays the other members (a liveliness
token and a state publisher each, publishing real encoded states, every member once a frame), the
other carries one airship's `SwarmNode` on a `ZenohPort`. Each frame the members publish, and after
a short pause the node delivers that frame's states to its agent, as the control thread does.

Figures, in microseconds of CPU per state message (``time.process_time`` counts every thread of the
process, Zenoh's included; ``time.thread_time`` the control thread alone):

* ``rx_us``: the whole process while the node hears, less the same run with a subscriber whose
  callback does nothing (publishing, the transport and Zenoh's own work are that baseline);
* ``control_us``: the control thread's share (`SwarmAgent.advance_clock` and `SwarmNode.deliver`,
  which takes the port's messages);
* ``decode_us``: `wire.decode_state` alone on a good payload.

``--pieces`` instead times the receive path's parts in the thread each runs on: the port's
decoding of each state it drains from its ring (``receive_us``, `_state_of`; a port's `_on_state`
callback where it has no ring, as before the ring channels), and take() with `SwarmNode.deliver`
less that decoding (``deliver_us``), with a
backlog of frames taken at once; the least (and the median) of 7 batches.

Run with ``python -m bench.mesh_rx [--frames N] [--members N] [--repeat N] [--pieces]``; the
machine's other load shows in the figures, so the least of a few repeats is printed.
"""

from __future__ import annotations

import argparse
import json
import time

from airswarm.up import free_tcp_port
from swarm import wire
from swarm.agent import AgentConfig, SwarmAgent
from swarm.mesh import SwarmNode
from swarm.mesh_config import peer_config_with_zenoh_timing
from swarm.types import MemberState

WORLD = "bench-rx"
DT_S = 0.1  # a control frame (sim seconds)
SETTLE_S = 0.01  # wall pause after a frame's puts, for them to arrive before the node takes them


def _payloads(members: list[int], frames: int) -> list[list[bytes]]:
    """Every frame's states: member k flies north at 2 m/s on its own line (plausible to the agent)."""
    out = []
    for f in range(frames):
        t = DT_S * (f + 1)
        out.append(
            [wire.encode_state(MemberState(k, t, (2.0 * t, 40.0 * k, -150.0), (2.0, 0.0, 0.0), 0.0))
             for k in members]
        )  # fmt: skip
    return out


def hear(members: int = 99, frames: int = 300, mode: str = "port") -> dict[str, float]:
    """One run; CPU microseconds per state message (see the module docstring).

    ``mode``: "port", the node on a `ZenohPort`; "callback", a subscriber whose callback only
    counts; "ring", a subscriber on a ring channel emptied each frame and the samples dropped.
    """
    import zenoh

    seed = f"tcp/127.0.0.1:{free_tcp_port()}"
    ids = list(range(1, members + 1))
    rx_sysid = members + 1
    payloads = _payloads(ids, frames)
    with (
        zenoh.open(peer_config_with_zenoh_timing([seed], [])) as rx,
        zenoh.open(peer_config_with_zenoh_timing(["tcp/127.0.0.1:0"], [seed])) as tx,
    ):
        agent = SwarmAgent(rx_sysid, AgentConfig())
        with_port = mode == "port"
        heard = []
        if with_port:
            node = SwarmNode.on_zenoh(rx, agent, WORLD)
        elif mode == "callback":
            sub = rx.declare_subscriber(wire.state_key(WORLD), lambda s: heard.append(1))  # noqa: F841
        else:
            ring = rx.declare_subscriber(wire.state_key(WORLD), zenoh.handlers.RingChannel(4096))
        tokens = [tx.liveliness().declare_token(wire.alive_key(WORLD, k)) for k in ids]  # noqa: F841
        pubs = [tx.declare_publisher(wire.state_key(WORLD, k)) for k in ids]
        deadline = time.monotonic() + 10.0
        while with_port and len(agent.members) < members:
            assert time.monotonic() < deadline, "the members' tokens did not arrive"
            node.deliver(0.0)
            time.sleep(0.01)
        time.sleep(0.5)  # the links settle
        control = 0.0
        p0 = time.process_time()
        for f in range(frames):
            for pub, payload in zip(pubs, payloads[f], strict=True):
                pub.put(payload)
            time.sleep(SETTLE_S)
            now = DT_S * (f + 2)
            c0 = time.thread_time()
            if with_port:
                agent.advance_clock(now)
                node.deliver(now)
            elif mode == "ring":
                while ring.try_recv() is not None:
                    heard.append(1)
            control += time.thread_time() - c0
        total = time.process_time() - p0
        n = members * frames
        out = {"total_us": 1e6 * total / n, "control_us": 1e6 * control / n}
        if with_port:
            out["states_taken"] = agent.stats.states / n
            out["malformed"] = node.stats.malformed
        else:
            out["heard"] = len(heard) / n
        return out


def decode_us(count: int = 50_000) -> float:
    payload = wire.encode_state(MemberState(7, 12.5, (100.0, -20.0, -150.0), (5.0, 1.0, 0.0), 0.3))
    decode = wire.decode_state
    t0 = time.process_time()
    for _ in range(count):
        decode(payload, 7, 5000.0)
    return 1e6 * (time.process_time() - t0) / count


def pieces(members: int = 99, frames: int = 20, batches: int = 7) -> dict[str, float]:
    """CPU microseconds per state of the receive path's parts (see the module docstring)."""
    import threading

    import zenoh

    from swarm.mesh import ZenohPort

    name = "_state_of" if hasattr(ZenohPort, "_state_of") else "_on_state"
    spent = [0.0]
    lock = threading.Lock()
    original = getattr(ZenohPort, name)

    def timed(*args):
        c0 = time.thread_time()
        out = original(*args)
        with lock:
            spent[0] += time.thread_time() - c0
        return out

    seed = f"tcp/127.0.0.1:{free_tcp_port()}"
    ids = list(range(1, members + 1))
    receive, deliver = [], []
    setattr(ZenohPort, name, timed)
    try:
        with (
            zenoh.open(peer_config_with_zenoh_timing([seed], [])) as rx,
            zenoh.open(peer_config_with_zenoh_timing(["tcp/127.0.0.1:0"], [seed])) as tx,
        ):
            tokens = [tx.liveliness().declare_token(wire.alive_key(WORLD, k)) for k in ids]  # noqa: F841
            pubs = [tx.declare_publisher(wire.state_key(WORLD, k)) for k in ids]
            agent = SwarmAgent(members + 1, AgentConfig())
            node = SwarmNode.on_zenoh(rx, agent, WORLD)
            deadline = time.monotonic() + 10.0
            while len(agent.members) < members:
                assert time.monotonic() < deadline, "the members' tokens did not arrive"
                node.deliver(0.0)
                time.sleep(0.01)
            time.sleep(0.3)
            for b in range(batches):
                spent[0] = 0.0
                for frame in _payloads(ids, frames * (b + 1))[frames * b :]:
                    for pub, payload in zip(pubs, frame, strict=True):
                        pub.put(payload)
                time.sleep(1.0)  # the backlog arrives
                before = agent.stats.states
                c0 = time.thread_time()
                now = DT_S * (frames * (b + 1) + 1)
                agent.advance_clock(now)
                node.deliver(now)
                c1 = time.thread_time()
                n = agent.stats.states - before
                assert n == members * frames, (n, agent.stats)
                receive.append(1e6 * spent[0] / n)
                in_deliver = spent[0] if name == "_state_of" else 0.0
                deliver.append(1e6 * (c1 - c0 - in_deliver) / n)
    finally:
        setattr(ZenohPort, name, original)
    return {"timed": name, "receive_us": round(min(receive), 2),
            "receive_median_us": round(sorted(receive)[len(receive) // 2], 2),
            "deliver_us": round(min(deliver), 2),
            "deliver_median_us": round(sorted(deliver)[len(deliver) // 2], 2),
            "receive_all": [round(x, 2) for x in receive],
            "deliver_all": [round(x, 2) for x in deliver]}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=99)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pieces", action="store_true", help="time the receive path's parts")
    a = ap.parse_args()
    if a.pieces:
        print(json.dumps(pieces(a.members)))
        return
    runs, bases, rings = [], [], []
    for _ in range(a.repeat):
        bases.append(hear(a.members, a.frames, "callback"))
        rings.append(hear(a.members, a.frames, "ring"))
        runs.append(hear(a.members, a.frames, "port"))
    base = min(b["total_us"] for b in bases)
    best = min(runs, key=lambda r: r["total_us"])
    print(json.dumps({
        "baseline_us": round(base, 2),
        "ring_floor_us": round(min(r["total_us"] for r in rings), 2),
        "total_us": round(best["total_us"], 2),
        "rx_us": round(best["total_us"] - base, 2),
        "control_us": round(min(r["control_us"] for r in runs), 2),
        "decode_us": round(min(decode_us() for _ in range(a.repeat)), 3),
        "states_taken": round(best["states_taken"], 4),
        "malformed": best["malformed"],
        "runs": runs,
        "baselines": bases,
        "rings": rings,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
