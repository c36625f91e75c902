"""The autopilot's tunables: one table of schema fields (name, kind, default, bounds, unit, meaning).

Each tunable is a `Field` of the project's one schema (sim_bridge/param_schema.py). The same table
builds the controllers' frozen gain records at start-up and, in the MAVLink shell, serves the
parameter protocol: names are at most 16 characters (MAVLink's PARAM_ID), upper case with a group
prefix, as PX4 names its parameters. A value outside its bounds, or an unknown name, is refused
with a reason; nothing changes. Values are held as floats, as MAVLink carries them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from autopilot.geofence import FenceAction
from autopilot.guidance import DEFAULT_GAINS, FOLLOWER_GAINS_SMC, HoverGains, SfkcGains
from autopilot.smc import SmcGains
from sim_bridge.param_schema import Field, record_fields
from swarm.boids import DEFAULT_PARAMS as BOIDS_DEFAULTS
from swarm.boids import BoidsParams
from swarm.rpso import DEFAULT_PARAMS as RPSO_DEFAULTS
from swarm.rpso import RpsoParams


def _smc_defs() -> list[Field]:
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
        out.append(Field(name, float, d, 0.0 if d == 0 else d / 10.0, d * 10.0, unit, text))
    return out


GUIDANCE_DEFS = [
    Field(
        "GDN_CRUISE_SPD", float, 6.0, 0.5, 13.0, "m/s", "cruise airspeed for missions and transits"
    ),
    Field(
        "GDN_ACC_RAD",
        float,
        10.0,
        1.0,
        200.0,
        "m",
        "waypoint acceptance radius when the item gives none",
    ),
    Field("GDN_HOVER_RAD", float, 20.0, 1.0, 200.0, "m", "hover (station-keeping) radius"),
    Field("GDN_LOOKAHEAD", float, 15.0, 5.0, 300.0, "m", "legs: least look-ahead distance"),
    Field("GDN_LOOK_T", float, 3.0, 0.0, 60.0, "s", "legs: look-ahead time at the ground speed"),
    Field("GDN_PATH_KZ", float, 0.7, 0.2, 2.0, "1/s", "legs: heading gain k_zeta of the path SFKC"),
    Field("GDN_PATH_KE", float, -0.1, -1.0, -0.001, "1/s", "legs: leg-heading gain k_eps (< 0)"),
    Field(
        "GDN_MIN_GSPD",
        float,
        2.0,
        0.0,
        10.0,
        "m/s",
        "legs: ground speed kept along the leg against the wind",
    ),
    Field(
        "GDN_TURN_FLOOR",
        float,
        0.3,
        0.05,
        1.0,
        "",
        "legs: airspeed fraction kept while turning onto the leg",
    ),
    Field(
        "GDN_TGT_LIMIT", float, 20.0, 1.0, 200.0, "m", "target tracking: hover inside this distance"
    ),
    Field(
        "GDN_TGT_SPD",
        float,
        6.0,
        0.5,
        13.0,
        "m/s",
        "target tracking: airspeed while walking (closing speed)",
    ),
    Field(
        "GDN_TGT_LAW",
        int,
        1,
        0,
        1,
        "",
        "target walk: 0 the paper's constant airspeed, 1 velocity matching",
    ),
    Field(
        "GDN_TGT_KPOS",
        float,
        0.1,
        0.01,
        2.0,
        "1/s",
        "target walk (law 1): closing speed per metre beyond the limit",
    ),
    Field(
        "GDN_TGT_BACK",
        float,
        0.0,
        0.0,
        5.0,
        "m/s",
        "target walk (law 1): most speed to back off a target nearer than the limit; 0 hovers over it",
    ),
    Field(
        "GDN_HOV_KPOS",
        float,
        0.2,
        0.01,
        2.0,
        "1/s",
        "hover: ground speed asked toward the centre per metre",
    ),
    Field(
        "GDN_HOV_VIN", float, 2.5, 0.1, 10.0, "m/s", "hover: ground speed limit inside the circle"
    ),
    Field(
        "GDN_HOV_VOUT",
        float,
        5.0,
        0.1,
        13.0,
        "m/s",
        "hover: ground speed limit at twice the radius",
    ),
    Field(
        "GDN_HOV_NOSE",
        float,
        10.0,
        0.0,
        90.0,
        "deg",
        "hover: the nose stays this close to the wind inside the circle",
    ),
    Field(
        "GDN_HOV_KPSI",
        float,
        0.8,
        0.02,
        2.0,
        "1/s",
        "hover, 6-DOF: yaw rate per rad of heading error",
    ),
    Field(
        "GDN_VEL_NOSE",
        float,
        3.0,
        0.0,
        10.0,
        "m/s",
        "velocity: below this needed air speed the nose turns toward the wind",
    ),
    Field("GDN_WIND_TAU", float, 1.0, 0.1, 60.0, "s", "time constant of the wind estimate"),
    Field(
        "GDN_WIND_TAU_N",
        float,
        0.5,
        0.1,
        60.0,
        "s",
        "hover and legs: the wind estimate the nose follows",
    ),
    Field("RTL_ALT", float, 100.0, 5.0, 1000.0, "m", "return-to-launch height above home"),
    Field("LND_SPEED", float, 0.5, 0.1, 2.0, "m/s", "landing descent rate"),
    Field("TKO_ALT", float, 50.0, 2.0, 1000.0, "m", "takeoff height above home when none is given"),
]

# The swarm layer's tunables (swarm/agent.py reads them; the values of SWM_SHAPE are swarm.formation
# shapes in declaration order: 0 V, 1 line, 2 column, 3 oblique, 4 hexagon).
SWARM_DEFS = [
    Field("SWM_SHAPE", int, 0, 0, 4, "", "formation: 0 V, 1 line, 2 column, 3 oblique, 4 hexagon"),
    Field(
        "SWM_SPACING",
        float,
        30.0,
        12.0,
        200.0,
        "m",
        "formation: distance of a slot from its leader",
    ),
    Field(
        "SWM_ALT_STEP", float, 5.0, 0.0, 50.0, "m", "formation: member k (0 leads) flies k steps up"
    ),
    Field("SWM_STALE", float, 1.5, 0.2, 10.0, "s", "a member silent this long is taken as lost"),
    Field(
        "SWM_STATE_HZ",
        float,
        10.0,
        2.0,
        10.0,
        "Hz",
        "a member publishes its state this often, at most once a control frame (keep SWM_STALE "
        "above two periods)",
    ),
    Field(
        "SWM_NEAR",
        float,
        200.0,
        0.0,
        20_000.0,
        "m",
        "members farther than this are heard once a second, the formation leader always at the "
        "full rate (0: every state of every member)",
    ),
    Field(
        "SWM_RANGE",
        float,
        20_000.0,
        100.0,
        1.0e6,
        "m",
        "mesh messages beyond this of home: refused",
    ),
]


def _record_defs(record, names: dict[str, tuple[str, float, float]], what: str) -> list[Field]:
    """Parameters for fields of a gain record (a frozen dataclass carrying its schema): the
    default is the record's own value (one source of truth: the record), the unit and meaning the
    record field's; the bounds are a narrower operating range, checked to lie within the record's.
    """
    out = []
    by_name = {f.name: f for f in record_fields(record)}
    for attr, (name, lo, hi) in names.items():
        f = by_name[attr]
        f.check(lo), f.check(hi)  # the operating range lies inside the record's own bounds
        d = getattr(record, attr)
        assert lo <= d <= hi, f"{name}: default {d} outside [{lo}, {hi}]"
        out.append(Field(name, float, d, lo, hi, f.unit, f"{what}: {f.description}"))
    return out


# The swarm controllers' gains (swarm/boids.py's BoidsParams, swarm/rpso.py's RpsoParams: their
# docstrings say how the defaults were chosen) and the formation follower's SFKC gains
# (autopilot/guidance.py: DEFAULT_GAINS over the kinematic model, FOLLOWER_GAINS_SMC over the
# sliding-mode loop). ``airswarm tune`` searches these ranges (docs/tuning.md).
_BOIDS_NAMES = {
    "delta": ("BOID_DELTA", 0.5, 0.99),
    "k_r": ("BOID_K_R", 0.0, 1.0),
    "k_m": ("BOID_K_M", 0.0, 1.0),
    "k_a": ("BOID_K_A", 0.01, 2.0),
    "k_goal": ("BOID_K_GOAL", 0.0, 100.0),
    "goal_range_m": ("BOID_GOAL_RNG", 5.0, 500.0),
    "d_lim_m": ("BOID_D_LIM", 0.0, 100.0),
    "t_lead_s": ("BOID_T_LEAD", 0.0, 30.0),
    "t_ff_s": ("BOID_T_FF", 0.0, 30.0),
    "k_s": ("BOID_K_S", 0.0, 2.0),
    "d_sep_m": ("BOID_D_SEP", 0.0, 200.0),
    "t_sep_s": ("BOID_T_SEP", 0.0, 20.0),
    "v_max_mps": ("BOID_V_MAX", 1.0, 13.0),
}
_RPSO_NAMES = {
    "a": ("RPSO_A", 0.5, 0.99),
    "b1": ("RPSO_B1", 0.0, 2.0),
    "b2": ("RPSO_B2", 0.0, 2.0),
    "b3": ("RPSO_B3", 0.0, 5.0),
    "k_S": ("RPSO_K_S", 0.0, 10.0),
    "k_d": ("RPSO_K_D", 0.0, 10.0),
    "R_S_m": ("RPSO_R_S", 10.0, 100_000.0),
    "R_d_m": ("RPSO_R_D", 10.0, 100_000.0),
    "d_obs_m": ("RPSO_D_OBS", 0.0, 200.0),
    "v_max_mps": ("RPSO_V_MAX", 1.0, 13.0),
    "t_obs_s": ("RPSO_T_OBS", 0.0, 30.0),
    "leg_lookahead_m": ("RPSO_LEG_LOOK", 1.0, 500.0),
    "pb_follow_goal": ("RPSO_PB_FOLLOW", 0.0, 1.0),
}


def _follower_names(prefix: str) -> dict[str, tuple[str, float, float]]:
    return {
        "k_rho_per_s": (f"{prefix}KRHO", 0.01, 1.0),
        "k_zeta_per_s": (f"{prefix}KZETA", 0.02, 5.0),
        "k_eps_per_s": (f"{prefix}KEPS", -2.0, -0.001),
        "k_ff": (f"{prefix}KFF", 0.0, 2.0),
    }


_FOL_SMC_NAMES = _follower_names("FOL_SMC_")
_FOL_KIN_NAMES = _follower_names("FOL_KIN_")
CONTROLLER_DEFS = [
    *_record_defs(BOIDS_DEFAULTS, _BOIDS_NAMES, "Boids"),
    *_record_defs(RPSO_DEFAULTS, _RPSO_NAMES, "RPSO"),
    *_record_defs(FOLLOWER_GAINS_SMC, _FOL_SMC_NAMES, "formation follower, 6-DOF (SMC)"),
    *_record_defs(DEFAULT_GAINS, _FOL_KIN_NAMES, "formation follower, kinematic"),
]
# Which swarm controller reads a group of parameters (the others' groups it never reads).
CONTROLLER_PREFIXES = {"boids": "BOID_", "rpso": "RPSO_", "formation": "FOL_"}


def read_by(controller: str, name: str) -> bool:
    """Whether a scenario flown by ``controller`` (a swarm controller or ``autopilot``) reads the
    parameter: every one but those of the other swarm controllers' groups."""
    return not any(
        name.startswith(prefix) for c, prefix in CONTROLLER_PREFIXES.items() if c != controller
    )


# Geofence and return (PX4's names and meanings, src/modules/navigator/geofence_params.c and
# rtl_params.c; the fence itself is uploaded with the MAVLink mission protocol's FENCE store).
GF_ACTIONS = tuple(int(a) for a in FenceAction)  # PX4's GF_ACTION values but 4 (termination)
SAFETY_DEFS = [
    Field(
        "GF_ACTION",
        int,
        2,
        0,
        5,
        "",
        "geofence breach: 0 none, 1 warning, 2 hold, 3 return, 5 land",
        choices=GF_ACTIONS,
    ),
    Field(
        "GF_MAX_HOR_DIST",
        float,
        0.0,
        0.0,
        100_000.0,
        "m",
        "geofence: farthest from home (0: no limit)",
    ),
    Field(
        "GF_MAX_VER_DIST",
        float,
        0.0,
        0.0,
        10_000.0,
        "m",
        "geofence: highest above home (0: no limit)",
    ),
    Field(
        "RTL_TYPE",
        int,
        1,
        0,
        1,
        "",
        "return to: 0 the nearest of home and rally points, 1 the nearest rally point (home if none)",
    ),
    # PX4's commander_params.c: in OFFBOARD, a setpoint stream silent this long is lost (failsafe:
    # HOLD). Wall-clock seconds, as the stream comes from a ground station (autopilot/mavlink/
    # offboard_protocol.py); PX4 allows 0, which would lose every stream at once.
    Field(
        "COM_OF_LOSS_T", float, 1.0, 0.1, 60.0, "s", "offboard: setpoint stream lost after (HOLD)"
    ),
    # PX4's name and meaning: MAV_CMD_INJECT_FAILURE is refused until this is 1 (MAVSDK's failure
    # plugin reads it first); autopilot/failures.py lists what can fail.
    Field("SYS_FAILURE_EN", int, 0, 0, 1, "", "failure injection: 1 allows INJECT_FAILURE"),
]

PARAM_DEFS: dict[str, Field] = {
    d.name: d for d in [*_smc_defs(), *GUIDANCE_DEFS, *SWARM_DEFS, *CONTROLLER_DEFS, *SAFETY_DEFS]
}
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
        out = cls(values)
        out.check_records()
        return out

    def with_value(self, name: str, value: float) -> AutopilotParams:
        """A copy with one parameter changed (ValueError naming the reason if refused)."""
        values = dict(self.values)
        values[name] = check_param(name, value)
        out = AutopilotParams(values)
        out.check_records()
        return out

    def check_records(self) -> None:
        """ValueError when the values are each in range but the gain records they build refuse
        them together (the SFKC's stability conditions k_zeta > k_rho, k_eps < 0)."""
        self.boids_params(), self.rpso_params()
        self.follower_gains(True), self.follower_gains(False)

    def boids_params(self) -> BoidsParams:
        """The Boids law's record (swarm/boids.py) with the BOID_* values."""
        return replace(BOIDS_DEFAULTS, **self._record(_BOIDS_NAMES))

    def rpso_params(self) -> RpsoParams:
        """The RPSO law's record (swarm/rpso.py) with the RPSO_* values."""
        return replace(RPSO_DEFAULTS, **self._record(_RPSO_NAMES))

    def follower_gains(self, sliding_mode: bool) -> SfkcGains:
        """The formation follower's SFKC gains: FOL_SMC_* over the sliding-mode loop (6-DOF),
        FOL_KIN_* over the kinematic model."""
        return SfkcGains(**self._record(_FOL_SMC_NAMES if sliding_mode else _FOL_KIN_NAMES))

    def _record(self, names: dict[str, tuple[str, float, float]]) -> dict[str, float]:
        return {attr: self.values[name] for attr, (name, _, _) in names.items()}

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def hover_gains(self) -> HoverGains:
        return HoverGains(
            k_pos_per_s=self.values["GDN_HOV_KPOS"],
            v_inside_max_mps=self.values["GDN_HOV_VIN"],
            v_outside_max_mps=max(self.values["GDN_HOV_VOUT"], self.values["GDN_HOV_VIN"]),
            max_nose_off_wind_rad=math.radians(self.values["GDN_HOV_NOSE"]),
        )

    def path_gains(self) -> SfkcGains:
        """The SFKC gains of the leg law (`guidance.waypoint_reference` uses k_zeta and k_eps)."""
        return SfkcGains(
            k_zeta_per_s=self.values["GDN_PATH_KZ"], k_eps_per_s=self.values["GDN_PATH_KE"]
        )

    def smc_gains(self) -> SmcGains:
        return SmcGains(**{field: self.values[param] for field, param in _SMC_NAMES.items()})


def check_param(name: str, value: float) -> float:
    """The value as the parameter holds it (a float, as MAVLink carries it); KeyError for an unknown
    name, SchemaError (a ValueError: ``NAME: reason``) for a value its `Field` refuses."""
    definition = PARAM_DEFS.get(name)
    if definition is None:
        raise KeyError(f"unknown parameter {name!r}")
    return float(definition.check(value))


# --- the names a PX4 ground station looks for --------------------------------------------------
# The heartbeat says MAV_AUTOPILOT_PX4 (autopilot/mavlink/command_protocol.py says why), so MAVSDK and
# QGroundControl read PX4's parameter names. Over MAVLink these are served besides the schema above:
# an alias reads and writes its tunable (one value, the tunable's bounds; only the tunable is
# saved), a fixed value describes the emulated airship and refuses every write.


@dataclass(frozen=True, slots=True)
class ParamAlias:
    """A PX4 name for one of the tunables above."""

    name: str
    target: str  # the tunable it reads and writes
    why: str  # who reads it, and what PX4 means by it


@dataclass(frozen=True, slots=True)
class FixedParam:
    """A read-only PX4 parameter that says what the emulated airship is and has."""

    name: str
    value: float
    unit: str
    why: str


_SPEED = "GDN_CRUISE_SPD"
PX4_ALIASES: tuple[ParamAlias, ...] = (
    ParamAlias("MIS_TAKEOFF_ALT", "TKO_ALT", "MAVSDK's action.get/set_takeoff_altitude"),
    ParamAlias("RTL_RETURN_ALT", "RTL_ALT", "MAVSDK's action.get/set_return_to_launch_altitude"),
    ParamAlias("NAV_ACC_RAD", "GDN_ACC_RAD", "PX4's default waypoint acceptance radius"),
    ParamAlias("NAV_LOITER_RAD", "GDN_HOVER_RAD", "loiter radius; an airship hovers inside it"),
    ParamAlias(
        "FW_AIRSPD_TRIM",
        _SPEED,
        "trim (cruise) airspeed: QGroundControl flies an airship like a fixed wing, by airspeed",
    ),
)
# QGroundControl's PX4 plugin reads these once the parameters are in, to decide whether the vehicle
# is set up (src/AutoPilotPlugins/PX4: AirframeComponent, SensorsComponent, PX4RadioComponent,
# PowerComponent, PX4AutoPilotPlugin; src/FirmwarePlugin/PX4/PX4FirmwarePlugin.cc). The device ids
# and the airspeed offset are the values PX4's SITL start-up script gives its simulated sensors.
PX4_FIXED: tuple[FixedParam, ...] = (
    FixedParam("SYS_AUTOSTART", 2507, "", "airframe: PX4's 2507 Cloudship airship (set up)"),
    FixedParam("SYS_HITL", 0, "", "not hardware in the loop (QGroundControl warns at 1)"),
    FixedParam("SYS_HAS_MAG", 1, "", "a magnetometer is fitted (SYS_STATUS says so too)"),
    FixedParam("SYS_HAS_NUM_ASPD", 1, "", "one airspeed sensor"),
    FixedParam("CAL_ACC0_ID", 1376264, "", "accelerometer device id: calibrated"),
    FixedParam("CAL_GYRO0_ID", 2293768, "", "gyroscope device id: calibrated"),
    FixedParam("CAL_MAG0_ID", 196616, "", "magnetometer device id: calibrated"),
    FixedParam("SENS_DPRES_OFF", 0.001, "Pa", "airspeed sensor offset: calibrated"),
    FixedParam("FW_ARSP_MODE", 0, "", "the airspeed sensor is used (PX4 before 1.15)"),
    FixedParam("CBRK_AIRSPD_CHK", 0, "", "airspeed checks are not circuit-broken"),
    FixedParam("COM_RC_IN_MODE", 1, "", "no RC receiver, MAVLink only (no radio setup needed)"),
    FixedParam("BAT_N_CELLS", 12, "", "battery cells (telemetry's 12S pack)"),
    FixedParam("BAT_V_CHARGED", 4.2, "V", "cell voltage when full (50.4 V the pack)"),
    FixedParam("BAT_V_EMPTY", 3.5, "V", "cell voltage when empty (42 V the pack)"),
    FixedParam(
        "FW_AIRSPD_MIN", 0.5, "m/s", f"lowest cruise airspeed accepted ({_SPEED}'s minimum)"
    ),
    FixedParam(
        "FW_AIRSPD_MAX", 13.0, "m/s", f"highest cruise airspeed accepted ({_SPEED}'s maximum)"
    ),
)
assert all(a.target in PARAM_DEFS for a in PX4_ALIASES)
assert (PX4_FIXED[-2].value, PX4_FIXED[-1].value) == (
    PARAM_DEFS[_SPEED].min,
    PARAM_DEFS[_SPEED].max,
)
assert all(
    len(n) <= 16 and n not in PARAM_DEFS for n in (x.name for x in (*PX4_ALIASES, *PX4_FIXED))
)


def parameter_table_markdown() -> str:
    """Every parameter as a Markdown table (docs/parameters.md embeds it; a test keeps it current)."""
    lines = ["| name | default | min | max | unit | meaning |", "|---|---|---|---|---|---|"]
    for d in PARAM_DEFS.values():
        lines.append(
            f"| `{d.name}` | {d.default:g} | {d.min:g} | {d.max:g} | {d.unit} | {d.description} |"
        )
    return "\n".join(lines)


def px4_parameter_table_markdown() -> str:
    """The PX4 names served over MAVLink, as a Markdown table (docs/parameters.md embeds it too)."""
    lines = ["| PX4 name | is | unit | why |", "|---|---|---|---|"]
    for a in PX4_ALIASES:
        d = PARAM_DEFS[a.target]
        lines.append(f"| `{a.name}` | `{a.target}` | {d.unit} | {a.why} |")
    for f in PX4_FIXED:
        lines.append(f"| `{f.name}` | {f.value:.10g}, read-only | {f.unit} | {f.why} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(parameter_table_markdown())
    print()
    print(px4_parameter_table_markdown())
