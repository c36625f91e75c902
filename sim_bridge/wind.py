"""Mean wind fields: the steady part of the wind, in NED, m/s.

A wind model is anything with ``wind_ned(t_s, p_ned_m) -> v_wind_ned_mps`` (the :class:`WindModel`
protocol): the velocity of the air mass at time t_s and NED position p_ned_m. Positions are (3,)
or (N, 3) arrays and the result has the same shape. Turbulence is separate
(``sim_bridge.turbulence``): the world adds the Dryden gust, rotated from FRD to NED, to this mean.

Conventions
-----------
* Direction is meteorological: ``from_deg`` is where the wind blows FROM, clockwise from north.
  A wind from 270 deg (a westerly) blows toward the east: +east velocity.
* Height above ground is ``h = -down_m``: the NED origin (home) is on the ground, terrain flat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class WindModel(Protocol):
    """A mean wind field."""

    def wind_ned(self, t_s: float, p_ned_m: np.ndarray) -> np.ndarray:
        """Air-mass velocity (north, east, down) in m/s at time t_s and position p_ned_m.

        p_ned_m is (3,) or (N, 3); the result is a new float64 array of the same shape.
        """
        ...


def _positions(p_ned_m: np.ndarray) -> np.ndarray:
    p = np.asarray(p_ned_m, dtype=np.float64)
    if p.shape[-1:] != (3,) or p.ndim > 2:
        raise ValueError(f"p_ned_m must have shape (3,) or (N, 3), got {p.shape}")
    return p


def _toward_unit_ne(from_deg: float) -> tuple[float, float]:
    """(north, east) unit vector the wind blows TOWARD, for a wind blowing FROM from_deg."""
    from_rad = math.radians(from_deg)
    return -math.cos(from_rad), -math.sin(from_rad)


def _require_finite(**values: float) -> None:
    for name, value in values.items():
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")


@dataclass(frozen=True, slots=True)
class ConstantWind:
    """The same wind everywhere and always."""

    mean_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (north, east, down), m/s

    def __post_init__(self) -> None:
        if len(self.mean_ned_mps) != 3:
            raise ValueError(f"mean_ned_mps must have 3 components, got {self.mean_ned_mps}")
        _require_finite(**{f"mean_ned_mps[{i}]": float(c) for i, c in enumerate(self.mean_ned_mps)})

    def wind_ned(self, t_s: float, p_ned_m: np.ndarray) -> np.ndarray:
        p = _positions(p_ned_m)
        return np.broadcast_to(np.asarray(self.mean_ned_mps, dtype=np.float64), p.shape).copy()


@dataclass(frozen=True, slots=True)
class WindFromDirection:
    """A uniform horizontal wind of ``speed_mps`` blowing FROM ``from_deg`` (clockwise from N)."""

    speed_mps: float
    from_deg: float

    def __post_init__(self) -> None:
        _require_finite(speed_mps=self.speed_mps, from_deg=self.from_deg)
        if self.speed_mps < 0.0:
            raise ValueError(
                f"speed_mps must be >= 0 (direction is from_deg), got {self.speed_mps}"
            )

    def wind_ned(self, t_s: float, p_ned_m: np.ndarray) -> np.ndarray:
        p = _positions(p_ned_m)
        n, e = _toward_unit_ne(self.from_deg)
        v = np.array([self.speed_mps * n, self.speed_mps * e, 0.0])
        return np.broadcast_to(v, p.shape).copy()


@dataclass(frozen=True, slots=True)
class LogProfileWind:
    """A horizontal wind with the neutral surface-layer logarithmic profile.

    ``u(h) = speed_at_ref_mps * ln(h / z0) / ln(ref_height_m / z0)``, h = -down_m clamped to at
    least z0 = roughness_m (so the wind is zero at and below z0). The default z0 of 0.03 m is open
    flat terrain (class "open" of the Davenport-Wieringa roughness classification, WMO-No. 8,
    Part I, ch. 5); the default reference height of 10 m is the standard anemometer height (same
    source).
    """

    speed_at_ref_mps: float
    from_deg: float
    ref_height_m: float = 10.0
    roughness_m: float = 0.03

    def __post_init__(self) -> None:
        _require_finite(
            speed_at_ref_mps=self.speed_at_ref_mps,
            from_deg=self.from_deg,
            ref_height_m=self.ref_height_m,
            roughness_m=self.roughness_m,
        )
        if self.speed_at_ref_mps < 0.0:
            raise ValueError(f"speed_at_ref_mps must be >= 0, got {self.speed_at_ref_mps}")
        if self.roughness_m <= 0.0:
            raise ValueError(f"roughness_m must be > 0, got {self.roughness_m}")
        if self.ref_height_m <= self.roughness_m:
            raise ValueError(
                f"ref_height_m ({self.ref_height_m}) must exceed roughness_m ({self.roughness_m})"
            )

    def speed_at_mps(self, height_m: np.ndarray | float) -> np.ndarray:
        """Horizontal wind speed at heights above ground (m), m/s."""
        h = np.maximum(np.asarray(height_m, dtype=np.float64), self.roughness_m)
        scale = math.log(self.ref_height_m / self.roughness_m)
        return self.speed_at_ref_mps * np.log(h / self.roughness_m) / scale

    def wind_ned(self, t_s: float, p_ned_m: np.ndarray) -> np.ndarray:
        p = _positions(p_ned_m)
        speed = self.speed_at_mps(-p[..., 2])
        n, e = _toward_unit_ne(self.from_deg)
        out = np.zeros(p.shape)
        out[..., 0] = speed * n
        out[..., 1] = speed * e
        return out
