"""``airswarm up``: the world, N autopilot processes and the mesh, until SIGINT or SIGTERM.

Every child is started here and stopped here: on a signal, on the world's exit, and when this
process is killed it takes its children with it at the next chance (they are also in its process
group, so Ctrl-C at a terminal reaches them directly). An autopilot that crashes leaves its airship
uncontrolled in the world, as a real one would; the rest fly on.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from airswarm.live import MESH_CONFIG_HELP, parse_home
from autopilot.mavlink.endpoint import API_BASE_PORT, GCS_PORT
from sim_bridge.zenoh_config import (
    WORLD_NODE,
    MeshConfigError,
    endpoint_protocol,
    load_mesh_security,
)

STOP_TIMEOUT_S = 10.0


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_up(args) -> int:
    scenario_args = ["--scenario", args.scenario] if args.scenario else []
    proto = "tcp"
    mesh_args = []
    if args.mesh_config:  # checked here once, so a bad file stops before anything starts
        try:
            proto = endpoint_protocol(load_mesh_security(args.mesh_config, WORLD_NODE))
        except MeshConfigError as e:
            print(f"airswarm up: {e}", file=sys.stderr)
            return 2
        mesh_args = ["--mesh-config", str(Path(args.mesh_config).absolute())]
    if args.swarm_port is not None and args.controller == "none":
        print("airswarm up: --swarm-port needs a swarm --controller", file=sys.stderr)
        return 2
    world_port = args.world_port or free_tcp_port()
    endpoint = f"{proto}/127.0.0.1:{world_port}"
    swarm_seed = None  # the swarm's own sessions (radios): airship 1 listens here, the rest dial it
    if args.swarm_port is not None:
        swarm_seed = f"{proto}/127.0.0.1:{args.swarm_port or free_tcp_port()}"
    state_dir = Path(args.state_dir)
    state_dir.mkdir(parents=True, exist_ok=True)
    python = sys.executable
    children: list[tuple[str, subprocess.Popen]] = []
    stop = threading.Event()

    def on_signal(signum, _frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        world = subprocess.Popen(
            [python, "-m", "airswarm.live", "world", "--airships", str(args.airships), "--listen", endpoint,
             "--speedup", str(args.speedup), *scenario_args, *mesh_args],
            stdout=subprocess.DEVNULL if args.json else None,
        )  # fmt: skip
        children.append(("world", world))
        for k in range(1, args.airships + 1):
            api_port = args.api_base_port + k - 1
            cmd = [python, "-m", "airswarm.live", "autopilot", "--sysid", str(k), "--connect", endpoint,
                   "--api-port", str(api_port), "--gcs-port", str(args.gcs_port),
                   "--params-file", str(state_dir / f"params_{k}.json"), "--tlog", str(state_dir / f"airship_{k}.tlog"),
                   "--controller", args.controller, "--swarm-log", str(state_dir / f"swarm_{k}.csv"),
                   *scenario_args, *mesh_args]  # fmt: skip
            if swarm_seed is not None and k == 1:
                cmd += ["--swarm-listen", swarm_seed]
            elif swarm_seed is not None:
                cmd += ["--swarm-listen", f"{proto}/127.0.0.1:0", "--swarm-connect", swarm_seed]
            if args.home:
                cmd += ["--home", ",".join(str(v) for v in args.home)]
            if args.tcp_base_port:
                cmd += ["--tcp-port", str(args.tcp_base_port + 10 * (k - 1))]
            if args.signing_key:
                cmd += ["--signing-key", args.signing_key]
            if args.mavlink_host:
                cmd += ["--mavlink-host", args.mavlink_host]
            p = subprocess.Popen(cmd)
            children.append((f"autopilot {k}", p))
            line = {"sysid": k, "pid": p.pid, "mavlink": f"udpin://0.0.0.0:{api_port}"}
            if args.tcp_base_port:
                line["mavlink_tcp"] = f"tcpout://127.0.0.1:{args.tcp_base_port + 10 * (k - 1)}"
            if args.json:
                print(json.dumps(line), flush=True)
            else:
                print(f"airship {k}: pid {p.pid}, MAVLink {line['mavlink']} (QGroundControl: udp {args.gcs_port})",
                      flush=True)  # fmt: skip
        reported: set[str] = set()
        while not stop.is_set():
            if world.poll() is not None:
                print(
                    f"airswarm up: the world exited ({world.returncode}); stopping", file=sys.stderr
                )
                return 1
            for name, p in children[1:]:
                if p.poll() is not None and name not in reported:
                    reported.add(name)
                    print(f"airswarm up: {name} exited ({p.returncode}); its airship is uncontrolled",
                          file=sys.stderr)  # fmt: skip
            stop.wait(0.2)
        return 0
    finally:
        stop_processes([p for _, p in children])


def stop_processes(processes, timeout_s: float = STOP_TIMEOUT_S) -> None:
    """SIGTERM every process still running, then SIGKILL whichever has not exited in time."""
    for p in processes:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    for p in processes:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def add_parser(sub) -> None:
    up = sub.add_parser(
        "up", help="start the world and one autopilot process per airship, until Ctrl-C"
    )
    up.add_argument("scenario", nargs="?", default=None, help="scenario file (optional)")
    up.add_argument("--airships", type=int, default=3)
    up.add_argument("--controller", choices=("formation", "boids", "rpso", "none"), default="formation",
                    help="the swarm controller every airship's agent runs (none: no swarm layer)")  # fmt: skip
    up.add_argument("--speedup", type=float, default=1.0)
    up.add_argument("--home", type=parse_home, default=None, help="LAT,LON,ALT_AMSL")
    up.add_argument("--json", action="store_true", help="one JSON line per airship once it is up")
    up.add_argument("--api-base-port", type=int, default=API_BASE_PORT)
    up.add_argument("--gcs-port", type=int, default=GCS_PORT)
    up.add_argument(
        "--mavlink-host", default=None, metavar="ADDRESS",
        help="the ground station's machine, if not this one (its API and GCS ports get MAVLink)",
    )  # fmt: skip
    up.add_argument(
        "--tcp-base-port", type=int, default=5760,
        help="airship k also serves MAVLink on TCP base + 10 (k - 1), like ArduPilot SITL; 0: none",
    )  # fmt: skip
    up.add_argument(
        "--world-port", type=int, default=0, help="the world's Zenoh port (0: any free one)"
    )
    up.add_argument(
        "--signing-key",
        default=None,
        help="MAVLink 2 signing passphrase: unsigned commands refused",
    )
    up.add_argument(
        "--swarm-port", type=int, default=None,
        help="give the swarm mesh its own Zenoh sessions, apart from the world link (each airship's "
             "radio), seeded at this port (0: any free one); default: one session for both",
    )  # fmt: skip
    up.add_argument("--mesh-config", default=None, help=MESH_CONFIG_HELP)
    up.add_argument(
        "--state-dir", default="out/state", help="where each airship keeps its parameters"
    )
    up.set_defaults(func=run_up)
