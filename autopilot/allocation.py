"""Control allocation: a virtual wrench (surge force, vertical force, pitch and yaw moments) onto the
paper's actuators (elevator, rudder, four thrusts, four tilt angles), with saturation handled.

The SMC asks for four things: X (surge force along body x), Z (force along body z, negative is up),
M (pitching moment) and N (yawing moment). Roll is left to the pendulum stability of the hull (CG
below CV), so left and right thrusters share vertical force equally and make no rolling moment.

Order of work, and why:

1. **Surfaces first.** The elevator and rudder cost no energy; they take as much of M and N as their
   authority at the present airspeed allows, keeping a margin (``surface_share``). Their effectiveness
   is the model's: two fins, dynamic pressure, fin slope, flap effectiveness, arm.
2. **Thrusters for the rest.** Each thruster i makes a force (X_i, Z_i) in the body x-z plane. The
   paper's combinations do this: differential surge X_i between the sides (delta_cd) makes N,
   differential vertical Z_i between front and back (delta_fb with vectored thrust) makes M, the
   common parts (delta_tt, delta_vt) make X and Z.
3. **Saturation with priorities.** A thruster gives at most its limit at the present airspeed
   (static thrust falling with the inflow, ``noamay.thrust_limit_n``). A share of every
   thruster (``vertical_reserve``, 30 % by default) is kept for vertical force, so that a downdraft
   cannot take the height away while the airship cruises; then yaw and surge share what is left (the
   common surge part is moved into the interval every thruster can still give, and if even the yaw
   differential does not fit it is scaled down until it does); then the rest of the vertical demand
   gets whatever surge left over.
4. **Tilting takes time.** Each thruster's tilt is commanded toward its force direction (or the
   opposite one, with the propeller reversed, whichever is reachable and nearer), and its thrust is
   the projection of the wanted force on the direction the thruster points *now*, forward or reverse
   within the propeller's limits: while a thruster swings round it never pushes the wrong way. With
   almost no force wanted, the tilt holds (no chattering of the tilt servos about a meaningless
   direction).
5. **Reachable directions.** Tilt is limited (-120..120 deg); a direction reachable neither forward
   nor reversed is replaced by the nearest reachable one, and the thrust by the projection on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_bridge.jit import njit
from sim_bridge.messages import ActuatorCommand
from sim_bridge.noamay import AirshipParams, propeller_thrust_limit_n, reverse_thrust_limit_n

TILT_HOLD_FORCE_N = (
    0.3  # below this wanted force a thruster keeps its tilt (about 2 % of full thrust)
)


@dataclass(frozen=True, slots=True)
class VirtualCommand:
    """What the inner loop wants from the actuators, body FRD axes about the CV."""

    x_force_n: float = 0.0
    z_force_n: float = 0.0  # negative: upward
    pitch_moment_nm: float = 0.0  # positive: nose up
    yaw_moment_nm: float = 0.0  # positive: nose right


@dataclass(frozen=True, slots=True)
class AllocationResult:
    command: ActuatorCommand
    achieved: VirtualCommand  # what the command gives at the current tilts (steady state)
    surge_limited: bool  # the surge demand did not fit
    yaw_limited: bool  # the yaw differential was scaled down
    vertical_limited: bool  # some thruster's vertical demand was clipped


def surface_moment_per_rad(params: AirshipParams, airspeed_mps: float) -> float:
    """|dN/d(rudder)| = |dM/d(elevator)| in N m per rad, linear range: 2 fins x q S a tau |x_fin|."""
    q_dyn = 0.5 * params.rho_air_kgpm3 * airspeed_mps * airspeed_mps
    return (
        2.0
        * q_dyn
        * params.fin_area_m2
        * params.fin_cla_per_rad
        * params.flap_tau
        * abs(params.fin_pos_frd_m[0, 0])
    )


class Allocator:
    """Geometry and limits taken once from the airship parameters; ``allocate`` is then pure."""

    def __init__(
        self, params: AirshipParams, surface_share: float = 0.8, vertical_reserve: float = 0.3
    ) -> None:
        self.params = params
        self.surface_share = surface_share
        self.vertical_reserve = vertical_reserve
        pos = params.thruster_pos_frd_m
        self.x_m = [float(pos[i, 0]) for i in range(4)]
        self.y_m = [float(pos[i, 1]) for i in range(4)]
        self.sum_x2 = sum(x * x for x in self.x_m)
        self.sum_y2 = sum(y * y for y in self.y_m)
        self.t_static = float(params.thrust_max_n)
        self.v_zero_thrust = float(params.prop_zero_thrust_mps)
        self.t_reverse = float(reverse_thrust_limit_n(params))
        self.tilt_min = float(params.tilt_min_rad)
        self.tilt_max = float(params.tilt_max_rad)
        self.surface_max = float(params.surface_max_rad)
        self.surface_per_rad_per_v2 = float(surface_moment_per_rad(params, 1.0))  # scales with V^2
        self._geometry = (
            _four(self.x_m), _four(self.y_m), float(self.sum_x2), float(self.sum_y2), self.t_static,
            self.v_zero_thrust, self.t_reverse, self.tilt_min, self.tilt_max, self.surface_per_rad_per_v2,
            self.surface_max, float(surface_share), float(vertical_reserve), TILT_HOLD_FORCE_N,
        )  # fmt: skip

    def allocate(self, want: VirtualCommand, airspeed_mps: float, tilt_now_rad: tuple[float, ...],
                 tilt_prev_cmd_rad: tuple[float, ...]) -> AllocationResult:  # fmt: skip
        """Actuator command for ``want`` at this airspeed, given the tilts now and last commanded."""
        r = _allocate(
            float(want.x_force_n), float(want.z_force_n), float(want.pitch_moment_nm), float(want.yaw_moment_nm),
            float(airspeed_mps), _four(tilt_now_rad), _four(tilt_prev_cmd_rad), self._geometry,
        )  # fmt: skip
        command = ActuatorCommand(
            elevator_rad=r[0], rudder_rad=r[1], thrust_n=r[2:6], tilt_rad=r[6:10]
        )
        achieved = VirtualCommand(r[10], r[11], r[12], r[13])
        return AllocationResult(command, achieved, r[14] > 0.5, r[15] > 0.5, r[16] > 0.5)


def _four(values) -> tuple[float, float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]), float(values[3]))


@njit(cache=True)
def _clip_nb(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


@njit(cache=True)
def _tilt_for(direction, now, tilt_min, tilt_max, reversible):
    """The tilt that makes a force along ``direction``: the direction itself (forward thrust) or
    its opposite (reverse thrust), whichever is reachable and nearer the present tilt."""
    forward = direction
    if not reversible:
        return _clip_nb(forward, tilt_min, tilt_max)
    reverse = direction - math.pi if direction > 0.0 else direction + math.pi
    f_ok = tilt_min <= forward <= tilt_max
    r_ok = tilt_min <= reverse <= tilt_max
    if f_ok != r_ok:
        return forward if f_ok else reverse
    if not f_ok:
        forward = _clip_nb(forward, tilt_min, tilt_max)
        reverse = _clip_nb(reverse, tilt_min, tilt_max)
    return forward if abs(forward - now) <= abs(reverse - now) else reverse


@njit(cache=True)
def _allocate(x_force, z_force, pitch_moment, yaw_moment, airspeed, tilt_now, tilt_prev, g):
    """The allocation of the module docstring, compiled; g is Allocator._geometry.

    Returns (elevator, rudder, thrust x4, tilt x4, achieved X, Z, M, N, surge_limited, yaw_limited,
    vertical_limited) as one tuple of floats.
    """
    (x_m, y_m, sum_x2, sum_y2, t_static, v_zero, t_rev, tilt_min, tilt_max, surf_k, surf_max,
     surface_share, vertical_reserve, hold_force) = g  # fmt: skip
    # the thrust limit at the present airspeed (noamay.thrust_limit_n), and the surfaces' authority
    t_max = propeller_thrust_limit_n(t_static, v_zero, max(airspeed, 0.0))
    # 1. surfaces; positive elevator pitches nose down, positive rudder yaws nose left
    per_rad = surf_k * airspeed * airspeed
    authority = surface_share * per_rad * surf_max
    m_surface = _clip_nb(pitch_moment, -authority, authority)
    n_surface = _clip_nb(yaw_moment, -authority, authority)
    elevator = -m_surface / per_rad if per_rad > 1e-9 else 0.0
    rudder = -n_surface / per_rad if per_rad > 1e-9 else 0.0
    m_rest = pitch_moment - m_surface
    n_rest = yaw_moment - n_surface
    # 2. thrusters: N = sum(-y_i X_i), M = sum(-x_i Z_i)
    z_want = np.empty(4)
    d = np.empty(4)
    x_lim = np.empty(4)
    reserve = vertical_reserve * t_max
    for i in range(4):
        z_want[i] = z_force / 4.0 - x_m[i] * m_rest / sum_x2
        d[i] = -y_m[i] * n_rest / sum_y2
        z_first = _clip_nb(z_want[i], -reserve, reserve)
        x_lim[i] = math.sqrt(max(t_max * t_max - z_first * z_first, 0.0))
    # 3. every thruster needs |c + s d_i| <= x_lim_i for the common surge part c; some c exists iff
    #    s (d_j - d_i) <= x_lim_i + x_lim_j for every pair: the largest yaw scale s
    yaw_scale = 1.0
    for i in range(4):
        for j in range(4):
            spread = d[j] - d[i]
            if spread > 1e-12:
                yaw_scale = min(yaw_scale, (x_lim[i] + x_lim[j]) / spread)
    lo = -1e300
    hi = 1e300
    for i in range(4):
        lo = max(lo, -x_lim[i] - yaw_scale * d[i])
        hi = min(hi, x_lim[i] - yaw_scale * d[i])
    hi = max(hi, lo)  # equal up to rounding when the yaw scale is at its limit
    x_common = _clip_nb(x_force / 4.0, lo, hi)
    surge_limited = abs(x_common - x_force / 4.0) > 1e-9
    # then the rest of the vertical demand in what surge left over; 4./5. tilt and thrust
    vertical_limited = False
    out = np.empty(17)
    ax = az = am = an = 0.0
    for i in range(4):
        fx = x_common + yaw_scale * d[i]
        room = math.sqrt(max(t_max * t_max - fx * fx, 0.0))
        fz = _clip_nb(z_want[i], -room, room)
        if abs(fz - z_want[i]) > 1e-9:
            vertical_limited = True
        now = tilt_now[i]
        if math.hypot(fx, fz) < hold_force:
            tilt = tilt_prev[i]
        else:
            tilt = _tilt_for(math.atan2(-fz, fx), now, tilt_min, tilt_max, t_rev > 0.0)
        c, s = math.cos(now), math.sin(now)
        thrust = _clip_nb(fx * c - fz * s, -t_rev, t_max)
        gx, gz = thrust * c, -thrust * s
        ax += gx
        az += gz
        am -= x_m[i] * gz
        an -= y_m[i] * gx
        out[2 + i] = thrust
        out[6 + i] = tilt
    out[0] = _clip_nb(elevator, -surf_max, surf_max)
    out[1] = _clip_nb(rudder, -surf_max, surf_max)
    out[10], out[11], out[12], out[13] = ax, az, am + m_surface, an + n_surface
    out[14] = 1.0 if surge_limited else 0.0
    out[15] = 1.0 if yaw_scale < 1.0 else 0.0
    out[16] = 1.0 if vertical_limited else 0.0
    return out
