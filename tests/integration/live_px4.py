"""One live airship for ground-tool tests: a world process and one autopilot process (sysid 1) on
loopback, MAVLink on a free UDP API port, run at a speed-up so that flights are short. Both
processes are stopped when the context ends, also when the test fails; their stderr goes to files
in the test's directory (``logs()`` gives the tails, for assertion messages)."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from autopilot.mavlink.geo import Home, geodetic_to_ned, ned_to_geodetic
from tests.ports import free_port

ROOT = Path(__file__).resolve().parents[2]
HOME = (-22.8184, -47.0647, 600.0)  # the default world's home (docs/contracts.md)
START_HEIGHT_M = 150.0  # the default world starts its airships 150 m above home


@dataclass
class LiveAirship:
    api_port: int
    procs: list[subprocess.Popen]
    log_dir: Path

    def logs(self, lines: int = 15) -> str:
        out = []
        for path in sorted(self.log_dir.glob("*.stderr")):
            tail = path.read_text(errors="replace").splitlines()[-lines:]
            out.append(f"--- {path.name}\n" + "\n".join(tail))
        return "\n".join(out)

    def alive(self) -> bool:
        return all(p.poll() is None for p in self.procs)


@contextlib.contextmanager
def live_airship(log_dir: Path, speedup: float, *autopilot_args: str) -> Iterator[LiveAirship]:
    world_port, api_port = free_port(), free_port(socket.SOCK_DGRAM)
    py = sys.executable
    world = [py, "-m", "airswarm.live", "world", "--airships", "1", "--speedup", str(speedup),
             "--listen", f"tcp/127.0.0.1:{world_port}",
             "--wait-for-autopilots-s", "120"]  # frame 0 waits: a slow start loses no altitude  # fmt: skip
    autopilot = [py, "-m", "airswarm.live", "autopilot", "--sysid", "1", "--connect",
                 f"tcp/127.0.0.1:{world_port}", "--api-port", str(api_port), "--gcs-port", "0",
                 *autopilot_args]  # fmt: skip
    procs: list[subprocess.Popen] = []
    try:
        for name, argv in (("world", world), ("autopilot", autopilot)):
            with open(log_dir / f"{name}.stderr", "wb") as err:
                procs.append(
                    subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err)
                )
        yield LiveAirship(api_port, procs, log_dir)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


def ne_of(lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """North and east metres from HOME."""
    north, east, _ = geodetic_to_ned(lat_deg, lon_deg, HOME[2], Home(*HOME))
    return north, east


def lat_lon_of(north_m: float, east_m: float) -> tuple[float, float]:
    """Latitude and longitude of a point north and east of HOME."""
    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, Home(*HOME))
    return lat, lon


async def first(stream, predicate, what: str, timeout_s: float = 30.0):
    """The first item of an async ``stream`` that satisfies ``predicate`` (a wall-clock guard)."""
    import asyncio

    async def look():
        async for item in stream:
            if predicate(item):
                return item
        raise AssertionError(f"stream ended before {what}")

    try:
        return await asyncio.wait_for(look(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"no {what} within {timeout_s} s") from None


@contextlib.asynccontextmanager
async def mavsdk_system(api_port: int):
    """MAVSDK 4.x as a ground station, connected to the airship; yields its System."""
    from mavsdk.asyncio import Configuration, Mavsdk
    from mavsdk.component_type import ComponentType

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://0.0.0.0:{api_port}")
        yield await sdk.first_autopilot(timeout_s=60.0)
