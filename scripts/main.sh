#!/usr/bin/env bash
# The main job: set up, then fly the live swarm end to end. The world, three autopilot processes and
# their Zenoh peer mesh (no router) start; a MAVSDK ground script uploads the paper's waypoint plan to
# one airship, the swarm replicates it and flies it in V formation at ten times real time; the command
# prints each airship's error and the mission result, writes plots to out/fly/, and stops everything.
# The world is the paper's formation setup (scenarios/paper/formation_waypoint.toml: three airships in
# their V, 3 m/s wind, moderate turbulence). Extra arguments go to `airswarm fly` (e.g. --speedup 5).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/setup.sh"
cd "$root"
.venv/bin/airswarm fly scenarios/paper/formation_waypoint.toml --plan scenarios/paper_waypoints.plan \
    --out out/fly "$@"
