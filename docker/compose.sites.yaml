# The sites layout of `airswarm sites` (docs/sites.md) in containers: each compose network is one
# namespace of that command, i.e. one machine's network. The backbone network holds the world, the
# world's own router and one leg of each site's router; site network X holds router X and its
# airships, every autopilot a Zenoh client of its own site's router and of nothing else. Router B
# dials the world's router and router A, router C dials the world's router, A and B; MAVLink goes
# to the Docker host, where the ground tools listen as for PX4's SITL:
#
#   docker compose -f docker/compose.sites.yaml up --build        # from the repository root
#   python -m gcs_scripts.fly_mission --plan scenarios/paper_waypoints.plan \
#       --airship 1 --airship 3 --airship 5                       # on the host: one a site
#
# Two airships a site, three sites; add an airship by copying one of its site's services with the
# next --sysid and raising the world's --airships. Not run in CI (no Docker engine there):
# tests/unit/test_docker_compose.py checks every command and that each endpoint dialled is a
# service listening on a network the two share; tests/integration/test_swarm_sites.py flies the
# same layout in network namespaces.
x-live: &live
  build: {context: .., dockerfile: docker/Dockerfile}
  entrypoint: ["python", "-m", "airswarm.live"]
  stop_signal: SIGTERM
x-airship: &airship
  <<: *live
  extra_hosts: ["host.docker.internal:host-gateway"]  # the Docker host, where the ground tools are

networks:
  backbone: {}
  site-a: {}
  site-b: {}
  site-c: {}

services:
  world:
    <<: *live
    networks: [backbone]
    command: [world, --airships, "6", --listen, "tcp/0.0.0.0:7447", --speedup, "1"]
  router-world:  # the world's own router: the world is linked to one router only
    <<: *live
    networks: [backbone]
    depends_on: [world]
    command: [router, --listen, "tcp/0.0.0.0:7460", --connect, "tcp/world:7447"]
  router-a:
    <<: *live
    networks: [backbone, site-a]
    depends_on: [router-world]
    command: [router, --listen, "tcp/0.0.0.0:7460", --connect, "tcp/router-world:7460"]
  router-b:
    <<: *live
    networks: [backbone, site-b]
    depends_on: [router-world, router-a]
    command: [router, --listen, "tcp/0.0.0.0:7460", --connect, "tcp/router-world:7460",
              --connect, "tcp/router-a:7460"]
  router-c:
    <<: *live
    networks: [backbone, site-c]
    depends_on: [router-world, router-a, router-b]
    command: [router, --listen, "tcp/0.0.0.0:7460", --connect, "tcp/router-world:7460",
              --connect, "tcp/router-a:7460", --connect, "tcp/router-b:7460"]
  airship-1:
    <<: *airship
    networks: [site-a]
    depends_on: [router-a]
    command: [autopilot, --sysid, "1", --mode, client, --connect, "tcp/router-a:7460",
              --controller, formation, --mavlink-host, host.docker.internal]
  airship-2:
    <<: *airship
    networks: [site-a]
    depends_on: [router-a]
    command: [autopilot, --sysid, "2", --mode, client, --connect, "tcp/router-a:7460",
              --controller, formation, --mavlink-host, host.docker.internal]
  airship-3:
    <<: *airship
    networks: [site-b]
    depends_on: [router-b]
    command: [autopilot, --sysid, "3", --mode, client, --connect, "tcp/router-b:7460",
              --controller, formation, --mavlink-host, host.docker.internal]
  airship-4:
    <<: *airship
    networks: [site-b]
    depends_on: [router-b]
    command: [autopilot, --sysid, "4", --mode, client, --connect, "tcp/router-b:7460",
              --controller, formation, --mavlink-host, host.docker.internal]
  airship-5:
    <<: *airship
    networks: [site-c]
    depends_on: [router-c]
    command: [autopilot, --sysid, "5", --mode, client, --connect, "tcp/router-c:7460",
              --controller, formation, --mavlink-host, host.docker.internal]
  airship-6:
    <<: *airship
    networks: [site-c]
    depends_on: [router-c]
    command: [autopilot, --sysid, "6", --mode, client, --connect, "tcp/router-c:7460",
              --controller, formation, --mavlink-host, host.docker.internal]
