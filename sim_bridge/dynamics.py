"""6-DOF airship dynamics: the paper's M [v_dot; w_dot] = F_d + F_a + F_p + F_w + F_g.

Each force model returns its body-frame wrench (force FRD in N, moment about the CV in N m, stacked
as a 6-vector); ``state_derivative`` adds them and solves the one rigid-body equation. The integrator
(``rk4_step``) is separate, and actuator dynamics (motor lag, tilt and surface rate limits) are a
discrete update outside the derivative.

The equation of motion is Fossen's for a body in a moving fluid (T. I. Fossen, *Handbook of Marine
Craft Hydrodynamics and Motion Control*, 2011, eq. 10.1 with §10.3 currents), with air in place of
water: with nu the body velocity over ground and nu_r = nu - nu_c its velocity relative to the air,

    (M_rb + M_a) nu_dot = - C_rb(nu) nu - C_a(nu_r) nu_r + M_a nu_c_dot      (F_d, F_w)
                          + tau_aero(nu_r) + tau_prop(u) + tau_gravity_buoyancy (F_a, F_p, F_g)

where C(nu) nu = [w x p1; v x p1 + w x p2], p = M nu (Kirchhoff's form; Fossen Thm 3.2). The wind is
held constant in NED over one step, so in the body frame nu_c_dot = -w x nu_c. The added-mass Coriolis
term carries the full potential-flow (Munk) moment; the aerodynamic model gives back the part that flow
separation over the aft hull removes (Jones & DeLaurier's eta_k).

State vector x (13): v_frd (0:3, m/s over ground), w_frd (3:6, rad/s), q_wxyz (6:10), p_ned (10:13, m).
Actuator vector u (10): elevator, rudder (rad), four thrusts (N), four tilt angles (rad; 0 = thrust
forward along +x, +pi/2 = thrust up along -z).
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge import vec3
from sim_bridge.frames import euler_to_quat, quat_normalise
from sim_bridge.jit import njit
from sim_bridge.noamay import FIN_HORIZONTAL, AirshipParams, propeller_thrust_limit_n

_jit = njit(cache=True)
# The force models are inlined into the derivative: as separate functions each call passed the
# parameter record (nine arrays) by value with its reference counts, a fifth of a step's cost.
_jit_inline = njit(cache=True, inline="always")

X_V = 0  # v_frd, 3 components
X_W = 3  # w_frd, 3 components
X_Q = 6  # q_wxyz, 4 components
X_P = 10  # p_ned, 3 components
N_STATE = 13

# A wrench is (force_frd_n, moment_frd_nm), each a vec3 tuple (see vec3.py for why tuples).


@_jit_inline
def wrench_add(a, b):
    return vec3.add(a[0], b[0]), vec3.add(a[1], b[1])


@_jit_inline
def mass_times(M: np.ndarray, v: vec3.Vec3, w: vec3.Vec3):
    """M @ [v; w] for a 6x6 matrix, returned as the two 3-vector halves."""
    top = (
        M[0, 0] * v[0]
        + M[0, 1] * v[1]
        + M[0, 2] * v[2]
        + M[0, 3] * w[0]
        + M[0, 4] * w[1]
        + M[0, 5] * w[2],
        M[1, 0] * v[0]
        + M[1, 1] * v[1]
        + M[1, 2] * v[2]
        + M[1, 3] * w[0]
        + M[1, 4] * w[1]
        + M[1, 5] * w[2],
        M[2, 0] * v[0]
        + M[2, 1] * v[1]
        + M[2, 2] * v[2]
        + M[2, 3] * w[0]
        + M[2, 4] * w[1]
        + M[2, 5] * w[2],
    )
    bottom = (
        M[3, 0] * v[0]
        + M[3, 1] * v[1]
        + M[3, 2] * v[2]
        + M[3, 3] * w[0]
        + M[3, 4] * w[1]
        + M[3, 5] * w[2],
        M[4, 0] * v[0]
        + M[4, 1] * v[1]
        + M[4, 2] * v[2]
        + M[4, 3] * w[0]
        + M[4, 4] * w[1]
        + M[4, 5] * w[2],
        M[5, 0] * v[0]
        + M[5, 1] * v[1]
        + M[5, 2] * v[2]
        + M[5, 3] * w[0]
        + M[5, 4] * w[1]
        + M[5, 5] * w[2],
    )
    return top, bottom


@_jit_inline
def coriolis_wrench(v_frd, w_frd, v_rel_frd, p: AirshipParams):
    """F_d + F_w: rigid-body and added-mass Coriolis/centripetal terms and the wind-acceleration term."""
    p1_rb, p2_rb = mass_times(p.M_rb, v_frd, w_frd)
    p1_a, p2_a = mass_times(p.M_a, v_rel_frd, w_frd)
    force = vec3.scale(-1.0, vec3.add(vec3.cross(w_frd, p1_rb), vec3.cross(w_frd, p1_a)))
    moment = vec3.scale(
        -1.0,
        vec3.add(
            vec3.add(vec3.cross(v_frd, p1_rb), vec3.cross(w_frd, p2_rb)),
            vec3.add(vec3.cross(v_rel_frd, p1_a), vec3.cross(w_frd, p2_a)),
        ),
    )
    # M_a nu_c_dot with nu_c = v_frd - v_rel_frd and nu_c_dot = -w x nu_c (wind fixed in NED).
    nu_c_dot = vec3.scale(-1.0, vec3.cross(w_frd, vec3.sub(v_frd, v_rel_frd)))
    f_w, m_w = mass_times(p.M_a, nu_c_dot, (0.0, 0.0, 0.0))
    return vec3.add(force, f_w), vec3.add(moment, m_w)


@_jit_inline
def dcm_rows(q_wxyz):
    """R_frd2ned of a unit quaternion as three row tuples: `frames.quat_to_dcm`'s numbers without
    its array (an allocation per derivative call)."""
    w, x, y, z = q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


@_jit_inline
def rows_vec(R, a):
    """R @ a for R as `dcm_rows` gives it (`vec3.mat_vec`'s arithmetic)."""
    return (
        R[0][0] * a[0] + R[0][1] * a[1] + R[0][2] * a[2],
        R[1][0] * a[0] + R[1][1] * a[1] + R[1][2] * a[2],
        R[2][0] * a[0] + R[2][1] * a[1] + R[2][2] * a[2],
    )


@_jit_inline
def rows_t_vec(R, a):
    """R.T @ a for R as `dcm_rows` gives it (`vec3.mat_t_vec`'s arithmetic)."""
    return (
        R[0][0] * a[0] + R[1][0] * a[1] + R[2][0] * a[2],
        R[0][1] * a[0] + R[1][1] * a[1] + R[2][1] * a[2],
        R[0][2] * a[0] + R[1][2] * a[1] + R[2][2] * a[2],
    )


@_jit_inline
def gravity_buoyancy_wrench(R_frd2ned, p: AirshipParams):
    """F_g: weight at the CG, buoyancy at the CV (the body origin); R as `dcm_rows` gives it."""
    g_frd = vec3.scale(p.g_mps2, R_frd2ned[2])  # R^T (0, 0, g)
    force = vec3.scale(p.mass_kg - p.displaced_mass_kg, g_frd)
    r_cg = (p.r_cg_frd_m[0], p.r_cg_frd_m[1], p.r_cg_frd_m[2])
    moment = vec3.cross(r_cg, vec3.scale(p.mass_kg, g_frd))
    return force, moment


@_jit_inline
def fin_normal_coefficient(alpha_rad: float, p: AirshipParams) -> float:
    """Normal-force coefficient of one fin: linear to stall, never below a flat plate's.

    The angle is folded to the acute angle between flow and fin plane, so reversed flow (hovering
    tail first) is handled; the sign follows sin(alpha).
    """
    s = math.sin(alpha_rad)
    acute = math.asin(min(1.0, abs(s)))
    linear = p.fin_cla_per_rad * min(acute, p.fin_alpha_stall_rad)
    magnitude = max(linear, p.fin_cn_flat_plate * abs(s))
    return magnitude if s >= 0.0 else -magnitude


@_jit_inline
def aero_wrench(v_rel_frd, w_frd, u: np.ndarray, p: AirshipParams):
    """F_a: hull axial drag, hull cross-flow, Munk-moment relief, and the four fins with their flaps."""
    rho = p.rho_air_kgpm3
    ur, vr, wr = v_rel_frd
    fx = -0.5 * rho * p.s_ref_m2 * p.cx0 * abs(ur) * ur  # hull axial drag
    fy = 0.0
    fz = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    # Viscous cross-flow, strip by strip: local lateral flow at station x is (v + r x, w - q x).
    k_cf = 0.5 * rho * p.cdc * p.eta_cf
    for k in range(p.strip_x_m.shape[0]):
        x = p.strip_x_m[k]
        vy = vr + w_frd[2] * x
        vz = wr - w_frd[1] * x
        c = -k_cf * p.strip_w_m[k] * math.sqrt(vy * vy + vz * vz)
        fy += c * vy
        fz += c * vz
        my -= x * c * vz
        mz += x * c * vy
    # Separation relieves (1 - eta_k) of the potential-flow moment carried by the Coriolis terms.
    relief = 1.0 - p.eta_k
    ma_x, ma_y, ma_z = p.M_a[0, 0], p.M_a[1, 1], p.M_a[2, 2]
    my -= relief * (ma_z - ma_x) * ur * wr
    mz -= relief * (ma_x - ma_y) * ur * vr
    force = (fx, fy, fz)
    moment = (mx, my, mz)
    # Fins: the local flow includes the rotation, so they also damp pitch, yaw and roll.
    for i in range(4):
        r_f = (p.fin_pos_frd_m[i, 0], p.fin_pos_frd_m[i, 1], p.fin_pos_frd_m[i, 2])
        v_f = vec3.add(v_rel_frd, vec3.cross(w_frd, r_f))
        if p.fin_kind[i] == FIN_HORIZONTAL:
            q_dyn = 0.5 * rho * (v_f[0] * v_f[0] + v_f[2] * v_f[2])
            alpha = math.atan2(v_f[2], v_f[0]) + p.flap_tau * u[0]
            f = (0.0, 0.0, -q_dyn * p.fin_area_m2 * fin_normal_coefficient(alpha, p))
        else:
            q_dyn = 0.5 * rho * (v_f[0] * v_f[0] + v_f[1] * v_f[1])
            beta = math.atan2(v_f[1], v_f[0]) - p.flap_tau * u[1]
            f = (0.0, -q_dyn * p.fin_area_m2 * fin_normal_coefficient(beta, p), 0.0)
        force = vec3.add(force, f)
        moment = vec3.add(moment, vec3.cross(r_f, f))
    return force, moment


@_jit_inline
def propulsion_wrench(u: np.ndarray, v_rel_frd, p: AirshipParams):
    """F_p: four tilting thrusters; tilt rotates the thrust about the body y axis.

    Each propeller gives at most its limit at the inflow along its axis (noamay.thrust_limit_n).
    """
    return propulsion_wrench_tilted(u, tilt_cos_sin(u), v_rel_frd, p)


@_jit_inline
def tilt_cos_sin(u: np.ndarray):
    """((cos, sin) of each thruster's tilt): held over an integration step, so worked out once."""
    return (
        (math.cos(u[6]), math.sin(u[6])),
        (math.cos(u[7]), math.sin(u[7])),
        (math.cos(u[8]), math.sin(u[8])),
        (math.cos(u[9]), math.sin(u[9])),
    )


@_jit_inline
def propulsion_wrench_tilted(u: np.ndarray, tilt_cs, v_rel_frd, p: AirshipParams):
    """`propulsion_wrench` with the tilts' cosines and sines given (`tilt_cos_sin`)."""
    force = (0.0, 0.0, 0.0)
    moment = (0.0, 0.0, 0.0)
    for i in range(4):
        c, s = tilt_cs[i]
        inflow = v_rel_frd[0] * c - v_rel_frd[2] * s
        limit = propeller_thrust_limit_n(p.thrust_max_n, p.prop_zero_thrust_mps, inflow)
        thrust = min(u[2 + i], limit)  # reverse thrust (negative) is limited by thrust_min_n alone
        f = (thrust * c, 0.0, -thrust * s)
        r = (p.thruster_pos_frd_m[i, 0], p.thruster_pos_frd_m[i, 1], p.thruster_pos_frd_m[i, 2])
        force = vec3.add(force, f)
        moment = vec3.add(moment, vec3.cross(r, f))
    return force, moment


@_jit_inline
def body_accelerations(x: np.ndarray, u: np.ndarray, wind_ned: np.ndarray, p: AirshipParams):
    """(v_dot_frd, w_dot_frd, R_frd2ned) from the sum of the wrenches."""
    return body_accelerations_tilted(x, u, tilt_cos_sin(u), wind_ned, p)


@_jit_inline
def body_accelerations_tilted(x: np.ndarray, u: np.ndarray, tilt_cs, wind_ned: np.ndarray,
                              p: AirshipParams):  # fmt: skip
    """`body_accelerations` with the tilts' cosines and sines given (`tilt_cos_sin`)."""
    v_frd = (x[X_V], x[X_V + 1], x[X_V + 2])
    w_frd = (x[X_W], x[X_W + 1], x[X_W + 2])
    R = dcm_rows(x[X_Q : X_Q + 4])
    v_rel_frd = vec3.sub(v_frd, rows_t_vec(R, (wind_ned[0], wind_ned[1], wind_ned[2])))
    tau = wrench_add(
        wrench_add(coriolis_wrench(v_frd, w_frd, v_rel_frd, p), gravity_buoyancy_wrench(R, p)),
        wrench_add(
            aero_wrench(v_rel_frd, w_frd, u, p), propulsion_wrench_tilted(u, tilt_cs, v_rel_frd, p)
        ),
    )
    v_dot, w_dot = mass_times(p.M_inv, tau[0], tau[1])
    return v_dot, w_dot, R


@_jit_inline
def state_derivative_into(
    x: np.ndarray, u: np.ndarray, wind_ned: np.ndarray, p: AirshipParams, x_dot: np.ndarray
) -> None:
    """Write f(x, u, d) into x_dot (the allocation-free form used by the integrator)."""
    state_derivative_tilted_into(x, u, tilt_cos_sin(u), wind_ned, p, x_dot)


@_jit_inline
def state_derivative_tilted_into(x: np.ndarray, u: np.ndarray, tilt_cs, wind_ned: np.ndarray,
                                 p: AirshipParams, x_dot: np.ndarray) -> None:  # fmt: skip
    """`state_derivative_into` with the tilts' cosines and sines given (`tilt_cos_sin`)."""
    v_dot, w_dot, R = body_accelerations_tilted(x, u, tilt_cs, wind_ned, p)
    qw, qx, qy, qz = x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3]
    wx, wy, wz = x[X_W], x[X_W + 1], x[X_W + 2]
    p_dot = rows_vec(R, (x[X_V], x[X_V + 1], x[X_V + 2]))
    x_dot[0], x_dot[1], x_dot[2] = v_dot
    x_dot[3], x_dot[4], x_dot[5] = w_dot
    # q_dot = 1/2 q * (0, w)
    x_dot[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    x_dot[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    x_dot[8] = 0.5 * (qw * wy - qx * wz + qz * wx)
    x_dot[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    x_dot[10], x_dot[11], x_dot[12] = p_dot


@_jit
def state_derivative(
    t_s: float, x: np.ndarray, u: np.ndarray, wind_ned: np.ndarray, p: AirshipParams
) -> np.ndarray:
    """x_dot = f(x, u, d): the paper's eq. (2), time-invariant (t_s is unused)."""
    x_dot = np.empty(N_STATE)
    state_derivative_into(x, u, wind_ned, p, x_dot)
    return x_dot


@_jit
def rk4_step_into(
    x: np.ndarray,
    u: np.ndarray,
    wind_ned: np.ndarray,
    dt_s: float,
    p: AirshipParams,
    work: np.ndarray,
) -> None:
    """Advance x in place by one classical Runge-Kutta step; ``work`` is a (5, N_STATE) scratch array.

    u and the wind are held over the step; the quaternion is renormalised at the end.
    """
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    cs = tilt_cos_sin(u)  # u is held over the step
    state_derivative_tilted_into(x, u, cs, wind_ned, p, k1)
    for i in range(N_STATE):
        xs[i] = x[i] + 0.5 * dt_s * k1[i]
    state_derivative_tilted_into(xs, u, cs, wind_ned, p, k2)
    for i in range(N_STATE):
        xs[i] = x[i] + 0.5 * dt_s * k2[i]
    state_derivative_tilted_into(xs, u, cs, wind_ned, p, k3)
    for i in range(N_STATE):
        xs[i] = x[i] + dt_s * k3[i]
    state_derivative_tilted_into(xs, u, cs, wind_ned, p, k4)
    for i in range(N_STATE):
        x[i] += dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    x[X_Q : X_Q + 4] = quat_normalise(x[X_Q : X_Q + 4])


@_jit
def rk4_step(
    t_s: float, x: np.ndarray, u: np.ndarray, wind_ned: np.ndarray, dt_s: float, p: AirshipParams
) -> np.ndarray:
    """One classical Runge-Kutta step, returning the new state (x is not modified)."""
    x_next = x.copy()
    rk4_step_into(x_next, u, wind_ned, dt_s, p, np.empty((5, N_STATE)))
    return x_next


@_jit_inline
def clamp_command(u_cmd: np.ndarray, p: AirshipParams) -> np.ndarray:
    """Saturate a commanded actuator vector to the actuators' ranges (NaN commands become neutral)."""
    out = np.empty(10)
    for i in range(2):
        c = u_cmd[i] if math.isfinite(u_cmd[i]) else 0.0
        out[i] = min(p.surface_max_rad, max(-p.surface_max_rad, c))
    for i in range(2, 6):
        c = u_cmd[i] if math.isfinite(u_cmd[i]) else 0.0
        out[i] = min(p.thrust_max_n, max(p.thrust_min_n, c))
    for i in range(6, 10):
        c = u_cmd[i] if math.isfinite(u_cmd[i]) else 0.0
        out[i] = min(p.tilt_max_rad, max(p.tilt_min_rad, c))
    return out


@_jit_inline
def actuator_step(
    u_actual: np.ndarray, u_cmd: np.ndarray, dt_s: float, p: AirshipParams
) -> np.ndarray:
    """Advance the actuators one step toward a (saturated) command.

    Thrust: first-order lag, exact over the step. Tilt and surfaces: rate-limited servos.
    """
    out = u_actual.copy()
    actuator_step_into(out, u_cmd, dt_s, p)
    return out


@_jit_inline
def actuator_step_into(u: np.ndarray, u_cmd: np.ndarray, dt_s: float, p: AirshipParams) -> None:
    """`actuator_step` in place on ``u`` (no arrays made: the world calls it every step)."""
    surface_step = p.surface_rate_radps * dt_s
    for i in range(2):
        c = u_cmd[i] if math.isfinite(u_cmd[i]) else 0.0  # clamp_command, element by element
        target = min(p.surface_max_rad, max(-p.surface_max_rad, c))
        u[i] = u[i] + min(surface_step, max(-surface_step, target - u[i]))
    lag = 1.0 - math.exp(-dt_s / p.motor_tau_s)
    for i in range(2, 6):
        c = u_cmd[i] if math.isfinite(u_cmd[i]) else 0.0
        target = min(p.thrust_max_n, max(p.thrust_min_n, c))
        u[i] = u[i] + lag * (target - u[i])
    tilt_step = p.tilt_rate_radps * dt_s
    for i in range(6, 10):
        c = u_cmd[i] if math.isfinite(u_cmd[i]) else 0.0
        target = min(p.tilt_max_rad, max(p.tilt_min_rad, c))
        u[i] = u[i] + min(tilt_step, max(-tilt_step, target - u[i]))


def rest_state(
    p_ned_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0, v_frd_mps=(0.0, 0.0, 0.0)
) -> np.ndarray:
    """A state vector at a position and heading, level, with a body velocity."""
    x = np.zeros(N_STATE)
    x[X_V : X_V + 3] = v_frd_mps
    x[X_Q : X_Q + 4] = euler_to_quat(0.0, 0.0, yaw_rad)
    x[X_P : X_P + 3] = p_ned_m
    return x
