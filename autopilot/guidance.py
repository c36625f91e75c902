"""Layer 2 of the paper: kinematic guidance (section V-A), as pure functions.

Every function here maps the airship's planar pose and its goal to a `GuidanceReference`, the
forward airspeed and yaw-rate references the layer-3 sliding-mode controller tracks (the paper's
``u_a_ref = [u_ref 0 0 0 0 r_ref]``, eq. SFKCoutput). Altitude is not here: the SMC holds it from
its own reference. Nothing is imported from pymavlink, zenoh, asyncio or the world model; scalars
use plain `math`: a call costs 2 to 10 us in CPython on the 2-core development machine. The leg
law, most of a mission step's guidance, runs compiled (`_leg_law`, numba; about 3 us a call).

Conventions (docs/conventions.md)
---------------------------------
Positions are ``(north_m, east_m)`` pairs on the NED tangent plane (`NePoint`), velocities
``(north_mps, east_mps)``. Yaw and bearings are measured from north, positive toward east (nose
right), wrapped to [-pi, pi) by `sim_bridge.frames.wrap_pi`. Wind is the air's velocity over the
ground; an airship points "into the wind" when its nose points where the wind comes from.

State feedback kinematic control (SFKC), eqs. rho, delta, epsilon
-----------------------------------------------------------------
With ``Delta = goal - own``, ``psi`` the airship's yaw and ``psi_j`` the goal's heading::

    rho   = sqrt(Delta_E^2 + Delta_N^2) - rho_d
    zeta  = -psi + atan2(Delta_E, Delta_N) - zeta_d        (the paper's delta, eq. delta)
    eps   = -psi - zeta + psi_j

so zeta is the bearing of the goal off the nose (positive: goal to the right) and eps the goal's
heading off that bearing; ``zeta + eps = psi_j - psi`` is the heading error. For a goal at rest the
errors obey the paper's polar model (eq. modCarro)::

    rho_dot = -cos(zeta) u,   zeta_dot = sin(zeta) u / rho - r,   eps_dot = -sin(zeta) u / rho

and the control law ``u_ref = k_rho rho + k_ff v_ff``, ``r_ref = k_zeta zeta + k_eps eps``
linearises it into the closed loop of eq. modCinCarro (`closed_loop_matrix`), whose eigenvalues are
``-k_rho`` and the roots of ``s^2 + (k_zeta - k_rho) s - k_rho k_eps``: stable iff k_rho > 0,
k_eps < 0 and k_zeta > k_rho, the paper's conditions, which `SfkcGains` enforces.

Two additions the paper's robot-derived law needs on an airship (`sfkc_command`):

* **No flying backwards.** Siegwart's law reverses when the goal is behind; an airship cannot. The
  airspeed command is multiplied by `behind_speed_factor`: 1 while the goal is in the front half
  plane (the paper's law unchanged there), ``1 + cos(zeta)`` behind it, falling continuously to 0
  with the goal dead astern, so the airship slows and turns (the yaw-rate law is unchanged and
  saturates) instead of flying away from the goal. `GuidanceLimits.airspeed_min_mps` is the floor:
  0 by default (the NOAMAY turns on the spot on differential thrust); 3 m/s keeps the SMC in its
  tested 3..13 m/s range, and a goal astern is then reached through a 12 m turn (3 / 0.25).
* **Saturation** of both references to `GuidanceLimits`.

The same law serves all the paper's modes, with the goal chosen per mode: a virtual goal ahead
of the follower's slot (`follow_slot`, which explains why not the slot itself), a carrot on the
leg (`waypoint_reference`), the target (`target_reference`, WALK). The last two steer over the
ground rather than by the yaw, since their goal headings are ground directions and a crosswind
would otherwise leave a standing offset: the target walk steers the course
(`course_over_ground_rad`), the leg law the heading that the wind triangle gives for its
line-of-sight course (`heading_for_course_rad`), and a fly-by waypoint is turned through on an
arc tangent to both legs (`fly_by_arc`, `fly_by_reference`). Hovering
(`hover_reference`) is a velocity field, since a goal that must be held, nose into the wind, at
zero ground speed is where the polar errors are undefined; the autopilot's default target walk
(`pursuit_reference`) is one too, the target's velocity plus a closing speed, so that the airship
keeps pace with a moving target rather than overtaking it.

Feed-forward (the paper's y_ref(k) and V_tref)
----------------------------------------------
`slot_position` is the follower's equilibrium point y_ref; `SlotVelocityEstimator.update`
differences it, ``V_tref = (y_ref(k) - y_ref(k-1)) / T_s``, through a first-order filter. That
velocity is over the ground; the airspeed that keeps pace with the slot is its air-relative
magnitude `feedforward_airspeed_mps` (equal to it in calm air, larger into a headwind).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.geofence import distance_to_segment_m
from sim_bridge.frames import wrap_pi
from sim_bridge.jit import njit
from sim_bridge.param_schema import check_bounds, spec

_njit = njit(cache=True)  # the leg law is a kernel (sim_bridge/jit.py): most of a mission step
# The convention's own function, called without numba's dispatcher (the same code; about 0.1 us
# less per call on Python floats, and guidance wraps two or three angles per call).
_wrap_pi = getattr(wrap_pi, "py_func", wrap_pi)

NePoint = tuple[float, float]
"""A position ``(north_m, east_m)`` or a velocity ``(north_mps, east_mps)`` on the NED plane."""

# --- Numbers from the paper (section VI-A) and the design choices documented where used ---------
HOVER_RADIUS_M = 20.0  # radius of the hovering areas (paper VI-A: "chosen limit radius of 20 m")
# Followers "see their given formation point as a hover point of radius 1 m" (paper VI-A).
FOLLOWER_HOVER_RADIUS_M = 1.0
TARGET_LIMIT_DISTANCE_M = 20.0  # WALK -> STOP distance of the walk-stop-walk target tracking
TARGET_HYSTERESIS_FACTOR = 1.25  # STOP -> WALK when farther than limit * this (see target_phase)
# Below this target ground speed (m/s) its course is noise (a GNSS velocity is good to about
# 0.1-0.2 m/s; a person walks at 1.4 m/s), and target_reference fades the course out.
TARGET_MOVING_MIN_SPEED_MPS = 0.5
# The follower's virtual goal is max(FOLLOWER_LOOKAHEAD_MIN_M, FOLLOWER_LOOKAHEAD_S * v_ff) ahead
# of its slot (see follow_slot): 10 s keeps its lateral loop stable with a factor 3 at any speed.
FOLLOWER_LOOKAHEAD_S = 10.0
FOLLOWER_LOOKAHEAD_MIN_M = 20.0
# Over the sliding-mode loop of the 6-DOF airship the yaw rate follows its reference with a lag of
# about 0.6 s (a first-order fit to r against r_ref over the paper's formation waypoint run: RMS
# residual 0.024 rad/s at 0.6 s, against 0.048 rad/s at the kinematic model's 2.5 s), so
# follow_slot's stability condition D > tau_r (k_zeta - k_eps) V / k_zeta asks only 0.8 s * V;
# 3.5 s keeps a factor 4.5 over it and follows the slot's gust-driven motion much closer
# (followers' mean error 8.7 m against 13.0 m with 10 s and 20 m, moderate turbulence).
FOLLOWER_LOOKAHEAD_SMC_S = 3.5
FOLLOWER_LOOKAHEAD_SMC_MIN_M = 10.0
# Time constant (s) of the slot-velocity filter (see SlotVelocityEstimator).
SLOT_VELOCITY_TIME_CONSTANT_S = 2.0
# Over the sliding-mode loop the airspeed follows its reference with a lag of about 1.5 s (a
# first-order fit to the followers' airspeed against u_ref over the formation waypoint run), not
# the kinematic model's 4 s, so the slot-velocity filter may be shorter: 0.5 s still cuts the
# differenced jitter several times at 10 Hz, and the slot's gust-driven speed changes reach the
# feed-forward 1.5 s sooner (followers' mean slot error on the paper's formation waypoint run over
# seeds 1-6: 4.7 m, against 4.9 m with 1 s and 5.6 m with 2 s).
SLOT_VELOCITY_TIME_CONSTANT_SMC_S = 0.5
# A heading command more than this off the nose is reached by turning on the way the airship
# already turns (see ground_velocity_reference).
TURN_COMMIT_RAD = math.radians(150.0)
# A fly-by turn passes its waypoint at most this share of the acceptance radius away, so that the
# waypoint is still reached (see fly_by_turn_distance_m).
FLY_BY_MAX_MISS_FRACTION = 1.0
# Before a corner whose fly-by arc is tighter than the cruise speed turns on, the airship slows
# at this rate (m/s^2) so that it reaches the arc at the speed that flies it. The 6-DOF NOAMAY
# under the SMC, told to slow from 10 to 2 m/s in calm air, loses 6.6 m/s in the first 4 s
# (1.65 m/s^2; 1.5 m/s^2 from 7 m/s): the plan asks for half of that, for the SMC's lag and wind.
CORNER_DECELERATION_MPS2 = 0.8
# The slowest corner speed (m/s) the approach asks for: below it the NOAMAY turns on the spot
# anyway (the SMC holds about 0.8 m/s when told 1 m/s), and a waypoint is still reached by
# passing its finish line (`passed_finish_line`) if the arc is not held.
CORNER_SPEED_MIN_MPS = 1.0
# Closer than this (m) the bearing to a goal is undefined (see sfkc_errors).
_COINCIDENT_M = 1e-6


# --- Configuration ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SfkcGains:
    """Gains of the SFKC law ``u_ref = k_rho rho + k_ff v_ff``, ``r_ref = k_zeta zeta + k_eps eps``.

    Validated against the paper's stability conditions k_rho > 0, k_eps < 0, k_zeta > k_rho
    (the eigenvalues of eq. modCinCarro), then against the schema bounds.

    Defaults, for the 10 m NOAMAY at 3..13 m/s (speed lag tau_u = 4 s, yaw-rate lag tau_r = 2.5 s,
    yaw rate limited to 0.25 rad/s; sim_bridge/kinematic.py derives these):

    * k_rho = 0.1 1/s: the distance error closes with a 10 s time constant; a 50 m slot error asks
      5 m/s on top of the feed-forward, and the 13 m/s limit is reached only beyond 130 m. With the
      4 s speed lag the distance loop 4 s^2 + s + 0.1 has a damping of 0.79. It also keeps
      k_rho < r_max / 2 = 0.125 1/s: a goal abeam at rho then lies outside the turning circle
      (radius k_rho rho / r_max < rho / 2), so the law never orbits a fixed goal.
    * k_zeta = 0.35, k_eps = -0.1 1/s: the angle block s^2 + 0.25 s + 0.01 = (s + 0.05)(s + 0.2),
      real poles (the heading does not overshoot), time constants 5 s and 20 s; all three poles
      are {-0.05, -0.1, -0.2}. The yaw rate saturates for |zeta| > 0.25 / 0.35 rad = 41 deg.
      With the 2.5 s yaw-rate lag the bearing loop 2.5 s^2 + s + (k_zeta - k_rho) has a damping
      of 0.63. Siegwart's condition for the nonlinear law to converge with the goal kept ahead,
      k_zeta + 5/3 k_eps - 2/pi k_rho > 0, holds with a margin of 0.12 1/s.
    * k_ff = 1: the full slot speed is fed forward (the paper's u_ref ~ V_tref).
    """

    k_rho_per_s: float = field(
        default=0.1, metadata=spec(0.0, 5.0, "1/s", "distance gain k_rho (paper: > 0)")
    )
    k_zeta_per_s: float = field(
        default=0.35, metadata=spec(0.0, 10.0, "1/s", "bearing gain k_zeta (paper: > k_rho)")
    )
    k_eps_per_s: float = field(
        default=-0.1, metadata=spec(-10.0, 0.0, "1/s", "goal-heading gain k_eps (paper: < 0)")
    )
    k_ff: float = field(
        default=1.0, metadata=spec(0.0, 2.0, "1", "feed-forward gain on the slot speed")
    )

    def __post_init__(self) -> None:
        kr, kz, ke = self.k_rho_per_s, self.k_zeta_per_s, self.k_eps_per_s
        if not kr > 0.0:
            raise ValueError(f"SfkcGains violates the stability condition k_rho > 0 (k_rho = {kr})")
        if not ke < 0.0:
            raise ValueError(f"SfkcGains violates the stability condition k_eps < 0 (k_eps = {ke})")
        if not kz > kr:
            raise ValueError(
                f"SfkcGains violates the stability condition k_zeta > k_rho "
                f"(k_zeta = {kz}, k_rho = {kr})"
            )
        check_bounds(self)


@dataclass(frozen=True, slots=True)
class GuidanceLimits:
    """Saturation of the references sent to the SMC.

    The SMC was tested from 3 to 13 m/s (paper V-B); the floor defaults to 0 so that hovering in
    calm air and turning on the spot stay possible (the NOAMAY's thrusters work at zero airspeed).
    0.25 rad/s is below the airship's 0.3 rad/s yaw-rate limit (sim_bridge/kinematic.py), leaving
    the SMC a margin against gusts (CRUISE, which holds an airspeed asked from outside, turns at
    that envelope's own limit instead: modes.CruiseMode).
    """

    airspeed_min_mps: float = field(
        default=0.0, metadata=spec(0.0, 15.0, "m/s", "floor of the airspeed reference")
    )
    airspeed_max_mps: float = field(
        default=13.0, metadata=spec(0.0, 15.0, "m/s", "ceiling of the airspeed reference")
    )
    yaw_rate_max_radps: float = field(
        default=0.25, metadata=spec(0.0, 1.0, "rad/s", "magnitude limit of the yaw-rate reference")
    )

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.airspeed_min_mps > self.airspeed_max_mps:
            raise ValueError(
                f"GuidanceLimits.airspeed_min_mps = {self.airspeed_min_mps} m/s is above "
                f"airspeed_max_mps = {self.airspeed_max_mps} m/s"
            )


@dataclass(frozen=True, slots=True)
class HoverGains:
    """Gains of the station-keeping law `hover_reference`.

    * k_pos = 0.1 1/s: the ground velocity asked toward the centre per metre off it. With the 4 s
      speed lag the position loop 4 s^2 + s + 0.1 has a damping of 0.79.
    * 1.5 m/s inside the circle: in the paper's 3 m/s wind the nose then stays within
      atan(1.5 / 3) = 27 deg of the wind however the airship is displaced, and the approach to the
      centre is gentle (2 s of braking). Outside, the limit rises linearly to 4 m/s at twice the
      radius, so the airship comes back quickly without a step in the reference at the edge.
    * k_psi = 0.2 1/s: the heading loop with the 2.5 s yaw-rate lag has a damping of 0.71.
    * 0.3 m/s: below this air-relative speed the direction of the needed air velocity is
      meaningless; the nose is pointed into the wind instead (the paper's lowest trim airspeed).
    """

    k_pos_per_s: float = field(
        default=0.1, metadata=spec(0.0, 2.0, "1/s", "ground velocity toward the centre per metre")
    )
    v_inside_max_mps: float = field(
        default=1.5, metadata=spec(0.0, 15.0, "m/s", "ground speed limit inside the circle")
    )
    v_outside_max_mps: float = field(
        default=4.0, metadata=spec(0.0, 15.0, "m/s", "ground speed limit at twice the radius")
    )
    k_psi_per_s: float = field(
        default=0.2, metadata=spec(0.0, 5.0, "1/s", "yaw rate per radian of heading error")
    )
    max_nose_off_wind_rad: float = field(
        default=math.pi / 2,
        metadata=spec(
            0.0, math.pi / 2, "rad", "inside the circle, the nose stays this close to the wind"
        ),
    )
    heading_min_airspeed_mps: float = field(
        default=0.3,
        metadata=spec(0.0, 5.0, "m/s", "air speed below which the nose points into the wind"),
    )

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.v_outside_max_mps < self.v_inside_max_mps:
            raise ValueError(
                f"HoverGains.v_outside_max_mps = {self.v_outside_max_mps} m/s is below "
                f"v_inside_max_mps = {self.v_inside_max_mps} m/s"
            )


DEFAULT_GAINS = SfkcGains()
# The follower law's gains over the sliding-mode loop, whose airspeed lags its reference by about
# 1.5 s and its yaw rate by 0.6 s (the defaults are sized for the kinematic model's 4 s and 2.5 s):
# k_rho = 0.2 1/s closes a slot's along-track error with a 5 s time constant (distance loop
# 1.5 s^2 + s + 0.2: damping 0.91); k_zeta = 1.0, k_eps = -0.3 1/s hold the follower on the line
# of its lookahead goal about 3 times as stiffly (bearing loop 0.6 s^2 + s + 0.8: damping 0.72),
# against gusts each airship meets on its own. Siegwart's condition
# k_zeta + 5/3 k_eps - 2/pi k_rho > 0 holds with a margin of 0.37 1/s. Followers' mean slot error on
# the paper's formation waypoint run over seeds 1-6: 4.7 m against 6.1 m with the defaults.
FOLLOWER_GAINS_SMC = SfkcGains(k_rho_per_s=0.2, k_zeta_per_s=1.0, k_eps_per_s=-0.3)
DEFAULT_LIMITS = GuidanceLimits()
DEFAULT_HOVER_GAINS = HoverGains()


# --- Messages -----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SfkcErrors:
    """The SFKC's polar errors (eqs. rho, delta, epsilon)."""

    rho_m: float  # distance to the goal minus the desired distance rho_d (m)
    zeta_rad: float  # bearing of the goal off the nose minus zeta_d, positive right, wrapped
    eps_rad: float  # goal heading off the bearing of the goal, wrapped


@dataclass(frozen=True, slots=True)
class GuidanceReference:
    """References for the layer-3 SMC (eq. SFKCoutput); the other four components are zero."""

    airspeed_mps: float  # forward airspeed u_ref along the body x axis (m/s), >= 0
    yaw_rate_radps: float  # yaw rate r_ref about body z (down) (rad/s), positive nose right


@dataclass(frozen=True, slots=True)
class PlanarPose:
    """An airship's horizontal pose on the NED plane."""

    north_m: float
    east_m: float
    yaw_rad: float  # heading of the nose from north, positive toward east

    @property
    def ne_m(self) -> NePoint:
        return (self.north_m, self.east_m)


@dataclass(frozen=True, slots=True)
class FormationSlot:
    """A follower's place relative to its leader: the paper's rho_{i,d} and zeta_{i,d}.

    The slot is ``rho_d_m`` from the leader, in the direction ``leader_yaw + zeta_d_rad`` taken
    backwards (`slot_position`): zeta_d = 0 is straight behind, zeta_d > 0 behind and to the
    leader's left, zeta_d < 0 behind and to its right.
    """

    rho_d_m: float
    zeta_d_rad: float


class TargetPhase(enum.Enum):
    """Phase of the walk-stop-walk target tracking."""

    WALK = "walk"  # SFKC toward the target at the constant tracking airspeed
    STOP = "stop"  # hover over the target's current position


# --- SFKC ---------------------------------------------------------------------------------------


def sfkc_errors(
    own_ne_m: NePoint,
    own_yaw_rad: float,
    goal_ne_m: NePoint,
    goal_yaw_rad: float,
    rho_d_m: float = 0.0,
    zeta_d_rad: float = 0.0,
) -> SfkcErrors:
    """The polar errors of eqs. (rho), (delta) and (epsilon), with Delta = goal - own.

    When the airship is on the goal (closer than 1 um) the bearing is undefined; it is then taken
    as ``goal_yaw + zeta_d``, the bearing of the law's converged approach, which gives
    ``zeta = goal_yaw - own_yaw`` and ``eps = 0``: the law turns the nose to the goal heading.
    """
    d_n = goal_ne_m[0] - own_ne_m[0]
    d_e = goal_ne_m[1] - own_ne_m[1]
    dist = math.hypot(d_e, d_n)
    bearing = math.atan2(d_e, d_n) if dist > _COINCIDENT_M else goal_yaw_rad + zeta_d_rad
    zeta = _wrap_pi(-own_yaw_rad + bearing - zeta_d_rad)
    return SfkcErrors(dist - rho_d_m, zeta, _wrap_pi(-own_yaw_rad - zeta + goal_yaw_rad))


def behind_speed_factor(zeta_rad: float) -> float:
    """Airspeed factor for a goal at zeta off the nose: 1 ahead, ``1 + cos(zeta)`` behind.

    Continuous, 1 at |zeta| <= pi/2 and 0 with the goal dead astern (see the module docstring).
    """
    c = math.cos(zeta_rad)
    return 1.0 if c >= 0.0 else 1.0 + c


def _reference(
    airspeed_mps: float, yaw_rate_radps: float, limits: GuidanceLimits
) -> GuidanceReference:
    """The references saturated to the limits."""
    r_max = limits.yaw_rate_max_radps
    return GuidanceReference(
        min(max(airspeed_mps, limits.airspeed_min_mps), limits.airspeed_max_mps),
        min(max(yaw_rate_radps, -r_max), r_max),
    )


def sfkc_command(
    errors: SfkcErrors,
    gains: SfkcGains = DEFAULT_GAINS,
    v_ff_mps: float = 0.0,
    limits: GuidanceLimits = DEFAULT_LIMITS,
) -> GuidanceReference:
    """The SFKC law: ``u = (k_rho rho + k_ff v_ff) behind_speed_factor(zeta)``,
    ``r = k_zeta zeta + k_eps eps``, both saturated to the limits."""
    zeta = errors.zeta_rad
    u = (gains.k_rho_per_s * errors.rho_m + gains.k_ff * v_ff_mps) * behind_speed_factor(zeta)
    return _reference(u, gains.k_zeta_per_s * zeta + gains.k_eps_per_s * errors.eps_rad, limits)


def closed_loop_matrix(gains: SfkcGains) -> np.ndarray:
    """The paper's linearised closed-loop dynamic matrix (eq. modCinCarro), on (rho, zeta, eps)."""
    kr, kz, ke = gains.k_rho_per_s, gains.k_zeta_per_s, gains.k_eps_per_s
    return np.array(
        [
            [-kr, 0.0, 0.0],
            [0.0, -(kz - kr), -ke],
            [0.0, -kr, 0.0],
        ]
    )


def is_stable(gains: SfkcGains) -> bool:
    """Whether every eigenvalue of `closed_loop_matrix` has a negative real part."""
    return bool(np.max(np.linalg.eigvals(closed_loop_matrix(gains)).real) < 0.0)


# --- Formation: slot and feed-forward -----------------------------------------------------------


def slot_position(
    leader_ne_m: NePoint, leader_yaw_rad: float, rho_d_m: float, zeta_d_rad: float
) -> NePoint:
    """The follower's equilibrium point, the paper's y_ref(k)::

    y_ref = leader - rho_d [cos(psi_j + zeta_d), sin(psi_j + zeta_d)]

    zeta_d = 0 puts it rho_d straight behind the leader; zeta_d > 0 behind and to its left.
    """
    a = leader_yaw_rad + zeta_d_rad
    return (leader_ne_m[0] - rho_d_m * math.cos(a), leader_ne_m[1] - rho_d_m * math.sin(a))


@dataclass(frozen=True, slots=True)
class SlotVelocityEstimator:
    """Filter state of the slot velocity V_tref = (y_ref(k) - y_ref(k-1)) / T_s.

    The raw difference is passed through a first-order low-pass of time constant
    ``time_constant_s``: a leader in turbulence jitters by centimetres about its path from one
    sample to the next, and differencing divides that by T_s (5 cm at 10 Hz is 0.5 m/s of noise).
    The default 2 s cuts that noise about 30 times at 10 Hz for uncorrelated jitter (the
    differenced jitter has its power at high frequency; white velocity noise would be cut by
    sqrt(2 tau / T_s) = 6), while staying short next to the follower's 4 s speed lag and its 10 s
    distance loop (1 / k_rho), so it adds little lag. 0 gives the paper's raw difference.

    Start with ``SlotVelocityEstimator()``: the first `update` only stores the slot (the velocity
    stays zero), the second seeds the filter with the raw difference so a follower joining a
    moving leader does not wait for the filter to rise from zero. Reset by starting again.
    """

    time_constant_s: float = SLOT_VELOCITY_TIME_CONSTANT_S
    last_slot_ne_m: NePoint | None = None  # the slot at the previous update (m)
    v_ne_mps: NePoint = (0.0, 0.0)  # filtered slot velocity over the ground, NED (m/s)
    seeded: bool = False  # whether v_ne_mps holds an estimate yet

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_constant_s) and self.time_constant_s >= 0.0):
            raise ValueError(f"time_constant_s must be finite and >= 0, got {self.time_constant_s}")

    @property
    def speed_mps(self) -> float:
        """Magnitude of the filtered slot velocity (the norm of the filtered vector, so noise
        averages out instead of biasing the speed upward)."""
        return math.hypot(self.v_ne_mps[0], self.v_ne_mps[1])

    def update(self, slot_ne_m: NePoint, dt_s: float) -> tuple[SlotVelocityEstimator, float]:
        """(new state, v_ff_mps): the slot at this sample and the time since the last one.

        dt_s == 0 (a duplicate frame) returns the state unchanged; dt_s < 0 raises (a reset:
        start a new estimator). v_ff_mps is the filtered slot speed over the ground; in wind pass
        ``feedforward_airspeed_mps(state.v_ne_mps, wind)`` to the SFKC instead.
        """
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s must be finite and >= 0, got {dt_s}")
        last = self.last_slot_ne_m
        slot = (float(slot_ne_m[0]), float(slot_ne_m[1]))
        if last is None:
            new = SlotVelocityEstimator(self.time_constant_s, slot, self.v_ne_mps, False)
            return new, new.speed_mps
        if dt_s == 0.0:
            return self, self.speed_mps
        raw_n = (slot[0] - last[0]) / dt_s
        raw_e = (slot[1] - last[1]) / dt_s
        if self.seeded:
            # Exact discretisation of tau v_dot = raw - v for raw held over the step.
            a = 1.0 if self.time_constant_s == 0.0 else -math.expm1(-dt_s / self.time_constant_s)
            v_n, v_e = self.v_ne_mps
            raw_n = v_n + a * (raw_n - v_n)
            raw_e = v_e + a * (raw_e - v_e)
        new = SlotVelocityEstimator(self.time_constant_s, slot, (raw_n, raw_e), True)
        return new, math.hypot(raw_n, raw_e)


def feedforward_airspeed_mps(v_ground_ne_mps: NePoint, wind_ne_mps: NePoint) -> float:
    """Airspeed that moves with a ground velocity in a wind: ``|v_ground - wind|``."""
    return math.hypot(v_ground_ne_mps[0] - wind_ne_mps[0], v_ground_ne_mps[1] - wind_ne_mps[1])


def follower_lookahead_m(
    v_ff_mps: float,
    lookahead_s: float = FOLLOWER_LOOKAHEAD_S,
    lookahead_min_m: float = FOLLOWER_LOOKAHEAD_MIN_M,
) -> float:
    """Distance L of the follower's virtual goal ahead of its slot: ``max(L_min, T v_ff)``."""
    return max(lookahead_min_m, lookahead_s * v_ff_mps)


def follower_heading_rad(
    v_slot_ne_mps: NePoint, wind_ne_mps: NePoint, leader_yaw_rad: float
) -> float:
    """The heading a follower keeps pace with its slot on: the direction of the air velocity
    ``v_slot - wind`` that makes the slot's ground velocity in this follower's own wind (the
    direction `feedforward_airspeed_mps` is the magnitude of), or the leader's yaw when that air
    velocity is below `HoverGains`' 0.3 m/s heading threshold, where its direction is noise.

    Why not the leader's yaw (the paper's psi_j): each airship meets its own gusts, and its crab
    angle is its own. Over a 7 m/s leg a 2.5 m/s difference in crosswind turns the needed nose by
    about 20 degrees, and a follower steered to a goal ahead along the leader's nose settles
    beside its slot, some ``L tan(difference)`` downwind (5 m with a 17 m lookahead L). Hovering,
    the slot is at rest and the heading is into this follower's own wind, as the hover law's.
    (On the paper's formation waypoint run, seeds 1-6: followers' mean slot error 4.7 m, against
    7.4 m steering by the leader's yaw.)
    """
    va_n = v_slot_ne_mps[0] - wind_ne_mps[0]
    va_e = v_slot_ne_mps[1] - wind_ne_mps[1]
    if math.hypot(va_n, va_e) < DEFAULT_HOVER_GAINS.heading_min_airspeed_mps:
        return leader_yaw_rad
    return math.atan2(va_e, va_n)


def follow_slot(
    own: PlanarPose,
    leader: PlanarPose,
    slot: FormationSlot,
    v_ff_mps: float,
    gains: SfkcGains = DEFAULT_GAINS,
    limits: GuidanceLimits = DEFAULT_LIMITS,
    hover_radius_m: float = FOLLOWER_HOVER_RADIUS_M,
    lookahead_s: float = FOLLOWER_LOOKAHEAD_S,
    lookahead_min_m: float = FOLLOWER_LOOKAHEAD_MIN_M,
    frame_rad: float | None = None,
    heading_rad: float | None = None,
) -> GuidanceReference:
    """The follower law: the SFKC toward the slot, goal heading ``heading_rad``.

    **Slot frame.** The slot is `slot_position` about the leader turned by ``frame_rad``, the
    direction the formation faces; None takes the leader's yaw (the paper's psi_j). A swarm passes
    the leader's course over the ground, low-passed (`swarm.formation.CourseFilter`): in a
    crosswind the leader crabs, and in a hover it turns its nose into the wind, and with the yaw
    as the frame the slots would swing about it by the crab or the hover turn (30 m slots by
    90 degrees sweep 47 m).

    **Goal heading.** The virtual goal is the lookahead ahead of the slot along ``heading_rad``,
    which is also the SFKC's goal heading; None takes the leader's yaw (the paper's psi_j). The
    autopilot passes `follower_heading_rad`, the nose that keeps pace with the slot in this
    follower's own wind, so that a follower crabs by its own wind rather than by its leader's.
    (Steering the courses instead, with the lookahead along the leader's course, did worse on the
    6-DOF airships in a hover: 21.7 m against 13.1 m.)
    """
    psi_j = leader.yaw_rad if heading_rad is None else heading_rad
    c, s = math.cos(psi_j), math.sin(psi_j)
    a = (leader.yaw_rad if frame_rad is None else frame_rad) + slot.zeta_d_rad
    slot_n = leader.north_m - slot.rho_d_m * math.cos(a)  # slot_position, inlined
    slot_e = leader.east_m - slot.rho_d_m * math.sin(a)
    look = max(lookahead_min_m, lookahead_s * v_ff_mps)
    e = sfkc_errors(own.ne_m, own.yaw_rad, (slot_n + look * c, slot_e + look * s), psi_j, look)
    zeta = e.zeta_rad
    u_ff = gains.k_ff * v_ff_mps
    u = (gains.k_rho_per_s * e.rho_m + u_ff) * behind_speed_factor(zeta)
    r = gains.k_zeta_per_s * zeta + gains.k_eps_per_s * e.eps_rad
    d = math.hypot(own.north_m - slot_n, own.east_m - slot_e)
    if d < 2.0 * hover_radius_m:
        w = max(d - hover_radius_m, 0.0) / hover_radius_m
        r_hold = gains.k_zeta_per_s * _wrap_pi(psi_j - own.yaw_rad)
        u = w * u + (1.0 - w) * u_ff
        r = w * r + (1.0 - w) * r_hold
    return _reference(u, r, limits)


# --- Hover (station keeping) --------------------------------------------------------------------


def nose_into_wind_error_rad(own_yaw_rad: float, wind_ne_mps: NePoint) -> float:
    """Angle of the nose off the direction the wind comes from, wrapped, positive nose right.

    NaN in calm air (exactly zero wind), where the direction is undefined.
    """
    w_n, w_e = wind_ne_mps
    if w_n == 0.0 and w_e == 0.0:
        return math.nan
    return _wrap_pi(own_yaw_rad - math.atan2(-w_e, -w_n))


def hover_reference(
    own_ne_m: NePoint,
    own_yaw_rad: float,
    centre_ne_m: NePoint,
    radius_m: float,
    wind_ne_mps: NePoint,
    gains_hover: HoverGains = DEFAULT_HOVER_GAINS,
    limits: GuidanceLimits = DEFAULT_LIMITS,
    *,
    turning_radps: float = 0.0,
) -> GuidanceReference:
    """Station keeping within ``radius_m`` of the centre (paper: 20 m), nose into the wind.

    1. Desired ground velocity ``v_g = k_pos (centre - own)``, its magnitude limited to
       ``v_inside_max`` inside the circle, rising linearly to ``v_outside_max`` at twice the radius.
    2. Needed air velocity ``v_a = v_g - wind`` (docs/conventions.md).
    3. Heading command: the direction of v_a when ``|v_a| >= heading_min_airspeed``, otherwise
       into the wind (where it comes from), or with no wind either the current yaw.
       Near the centre v_g is small and v_a = -wind: the nose points into the wind and the
       airspeed equals the wind speed, which holds the airship still over the ground.
    4. Airspeed: the projection of v_a on the nose, ``|v_a| cos(angle nose to v_a)``, clamped at
       0 (the airship does not push while pointing away; it turns first).
    5. Yaw rate ``k_psi wrap(heading_cmd - yaw)``. Both saturated to ``limits``: a floor
       airspeed_min > 0 turns the hover into a loiter in calm air. ``turning_radps`` (the last
       yaw-rate reference) keeps a large turn going the way it began (`ground_velocity_reference`).
    """
    g = gains_hover
    d_n = centre_ne_m[0] - own_ne_m[0]
    d_e = centre_ne_m[1] - own_ne_m[1]
    dist = math.hypot(d_n, d_e)
    if radius_m > 0.0:
        blend = min(max((dist - radius_m) / radius_m, 0.0), 1.0)
        v_lim = g.v_inside_max_mps + (g.v_outside_max_mps - g.v_inside_max_mps) * blend
    else:
        v_lim = g.v_outside_max_mps
    scale = min(g.k_pos_per_s, v_lim / dist) if dist > _COINCIDENT_M else 0.0
    w_n, w_e = wind_ne_mps
    vg_n, vg_e = scale * d_n, scale * d_e
    wind_speed = math.hypot(w_n, w_e)
    if (
        g.max_nose_off_wind_rad < math.pi / 2
        and wind_speed > g.heading_min_airspeed_mps
        and dist <= radius_m
    ):
        # Inside the circle, limit the crosswind part of the asked ground velocity so the needed air
        # velocity (and so the nose) stays within max_nose_off_wind of the wind's direction, and
        # its downwind part to the wind speed less the heading threshold: the airship drifts back
        # downwind by slowing down, nose still into the wind, instead of turning round to fly
        # downwind faster than the wind (which a light wind would otherwise ask for).
        u_n, u_e = w_n / wind_speed, w_e / wind_speed
        along = min(vg_n * u_n + vg_e * u_e, wind_speed - g.heading_min_airspeed_mps)
        cross = -vg_n * u_e + vg_e * u_n
        limit = max(wind_speed - along, 0.0) * math.tan(g.max_nose_off_wind_rad)
        cross = max(-limit, min(limit, cross))
        vg_n, vg_e = along * u_n - cross * u_e, along * u_e + cross * u_n
    return ground_velocity_reference(
        own_yaw_rad, (vg_n, vg_e), wind_ne_mps, g, limits, turning_radps=turning_radps
    )


def ground_velocity_reference(
    own_yaw_rad: float,
    v_ground_ne_mps: NePoint,
    wind_ne_mps: NePoint,
    gains_hover: HoverGains = DEFAULT_HOVER_GAINS,
    limits: GuidanceLimits = DEFAULT_LIMITS,
    *,
    turning_radps: float = 0.0,
    nose_wind_below_mps: float = 0.0,
) -> GuidanceReference:
    """References that fly a wanted ground velocity (steps 2-5 of `hover_reference`).

    The needed air velocity is ``v_ground - wind``; the nose goes along it (into the wind when it is
    below ``heading_min_airspeed``, or holds with no wind either), the airspeed is its projection on
    the nose, never negative. Also what the swarm controllers' velocity commands are flown with.

    ``nose_wind_below_mps`` (the VELOCITY mode's GDN_VEL_NOSE; 0 here, as the hover law wants):
    while the needed air speed ``a`` is below it, the nose is aimed between the air velocity and
    the wind's eye, at the unit vectors' blend ``(a / v) along + (1 - a / v) into the wind``
    (``v`` = nose_wind_below_mps), so it faces the wind at ``a = 0`` and follows the air velocity
    from ``a = v`` up. Why: an airship asked to keep pace with something moving downwind at about
    the wind's speed needs almost no air speed, and the direction of that little air velocity
    wanders with every gust; its nose wandered with it (the paper's Boids target cell, seed 12,
    the target walking east with the 3 m/s west wind: the seven noses between 74 deg left and 40
    deg right of north at t = 104-110 s). When the target stopped, each had to turn 60-130 deg
    into the wind before it could push at all (the airspeed is the projection on the nose), and
    drifted on with the wind at 3 m/s meanwhile: the swarm centre overshot the stop by 18 m. The
    paper keeps a hovering airship facing the wind, "a technical constraint necessary to minimize
    drag and increase maneuverability" (section II); this is that nose for a slow air velocity.
    The push is still the air velocity's projection on the nose, so what is given up is the part
    of a slow air velocity across the wind (at most ``v`` of ground speed, and the position loops
    above take it back).

    A heading command nearly astern (more than `TURN_COMMIT_RAD` off the nose) is reached by
    going on turning the way the airship already turns (the sign of ``turning_radps``, the last
    yaw-rate reference; 0 takes the shortest way): in a light wind whose direction wanders, the
    shortest way flips from side to side as the wind swings across the tail, and the airship
    would rock its nose back and forth instead of coming round.
    """
    g = gains_hover
    w_n, w_e = wind_ne_mps
    va_n = v_ground_ne_mps[0] - w_n
    va_e = v_ground_ne_mps[1] - w_e
    air = math.hypot(va_n, va_e)
    wind = math.hypot(w_n, w_e)
    if wind >= g.heading_min_airspeed_mps and air < nose_wind_below_mps:
        share = air / nose_wind_below_mps  # of the air velocity's direction; the rest the wind's
        h_n = -(1.0 - share) * w_n / wind + (share * va_n / air if air > 0.0 else 0.0)
        h_e = -(1.0 - share) * w_e / wind + (share * va_e / air if air > 0.0 else 0.0)
        # the blend of the two unit vectors has no direction only for an air velocity exactly
        # downwind at share 1/2; the nose then holds
        heading = math.atan2(h_e, h_n) if math.hypot(h_n, h_e) > 1e-9 else own_yaw_rad
    elif air >= g.heading_min_airspeed_mps:
        heading = math.atan2(va_e, va_n)
    elif wind >= g.heading_min_airspeed_mps:
        heading = math.atan2(-w_e, -w_n)
    else:
        heading = own_yaw_rad
    u = max(va_n * math.cos(own_yaw_rad) + va_e * math.sin(own_yaw_rad), 0.0)
    error = _wrap_pi(heading - own_yaw_rad)
    if abs(error) > TURN_COMMIT_RAD and turning_radps * error < 0.0:
        error -= math.copysign(2.0 * math.pi, error)  # keep turning the way the turn began
    return _reference(u, g.k_psi_per_s * error, limits)


# --- Waypoint path following --------------------------------------------------------------------


def course_over_ground_rad(own_yaw_rad: float, airspeed_mps: float, wind_ne_mps: NePoint) -> float:
    """Direction of the ground velocity ``airspeed * nose + wind``, or the yaw when that velocity
    is below 0.3 m/s (the heading threshold of `HoverGains`), where its direction is noise.

    `waypoint_reference` and `target_reference` steer this course instead of the yaw: their goal
    headings are directions over the ground, and with the yaw a crosswind w would leave the
    airship flying at the crab angle asin(w / u) off its goal, a lookahead L off the track by
    about L tan(crab) (26 m for 3 m/s across a 6 m/s leg with L = 60 m). With the course the
    law converges onto the track and the nose takes up the crab angle by itself. The yaw rate
    turns the course at ``d course / d yaw = u (u + w . nose) / |v_ground|^2``, 1 in calm air.
    """
    v_n = airspeed_mps * math.cos(own_yaw_rad) + wind_ne_mps[0]
    v_e = airspeed_mps * math.sin(own_yaw_rad) + wind_ne_mps[1]
    if math.hypot(v_n, v_e) < DEFAULT_HOVER_GAINS.heading_min_airspeed_mps:
        return own_yaw_rad
    return math.atan2(v_e, v_n)


def _leg(leg_start_ne_m: NePoint, leg_end_ne_m: NePoint) -> tuple[float, float, float]:
    """(unit north, unit east, length) of a leg; a zero-length leg points north."""
    t_n = leg_end_ne_m[0] - leg_start_ne_m[0]
    t_e = leg_end_ne_m[1] - leg_start_ne_m[1]
    length = math.hypot(t_n, t_e)
    if length <= _COINCIDENT_M:
        return 1.0, 0.0, 0.0
    return t_n / length, t_e / length, length


def along_track_m(own_ne_m: NePoint, leg_start_ne_m: NePoint, leg_end_ne_m: NePoint) -> float:
    """Distance from the leg's start along the leg to the projection of own position (m).

    Negative before the start, beyond the leg's length past its end; 0 on a zero-length leg.
    """
    t_n, t_e, length = _leg(leg_start_ne_m, leg_end_ne_m)
    if length == 0.0:
        return 0.0
    return (own_ne_m[0] - leg_start_ne_m[0]) * t_n + (own_ne_m[1] - leg_start_ne_m[1]) * t_e


def cross_track_error_m(own_ne_m: NePoint, leg_start_ne_m: NePoint, leg_end_ne_m: NePoint) -> float:
    """Signed distance of own position off the leg's line (m), positive right of track.

    "Right" is as seen flying the leg from start to end: on a northbound leg, east is right.
    0 on a zero-length leg.
    """
    t_n, t_e, length = _leg(leg_start_ne_m, leg_end_ne_m)
    if length == 0.0:
        return 0.0
    # Right-of-track normal: the leg direction turned +90 deg (clockwise from above), (-t_e, t_n).
    return -(own_ne_m[0] - leg_start_ne_m[0]) * t_e + (own_ne_m[1] - leg_start_ne_m[1]) * t_n


def path_distance_m(p, points) -> float:
    """The distance (m) of ``p`` from the route toward its present item: the nearer of the leg
    being flown (``points[-2]`` to ``points[-1]``) and the leg before it, as segments.

    Why segments and the leg before: the distance off the present leg's line (the first measure
    here) jumped at every waypoint, where the present leg changes: the Boids flock's centre, on the
    route 0.5 m from it as it came within the waypoint's 15 m, was then 10 m off the new leg's
    line, and a centre past a waypoint along the line was counted on the route. Held-out seeds
    11-19, mean / std: Boids 0.55 / 1.14 m off the line, 0.46 / 0.71 m from the route; RPSO 8.35
    / 6.45 and 9.38 / 7.34 m (its swarm overshoots the waypoints, which the line did not count).
    The formation leader's error stays its autopilot's cross-track (docs/contracts.md); the
    swarm agent reports the same distance for its own view of the centre (swarm/agent.py)."""
    d = distance_to_segment_m(p, points[-2], points[-1])
    if len(points) >= 3:
        d = min(d, distance_to_segment_m(p, points[-3], points[-2]))
    return d


def heading_for_course_rad(
    course_rad: float,
    airspeed_mps: float,
    wind_ne_mps: NePoint,
    min_ground_speed_mps: float = 0.0,
    airspeed_max_mps: float = math.inf,
) -> tuple[float, float]:
    """(heading, airspeed) that make good ``course_rad`` over the ground: the wind triangle.

    With the wind's components ``w_par`` along the course and ``w_perp`` across it (positive
    blowing to the right of it), an airship flying at airspeed u holds the course with its nose
    ``asin(w_perp / u)`` into the crosswind, and makes ``w_par + sqrt(u^2 - w_perp^2)`` over the
    ground along it. Where that is below ``min_ground_speed_mps`` (a headwind, or a crosswind as
    strong as u) the airspeed is raised to ``|g_min course - wind|``, the air velocity that makes
    exactly g_min along the course, capped at ``airspeed_max_mps``; if even that cannot cancel the
    crosswind the nose points square across the course, into it.
    """
    return _heading_for_course(
        float(course_rad), float(airspeed_mps), float(wind_ne_mps[0]), float(wind_ne_mps[1]),
        float(min_ground_speed_mps), float(airspeed_max_mps),
    )  # fmt: skip


@_njit
def _heading_for_course(course_rad, u, w_n, w_e, min_ground_speed_mps, airspeed_max_mps):
    """`heading_for_course_rad`, compiled (the leg law calls it twice per step)."""
    c, s = math.cos(course_rad), math.sin(course_rad)
    w_par = w_n * c + w_e * s
    w_perp = -w_n * s + w_e * c
    slack = u * u - w_perp * w_perp
    if slack <= 0.0 or w_par + math.sqrt(slack) < min_ground_speed_mps:
        needed = math.hypot(min_ground_speed_mps - w_par, w_perp)
        u = min(max(u, needed), airspeed_max_mps)
    if abs(w_perp) < u:
        return course_rad - math.asin(w_perp / u), u
    return course_rad - math.copysign(math.pi / 2, w_perp), u


def waypoint_reference(
    own_ne_m: NePoint,
    own_yaw_rad: float,
    leg_start_ne_m: NePoint,
    leg_end_ne_m: NePoint,
    speed_mps: float,
    lookahead_m: float,
    gains: SfkcGains = DEFAULT_GAINS,
    limits: GuidanceLimits = DEFAULT_LIMITS,
    ramp_down_m: float = 0.0,
    wind_ne_mps: NePoint = (0.0, 0.0),
    turn_speed_floor: float = 1.0,
    *,
    lookahead_s: float = 0.0,
    min_ground_speed_mps: float = 0.0,
    curvature_per_m: float = 0.0,
) -> GuidanceReference:
    """Fly a leg at the airspeed ``speed_mps``: line-of-sight path following, the SFKC on headings.

    **Course.** With ``y`` the cross-track error (`cross_track_error_m`, positive right) and D the
    lookahead, the course to make good is the line of sight to a point D ahead on the leg,
    ``chi_los = chi_leg - atan(y / D)`` (Fossen, *Handbook of Marine Craft Hydrodynamics and
    Motion Control*, 2011, §10.3.2; Breivik's lookahead-based steering). Past the leg's end it is
    the bearing of the end point, behind the airship: it slows and turns back.

    **Heading.** The wind triangle (`heading_for_course_rad`, with ``wind_ne_mps``) turns the
    courses chi_los and chi_leg into the headings psi_los and psi_leg the airship must hold to
    make them good, raising the airspeed where the wind would leave less than
    ``min_ground_speed_mps`` along chi_los. The SFKC then works on headings:
    ``zeta = psi_los - psi`` (the goal's bearing off the nose, in the air), ``eps = psi_leg -
    psi_los``, ``r = k_zeta zeta + k_eps eps``. In calm air these are the paper's errors toward a
    carrot D ahead; in wind the crab angle is fed forward, so the course loop has the same gain
    at any wind (steering the course itself, its gain per yaw is ``u (u + w . nose) / |v_g|^2``:
    0.6 in a 5 m/s tailwind at 7 m/s, 2.8 in a 4.5 m/s headwind) and a gust across the leg turns
    the nose as soon as the wind estimate sees it, before the airship has drifted.

    **Lookahead** ``D = max(lookahead_m, lookahead_s g)``, g the ground speed the wind triangle
    gives along the leg: the cross-track error then closes with a time constant of about
    ``D / (g (1 - k_eps / k_zeta))``, the same at every ground speed (L1 guidance's constant
    period, Park, Deyst & How 2004). With the heading loop ``r = k_zeta zeta`` behind the yaw-rate
    lag tau_r, the cross-track loop ``tau_r s^3 + s^2 + k_zeta s + (k_zeta - k_eps) g / D`` is
    stable (Routh) for ``D / g > tau_r (k_zeta - k_eps) / k_zeta``.

    **Airspeed.** The airspeed psi_los needs, times ``min(1, remaining / ramp_down_m)`` when
    ``ramp_down_m > 0`` (remaining: the along-track distance left; the airship arrives slowly),
    times `turn_speed_factor` of zeta. Switching legs is the caller's (an acceptance radius).

    **Curves.** On a curved path pass the tangent at the nearest point as the leg and the path's
    curvature (1 / radius, positive turning right): the yaw rate then carries the feed-forward
    ``curvature g`` that holds the airship on the curve (`fly_by_reference`).
    """
    if not lookahead_m > 0.0:
        raise ValueError(f"lookahead_m must be > 0, got {lookahead_m}")
    u, r = _leg_law(
        own_ne_m[0], own_ne_m[1], own_yaw_rad, leg_start_ne_m[0], leg_start_ne_m[1],
        leg_end_ne_m[0], leg_end_ne_m[1], speed_mps, lookahead_m, lookahead_s, ramp_down_m,
        wind_ne_mps[0], wind_ne_mps[1], min_ground_speed_mps, turn_speed_floor, curvature_per_m,
        gains.k_zeta_per_s, gains.k_eps_per_s, limits.airspeed_min_mps, limits.airspeed_max_mps,
        limits.yaw_rate_max_radps,
    )  # fmt: skip
    return GuidanceReference(u, r)


@_njit
def _leg_law(own_n, own_e, yaw, s_n, s_e, e_n, e_e, speed, look_min, look_s, ramp_down, w_n, w_e,
             g_min, floor, curvature, k_zeta, k_eps, u_min, u_max, r_max):  # fmt: skip
    """`waypoint_reference`'s law, compiled: (airspeed, yaw rate), saturated to the limits."""
    t_n, t_e = e_n - s_n, e_e - s_e
    length = math.hypot(t_n, t_e)
    if length <= _COINCIDENT_M:
        t_n, t_e, length = 1.0, 0.0, 0.0
    else:
        t_n, t_e = t_n / length, t_e / length
    d_n, d_e = own_n - s_n, own_e - s_e
    along = d_n * t_n + d_e * t_e if length > 0.0 else 0.0
    cross = -d_n * t_e + d_e * t_n if length > 0.0 else 0.0
    chi_leg = math.atan2(t_e, t_n)
    u = speed
    if ramp_down > 0.0:
        u *= min(max(length - along, 0.0) / ramp_down, 1.0)
    psi_leg, u_leg = _heading_for_course(chi_leg, u, w_n, w_e, g_min, u_max)
    ground_speed = max(u_leg * math.cos(psi_leg - chi_leg) + w_n * t_n + w_e * t_e, 0.0)
    look = max(look_min, look_s * ground_speed)
    # the line of sight D ahead on the leg; past its end the bearing of the end (behind)
    to_end = math.atan2(e_e - own_e, e_n - own_n)
    chi_los = chi_leg - math.atan2(cross, look) if along < length else to_end
    psi_los, u_los = _heading_for_course(chi_los, u, w_n, w_e, g_min, u_max)
    zeta = wrap_pi(psi_los - yaw)
    eps = wrap_pi(psi_leg - psi_los)
    c = math.cos(zeta)
    u_ref = u_los * (max(floor, c) if c >= 0.0 else floor * (1.0 + c))  # turn_speed_factor
    r = k_zeta * zeta + k_eps * eps + curvature * ground_speed
    return min(max(u_ref, u_min), u_max), min(max(r, -r_max), r_max)


@dataclass(frozen=True, slots=True)
class FlyByArc:
    """The circular arc that joins two legs at a fly-by waypoint (`fly_by_arc`)."""

    centre_ne_m: NePoint
    radius_m: float
    direction: float  # +1 turning right (clockwise seen from above), -1 turning left
    corner_ne_m: NePoint  # the waypoint: the next leg starts here
    next_end_ne_m: NePoint  # where the next leg ends
    lead_m: float  # the arc leaves the first leg, and joins the next, this far from the corner


def fly_by_arc(
    leg_start_ne_m: NePoint,
    corner_ne_m: NePoint,
    next_end_ne_m: NePoint,
    ground_speed_mps: float,
    turn_rate_radps: float,
    acceptance_radius_m: float,
    airspeed_mps: float = math.nan,
) -> FlyByArc | None:
    """The arc tangent to the leg into a fly-by waypoint and the leg out of it, flown at about
    ``ground_speed / turn_rate`` radius (`fly_by_turn_distance_m` bounds it so that the waypoint
    is still reached, and so that the arc uses at most half of either leg). None for a straight
    continuation, a reversal, or a degenerate leg."""
    t1_n, t1_e, len1 = _leg(leg_start_ne_m, corner_ne_m)
    t2_n, t2_e, len2 = _leg(corner_ne_m, next_end_ne_m)
    if len1 == 0.0 or len2 == 0.0:
        return None
    turn = _wrap_pi(math.atan2(t2_e, t2_n) - math.atan2(t1_e, t1_n))
    lead = fly_by_turn_distance_m(
        turn, ground_speed_mps, turn_rate_radps, acceptance_radius_m, airspeed_mps=airspeed_mps
    )
    lead = min(lead, 0.5 * len1, 0.5 * len2)
    if lead <= 0.0:
        return None
    radius = lead / math.tan(0.5 * abs(turn))
    direction = 1.0 if turn > 0.0 else -1.0
    # the centre: from the arc's start on the first leg, a radius toward the inside of the turn
    a_n, a_e = corner_ne_m[0] - lead * t1_n, corner_ne_m[1] - lead * t1_e
    centre = (a_n - direction * radius * t1_e, a_e + direction * radius * t1_n)
    return FlyByArc(centre, radius, direction, corner_ne_m, next_end_ne_m, lead)


def passed_finish_line(own_ne_m: NePoint, leg_start_ne_m: NePoint, waypoint_ne_m: NePoint) -> bool:
    """Whether the airship is past the line through the waypoint perpendicular to the leg into it.

    A vehicle that cannot turn inside a waypoint's acceptance radius would circle it for ever;
    fixed-wing autopilots also accept a waypoint once the vehicle crosses this finish line
    (ArduPlane: ``Location::past_interval_finish_line``, the leg proportion >= 1; PX4 fixed-wing:
    the dot product of the leg and waypoint-to-vehicle vectors > 0, `MissionBlock::
    is_mission_item_reached`). False on a zero-length leg (no direction to cross)."""
    t_n, t_e, length = _leg(leg_start_ne_m, waypoint_ne_m)
    if length == 0.0:
        return False
    return (own_ne_m[0] - waypoint_ne_m[0]) * t_n + (own_ne_m[1] - waypoint_ne_m[1]) * t_e >= 0.0


def corner_speed_mps(arc: FlyByArc, turn_rate_radps: float, cruise_mps: float) -> float:
    """The airspeed at which the airship turns on the fly-by ``arc`` at ``turn_rate_radps``:
    ``radius * rate`` (calm air), at most the cruise speed, at least `CORNER_SPEED_MIN_MPS`."""
    return min(cruise_mps, max(arc.radius_m * turn_rate_radps, CORNER_SPEED_MIN_MPS))


def approach_speed_mps(
    distance_to_turn_m: float,
    corner_speed: float,
    cruise_mps: float,
    deceleration_mps2: float = CORNER_DECELERATION_MPS2,
) -> float:
    """The fastest airspeed from which the airship can still slow to ``corner_speed`` over the
    ``distance_to_turn_m`` left before its turn begins: ``sqrt(v_c^2 + 2 a d)``, at most the
    cruise speed (the braking curve of a constant deceleration a; d < 0 counts as 0)."""
    d = max(distance_to_turn_m, 0.0)
    return min(cruise_mps, math.sqrt(corner_speed * corner_speed + 2.0 * deceleration_mps2 * d))


def fly_by_passed(own_ne_m: NePoint, arc: FlyByArc) -> bool:
    """Whether the airship has passed the arc's midpoint (the bisector of the corner), where a
    fly-by waypoint counts as reached even if the arc stays outside its acceptance radius."""
    c_n, c_e = arc.corner_ne_m[0] - arc.centre_ne_m[0], arc.corner_ne_m[1] - arc.centre_ne_m[1]
    p_n, p_e = own_ne_m[0] - arc.centre_ne_m[0], own_ne_m[1] - arc.centre_ne_m[1]
    return arc.direction * (c_n * p_e - c_e * p_n) >= 0.0


def fly_by_reference(
    own_ne_m: NePoint, own_yaw_rad: float, arc: FlyByArc, speed_mps: float, lookahead_m: float,
    gains: SfkcGains = DEFAULT_GAINS, limits: GuidanceLimits = DEFAULT_LIMITS,
    wind_ne_mps: NePoint = (0.0, 0.0), turn_speed_floor: float = 1.0, *, lookahead_s: float = 0.0,
    min_ground_speed_mps: float = 0.0,
) -> GuidanceReference | None:  # fmt: skip
    """`waypoint_reference` along a fly-by arc: the leg is the arc's tangent at the nearest point
    and the yaw rate carries the arc's curvature. None once the airship has passed the arc's end
    on the next leg (then fly that leg)."""
    past_corner = along_track_m(own_ne_m, arc.corner_ne_m, arc.next_end_ne_m)
    r_n, r_e = own_ne_m[0] - arc.centre_ne_m[0], own_ne_m[1] - arc.centre_ne_m[1]
    rho = math.hypot(r_n, r_e)
    if past_corner >= arc.lead_m or rho < _COINCIDENT_M:
        return None
    r_n, r_e = r_n / rho, r_e / rho
    start = (arc.centre_ne_m[0] + arc.radius_m * r_n, arc.centre_ne_m[1] + arc.radius_m * r_e)
    tangent = (-arc.direction * r_e, arc.direction * r_n)
    end = (start[0] + arc.radius_m * tangent[0], start[1] + arc.radius_m * tangent[1])
    return waypoint_reference(
        own_ne_m, own_yaw_rad, start, end, speed_mps, lookahead_m, gains, limits, 0.0, wind_ne_mps,
        turn_speed_floor, lookahead_s=lookahead_s, min_ground_speed_mps=min_ground_speed_mps,
        curvature_per_m=arc.direction / arc.radius_m,
    )  # fmt: skip


def fly_by_turn_distance_m(
    turn_rad: float,
    ground_speed_mps: float,
    turn_rate_radps: float,
    acceptance_radius_m: float,
    max_miss_fraction: float = FLY_BY_MAX_MISS_FRACTION,
    airspeed_mps: float = math.nan,
) -> float:
    """How far before a fly-by waypoint the turn onto the next leg begins (m).

    The arc tangent to both legs with radius R begins ``R tan(turn / 2)`` before the corner and
    passes ``R (1 / cos(turn / 2) - 1)`` from it. R is the radius the ground track turns on at
    the yaw rate ``turn_rate``: ``g / turn_rate`` in calm air, ``g^2 / (u turn_rate)`` with the
    airspeed u given (the course turns ``u / g`` times as fast as the nose in a tail wind, where
    g > u), then reduced so that the miss distance stays within ``max_miss_fraction`` of the
    acceptance radius, so the waypoint is still reached (a reversal gets no anticipation at all).
    """
    half = 0.5 * min(abs(turn_rad), math.pi)
    if half < 1e-3 or turn_rate_radps <= 0.0:
        return 0.0
    g = max(ground_speed_mps, 0.0)
    radius = g / turn_rate_radps
    if airspeed_mps > 0.5:
        radius *= g / airspeed_mps
    miss_per_radius = 1.0 / math.cos(half) - 1.0 if half < 0.5 * math.pi - 1e-6 else math.inf
    radius = min(radius, max_miss_fraction * acceptance_radius_m / miss_per_radius)
    return radius * math.tan(half) if math.isfinite(radius) else 0.0


def turn_speed_factor(zeta_rad: float, floor: float) -> float:
    """Airspeed factor that tightens turns onto a leg: ``max(floor, cos zeta)`` with the carrot ahead,
    falling from ``floor`` to 0 as it moves astern (``floor (1 + cos zeta)``).

    A turn's radius is V / r; with the yaw rate at its limit the only way to turn tighter is to fly
    slower, so the airship slows while its course points well away from the carrot (a leg that leaves
    a hover point at 150 deg to the wind, say) and speeds up as it comes onto it. ``floor = 1``
    gives `behind_speed_factor`, the law without this.
    """
    c = math.cos(zeta_rad)
    return max(floor, c) if c >= 0.0 else floor * (1.0 + c)


# --- Target tracking: walk-stop-walk ------------------------------------------------------------


def target_phase(
    previous_phase: TargetPhase,
    distance_m: float,
    limit_distance_m: float = TARGET_LIMIT_DISTANCE_M,
    hysteresis_factor: float = TARGET_HYSTERESIS_FACTOR,
) -> TargetPhase:
    """The walk-stop-walk phase from the previous one and the horizontal distance to the target.

    WALK -> STOP when ``distance <= limit``; STOP -> WALK when ``distance > limit * factor``
    (default 1.25: 25 m for the 20 m limit). In between the phase is kept: the hover keeps the
    airship within the limit of a target at rest, and a target must draw 5 m further away before
    the airship walks again, so the phase does not chatter with the hover's excursions.
    """
    if previous_phase is TargetPhase.WALK:
        return TargetPhase.STOP if distance_m <= limit_distance_m else TargetPhase.WALK
    if distance_m > limit_distance_m * hysteresis_factor:
        return TargetPhase.WALK
    return TargetPhase.STOP


def target_reference(
    own_ne_m: NePoint,
    own_yaw_rad: float,
    target_ne_m: NePoint,
    target_v_ne_mps: NePoint,
    wind_ne_mps: NePoint,
    limit_distance_m: float,
    track_airspeed_mps: float,
    gains: SfkcGains = DEFAULT_GAINS,
    limits: GuidanceLimits = DEFAULT_LIMITS,
    hover_gains: HoverGains = DEFAULT_HOVER_GAINS,
    *,
    previous_phase: TargetPhase,
    hysteresis_factor: float = TARGET_HYSTERESIS_FACTOR,
) -> tuple[GuidanceReference, TargetPhase]:
    """(reference, phase) of the walk-stop-walk tracking of a ground target (paper V-A).

    The phase comes from `target_phase` (pass the phase returned at the previous step; start
    with WALK). Distances are horizontal (the paper's "projected distance").

    * WALK: the SFKC toward the target's current position at the constant ``track_airspeed_mps``
      (times `behind_speed_factor`; equal to it when the nose points at the target). Goal
      heading: the bearing to the target turned toward the target's course by
      ``w wrap(course - bearing)`` with ``w = min(speed / 0.5 m/s, 1) max(cos(course - bearing),
      0)``. A target moving away is thus approached from behind, along its course, so that when
      it draws away again after a STOP the airship already points the right way; a target coming
      toward the airship (course more than 90 deg off the line of sight) or a slow one is met by
      pure pursuit (eps = 0), not looped around. The weight is continuous in the target's
      velocity, so the reference has no steps.
    * STOP: `hover_reference` over the target's current position with radius = the limit.
    """
    d_n = target_ne_m[0] - own_ne_m[0]
    d_e = target_ne_m[1] - own_ne_m[1]
    phase = target_phase(previous_phase, math.hypot(d_n, d_e), limit_distance_m, hysteresis_factor)
    if phase is TargetPhase.STOP:
        ref = hover_reference(
            own_ne_m, own_yaw_rad, target_ne_m, limit_distance_m, wind_ne_mps, hover_gains, limits
        )
        return ref, phase
    bearing = math.atan2(d_e, d_n)
    v_n, v_e = target_v_ne_mps
    speed = math.hypot(v_n, v_e)
    goal_yaw = bearing
    if speed > 0.0:
        off = _wrap_pi(math.atan2(v_e, v_n) - bearing)
        goal_yaw += min(speed / TARGET_MOVING_MIN_SPEED_MPS, 1.0) * max(math.cos(off), 0.0) * off
    course = course_over_ground_rad(own_yaw_rad, track_airspeed_mps, wind_ne_mps)
    e = sfkc_errors(own_ne_m, course, target_ne_m, goal_yaw)
    u = track_airspeed_mps * behind_speed_factor(e.zeta_rad)
    r = gains.k_zeta_per_s * e.zeta_rad + gains.k_eps_per_s * e.eps_rad
    return _reference(u, r, limits), phase


def pursuit_reference(
    own_ne_m: NePoint,
    own_yaw_rad: float,
    target_ne_m: NePoint,
    target_v_ne_mps: NePoint,
    wind_ne_mps: NePoint,
    limit_distance_m: float,
    k_pos_per_s: float,
    walk_airspeed_mps: float,
    limits: GuidanceLimits = DEFAULT_LIMITS,
    hover_gains: HoverGains = DEFAULT_HOVER_GAINS,
    *,
    previous_phase: TargetPhase,
    nose_wind_below_mps: float = 0.0,
    back_off_mps: float = 0.0,
) -> tuple[GuidanceReference, TargetPhase]:
    """(reference, phase) of walk-stop-walk with a velocity-matching walk (GDN_TGT_LAW = 1).

    * STOP as in `target_reference`: `hover_reference` over the target inside ``limit_distance_m``,
      the phase from `target_phase` with its hysteresis.
    * WALK asks for the ground velocity ``v_target + min(k_pos (distance - limit), walk_airspeed)``
      toward the target, flown by `ground_velocity_reference`: the target's own velocity fed
      forward, and a closing part that shrinks as the airship nears the limit and never exceeds
      ``walk_airspeed_mps``. The airship keeps pace with the target instead of overtaking it at a
      constant airspeed and looping back, which is what makes the paper's leader error of 21 m
      (its hover radius) hard to beat. In calm air its ground speed stays within the walk
      airspeed plus the target's speed; both references are saturated to ``limits``.
    * ``nose_wind_below_mps``: the VELOCITY mode's nose rule (GDN_VEL_NOSE,
      `ground_velocity_reference`), which TARGET passes too: the walk is a ground velocity flown as
      VELOCITY flies one. A target walking downwind at about the wind's speed needs almost no air
      speed; without the rule the nose followed that little air velocity (the formation target
      cell's leader pointed north while the target turned east with the west wind), and when the
      target stopped the airship had to turn into the wind before it could brake. Paper formation
      target cell, seeds 1-4, without and with: followers 3.12 / 4.69 and 2.36 / 2.67 m, the
      leader 18.18 / 6.87 and 19.17 / 7.15 m; scenarios/target_reversal_tailwind.toml 20.82 and
      21.27 m, target_tracking.toml 17.37 m both.
    * ``back_off_mps`` > 0 (GDN_TGT_BACK): the limit is kept as a standoff instead. Inside it too
      the airship flies the velocity law, whose closing part is then negative, at most
      ``back_off_mps`` away from the target: it holds the limit distance from a target that stops
      or comes toward it, instead of hovering over the target. The phase is still reported (STOP
      inside the limit). The paper's leader does about this: its hover point on the target is
      "not compensated" inside its 20 m radius (section VI-B), and it flew 21.30 m off the target
      with a spread of 3.75 m; hovering over the target instead brings the airship over it
      whenever the target stops or turns back (the formation target cell, seeds 1-4: leader
      19.17 / 7.15 m, against 20.69 / 3.50 m at 1 m/s with GDN_TGT_KPOS 0.2).
    """
    d_n, d_e = target_ne_m[0] - own_ne_m[0], target_ne_m[1] - own_ne_m[1]
    distance = math.hypot(d_n, d_e)
    phase = target_phase(previous_phase, distance, limit_distance_m)
    if phase is TargetPhase.STOP and back_off_mps <= 0.0:
        ref = hover_reference(
            own_ne_m, own_yaw_rad, target_ne_m, limit_distance_m, wind_ne_mps, hover_gains, limits
        )
        return ref, phase
    closing = min(k_pos_per_s * (distance - limit_distance_m), walk_airspeed_mps)
    closing = max(closing, -back_off_mps)
    scale = closing / distance if distance > _COINCIDENT_M else 0.0
    v_ground = (target_v_ne_mps[0] + scale * d_n, target_v_ne_mps[1] + scale * d_e)
    ref = ground_velocity_reference(
        own_yaw_rad, v_ground, wind_ne_mps, hover_gains, limits,
        nose_wind_below_mps=nose_wind_below_mps,
    )  # fmt: skip
    return ref, phase
