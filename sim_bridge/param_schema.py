"""The one declarative schema: every typed, ranged, documented value the project is configured with.

A `Field` declares one value: name, kind, default, bounds, unit, description (and, where only some
values are allowed, their list), as PX4 declares a module's parameters in its ``*_params.yaml``.
``Field.check`` is the one judge: it converts an accepted value and refuses any other with a
`SchemaError` that names the field and says why. Three kinds of declaration build on it:

* **Tables of fields**: a scenario file's tables (airswarm/scenario.py) and the autopilot's
  tunables (autopilot/params.py, which the MAVLink parameter protocol serves). ``parse_table``
  checks a raw mapping against a table: unknown keys and missing required fields are errors too.
* **Parameter records**: frozen dataclasses whose fields carry their schema in their metadata,
  declared with ``field(default=..., metadata=spec(min, max, unit, description))``; the record's
  ``__post_init__`` calls `check_bounds`, which judges every field with its `Field`
  (``record_fields`` lists them). The guidance, kinematic-model, Boids and RPSO gain records, and
  the `Home`, are such records.

Numbers are finite, except that a bound of ``inf`` admits that infinity (a Boids view distance of
``inf`` means "every member"). The module lives in the physics package because that is the one
package every other one imports and which imports none of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass, replace
from typing import Any

REQUIRED = object()  # a default meaning "the field must be given"
_SCHEMA = "schema"  # the key of a record field's `Field` in its dataclass metadata


class SchemaError(ValueError):
    """A value that does not fit its schema; ``where`` names the field, ``reason`` says why."""

    def __init__(self, where: str, reason: str) -> None:
        super().__init__(f"{where}: {reason}")
        self.where = where
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Field:
    """One value: ``kind`` is float, int, str, bool, or "floats" (a list of floats of ``size``).

    ``choices``: when given, the only values accepted (names for a str, numbers for an
    enumeration of numbers).
    """

    name: str
    kind: Any
    default: Any = REQUIRED
    min: float | None = None
    max: float | None = None
    unit: str = ""
    description: str = ""
    choices: tuple = ()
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

    def check(self, value: Any, where: str | None = None) -> Any:
        """The validated (and converted) value, or SchemaError naming ``where`` (the field's name
        if not given)."""
        where = self.name if where is None else where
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
        if not (math.isfinite(value) or value in (self.min, self.max)):
            raise SchemaError(where, f"expected a finite number, got {value!r}")
        if (self.min is not None and value < self.min) or (
            self.max is not None and value > self.max
        ):
            raise SchemaError(where, f"{value:g} is outside {self.range_text()}")
        if self.kind is int and not float(value).is_integer():
            raise SchemaError(where, f"expected a whole number, got {value:g}")
        if self.choices and value not in self.choices:
            allowed = ", ".join(f"{v:g}" for v in self.choices)
            raise SchemaError(where, f"{value:g} is not one of {allowed}")
        return int(value) if self.kind is int else float(value)

    def _in_range(self) -> str:
        text = self.range_text()
        return f" in {text}" if text and (self.min is not None or self.max is not None) else ""


def parse_table(
    raw: Any, table: Sequence[Field], where: str, extra: Sequence[str] = ()
) -> dict[str, Any]:
    """Check ``raw`` against the fields of ``table``; returns every field's value (defaults
    filled in).

    ``extra`` names keys that are allowed but parsed by the caller (sub-tables, lists of tables).
    Unknown keys are errors: a misspelt field silently taking its default is the worst outcome.
    """
    if not isinstance(raw, Mapping):
        raise SchemaError(where, f"expected a table, got {type(raw).__name__}")
    known = {f.name for f in table}
    for key in raw:
        if key not in known and key not in extra:
            names = ", ".join(sorted([*known, *extra]))
            raise SchemaError(f"{where}.{key}", f"unknown field (expected one of: {names})")
    out: dict[str, Any] = {}
    for f in table:
        if f.name in raw:
            out[f.name] = f.check(raw[f.name], f"{where}.{f.name}")
        elif f.default is REQUIRED:
            raise SchemaError(f"{where}.{f.name}", f"missing ({f.description or f.range_text()})")
        else:
            out[f.name] = f.default
    return out


# --- parameter records: frozen dataclasses whose fields carry their `Field` ------------------------


def spec(
    minimum: float, maximum: float, unit: str, description: str, kind: Any = float
) -> dict[str, Field]:
    """A record field's schema (its dataclass metadata): bounds, unit and meaning; the name and
    the default are the dataclass field's own."""
    return {_SCHEMA: Field("", kind, REQUIRED, minimum, maximum, unit, description)}


def record_fields(record: Any) -> tuple[Field, ...]:
    """The `Field` of every field of a parameter record (a dataclass, or an instance of one)."""
    if not is_dataclass(record):
        raise TypeError(f"{record!r} is not a dataclass")
    return tuple(
        replace(f.metadata[_SCHEMA], name=f.name, default=f.default) for f in fields(record)
    )


def check_bounds(record: Any) -> None:
    """SchemaError (a ValueError) naming the first field of ``record`` its `Field` refuses:
    ``Class.field``, the reason, and what the field means."""
    cls = type(record).__name__
    for f in record_fields(record):
        try:
            f.check(getattr(record, f.name), f"{cls}.{f.name}")
        except SchemaError as e:
            raise SchemaError(e.where, f"{e.reason} ({f.description})") from None
