"""The one schema mechanism: a `Field` judges a value the same way in a table and in a record."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from sim_bridge.param_schema import (
    REQUIRED,
    Field,
    SchemaError,
    check_bounds,
    parse_table,
    record_fields,
    spec,
)


@dataclass(frozen=True, slots=True)
class _Gains:
    k_per_s: float = field(default=0.5, metadata=spec(0.0, 2.0, "1/s", "a convergence rate"))
    range_m: float = field(default=math.inf, metadata=spec(1.0, math.inf, "m", "inf: everyone"))

    def __post_init__(self) -> None:
        check_bounds(self)


def test_a_record_field_is_a_field_with_the_dataclass_name_and_default():
    k, r = record_fields(_Gains)
    assert k == Field("k_per_s", float, 0.5, 0.0, 2.0, "1/s", "a convergence rate")
    assert (r.name, r.default, r.max) == ("range_m", math.inf, math.inf)
    assert record_fields(_Gains()) == record_fields(_Gains)


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"k_per_s": 2.5}, "2.5 is outside [0, 2] 1/s (a convergence rate)"),
        ({"k_per_s": math.nan}, "expected a finite number, got nan (a convergence rate)"),
        ({"k_per_s": math.inf}, "expected a finite number, got inf (a convergence rate)"),
        ({"k_per_s": True}, "expected a number in [0, 2] 1/s, got True (a convergence rate)"),
        ({"range_m": 0.5}, "0.5 is outside [1, inf] m (inf: everyone)"),
    ],
)
def test_a_record_refuses_naming_class_field_reason_and_meaning(kwargs, reason):
    with pytest.raises(SchemaError) as e:
        _Gains(**kwargs)
    name = next(iter(kwargs))
    assert e.value.where == f"_Gains.{name}"
    assert str(e.value) == f"_Gains.{name}: {reason}"


def test_an_infinite_bound_admits_that_infinity_and_no_other():
    assert _Gains(range_m=math.inf).range_m == math.inf
    with pytest.raises(SchemaError, match="finite"):
        _Gains(range_m=-math.inf)
    whole = Field("n", int, 0, 0, 10)
    with pytest.raises(SchemaError, match="finite"):
        whole.check(math.inf)


def test_a_table_and_a_record_judge_alike():
    table = record_fields(_Gains)
    assert parse_table({"k_per_s": 1.0}, table, "gains") == {"k_per_s": 1.0, "range_m": math.inf}
    with pytest.raises(SchemaError) as e:
        parse_table({"k_per_s": 2.5}, table, "gains")
    assert str(e.value) == "gains.k_per_s: 2.5 is outside [0, 2] 1/s"


def test_whole_numbers_and_enumerations():
    action = Field("GF_ACTION", int, 2, 0, 5, choices=(0, 1, 2, 3, 5))
    assert action.check(3.0) == 3 and isinstance(action.check(3.0), int)
    with pytest.raises(SchemaError, match=r"^GF_ACTION: 4 is not one of 0, 1, 2, 3, 5$"):
        action.check(4)
    with pytest.raises(SchemaError, match=r"^GF_ACTION: expected a whole number, got 2.5$"):
        action.check(2.5)
    with pytest.raises(SchemaError, match=r"^GF_ACTION: 6 is outside \[0, 5\]$"):
        action.check(6)


def test_unknown_and_missing_keys_are_named():
    table = (Field("t_s", float, REQUIRED, 0.0, 10.0, "s", "when"), Field("on", bool, False))
    with pytest.raises(SchemaError, match=r"^x\.t_s: missing \(when\)$"):
        parse_table({}, table, "x")
    with pytest.raises(SchemaError, match=r"^x\.of: unknown field \(expected one of: on, t_s\)$"):
        parse_table({"t_s": 1.0, "of": True}, table, "x")
