"""docker/compose.yaml and compose.sites.yaml, which CI cannot run (no Docker engine): every
service's command is one the live entry points accept, its files are in the image, and every
endpoint it dials is a service that listens there (on a network the two share)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from airswarm.live import autopilot_mesh_options, build_parser

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text(encoding="utf-8"))
SERVICES = COMPOSE["services"]
SITES = yaml.safe_load((ROOT / "docker" / "compose.sites.yaml").read_text(encoding="utf-8"))
COPIED = {line.split()[1] for line in (ROOT / "docker" / "Dockerfile").read_text().splitlines()
          if line.startswith("COPY")}  # fmt: skip


def _args(name: str, services: dict = SERVICES):
    service = services[name]
    assert service["entrypoint"] == ["python", "-m", "airswarm.live"], name
    return build_parser().parse_args([str(v) for v in service["command"]])


@pytest.mark.parametrize(
    ("services", "name"),
    [(SERVICES, n) for n in sorted(SERVICES)] + [(SITES["services"], n) for n in sorted(SITES["services"])],
    ids=[n for n in sorted(SERVICES)] + [f"sites-{n}" for n in sorted(SITES["services"])],
)  # fmt: skip
def test_every_service_command_parses_and_its_scenario_is_in_the_image(services, name):
    args = _args(name, services)
    if getattr(args, "scenario", None):  # a router has none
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


def _dialled(endpoint: str, services: dict, networks: set[str]) -> str:
    """The service an endpoint names; it must listen on that port and share a network with the
    dialler."""
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    assert host in services, endpoint
    assert f"tcp/0.0.0.0:{port}" in _listens(host, services), endpoint
    assert networks & set(services[host]["networks"]), f"{endpoint}: no network in common"
    return host


def _listens(name: str, services: dict) -> list[str]:
    listen = _args(name, services).listen
    return [listen] if isinstance(listen, str) else list(listen or ())


def test_the_sites_layout_each_airship_a_client_of_its_own_sites_router():
    services = SITES["services"]
    assert set(SITES["networks"]) == {"backbone", "site-a", "site-b", "site-c"}
    airships = sorted((n for n in services if n.startswith("airship-")), key=lambda n: int(n[8:]))
    assert _args("world", services).airships == len(airships)
    routers = {n for n in services if _args(n, services).role == "router"}
    for name in airships:
        args, nets = _args(name, services), set(services[name]["networks"])
        assert args.sysid == int(name.split("-")[1])
        assert args.mode == "client" and args.swarm_connect is None  # one session: world and swarm
        assert len(nets) == 1 and next(iter(nets)).startswith("site-")  # on its site's network only
        router = _dialled(args.connect, services, nets)
        assert router == f"router-{next(iter(nets)).removeprefix('site-')}", (name, router)
        assert args.mavlink_host == "host.docker.internal"
        assert "host.docker.internal:host-gateway" in services[name]["extra_hosts"]
    dials_world = []
    for name in sorted(routers):
        nets = set(services[name]["networks"])
        assert "backbone" in nets, name
        for endpoint in _args(name, services).connect or ():
            target = _dialled(endpoint, services, nets)
            assert target in routers or target == "world", (name, endpoint)
            if target == "world":
                dials_world.append(name)
    # one router only is linked to the world: a peer linked to several routers that dial each other
    # has its messages delivered twice (docs/sites.md)
    assert dials_world == ["router-world"]
    site_routers = sorted(routers - {"router-world"})
    for i, name in enumerate(
        site_routers
    ):  # each dials the world's router and every earlier site's
        dialled = {_dialled(e, services, set(services[name]["networks"]))
                   for e in _args(name, services).connect}  # fmt: skip
        assert dialled == {"router-world", *site_routers[:i]}, (name, dialled)
