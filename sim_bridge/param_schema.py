"""Parameters as frozen dataclasses whose fields carry their schema: bounds, unit and meaning.

"One declarative schema per module" (docs/contracts.md): each field is declared with
``field(default=..., metadata=spec(min, max, unit, description))`` and the dataclass's
``__post_init__`` calls `check_bounds`, which names the first field outside its bounds. The guidance,
kinematic-model, Boids and RPSO parameter records all use it.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any


def spec(minimum: float, maximum: float, unit: str, description: str) -> dict[str, object]:
    """Schema entry of one parameter: its bounds, unit and meaning (kept in the field metadata)."""
    return {"min": minimum, "max": maximum, "unit": unit, "description": description}


def check_bounds(obj: Any, *, finite: bool = True) -> None:
    """ValueError naming the first field that is not a number in its [min, max].

    ``finite=False`` lets a field whose bound is infinite take that value (a range of ``inf`` that
    means "everyone", as Boids' view distance).
    """
    for f in fields(obj):
        value = getattr(obj, f.name)
        lo, hi = f.metadata["min"], f.metadata["max"]
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (number and (math.isfinite(value) or not finite) and lo <= value <= hi):
            raise ValueError(
                f"{type(obj).__name__}.{f.name} = {value!r} {f.metadata['unit']} is outside "
                f"[{lo}, {hi}] ({f.metadata['description']})"
            )
