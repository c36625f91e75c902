"""Free loopback ports for the tests: the one helper every test and test helper asks.

A port is free when the kernel hands it out for a bind to port 0; it is released again at once, so
another process may take it before the test binds it. On a machine shared by parallel runs that is
rare and shows as a clear bind error, never as a test that passes wrongly. A range is looked for
from a random place, so that two test workers asking at once are not handed the same one (a fleet
binds its ports seconds after asking: the first free range is the same to both until then).
"""

from __future__ import annotations

import random
import socket

from airswarm.live import API_LOCAL_OFFSET


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A free port on 127.0.0.1 for a TCP (default) or UDP (``socket.SOCK_DGRAM``) socket."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_udp_range(n: int, start: int = 20000, stop: int = 60000, step: int = 97,
                   offsets: tuple[int, ...] = (0, API_LOCAL_OFFSET)) -> int:  # fmt: skip
    """The first port of ``n`` consecutive free UDP ports (API ports are base + sysid - 1) whose
    twins at each of ``offsets`` are free too: by default the autopilots' own ends of their API
    links, which the live autopilot binds at API port + 40 (PX4's 14580 + k - 1)."""
    bases = range(start, stop - n - max(offsets), step)
    first = random.SystemRandom().randrange(len(bases))
    for base in (bases[(first + j) % len(bases)] for j in range(len(bases))):
        socks = []
        try:
            # a set: past 40 airships the API ports and the autopilots' ends overlap
            for port in sorted({base + off + k for off in offsets for k in range(n)}):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError(f"no {n} consecutive free UDP ports in [{start}, {stop})")
