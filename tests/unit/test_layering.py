"""The physics package stands alone: sim_bridge imports nothing of Zenoh, MAVLink or the layers above.

The world knows airships only through sensor and actuator messages (sim_bridge/__init__.py); the
world server is given an open Zenoh session by its caller (airswarm/live.py) rather than opening
one. Two checks, since either alone misses a case: the source's import statements (a lazy import
inside a function is caught, though it never runs at import), and a fresh interpreter that imports
every module of the package (an import done by a dependency is caught).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FORBIDDEN = ("zenoh", "pymavlink", "mavsdk", "autopilot", "swarm", "airswarm", "gcs_scripts")


def _imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


def test_no_sim_bridge_source_imports_zenoh_mavlink_or_the_layers_above():
    sources = sorted((ROOT / "sim_bridge").glob("**/*.py"))
    assert len(sources) > 10
    found = {str(p.relative_to(ROOT)): sorted(_imported_roots(p) & set(FORBIDDEN)) for p in sources}
    assert {k: v for k, v in found.items() if v} == {}


def test_importing_every_sim_bridge_module_loads_no_zenoh():
    probe = (
        "import importlib, json, pkgutil, sys, sim_bridge\n"
        "names = [m.name for m in pkgutil.walk_packages(sim_bridge.__path__, 'sim_bridge.')]\n"
        "for n in names: importlib.import_module(n)\n"
        "print(json.dumps({'modules': names, 'loaded': sorted(sys.modules)}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert "sim_bridge.world_server" in report["modules"]
    loaded = {name.split(".")[0] for name in report["loaded"]}
    assert loaded & set(FORBIDDEN) == set()
