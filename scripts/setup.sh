#!/usr/bin/env bash
# Create (once) the project's virtual environment in .venv and install airswarm into it.
# Sourced by main.sh, test.sh and .ci/run; safe to run again (it only installs what changed).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-python3}"
if ! "$python" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
  echo "airswarm needs Python 3.11 or newer ($python is $("$python" --version 2>&1))" >&2
  exit 1
fi
if [ ! -x "$root/.venv/bin/python" ]; then
  echo "setup: creating $root/.venv" >&2
  "$python" -m venv "$root/.venv"
fi
stamp="$root/.venv/.airswarm-installed"
if [ ! -f "$stamp" ] || [ "$root/pyproject.toml" -nt "$stamp" ] || [ "$root/constraints.txt" -nt "$stamp" ]; then
  echo "setup: installing airswarm and its dependencies (first time takes a minute or two)" >&2
  "$root/.venv/bin/python" -m pip install --quiet --upgrade pip
  # constraints.txt: the versions the tests passed with (scripts/lock.sh, docs/installation.md)
  # (setuptools' notice that every editable install prints, a UserWarning, is left out)
  PYTHONWARNINGS="ignore::UserWarning" \
    "$root/.venv/bin/python" -m pip install --quiet -c "$root/constraints.txt" -e "$root[test]"
  # MAVProxy for the tests that run it against an airship (FTP, log download): its console alone,
  # without the 3-D map and camera viewers it depends on (VTK, OpenCV: about 1 GB); the "gcs"
  # extra installs it whole
  "$root/.venv/bin/python" -m pip install --quiet -c "$root/constraints.txt" --no-deps MAVProxy pyserial
  touch "$stamp"
fi
# The airship's kernels are compiled once here, not by every live process at once (airswarm/warmup.py);
# when they are already cached for today's sources this takes well under a second.
"$root/.venv/bin/python" -m airswarm.warmup --if-cold
