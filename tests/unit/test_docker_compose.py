"""docker/compose.yaml, which CI cannot run (no Docker engine): every service's command is one the
live entry points accept, its files are in the image, and every endpoint it dials is a service."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from airswarm.live import autopilot_mesh_options, build_parser

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text(encoding="utf-8"))
SERVICES = COMPOSE["services"]
COPIED = {line.split()[1] for line in (ROOT / "docker" / "Dockerfile").read_text().splitlines()
          if line.startswith("COPY")}  # fmt: skip


def _args(name: str):
    service = SERVICES[name]
    assert service["entrypoint"] == ["python", "-m", "airswarm.live"], name
    return build_parser().parse_args([str(v) for v in service["command"]])


@pytest.mark.parametrize("name", sorted(SERVICES))
def test_every_service_command_parses_and_its_scenario_is_in_the_image(name):
    args = _args(name)
    if args.scenario:
        assert (ROOT / args.scenario).is_file()
        assert args.scenario.split("/")[0] in COPIED


def test_the_autopilots_dial_services_that_listen_and_send_mavlink_to_the_docker_host():
    world = _args("world")
    assert world.listen.startswith("tcp/0.0.0.0:")
    world_port = world.listen.rsplit(":", 1)[1]
    airships = [n for n in SERVICES if n.startswith("airship-")]
    assert world.airships == len(airships)
    for name in airships:
        args = _args(name)
        assert args.sysid == int(name.split("-")[1])
        assert args.connect == f"tcp/world:{world_port}"
        assert args.mavlink_host == "host.docker.internal"
        assert "host.docker.internal:host-gateway" in SERVICES[name]["extra_hosts"]
        _, radio = autopilot_mesh_options(args)
        assert radio is not None  # the radio apart from the world link, as on a real airship
        for endpoint in args.swarm_connect or ():
            host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
            assert host in SERVICES and f"tcp/0.0.0.0:{port}" in _args(host).swarm_listen
