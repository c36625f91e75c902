"""Declarative field schemas: name, type, default, bounds, unit, description.

One schema per table of a scenario file (and later per parameter group of the MAVLink parameter
protocol). ``parse_table`` checks a raw mapping against a schema and reports the first problem as one
line that names the field and the reason.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

REQUIRED = object()  # a default meaning "the field must be given"


class SchemaError(ValueError):
    """A value that does not fit its schema; ``where`` names the field, ``reason`` says why."""

    def __init__(self, where: str, reason: str) -> None:
        super().__init__(f"{where}: {reason}")
        self.where = where
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Field:
    """One field: ``kind`` is float, int, str, bool, or "floats" (a list of floats of ``size``)."""

    name: str
    kind: Any
    default: Any = REQUIRED
    min: float | None = None
    max: float | None = None
    unit: str = ""
    description: str = ""
    choices: tuple[str, ...] = ()
    size: int | None = None  # for "floats"

    def range_text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.min is not None and self.max is not None:
            return f"[{self.min:g}, {self.max:g}]{unit}"
        if self.min is not None:
            return f">= {self.min:g}{unit}"
        if self.max is not None:
            return f"<= {self.max:g}{unit}"
        return unit.strip()

    def check(self, value: Any, where: str) -> Any:
        """The validated (and converted) value, or SchemaError."""
        if self.kind is bool:
            if not isinstance(value, bool):
                raise SchemaError(where, f"expected true or false, got {value!r}")
            return value
        if self.kind is str:
            if not isinstance(value, str):
                raise SchemaError(where, f"expected a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise SchemaError(
                    where, f"expected one of {', '.join(self.choices)}; got {value!r}"
                )
            return value
        if self.kind in (float, int):
            return self._number(value, where)
        if self.kind == "floats":
            if isinstance(value, (int, float)) and not isinstance(value, bool) and self.size:
                value = [value] * self.size  # one number stands for all
            if not isinstance(value, Sequence) or isinstance(value, str):
                raise SchemaError(where, f"expected a list of {self.size} numbers, got {value!r}")
            if self.size is not None and len(value) != self.size:
                raise SchemaError(where, f"expected {self.size} numbers, got {len(value)}")
            return tuple(self._number(v, f"{where}[{k}]") for k, v in enumerate(value))
        raise TypeError(f"unsupported field kind {self.kind!r}")

    def _number(self, value: Any, where: str) -> float | int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SchemaError(where, f"expected a number{self._in_range()}, got {value!r}")
        if self.kind is int and not (isinstance(value, int) or float(value).is_integer()):
            raise SchemaError(where, f"expected a whole number, got {value!r}")
        if not math.isfinite(value):
            raise SchemaError(where, f"expected a finite number, got {value!r}")
        if (self.min is not None and value < self.min) or (
            self.max is not None and value > self.max
        ):
            raise SchemaError(where, f"{value:g} is outside {self.range_text()}")
        return int(value) if self.kind is int else float(value)

    def _in_range(self) -> str:
        text = self.range_text()
        return f" in {text}" if text and (self.min is not None or self.max is not None) else ""


def parse_table(
    raw: Any, fields: Sequence[Field], where: str, extra: Sequence[str] = ()
) -> dict[str, Any]:
    """Check ``raw`` against ``fields``; returns every field's value (defaults filled in).

    ``extra`` names keys that are allowed but parsed by the caller (sub-tables, lists of tables).
    Unknown keys are errors: a misspelt field silently taking its default is the worst outcome.
    """
    if not isinstance(raw, Mapping):
        raise SchemaError(where, f"expected a table, got {type(raw).__name__}")
    known = {f.name for f in fields}
    for key in raw:
        if key not in known and key not in extra:
            names = ", ".join(sorted([*known, *extra]))
            raise SchemaError(f"{where}.{key}", f"unknown field (expected one of: {names})")
    out: dict[str, Any] = {}
    for f in fields:
        if f.name in raw:
            out[f.name] = f.check(raw[f.name], f"{where}.{f.name}")
        elif f.default is REQUIRED:
            raise SchemaError(f"{where}.{f.name}", f"missing ({f.description or f.range_text()})")
        else:
            out[f.name] = f.default
    return out
