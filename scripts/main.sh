#!/usr/bin/env bash
# The main job: set up, then fly the demo scenario end to end and write its outputs to out/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/setup.sh"
cd "$root"
scenario="${1:-scenarios/waypoint_route.toml}"
out="${2:-out/$(basename "$scenario" .toml)}"
.venv/bin/airswarm run "$scenario" --out "$out"
echo "report: $out/report.md"
