"""Process entry points of the live deployment: the world server and one autopilot.

    python -m airswarm.live world --airships 3 --listen tcp/127.0.0.1:7447 [--speedup 10] [--scenario F]
    python -m airswarm.live autopilot --sysid 1 --connect tcp/127.0.0.1:7447 [--scenario F]

Both stop cleanly on SIGINT or SIGTERM, closing their Zenoh session. The world prints one JSON status
line a second (of wall time) on stdout. Without a scenario the world is the embedded default: N
airships 60 m apart at 150 m, a 3 m/s wind from the west, moderate turbulence.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from airswarm.scenario import Scenario, ScenarioError, load_scenario

DEFAULT_WORLD_ID = "default"


def _default_world(n: int, seed: int):
    from sim_bridge.turbulence import TurbulenceSeverity, w20_for
    from sim_bridge.world import AirshipStart, WorldConfig

    starts = tuple(AirshipStart((0.0, 60.0 * k, -150.0), 0.0, 0.0) for k in range(n))
    return WorldConfig(starts=starts, mean_wind_ned_mps=(0.0, 3.0, 0.0),
                       w20_mps=w20_for(TurbulenceSeverity.MODERATE), seed=seed)  # fmt: skip


def _stop_on_signals(stop) -> None:
    def handler(signum, _frame):
        stop()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def _load(path: str | None) -> Scenario | None:
    if path is None:
        return None
    try:
        return load_scenario(path)
    except ScenarioError as e:
        print(f"airswarm: {e}", file=sys.stderr)
        raise SystemExit(2) from None


def world_main(args: argparse.Namespace) -> int:
    import zenoh

    from sim_bridge.lockstep import zenoh_peer_config
    from sim_bridge.world import World
    from sim_bridge.world_server import WorldServer, print_status

    scenario = _load(args.scenario)
    config = (
        scenario.world_config(args.seed)
        if scenario
        else _default_world(args.airships, args.seed or 0)
    )
    world = World(config)
    with zenoh.open(zenoh_peer_config([args.listen], [])) as session:
        server = WorldServer(world, session, args.world_id, args.speedup, args.control_rate_hz,
                             args.answer_timeout_s, status=print_status)  # fmt: skip
        _stop_on_signals(server.stop)
        server.run()
    return 0


def autopilot_main(args: argparse.Namespace) -> int:
    import zenoh

    from autopilot.core import Autopilot, FlightMode
    from autopilot.node import AutopilotNode
    from autopilot.params import AutopilotParams
    from autopilot.trim import load_trim_table
    from sim_bridge.lockstep import zenoh_peer_config
    from sim_bridge.noamay import noamay_params
    from sim_bridge.zenoh_config import build_config, peer_options

    scenario = _load(args.scenario)
    params = noamay_params()
    ap_params = AutopilotParams.from_values(dict(scenario.autopilot_params)) if scenario else None
    autopilot = Autopilot(params, load_trim_table(params), ap_params)
    if scenario and scenario.mission:
        autopilot.set_mission(scenario.mission)
        spec = next((a for a in scenario.airships if a.sysid == args.sysid), None)
        if spec is not None and spec.mode == "mission":
            autopilot.set_mode(FlightMode.MISSION)
    from autopilot.mavlink.endpoint import MavlinkEndpoint, signing_key
    from autopilot.mavlink.geo import Home

    home = Home(*(args.home if args.home else scenario_home(scenario)))
    endpoint = MavlinkEndpoint(
        args.sysid,
        home,
        api_port=args.api_port,
        gcs_port=args.gcs_port or None,
        params_path=args.params_file,
        tlog_path=args.tlog,
        tcp_port=args.tcp_port,
        signing=signing_key(args.signing_key) if args.signing_key else None,
    )
    autopilot.set_params(endpoint.param_store.params)  # the values a previous run saved
    if scenario and scenario.mission:
        endpoint.missions.load_mission(scenario.mission)
    if args.controller == "none":
        config = zenoh_peer_config(["tcp/127.0.0.1:0"], [args.connect])
    else:  # the swarm's short lease: a frozen agent or a cut link is noticed within about 1.5 s
        config = build_config(peer_options(["tcp/127.0.0.1:0"], [args.connect]))
    with zenoh.open(config) as session:
        swarm = _swarm_node(args, session, autopilot) if args.controller != "none" else None
        node = AutopilotNode(
            autopilot, session, args.sysid, args.world_id, mavlink=endpoint, swarm=swarm
        )
        _stop_on_signals(node.stop)
        worker = threading.Thread(target=node.run, name=f"autopilot-{args.sysid}", daemon=True)
        worker.start()
        while worker.is_alive():
            worker.join(0.2)
        if swarm is not None:
            swarm.close()
    endpoint.close()
    return 0


def _swarm_node(args: argparse.Namespace, session, autopilot):
    import numpy as np

    from swarm.agent import AgentConfig, SwarmAgent, SwarmController
    from swarm.mesh import SwarmNode

    config = AgentConfig.from_params(SwarmController(args.controller), autopilot.params)
    agent = SwarmAgent(args.sysid, config, np.random.default_rng([args.seed or 0, args.sysid]))
    return SwarmNode(session, agent, args.world_id, log_path=args.swarm_log)


def scenario_home(scenario: Scenario | None) -> tuple[float, float, float]:
    if scenario is None:
        return (-22.8184, -47.0647, 600.0)  # DESIGN.md's default home, near Campinas
    h = scenario.home
    return (h.lat_deg, h.lon_deg, h.alt_amsl_m)


def parse_home(text: str) -> tuple[float, float, float]:
    """LAT,LON,ALT_AMSL in degrees and metres, checked."""
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"home must be LAT,LON,ALT_AMSL, got {text!r}") from None
    if not (-89.0 <= lat <= 89.0 and -180.0 <= lon <= 180.0 and -400.0 <= alt <= 9000.0):
        raise argparse.ArgumentTypeError(
            f"home {text!r} is out of range (|lat| <= 89, |lon| <= 180)"
        )
    return lat, lon, alt


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m airswarm.live")
    sub = parser.add_subparsers(dest="role", required=True)
    w = sub.add_parser("world", help="the world server")
    w.add_argument("--airships", type=int, default=3)
    w.add_argument("--scenario", default=None)
    w.add_argument("--seed", type=int, default=None)
    w.add_argument("--speedup", type=float, default=1.0)
    w.add_argument("--control-rate-hz", type=float, default=10.0)
    w.add_argument("--answer-timeout-s", type=float, default=0.5)
    w.add_argument("--listen", default="tcp/127.0.0.1:7447")
    w.add_argument("--world-id", default=DEFAULT_WORLD_ID)
    w.set_defaults(func=world_main)
    a = sub.add_parser("autopilot", help="one airship's autopilot")
    a.add_argument("--sysid", type=int, required=True)
    a.add_argument("--scenario", default=None)
    a.add_argument("--connect", default="tcp/127.0.0.1:7447")
    a.add_argument("--world-id", default=DEFAULT_WORLD_ID)
    a.add_argument(
        "--api-port", type=int, default=None, help="MAVLink API port (default 14540 + sysid - 1)"
    )
    a.add_argument("--gcs-port", type=int, default=14550, help="MAVLink GCS port (0: none)")
    a.add_argument("--params-file", default=None, help="JSON file the parameters persist in")
    a.add_argument("--tlog", default=None, help="telemetry log (.tlog) of the API link")
    a.add_argument("--tcp-port", type=int, default=None, help="also serve MAVLink on this TCP port")
    a.add_argument(
        "--signing-key",
        default=None,
        help="MAVLink 2 signing passphrase (SHA-256 key, as MAVProxy)",
    )
    a.add_argument(
        "--home", type=parse_home, default=None, help="LAT,LON,ALT_AMSL (default: the scenario's)"
    )
    a.add_argument("--controller", choices=("none", "formation", "boids", "rpso"), default="none",
                   help="swarm controller of this airship's agent (none: no swarm agent)")  # fmt: skip
    a.add_argument(
        "--seed", type=int, default=None, help="seed of the agent's random numbers (RPSO)"
    )
    a.add_argument("--swarm-log", default=None, help="CSV log of the swarm agent's view")
    a.set_defaults(func=autopilot_main)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
