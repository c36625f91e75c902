"""The autopilot's tunables: one declarative schema (name, default, bounds, unit, description).

The same schema builds the controllers' frozen gain records at start-up and, in the MAVLink shell,
serves the parameter protocol: names are at most 16 characters (MAVLink's PARAM_ID), upper case with
a group prefix, as PX4 names its parameters. A value outside its bounds, or an unknown name, is
refused with a reason; nothing changes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

from autopilot.guidance import HoverGains
from autopilot.smc import SmcGains


@dataclass(frozen=True, slots=True)
class ParamDef:
    name: str
    default: float
    min: float
    max: float
    unit: str
    description: str
    is_int: bool = False

    def check(self, value: float) -> float:
        if (
            not isinstance(value, (int, float))
            or isinstance(value, bool)
            or not math.isfinite(value)
        ):
            raise ValueError(f"{self.name}: expected a finite number, got {value!r}")
        if not self.min <= value <= self.max:
            raise ValueError(
                f"{self.name}: {value:g} is outside [{self.min:g}, {self.max:g}] {self.unit}".rstrip()
            )
        if self.is_int and not float(value).is_integer():
            raise ValueError(f"{self.name}: expected a whole number, got {value:g}")
        return float(value)


def _smc_defs() -> list[ParamDef]:
    """SmcGains fields as parameters SMC_<FIELD>, bounds a decade either side of the default."""
    names = {
        "k_u_per_s": ("SMC_K_U", "1/s", "surge convergence rate"),
        "eta_u_mps2": ("SMC_ETA_U", "m/s^2", "surge switching gain"),
        "phi_u_mps": ("SMC_PHI_U", "m/s", "surge boundary layer"),
        "k_i_u_per_s": ("SMC_KI_U", "1/s", "surge integral weight"),
        "k_r_per_s": ("SMC_K_R", "1/s", "yaw-rate convergence rate"),
        "k_i_r_per_s": ("SMC_KI_R", "1/s", "yaw-rate integral weight"),
        "eta_r_radps2": ("SMC_ETA_R", "rad/s^2", "yaw-rate switching gain"),
        "phi_r_radps": ("SMC_PHI_R", "rad/s", "yaw-rate boundary layer"),
        "lambda_z_per_s": ("SMC_LAM_Z", "1/s", "height error to climb-rate reference"),
        "vz_max_mps": ("SMC_VZ_MAX", "m/s", "largest climb or descent rate asked for"),
        "k_z_per_s": ("SMC_K_Z", "1/s", "climb-rate convergence rate"),
        "eta_z_mps2": ("SMC_ETA_Z", "m/s^2", "climb-rate switching gain"),
        "phi_z_mps": ("SMC_PHI_Z", "m/s", "climb-rate boundary layer"),
        "k_i_z_per_s2": ("SMC_KI_Z", "1/s^2", "height integral weight"),
        "lambda_q_per_s": ("SMC_LAM_Q", "1/s", "pitch surface slope"),
        "k_q_per_s": ("SMC_K_Q", "1/s", "pitch convergence rate"),
        "eta_q_radps2": ("SMC_ETA_Q", "rad/s^2", "pitch switching gain"),
        "phi_q_radps": ("SMC_PHI_Q", "rad/s", "pitch boundary layer"),
        "integral_limit": ("SMC_INT_LIM", "m/s", "integrator limit (anti-windup)"),
        "k_theta_rad_per_mps": (
            "SMC_K_THETA",
            "rad/(m/s)",
            "pitch asked per m/s of sink-rate error",
        ),
        "theta_max_rad": ("SMC_THETA_MAX", "rad", "largest pitch offset for height"),
        "v_aero_mps": ("SMC_V_AERO", "m/s", "airspeed of full dynamic lift"),
    }
    defaults = SmcGains()
    out = []
    for f in fields(SmcGains):
        name, unit, text = names[f.name]
        d = getattr(defaults, f.name)
        out.append(ParamDef(name, d, 0.0 if d == 0 else d / 10.0, d * 10.0, unit, text))
    return out


GUIDANCE_DEFS = [
    ParamDef("GDN_CRUISE_SPD", 6.0, 0.5, 13.0, "m/s", "cruise airspeed for missions and transits"),
    ParamDef(
        "GDN_ACC_RAD", 10.0, 1.0, 200.0, "m", "waypoint acceptance radius when the item gives none"
    ),
    ParamDef("GDN_HOVER_RAD", 20.0, 1.0, 200.0, "m", "hover (station-keeping) radius"),
    ParamDef("GDN_LOOKAHEAD", 60.0, 5.0, 300.0, "m", "path-following look-ahead distance"),
    ParamDef(
        "GDN_MIN_GSPD",
        2.0,
        0.0,
        10.0,
        "m/s",
        "legs: ground speed kept along the leg against the wind",
    ),
    ParamDef(
        "GDN_TURN_FLOOR",
        0.3,
        0.05,
        1.0,
        "",
        "legs: airspeed fraction kept while turning onto the leg",
    ),
    ParamDef("GDN_TGT_LIMIT", 20.0, 1.0, 200.0, "m", "target tracking: hover inside this distance"),
    ParamDef(
        "GDN_TGT_SPD",
        6.0,
        0.5,
        13.0,
        "m/s",
        "target tracking: airspeed while walking (closing speed)",
    ),
    ParamDef(
        "GDN_TGT_LAW",
        1,
        0,
        1,
        "",
        "target walk: 0 the paper's constant airspeed, 1 velocity matching",
        True,
    ),
    ParamDef(
        "GDN_TGT_KPOS",
        0.1,
        0.01,
        2.0,
        "1/s",
        "target walk (law 1): closing speed per metre beyond the limit",
    ),
    ParamDef(
        "GDN_HOV_KPOS",
        0.2,
        0.01,
        2.0,
        "1/s",
        "hover: ground speed asked toward the centre per metre",
    ),
    ParamDef("GDN_HOV_VIN", 2.5, 0.1, 10.0, "m/s", "hover: ground speed limit inside the circle"),
    ParamDef(
        "GDN_HOV_VOUT", 5.0, 0.1, 13.0, "m/s", "hover: ground speed limit at twice the radius"
    ),
    ParamDef(
        "GDN_HOV_NOSE",
        10.0,
        0.0,
        90.0,
        "deg",
        "hover: the nose stays this close to the wind inside the circle",
    ),
    ParamDef("GDN_WIND_TAU", 1.0, 0.1, 60.0, "s", "time constant of the wind estimate"),
    ParamDef("RTL_ALT", 100.0, 5.0, 1000.0, "m", "return-to-launch height above home"),
    ParamDef("LND_SPEED", 0.5, 0.1, 2.0, "m/s", "landing descent rate"),
    ParamDef("TKO_ALT", 50.0, 2.0, 1000.0, "m", "takeoff height above home when none is given"),
]

# The swarm layer's tunables (swarm/agent.py reads them; the values of SWM_SHAPE are swarm.formation
# shapes in declaration order: 0 V, 1 line, 2 column, 3 oblique, 4 hexagon).
SWARM_DEFS = [
    ParamDef(
        "SWM_SHAPE", 0, 0, 4, "", "formation: 0 V, 1 line, 2 column, 3 oblique, 4 hexagon", True
    ),
    ParamDef(
        "SWM_SPACING", 30.0, 12.0, 200.0, "m", "formation: distance of a slot from its leader"
    ),
    ParamDef("SWM_STALE", 1.5, 0.2, 10.0, "s", "a member silent this long is taken as lost"),
]

PARAM_DEFS: dict[str, ParamDef] = {d.name: d for d in [*_smc_defs(), *GUIDANCE_DEFS, *SWARM_DEFS]}
assert all(len(name) <= 16 for name in PARAM_DEFS), (
    "MAVLink parameter names are at most 16 characters"
)
_SMC_NAMES = {f.name: d.name for f, d in zip(fields(SmcGains), _smc_defs(), strict=True)}


@dataclass(frozen=True, slots=True)
class AutopilotParams:
    """A checked set of parameter values; build with ``AutopilotParams.from_values``."""

    values: Mapping[str, float]

    @classmethod
    def defaults(cls) -> AutopilotParams:
        return cls({name: d.default for name, d in PARAM_DEFS.items()})

    @classmethod
    def from_values(cls, overrides: Mapping[str, float] | None = None) -> AutopilotParams:
        values = {name: d.default for name, d in PARAM_DEFS.items()}
        for name, value in (overrides or {}).items():
            values[name] = check_param(name, value)
        return cls(values)

    def with_value(self, name: str, value: float) -> AutopilotParams:
        """A copy with one parameter changed (ValueError naming the reason if refused)."""
        values = dict(self.values)
        values[name] = check_param(name, value)
        return AutopilotParams(values)

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def hover_gains(self) -> HoverGains:
        return HoverGains(
            k_pos_per_s=self.values["GDN_HOV_KPOS"],
            v_inside_max_mps=self.values["GDN_HOV_VIN"],
            v_outside_max_mps=max(self.values["GDN_HOV_VOUT"], self.values["GDN_HOV_VIN"]),
            max_nose_off_wind_rad=math.radians(self.values["GDN_HOV_NOSE"]),
        )

    def smc_gains(self) -> SmcGains:
        return SmcGains(**{field: self.values[param] for field, param in _SMC_NAMES.items()})


def check_param(name: str, value: float) -> float:
    definition = PARAM_DEFS.get(name)
    if definition is None:
        raise KeyError(f"unknown parameter {name!r}")
    return definition.check(value)


def parameter_table_markdown() -> str:
    """Every parameter as a Markdown table (docs/parameters.md embeds it; a test keeps it current)."""
    lines = ["| name | default | min | max | unit | meaning |", "|---|---|---|---|---|---|"]
    for d in PARAM_DEFS.values():
        lines.append(
            f"| `{d.name}` | {d.default:g} | {d.min:g} | {d.max:g} | {d.unit} | {d.description} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    print(parameter_table_markdown())
