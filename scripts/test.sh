#!/usr/bin/env bash
# The tests: set up, lint, then the suite. With no arguments the default set (at most 5 minutes on
# two cores: unit, integration and scenario tests, live ones included, without the tests marked
# slow or netns); `--full` runs the whole set, as CI does. Other arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/setup.sh"
cd "$root"
# the batch host's compiled kernels too, once (the tests fly it; airswarm/warmup.py)
.venv/bin/python -m airswarm.warmup --if-cold --batch
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/python -m pytest "$@"
