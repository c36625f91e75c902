"""What every test directory shares: the default and the full set, free ports, trim tables.

The default run (``pytest``, the README's ``bash scripts/test.sh``) leaves out the tests marked
``slow`` or ``netns``; ``pytest --full`` (``bash scripts/test.sh --full``, which CI runs) runs
every test. An explicit ``-m`` expression replaces the default choice. The markers are declared
in ``pyproject.toml``:

* ``live``: real multi-process runs (a world and autopilot processes, ``airswarm up``), in both
  sets unless also ``slow``; ``pytest -m live`` runs them alone.
* ``netns``: the swarm across Linux network namespaces (needs root and iproute2), full set only.
* ``slow``: long closed-loop, statistical or multi-process runs whose proof the default set holds
  in a shorter form; full set only.
"""

from __future__ import annotations

import pytest

from tests.ports import free_port as _free_port

FULL_ONLY = ("slow", "netns")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--full",
        action="store_true",
        default=False,
        help="run the whole set, also the tests marked slow or netns (CI runs this)",
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--full") or config.getoption("markexpr"):
        return
    keep, left_out = [], []
    for item in items:
        (left_out if any(item.get_closest_marker(m) for m in FULL_ONLY) else keep).append(item)
    if left_out:
        config.hook.pytest_deselected(items=left_out)
        items[:] = keep


def pytest_report_header(config: pytest.Config) -> str:
    if config.getoption("--full") or config.getoption("markexpr"):
        return "test set: full" if config.getoption("--full") else "test set: by -m"
    return "test set: default (tests marked slow or netns left out; --full runs them)"


@pytest.fixture(scope="session")
def free_port():
    """``free_port(kind=socket.SOCK_STREAM)``: a free loopback port (tests/ports.py)."""
    return _free_port


@pytest.fixture(scope="session")
def neutral_trim_table():
    """The default (neutral) NOAMAY airship's trim table, computed for real once per session."""
    from autopilot.trim import compute_trim_table
    from sim_bridge.noamay import noamay_params

    return compute_trim_table(noamay_params())


@pytest.fixture(scope="session")
def heavy_trim_table():
    """The trim table of a NOAMAY airship 1 kg statically heavy, computed once per session."""
    from autopilot.trim import compute_trim_table
    from sim_bridge.noamay import NoamayDesign, noamay_params

    return compute_trim_table(noamay_params(NoamayDesign(static_heaviness_kg=1.0)))
