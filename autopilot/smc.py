"""Sliding-mode inner loop (the paper's layer 3) with gain scheduling over the trim table.

Four channels, each a sliding surface s, an equivalent control from the linearised model at the
selected trim point, and a switching term -eta sat(s / phi) whose boundary layer phi stops chattering:

* surge:    s_u = (u_a - u_ref) + k_i_u integral(u_a - u_ref)        -> X  (surge force)
* yaw rate: s_r = (r - r_ref) + k_i_r integral(r - r_ref)              -> N  (yawing moment)
* height:   s_z = (v_down - v_down_ref) + k_i_z integral(e_z)           -> Z  (vertical force)
            with v_down_ref = -sat(lambda_z e_z, vz_max), e_z = down - down_ref
* pitch:    s_q = q + lambda_q (theta - theta_ref)                       -> M  (pitching moment)
            theta_ref = theta_trim + w(V) sat(k_theta e_vz): at speed the hull and fins give
            dynamic lift, so a sinking airship also pitches up (w fades in with dynamic pressure)

With a channel model x_dot = f(x) + b v (f and b from A_long, A_lat and the mass matrix at the trim
point), the control v = (1/b) (x_dot_ref - f - k s - eta sat(s/phi)) gives s_dot = -k s - eta sat(s/phi)
plus the model error, which the switching term dominates while |model error| < eta: s reaches the
boundary layer in finite time and stays there (Slotine & Li, *Applied Nonlinear Control*, ch. 7).
Sideslip is not a channel: the airship is laterally under-actuated; guidance points the nose along
the air-relative velocity and the fins weathercock it.

Gain scheduling is the paper's trimMinimization: the trim point nearest the reference airspeed
selects the model terms (and so the equivalent control) at every update. The virtual wrench goes to
the allocation (allocation.py), which maps it onto the surfaces and the tilting thrusters.

Nothing here imports pymavlink, zenoh or asyncio; ``update`` takes typed measurements, a typed
reference and a dt, and returns a typed command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from autopilot.allocation import AllocationResult, Allocator, VirtualCommand
from autopilot.trim import TrimPoint, TrimTable
from sim_bridge.noamay import AirshipParams

DT_MIN_S = 0.002  # dt is clamped into [DT_MIN_S, DT_MAX_S], as PX4's modules clamp theirs
DT_MAX_S = 0.5
# Guidance may step its yaw-rate reference; feeding the raw difference forward would ask for a
# spike of yawing moment, so the feed-forward of r_ref is limited to this rate of change.
R_REF_DOT_MAX_RADPS2 = 0.1


@dataclass(frozen=True, slots=True)
class SmcGains:
    """Tunables of the sliding-mode loop (the same numbers at every trim point; the model terms vary)."""

    k_u_per_s: float = 0.6  # surge convergence rate outside the boundary layer
    eta_u_mps2: float = 0.15  # surge switching gain (bound on the unmodelled surge acceleration)
    phi_u_mps: float = 0.5  # surge boundary layer
    k_i_u_per_s: float = 0.05  # surge integral weight
    k_r_per_s: float = 1.2  # yaw-rate convergence
    k_i_r_per_s: float = 0.3  # yaw-rate integral weight (a steady turn's sideslip is not modelled)
    eta_r_radps2: float = 0.02
    phi_r_radps: float = 0.03
    lambda_z_per_s: float = 0.25  # height error to climb-rate reference
    vz_max_mps: float = 1.5  # climb/descent rate the height loop asks for at most
    k_z_per_s: float = 0.8  # climb-rate convergence
    eta_z_mps2: float = 0.1
    phi_z_mps: float = 0.4
    k_i_z_per_s2: float = 0.01  # height integral weight
    lambda_q_per_s: float = 0.5  # pitch surface slope
    k_q_per_s: float = 1.0
    eta_q_radps2: float = 0.01
    phi_q_radps: float = 0.05
    integral_limit: float = 1.0  # |integral term| in units of its surface (m/s), anti-windup
    k_theta_rad_per_mps: float = 0.09  # nose-up pitch asked per m/s of sink-rate error (at speed)
    theta_max_rad: float = 0.17  # largest pitch offset the height loop asks for (10 deg)
    v_aero_mps: float = 8.0  # airspeed from which the hull and fins give their full dynamic lift


@dataclass(frozen=True, slots=True)
class InnerLoopMeasurement:
    """What the inner loop reads: air-relative body velocity, rates, attitude, height state."""

    v_air_frd_mps: tuple[float, float, float]
    w_frd_radps: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    down_m: float
    v_down_mps: float  # over ground, NED


@dataclass(frozen=True, slots=True)
class InnerLoopReference:
    """What guidance asks of the inner loop (the paper's u_a_ref = [u_ref 0 0 0 0 r_ref], plus height)."""

    airspeed_mps: float
    yaw_rate_radps: float
    down_m: float


@dataclass(slots=True)
class SmcState:
    """The loop's memory: integrators, the last yaw-rate reference, the selected trim point."""

    int_u: float = 0.0
    int_r: float = 0.0
    int_z: float = 0.0
    last_r_ref: float = 0.0
    surge_saturated: bool = False  # the last allocation could not give the surge asked for
    vertical_saturated: bool = False  # ... or the vertical force
    trim_index: int = -1
    tilt_cmd_rad: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    surfaces: dict[str, float] = field(default_factory=dict)  # the last surface values, for logs


def _sat(x: float) -> float:
    return -1.0 if x < -1.0 else 1.0 if x > 1.0 else x


@dataclass(frozen=True, slots=True)
class ChannelModel:
    """The model terms one trim point gives the four channels (derivatives at the trim point)."""

    airspeed_mps: float
    theta_rad: float
    x_trim_n: float
    z_trim_n: float
    a_uu: float  # du/du, 1/s
    a_ww: float  # dw/dw, 1/s
    a_qq: float  # dq/dq, 1/s
    a_qtheta: float  # dq/dtheta, 1/s^2
    a_qw: float  # dq/dw, 1/(m s): the Munk moment and the fins' restoring moment
    w_trim_mps: float  # body heave velocity at the trim (V sin alpha)
    a_rr: float  # dr/dr, 1/s
    a_rv: float  # dr/dv, 1/(m s)
    b_x: float  # du/dX, 1/kg
    b_z: float  # dw/dZ, 1/kg
    b_m: float  # dq/dM, 1/(kg m^2)
    b_n: float  # dr/dN, 1/(kg m^2)

    @classmethod
    def from_trim(cls, point: TrimPoint, params: AirshipParams) -> ChannelModel:
        A_long, A_lat = point.A_long, point.A_lat
        return cls(
            airspeed_mps=point.airspeed_mps,
            theta_rad=point.theta_rad,
            x_trim_n=point.thrust_total_n * math.cos(point.tilt_rad),
            z_trim_n=-point.thrust_total_n * math.sin(point.tilt_rad),
            a_uu=float(A_long[0, 0]),
            a_ww=float(A_long[1, 1]),
            a_qq=float(A_long[2, 2]),
            a_qtheta=float(A_long[2, 3]),
            a_qw=float(A_long[2, 1]),
            w_trim_mps=point.airspeed_mps * math.sin(point.alpha_rad),
            a_rr=float(A_lat[2, 2]),
            a_rv=float(A_lat[2, 0]),
            b_x=float(params.M_inv[0, 0]),
            b_z=float(params.M_inv[2, 2]),
            b_m=float(params.M_inv[4, 4]),
            b_n=float(params.M_inv[5, 5]),
        )


class SlidingModeController:
    """The inner loop: ``update(measurement, reference, dt) -> AllocationResult``."""

    def __init__(
        self, trim_table: TrimTable, params: AirshipParams, gains: SmcGains | None = None
    ) -> None:
        self.trim_table = trim_table
        self.params = params
        self.gains = gains or SmcGains()
        self.models = tuple(ChannelModel.from_trim(p, params) for p in trim_table.points)
        self.allocator = Allocator(params)
        self.state = SmcState()

    def reset(self) -> None:
        self.state = SmcState()

    def virtual_command(
        self, m: InnerLoopMeasurement, ref: InnerLoopReference, dt_s: float
    ) -> VirtualCommand:
        """The wrench the four sliding surfaces ask for (before allocation)."""
        g = self.gains
        st = self.state
        dt = min(DT_MAX_S, max(DT_MIN_S, dt_s)) if math.isfinite(dt_s) else DT_MAX_S
        k = self.trim_table.nearest_index(ref.airspeed_mps)
        st.trim_index = k
        cm = self.models[k]
        u_a, v_a, w_a = m.v_air_frd_mps
        _, q, r = m.w_frd_radps

        # surge
        e_u = u_a - ref.airspeed_mps
        if not st.surge_saturated:  # conditional integration: no wind-up against saturation
            st.int_u = _bounded(st.int_u + g.k_i_u_per_s * e_u * dt, g.integral_limit)
        s_u = e_u + st.int_u
        u_dot_des = (
            -g.k_i_u_per_s * e_u - g.k_u_per_s * s_u - g.eta_u_mps2 * _sat(s_u / g.phi_u_mps)
        )
        x_force = cm.x_trim_n + (u_dot_des - cm.a_uu * (u_a - cm.airspeed_mps)) / cm.b_x

        # yaw rate (reference derivative by difference; guidance changes it slowly)
        r_ref_dot = _bounded((ref.yaw_rate_radps - st.last_r_ref) / dt, R_REF_DOT_MAX_RADPS2)
        st.last_r_ref = ref.yaw_rate_radps
        e_r = r - ref.yaw_rate_radps
        st.int_r = _bounded(st.int_r + g.k_i_r_per_s * e_r * dt, 0.1 * g.integral_limit)
        s_r = e_r + st.int_r
        r_dot_des = (
            r_ref_dot
            - g.k_i_r_per_s * e_r
            - g.k_r_per_s * s_r
            - g.eta_r_radps2 * _sat(s_r / g.phi_r_radps)
        )
        yaw_moment = (r_dot_des - cm.a_rr * r - cm.a_rv * v_a) / cm.b_n

        # height: the climb-rate reference comes from the height error, limited
        e_z = m.down_m - ref.down_m
        v_down_ref = -_bounded(g.lambda_z_per_s * e_z, g.vz_max_mps)
        v_down_ref_dot = (
            -g.lambda_z_per_s * m.v_down_mps if abs(g.lambda_z_per_s * e_z) < g.vz_max_mps else 0.0
        )
        e_vz = m.v_down_mps - v_down_ref
        if not st.vertical_saturated:
            st.int_z = _bounded(st.int_z + g.k_i_z_per_s2 * e_z * dt, g.integral_limit)
        s_z = e_vz + st.int_z
        w_dot_des = (
            v_down_ref_dot
            - g.k_i_z_per_s2 * e_z
            - g.k_z_per_s * s_z
            - g.eta_z_mps2 * _sat(s_z / g.phi_z_mps)
        )
        tilt_factor = max(0.3, math.cos(m.pitch_rad) * math.cos(m.roll_rad))
        z_force = cm.z_trim_n + (w_dot_des - cm.a_ww * w_a) / (cm.b_z * tilt_factor)

        # pitch: at speed the hull and fins lift, so the height loop also asks for a pitch offset
        # (nose up when sinking), faded in with dynamic pressure; at low speed pitch holds trim.
        aero_weight = min(1.0, (u_a / g.v_aero_mps) ** 2) if u_a > 0.0 else 0.0
        theta_ref = cm.theta_rad + aero_weight * _bounded(
            g.k_theta_rad_per_mps * e_vz, g.theta_max_rad
        )
        s_q = q + g.lambda_q_per_s * (m.pitch_rad - theta_ref)
        q_dot_des = (
            -g.lambda_q_per_s * q - g.k_q_per_s * s_q - g.eta_q_radps2 * _sat(s_q / g.phi_q_radps)
        )
        q_model = (
            cm.a_qq * q
            + cm.a_qtheta * (m.pitch_rad - cm.theta_rad)
            + cm.a_qw * (w_a - cm.w_trim_mps)
        )
        pitch_moment = (q_dot_des - q_model) / cm.b_m

        return VirtualCommand(x_force, z_force, pitch_moment, yaw_moment)

    def update(self, m: InnerLoopMeasurement, ref: InnerLoopReference, dt_s: float,
               tilt_now_rad: tuple[float, ...]) -> AllocationResult:  # fmt: skip
        """One inner-loop step: sliding surfaces, then allocation onto the actuators."""
        want = self.virtual_command(m, ref, dt_s)
        airspeed = math.sqrt(sum(c * c for c in m.v_air_frd_mps))
        result = self.allocator.allocate(want, airspeed, tilt_now_rad, self.state.tilt_cmd_rad)
        self.state.tilt_cmd_rad = tuple(result.command.tilt_rad)
        self.state.surge_saturated = result.surge_limited
        self.state.vertical_saturated = result.vertical_limited
        return result


def _bounded(x: float, limit: float) -> float:
    return -limit if x < -limit else limit if x > limit else x
