"""The swarm mesh: state latency among 20 agents, and how soon a killed agent is missed.

``mesh_latency_p99_ms_n20``: 20 Zenoh peer sessions on loopback (one process, so one clock; each
its own session and links, as 20 agents have), each publishing a 100-byte member state at 10 Hz on
its own key at its own phase and subscribing to everyone's; the figure is the 99th percentile of the one-way time
from ``put`` to the subscriber's callback over every pair. ``loss_detect_ms_kill``: an agent process
holding a liveliness token is SIGKILLed; the figure is the median time from the kill to the
liveliness DELETE at an observer, over a few kills.
"""

from __future__ import annotations

import json
import signal
import struct
import subprocess
import sys
import threading
import time

import numpy as np

from airswarm.up import free_tcp_port
from swarm import wire
from swarm.mesh_config import build_config, peer_options
from swarm.types import MemberState

WORLD = "bench"
_AGENT = """
import sys, time, zenoh
from airswarm.up import free_tcp_port
from swarm.mesh_config import build_config, peer_options
with zenoh.open(build_config(peer_options(["tcp/127.0.0.1:0"], [sys.argv[1]]))) as s:
    token = s.liveliness().declare_token(sys.argv[2])
    print("up", flush=True)
    time.sleep(600)
"""


def mesh_latency_p99_ms(n: int = 20, seconds: float = 3.0) -> float:
    import zenoh

    seed_ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    sessions = [zenoh.open(build_config(peer_options([seed_ep], [])))]
    for _ in range(n - 1):
        sessions.append(zenoh.open(build_config(peer_options(["tcp/127.0.0.1:0"], [seed_ep]))))
    lock = threading.Lock()
    samples: list[float] = []
    stamp = struct.Struct("<d")

    def on_state(sample) -> None:
        now = time.perf_counter()
        payload = bytes(sample.payload.to_bytes())
        sent = stamp.unpack_from(payload, len(payload) - 8)[0]  # best_fitness carries the send time
        with lock:
            samples.append(now - sent)

    try:
        subs = [s.declare_subscriber(wire.state_key(WORLD), on_state) for s in sessions]
        pubs = [s.declare_publisher(wire.state_key(WORLD, k + 1)) for k, s in enumerate(sessions)]
        time.sleep(2.0)  # the mesh settles (gossip, links)
        with lock:
            samples.clear()
        # each agent publishes at 10 Hz at its own phase, as independent control loops do
        period = 0.1 / n
        start = time.perf_counter()
        for tick in range(round(seconds / period)):
            k = tick % n
            delay = start + tick * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            s = MemberState(k + 1, 0.0, (0.0, 0.0, -100.0), (1.0, 0.0, 0.0), 0.0,
                            best_fitness=time.perf_counter())  # fmt: skip
            pubs[k].put(wire.encode_state(s))
        time.sleep(0.3)
        del subs
        with lock:
            lat = np.array(samples)
    finally:
        for s in sessions:
            s.close()
    return float(np.percentile(lat, 99) * 1000.0) if lat.size else float("nan")


def loss_detect_ms_kill(kills: int = 3) -> float:
    import zenoh

    times = []
    seed = f"tcp/127.0.0.1:{free_tcp_port()}"
    with zenoh.open(build_config(peer_options([seed], []))) as observer:
        gone = threading.Event()

        def on_token(sample) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                gone.set()

        _sub = observer.liveliness().declare_subscriber(wire.alive_key(WORLD), on_token)
        for k in range(kills):
            gone.clear()
            agent = subprocess.Popen([sys.executable, "-c", _AGENT, seed, wire.alive_key(WORLD, k + 1)],
                                     stdout=subprocess.PIPE, text=True)  # fmt: skip
            try:
                assert agent.stdout.readline().strip() == "up"
                time.sleep(1.0)
                t0 = time.perf_counter()
                agent.send_signal(signal.SIGKILL)
                if gone.wait(5.0):
                    times.append(time.perf_counter() - t0)
            finally:
                agent.kill()
                agent.wait()
    return float(np.median(times) * 1000.0) if times else float("nan")


def figures(quick: bool = False) -> dict[str, float]:
    return {
        "mesh_latency_p99_ms_n20": mesh_latency_p99_ms(20, 1.5 if quick else 3.0),
        "loss_detect_ms_kill": loss_detect_ms_kill(2 if quick else 3),
    }


if __name__ == "__main__":
    print(json.dumps(figures(quick="--quick" in sys.argv)))
