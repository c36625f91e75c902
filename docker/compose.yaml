# The live swarm in containers, each process with its own address on the compose network, as on
# many machines: the world, three autopilots (formation) and their swarm radios meshing as Zenoh
# peers, and MAVLink sent to the Docker host, where QGroundControl (UDP 14550) and MAVSDK
# (udpin://0.0.0.0:14540+k-1) listen as for PX4's SITL.
#
#   docker compose -f docker/compose.yaml up --build       # from the repository root
#   python -m gcs_scripts.fly_mission --airships 3 --plan scenarios/paper_waypoints.plan  # on the host
#
# The scenario is the main job's (scenarios/paper/formation_waypoint.toml, in the image). Every
# command here is one that tests/integration/test_swarm_routers.py and test_swarm_partition.py run
# in network namespaces; this file itself is not run in CI (no Docker engine there).
x-airship: &airship
  build: {context: .., dockerfile: docker/Dockerfile}
  entrypoint: ["python", "-m", "airswarm.live"]
  depends_on: [world]
  extra_hosts: ["host.docker.internal:host-gateway"]  # the Docker host, where the ground tools are
  stop_signal: SIGTERM

services:
  world:
    build: {context: .., dockerfile: docker/Dockerfile}
    entrypoint: ["python", "-m", "airswarm.live"]
    command: [world, --airships, "3", --listen, "tcp/0.0.0.0:7447", --speedup, "1",
              --scenario, scenarios/paper/formation_waypoint.toml]
  airship-1:
    <<: *airship
    command: [autopilot, --sysid, "1", --connect, "tcp/world:7447", --controller, formation,
              --scenario, scenarios/paper/formation_waypoint.toml, --mavlink-host, host.docker.internal,
              --swarm-listen, "tcp/0.0.0.0:7450"]
  airship-2:
    <<: *airship
    command: [autopilot, --sysid, "2", --connect, "tcp/world:7447", --controller, formation,
              --scenario, scenarios/paper/formation_waypoint.toml, --mavlink-host, host.docker.internal,
              --swarm-listen, "tcp/0.0.0.0:7450", --swarm-connect, "tcp/airship-1:7450"]
  airship-3:
    <<: *airship
    command: [autopilot, --sysid, "3", --connect, "tcp/world:7447", --controller, formation,
              --scenario, scenarios/paper/formation_waypoint.toml, --mavlink-host, host.docker.internal,
              --swarm-listen, "tcp/0.0.0.0:7450", --swarm-connect, "tcp/airship-1:7450",
              --swarm-connect, "tcp/airship-2:7450"]
