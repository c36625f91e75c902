"""The lock: constraints.txt pins every dependency pyproject.toml declares, at versions its ranges
allow, and scripts/setup.sh installs with it and installs again when the lock changes (run with a
stand-in for the environment's python that records what it was asked to do)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[2]


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, sep, version = line.partition("==")
        assert sep, f"constraints.txt: {line!r} is not pinned with =="
        pins[canonicalize_name(name)] = version
    return pins


def test_every_declared_dependency_is_pinned_inside_its_range():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        declared += extra
    pins = _pins()
    assert "airswarm" not in pins  # the project itself is the editable install
    for text in declared:
        req = Requirement(text)
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is not in constraints.txt (run scripts/lock.sh)"
        assert req.specifier.contains(pins[name], prereleases=True), (text, pins[name])


def _tree(tmp_path: Path) -> tuple[Path, Path]:
    """A copy of the set-up script beside pyproject.toml and the lock, with a .venv whose python
    only writes its arguments to a log."""
    root = tmp_path / "repo"
    (root / "scripts").mkdir(parents=True)
    shutil.copy(ROOT / "scripts" / "setup.sh", root / "scripts" / "setup.sh")
    shutil.copy(ROOT / "pyproject.toml", root / "pyproject.toml")
    shutil.copy(ROOT / "constraints.txt", root / "constraints.txt")
    log = tmp_path / "calls.log"
    fake = root / ".venv" / "bin" / "python"
    fake.parent.mkdir(parents=True)
    fake.write_text(f'#!/bin/sh\necho "$*" >> "{log}"\n')
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    return root, log


def _setup(root: Path, log: Path) -> list[str]:
    """Run the set-up script; the pip installs it asked for."""
    log.write_text("")
    env = {**os.environ, "PYTHON": sys.executable}
    subprocess.run(["bash", str(root / "scripts" / "setup.sh")], env=env, check=True,
                   capture_output=True, timeout=60)  # fmt: skip
    return [line for line in log.read_text().splitlines() if "-e " in line]


def _changed_since_install(path: Path, stamp: Path) -> None:
    """``path`` changed after the last install: the install's stamp is made 10 s older than it."""
    t = path.stat().st_mtime - 10.0
    os.utime(stamp, (t, t))


def test_setup_installs_with_the_lock_and_again_only_when_it_changes(tmp_path):
    root, log = _tree(tmp_path)
    first = _setup(root, log)
    assert first == [f"-m pip install --quiet -c {root}/constraints.txt -e {root}[test]"]
    assert _setup(root, log) == []  # installed, nothing changed
    stamp = root / ".venv" / ".airswarm-installed"
    _changed_since_install(root / "constraints.txt", stamp)  # a new lock
    assert _setup(root, log) == first
    assert _setup(root, log) == []
    _changed_since_install(root / "pyproject.toml", stamp)
    assert _setup(root, log) == first
