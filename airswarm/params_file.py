"""Parameter files: a set of autopilot parameter values that ``airswarm run``, ``airswarm paper``
and ``airswarm up`` fly instead of the defaults (``--params FILE``); ``airswarm tune`` writes them.

The format is a scenario's own ``[autopilot]`` table (airswarm/scenario.py, docs/parameters.md) in
a TOML file of its own, with an optional ``[tune]`` table saying where the values came from (it is
read by nobody but a person)::

    [tune]
    scenarios = ["scenarios/paper/boids_target.toml"]
    seeds = [1, 2, 3, 4]
    objective = 12.3

    [autopilot]
    BOID_K_A = 0.31
    BOID_T_LEAD = 7.2

Every name must be in the schema (autopilot/params.py), every value in its range, and the values
together must build the controllers' gain records (the SFKC's k_zeta > k_rho); anything else is a
`ParamsFileError`, one line naming the file and the reason. A file's values are applied over the
scenario's own ``[autopilot]`` values (`airswarm.scenario.Scenario.with_params`).
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sim_bridge.param_schema import SchemaError

Values = tuple[tuple[str, float], ...]


class ParamsFileError(ValueError):
    """A parameter file that cannot be read, is not TOML, or holds a value the schema refuses."""


def parse_params(raw: Any, where: str = "autopilot") -> Values:
    """A raw ``[autopilot]`` table, checked as a scenario's is (its names, each value's range, the
    values together): (name, value) pairs; SchemaError (a ValueError naming the parameter)."""
    from airswarm.scenario import parse_autopilot_params

    return parse_autopilot_params(raw, where)


def load_params_file(path: str | Path) -> Values:
    """The (name, value) pairs of a parameter file's ``[autopilot]`` table; ParamsFileError."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ParamsFileError(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ParamsFileError(f"{path}: not valid TOML: {e}") from None
    unknown = sorted(set(raw) - {"autopilot", "tune"})
    if unknown:
        raise ParamsFileError(f"{path}: unknown table {unknown[0]!r} (expected [autopilot], "
                              "and optionally [tune])")  # fmt: skip
    if "autopilot" not in raw:
        raise ParamsFileError(f"{path}: no [autopilot] table")
    try:
        return parse_params(raw["autopilot"])
    except SchemaError as e:
        raise ParamsFileError(f"{path}: {e}") from None


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string of printable text is a TOML basic string
    if isinstance(value, Sequence):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def write_params_file(path: str | Path, values: Mapping[str, float],
                      about: Mapping[str, Any] | None = None, comment: str = "") -> None:  # fmt: skip
    """Write ``values`` as a parameter file (checked first: ValueError if the schema refuses them);
    ``about`` goes in the ``[tune]`` table, ``comment`` as comment lines at the top."""
    parse_params(dict(values))
    lines = [f"# {line}".rstrip() for line in comment.splitlines()]
    if about:
        lines += ["", "[tune]", *(f"{k} = {_toml_value(v)}" for k, v in about.items())]
    lines += ["", "[autopilot]", *(f"{k} = {float(v)!r}" for k, v in values.items()), ""]
    Path(path).write_text("\n".join(lines).lstrip("\n"), encoding="utf-8")
