"""Free loopback ports for the tests: the one helper every test and test helper asks.

A port is free when the kernel hands it out for a bind to port 0; it is released again at once, so
another process may take it before the test binds it. On a machine shared by parallel runs that is
rare and shows as a clear bind error, never as a test that passes wrongly.
"""

from __future__ import annotations

import socket


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A free port on 127.0.0.1 for a TCP (default) or UDP (``socket.SOCK_DGRAM``) socket."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_udp_range(n: int, start: int = 20000, stop: int = 60000, step: int = 97) -> int:
    """The first port of ``n`` consecutive free UDP ports (API ports are base + sysid - 1)."""
    for base in range(start, stop - n, step):
        socks = []
        try:
            for k in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError(f"no {n} consecutive free UDP ports in [{start}, {stop})")
