"""Ground moving targets for the target-tracking task (paper sections II and VI-B).

A target moves on the ground plane: its down coordinate stays at the plan's start (0 by default,
the ground level at the home altitude) and its down velocity is zero. Its motion is a plan of legs:

* `Straight(duration_s, speed_mps, heading_deg)`: drive at a constant speed on an absolute heading.
* `Turn(duration_s, speed_mps, turn_rate_degps)`: drive while the heading turns at a constant rate
  (positive clockwise seen from above, north towards east).
* `Stop(duration_s)`: stand still (the heading is kept).
* `Reverse(duration_s, speed_mps)`: turn back, the heading flips by 180 deg at once; the paper's
  worst case is such a sudden backward movement of the target while the airships following it
  have a tailwind (section VII), see `worst_case_reversal_plan`.
* `RandomWalk(...)`: the paper's "random moving target". The speed set-point and the turn rate are
  Ornstein-Uhlenbeck processes with the given stationary standard deviations and correlation
  times, and the heading integrates the turn rate. The noise comes from a `numpy.random.Generator`
  passed to `target_step`, never from the global RNG. Both processes are updated with their exact
  discretisation, so their statistics do not depend on the step.

After the last leg the target stops, or, with `repeat`, the plan starts again from its first leg.

Acceleration limit: a ground vehicle, person or animal cannot change its velocity at once. The legs
set a desired velocity and the target's velocity moves towards it at no more than max_accel_mps2
(the magnitude of the velocity change, in any direction). Starting from rest, a leg of speed V
therefore covers V * T - V^2 / (2 a) in its first T >= V / a seconds; a `Reverse` passes through
zero after V / a seconds and is back to speed V after 2 V / a; a `Turn` follows the heading without
lag as long as V * turn_rate <= a. The default 1 m/s^2 lets a walking animal or person (1-2 m/s)
reverse in 2-4 s and a vehicle at 10 m/s reverse in 20 s, the pace of a gentle car manoeuvre.

Stepping (`target_step`) is pure. Within a leg the desired velocity is held over sub-steps of at
most MAX_SUBSTEP_S (only `Turn` and `RandomWalk` change it within a leg), each sub-step is
integrated exactly (constant-acceleration ramp, then constant velocity), and a step that crosses
the end of a leg is split at the boundary, so the leg durations are exact whatever dt_s is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim_bridge.frames import wrap_pi

# Longest sub-step (s) over which a `Turn` or a `RandomWalk` holds its desired velocity.
MAX_SUBSTEP_S = 0.1
# Default acceleration limit of a ground target (m/s^2), see the module docstring.
DEFAULT_MAX_ACCEL_MPS2 = 1.0
# Times closer than this (s) to the end of a leg count as the end (sums of float steps).
_T_EPS_S = 1e-9


def _check_duration(duration_s: float, leg: str) -> None:
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"{leg}.duration_s must be finite and > 0, got {duration_s}")


def _check_non_negative(value: float, name: str) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True, slots=True)
class Straight:
    """Drive at speed_mps on the absolute heading heading_deg (from north, towards east)."""

    duration_s: float
    speed_mps: float
    heading_deg: float

    def __post_init__(self) -> None:
        _check_duration(self.duration_s, "Straight")
        _check_non_negative(self.speed_mps, "Straight.speed_mps")
        if not math.isfinite(self.heading_deg):
            raise ValueError(f"Straight.heading_deg must be finite, got {self.heading_deg}")


@dataclass(frozen=True, slots=True)
class Turn:
    """Drive at speed_mps while the heading turns at turn_rate_degps (positive clockwise)."""

    duration_s: float
    speed_mps: float
    turn_rate_degps: float

    def __post_init__(self) -> None:
        _check_duration(self.duration_s, "Turn")
        _check_non_negative(self.speed_mps, "Turn.speed_mps")
        if not math.isfinite(self.turn_rate_degps):
            raise ValueError(f"Turn.turn_rate_degps must be finite, got {self.turn_rate_degps}")


@dataclass(frozen=True, slots=True)
class Stop:
    """Stand still (after braking at the acceleration limit); the heading is kept."""

    duration_s: float

    def __post_init__(self) -> None:
        _check_duration(self.duration_s, "Stop")


@dataclass(frozen=True, slots=True)
class Reverse:
    """Flip the heading by 180 deg at the start of the leg, then drive at speed_mps."""

    duration_s: float
    speed_mps: float

    def __post_init__(self) -> None:
        _check_duration(self.duration_s, "Reverse")
        _check_non_negative(self.speed_mps, "Reverse.speed_mps")


@dataclass(frozen=True, slots=True)
class RandomWalk:
    """Random motion: Ornstein-Uhlenbeck speed set-point and turn rate.

    speed: mean mean_speed_mps, stationary standard deviation speed_sigma_mps, correlation time
    speed_tau_s; the desired speed is the process clipped to [0, max_speed_mps].
    turn rate: mean 0, stationary standard deviation heading_sigma_degps, correlation time
    turn_tau_s; the heading is its integral (so over t >> turn_tau_s the heading wanders with a
    variance of about 2 heading_sigma^2 turn_tau t).
    Both start at the leg's entry from their means (speed mean_speed_mps, turn rate 0).
    """

    duration_s: float
    mean_speed_mps: float
    speed_sigma_mps: float
    heading_sigma_degps: float
    speed_tau_s: float = 30.0  # a walking animal or a vehicle changes pace over tens of seconds
    turn_tau_s: float = 10.0  # and keeps turning one way for several seconds
    max_speed_mps: float = math.inf

    def __post_init__(self) -> None:
        _check_duration(self.duration_s, "RandomWalk")
        _check_non_negative(self.mean_speed_mps, "RandomWalk.mean_speed_mps")
        _check_non_negative(self.speed_sigma_mps, "RandomWalk.speed_sigma_mps")
        _check_non_negative(self.heading_sigma_degps, "RandomWalk.heading_sigma_degps")
        for name in ("speed_tau_s", "turn_tau_s"):
            tau = getattr(self, name)
            if not (math.isfinite(tau) and tau > 0.0):
                raise ValueError(f"RandomWalk.{name} must be finite and > 0, got {tau}")
        if not self.max_speed_mps > 0.0:
            raise ValueError(f"RandomWalk.max_speed_mps must be > 0, got {self.max_speed_mps}")


Leg = Straight | Turn | Stop | Reverse | RandomWalk


def _frozen_vec3(v: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    """A read-only float copy of a 3-vector."""
    a = np.array(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite components, got {v!r}")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, slots=True, eq=False)
class TargetPlan:
    """How a target moves: its legs, where it starts, its acceleration limit.

    start_heading_deg is the heading (from north, towards east) the first leg starts from; a
    `Straight` leg sets its own heading. With repeat the plan loops; without, the target stops
    after the last leg.
    """

    legs: tuple[Leg, ...]
    start_ned_m: np.ndarray = (0.0, 0.0, 0.0)  # NED (m); down = 0 is ground level at home
    start_heading_deg: float = 0.0
    max_accel_mps2: float = DEFAULT_MAX_ACCEL_MPS2
    repeat: bool = False

    def __post_init__(self) -> None:
        legs = tuple(self.legs)
        if not legs:
            raise ValueError("TargetPlan needs at least one leg")
        for leg in legs:
            if not isinstance(leg, Leg):
                raise TypeError(f"not a target leg: {leg!r}")
        object.__setattr__(self, "legs", legs)
        object.__setattr__(self, "start_ned_m", _frozen_vec3(self.start_ned_m, "start_ned_m"))
        if not math.isfinite(self.start_heading_deg):
            raise ValueError(f"start_heading_deg must be finite, got {self.start_heading_deg}")
        if not (math.isfinite(self.max_accel_mps2) and self.max_accel_mps2 > 0.0):
            raise ValueError(f"max_accel_mps2 must be finite and > 0, got {self.max_accel_mps2}")


@dataclass(frozen=True, slots=True, eq=False)
class TargetState:
    """A ground target's state and its progress through its plan."""

    p_ned_m: np.ndarray  # position relative to home, NED (m), shape (3,)
    v_ned_mps: np.ndarray  # velocity over the ground, NED (m/s), shape (3,), down part 0
    heading_rad: float  # heading the plan drives the target on, from north, wrapped to [-pi, pi)
    leg_index: int  # current leg; len(plan.legs) once a plan without repeat is finished
    t_in_leg_s: float  # time spent in the current leg (after the end: time since the end)
    walk_speed_mps: float = 0.0  # RandomWalk: the OU speed set-point (before clipping)
    walk_turn_rate_radps: float = 0.0  # RandomWalk: the OU turn rate

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_ned_m", _frozen_vec3(self.p_ned_m, "p_ned_m"))
        object.__setattr__(self, "v_ned_mps", _frozen_vec3(self.v_ned_mps, "v_ned_mps"))


def target_finished(state: TargetState, plan: TargetPlan) -> bool:
    """Whether a plan without repeat has run through all its legs."""
    return state.leg_index >= len(plan.legs)


@dataclass(slots=True)
class _Motion:
    """Scratch state of one `target_step` (plain floats, local to the call)."""

    pn: float
    pe: float
    vn: float
    ve: float
    heading_rad: float
    leg_index: int
    t_in_leg_s: float
    walk_speed_mps: float
    walk_turn_rate_radps: float


def _enter_leg(m: _Motion, leg: Leg) -> None:
    """Start `leg`: set the heading and the random-walk processes it starts from."""
    m.t_in_leg_s = 0.0
    match leg:
        case Straight(heading_deg=heading_deg):
            m.heading_rad = wrap_pi(math.radians(heading_deg))
        case Reverse():
            m.heading_rad = wrap_pi(m.heading_rad + math.pi)
        case RandomWalk(mean_speed_mps=mean_speed_mps):
            m.walk_speed_mps = mean_speed_mps
            m.walk_turn_rate_radps = 0.0


def _ramp_to(m: _Motion, vn_des: float, ve_des: float, a_max: float, h: float) -> None:
    """Move the velocity towards the desired one at a_max for h seconds, exactly."""
    dvn, dve = vn_des - m.vn, ve_des - m.ve
    dv = math.hypot(dvn, dve)
    t_reach = dv / a_max
    if t_reach > h + _T_EPS_S:  # still accelerating at the end of the sub-step
        an, ae = a_max * dvn / dv, a_max * dve / dv
        m.pn += m.vn * h + 0.5 * an * h * h
        m.pe += m.ve * h + 0.5 * ae * h * h
        m.vn += an * h
        m.ve += ae * h
    else:  # reaches the desired velocity after t_reach, then holds it
        m.pn += 0.5 * (m.vn + vn_des) * t_reach + vn_des * (h - t_reach)
        m.pe += 0.5 * (m.ve + ve_des) * t_reach + ve_des * (h - t_reach)
        m.vn, m.ve = vn_des, ve_des


def _desired_speed(m: _Motion, leg: Leg | None, h: float, rng: np.random.Generator | None) -> float:
    """Advance the leg's own processes over h; the speed the target wants at the end of h."""
    match leg:
        case Straight(speed_mps=speed) | Reverse(speed_mps=speed):
            return speed
        case Turn(speed_mps=speed, turn_rate_degps=rate_degps):
            m.heading_rad = wrap_pi(m.heading_rad + math.radians(rate_degps) * h)
            return speed
        case RandomWalk():
            if rng is None:
                raise ValueError("a RandomWalk leg needs a numpy.random.Generator (rng)")
            z_speed, z_turn = rng.standard_normal(2)
            decay_s = math.exp(-h / leg.speed_tau_s)
            m.walk_speed_mps = (
                leg.mean_speed_mps
                + (m.walk_speed_mps - leg.mean_speed_mps) * decay_s
                + leg.speed_sigma_mps * math.sqrt(1.0 - decay_s * decay_s) * z_speed
            )
            decay_t = math.exp(-h / leg.turn_tau_s)
            turn0 = m.walk_turn_rate_radps
            m.walk_turn_rate_radps = (
                turn0 * decay_t
                + math.radians(leg.heading_sigma_degps)
                * math.sqrt(1.0 - decay_t * decay_t)
                * z_turn
            )
            m.heading_rad = wrap_pi(m.heading_rad + 0.5 * (turn0 + m.walk_turn_rate_radps) * h)
            return min(max(m.walk_speed_mps, 0.0), leg.max_speed_mps)
        case _:  # Stop, or the plan is finished
            return 0.0


def target_init(plan: TargetPlan) -> TargetState:
    """The target at the start of its plan: at start_ned_m, at rest, entering the first leg."""
    m = _Motion(
        pn=0.0,
        pe=0.0,
        vn=0.0,
        ve=0.0,
        heading_rad=wrap_pi(math.radians(plan.start_heading_deg)),
        leg_index=0,
        t_in_leg_s=0.0,
        walk_speed_mps=0.0,
        walk_turn_rate_radps=0.0,
    )
    _enter_leg(m, plan.legs[0])
    return TargetState(
        p_ned_m=plan.start_ned_m,
        v_ned_mps=(0.0, 0.0, 0.0),
        heading_rad=m.heading_rad,
        leg_index=0,
        t_in_leg_s=0.0,
        walk_speed_mps=m.walk_speed_mps,
        walk_turn_rate_radps=m.walk_turn_rate_radps,
    )


def target_step(
    state: TargetState,
    plan: TargetPlan,
    dt_s: float,
    rng: np.random.Generator | None = None,
) -> TargetState:
    """The target dt_s later.

    Pure: the state and the plan are untouched; the only side effect is drawing from rng, which
    is needed only while a `RandomWalk` leg runs; the same generator state and the same
    sequence of dt_s give the same path.
    """
    if not (math.isfinite(dt_s) and dt_s >= 0.0):
        raise ValueError(f"dt_s must be finite and >= 0, got {dt_s}")
    m = _Motion(
        pn=float(state.p_ned_m[0]),
        pe=float(state.p_ned_m[1]),
        vn=float(state.v_ned_mps[0]),
        ve=float(state.v_ned_mps[1]),
        heading_rad=state.heading_rad,
        leg_index=state.leg_index,
        t_in_leg_s=state.t_in_leg_s,
        walk_speed_mps=state.walk_speed_mps,
        walk_turn_rate_radps=state.walk_turn_rate_radps,
    )
    legs = plan.legs
    remaining_s = dt_s
    while remaining_s > _T_EPS_S:
        leg = legs[m.leg_index] if m.leg_index < len(legs) else None
        h = remaining_s
        if leg is not None:
            h = min(h, max(leg.duration_s - m.t_in_leg_s, 0.0))
            if isinstance(leg, Turn | RandomWalk):
                h = min(h, MAX_SUBSTEP_S)
        speed = _desired_speed(m, leg, h, rng)
        vn_des, ve_des = speed * math.cos(m.heading_rad), speed * math.sin(m.heading_rad)
        _ramp_to(m, vn_des, ve_des, plan.max_accel_mps2, h)
        m.t_in_leg_s += h
        remaining_s -= h
        if leg is not None and m.t_in_leg_s >= leg.duration_s - _T_EPS_S:
            m.leg_index += 1
            if m.leg_index == len(legs) and plan.repeat:
                m.leg_index = 0
            if m.leg_index < len(legs):
                _enter_leg(m, legs[m.leg_index])
            else:
                m.t_in_leg_s = 0.0
    return TargetState(
        p_ned_m=(m.pn, m.pe, float(state.p_ned_m[2])),
        v_ned_mps=(m.vn, m.ve, 0.0),
        heading_rad=m.heading_rad,
        leg_index=m.leg_index,
        t_in_leg_s=m.t_in_leg_s,
        walk_speed_mps=m.walk_speed_mps,
        walk_turn_rate_radps=m.walk_turn_rate_radps,
    )


def worst_case_reversal_plan(
    speed_mps: float,
    tailwind_from_deg: float,
    downwind_s: float = 120.0,
    upwind_s: float = 120.0,
    start_ned_m: Sequence[float] = (0.0, 0.0, 0.0),
    max_accel_mps2: float = DEFAULT_MAX_ACCEL_MPS2,
) -> TargetPlan:
    """The paper's worst case (section VII): a sudden backward movement in a tailwind.

    The target first drives downwind for downwind_s, so the airships following it have the wind
    from behind (tailwind_from_deg is where the wind blows from, as meteorologists give it; the
    target heads tailwind_from_deg + 180), then reverses into the wind for upwind_s and stops.
    """
    downwind_heading_deg = (tailwind_from_deg + 180.0) % 360.0
    return TargetPlan(
        legs=(
            Straight(duration_s=downwind_s, speed_mps=speed_mps, heading_deg=downwind_heading_deg),
            Reverse(duration_s=upwind_s, speed_mps=speed_mps),
        ),
        start_ned_m=start_ned_m,
        start_heading_deg=downwind_heading_deg,
        max_accel_mps2=max_accel_mps2,
        repeat=False,
    )
