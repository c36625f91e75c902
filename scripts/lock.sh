#!/usr/bin/env bash
# Write constraints.txt, the lock scripts/setup.sh installs with, from the project's virtual
# environment as it is: run it once the whole suite has passed there (bash scripts/test.sh), then
# commit constraints.txt with the change that needed it. docs/installation.md says when and why.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv_python="${VENV_PYTHON:-$root/.venv/bin/python}"
out="$root/constraints.txt"
if [ ! -x "$venv_python" ]; then
  echo "lock: no virtual environment at $venv_python (run bash scripts/setup.sh first)" >&2
  exit 1
fi
version="$("$venv_python" -c 'import platform; print(platform.python_version())')"
{
  echo "# The versions the test suite passed with, installed as pip constraints by scripts/setup.sh."
  echo "# Written by scripts/lock.sh from a Python $version environment; see docs/installation.md."
  # airswarm itself is the editable install, not a dependency
  "$venv_python" -m pip freeze --exclude-editable | grep -v '^#' | grep -iv '^airswarm[ =@]' || true
} > "$out.tmp"
mv "$out.tmp" "$out"
echo "lock: wrote $out ($(grep -vc '^#' "$out") packages)" >&2
