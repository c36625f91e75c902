"""Trim points and the paper's linearised lateral and longitudinal models, over 74 airspeeds.

The paper (§III-B, "Simplified Dynamic Models for Control Design") designs its sliding-mode
controller on the 6-DOF model linearised about trimmed flight and split into a lateral model
(eq. latModel) over the states [v, p, r, phi] and inputs [delta_r, delta_cd], and a longitudinal
model (eq. longModel) over [u, w, q, theta] and [delta_e, delta_tt, delta_fb, delta_vt]. §V-C keeps
one set of gains per trim point, at 74 airspeeds from 0.3 to 15 m/s, and picks the set whose trim
airspeed is nearest the reference (algorithm trimMinimization). This module computes those trim
points and models from ``sim_bridge.dynamics.state_derivative``, and caches them on disk.

Trim. Steady, wings-level, straight and level flight in still air at airspeed V: body velocity
(V cos alpha, 0, V sin alpha), zero rates, roll 0, pitch theta = alpha (flight-path angle 0). The
unknowns are alpha, the elevator, the total thrust (shared equally by the four thrusters) and the
common tilt; the equations are u_dot = w_dot = q_dot = 0 (v_dot, p_dot, r_dot vanish by the lateral
symmetry). Three equations in four unknowns leave a one-parameter family; among it the solver
prefers tilt 0 and a small elevator. It runs in two stages:

1. ``scipy.optimize.least_squares`` (bounded: alpha within +-60 deg, thrust in [0, 4 thrust_max],
   tilt in [tilt_min, tilt_max], elevator within +-surface_max) on the generalised-force imbalance
   (F_x, F_z in N, M_y over a 5 m arm) augmented with a small regularisation: ``TRIM_REGULARISATION_N``
   times the tilt as a fraction of 90 deg and the elevator as a fraction of its throw. Several
   starting points are tried (the previous airspeed's trim, the neutral guess, thrust tilted to
   carry the static heaviness) and the lowest cost is kept.
2. A few minimum-norm Gauss-Newton steps on the three equations alone move that point onto the
   trim family, so the residual accelerations end near machine precision (``TrimPoint.residual``,
   below 1e-13 for the default and the heavy airship), within 0.02 deg of the family's exact
   minimiser of (tilt / 90 deg)^2 + (elevator / surface_max)^2.

The default NOAMAY airship is exactly neutral (mass = displaced air mass), its CG lies exactly below
the CV, its thrust lines pass through the CV's height and its forces are top-bottom symmetric at
zero incidence; so its trim is exactly alpha = 0, elevator 0, tilt 0, thrust = axial drag
1/2 rho V^2 S_ref C_X0, which the solver finds (the tests check it to 1e-6). A statically heavy
airship (``NoamayDesign(static_heaviness_kg=1.0)``) trims non-trivially: at low airspeed the thrust
tilts up to nearly 90 deg to carry the excess weight, and as the dynamic pressure grows the hull
and fins take over, nose up, with the elevator holding the pitching moment and the tilt falling
toward 0.

Linearisation. Central finite differences of the full nonlinear ``state_derivative`` in Euler-angle
coordinates (``euler_state_derivative``: the 12-state [u v w p q r phi theta psi N E D], attitude
mapped to a quaternion with ``sim_bridge.frames.euler_to_quat``, attitude rates from the 3-2-1
kinematic relation), steps 1e-5 times max(1, |value|). The inputs are the paper's combinations:
delta_tt = d1+d2+d3+d4, delta_fb = d1-d2-d3+d4, delta_cd = d1-d2+d3-d4 and the common tilt
delta_vt; a change of the combinations maps to the four thrusts through ``COMBINATION_TO_THRUST``,
the inverse of that map completed by the fourth (diagonal) combination d1+d2-d3-d4, held at 0.
The lateral-longitudinal cross terms are dropped as in the paper; ``coupling_norm`` measures them.
For this laterally symmetric airship in straight, wings-level flight they vanish identically (every
cross derivative is a product of a lateral and a longitudinal perturbation): the Frobenius norm of
all cross blocks of A and B is below 1e-9 at every trim point, neutral or heavy.

Cache. ``load_trim_table`` keys a table by the SHA-256 of every field of the ``AirshipParams``
(arrays by dtype, shape and bytes), the airspeed grid and ``TRIM_FORMAT_VERSION``; it keeps an
in-process memo and an ``.npz`` file per key, written atomically (temporary file + ``os.replace``)
so a concurrent reader never sees half a file; a file that is corrupt or does not match the key is
recomputed, never trusted. Measured on the development machine (numba kernels already compiled;
the very first run of a fresh install compiles them, about 12 s with the sim_bridge kernels): the
74 points computed in 0.6 s (default airship) and 2.5 s (1 kg heavy, the tilted-thrust branch costs
more iterations), loaded from the cache file in about 4 ms, from the memo in about 0.15 ms (the
parameter hash).

Tie rule of ``TrimTable.nearest_index``: the index of the smallest |V_te - V_ref|; when two trim
airspeeds are exactly (in floating point) equally far from the reference, the lower index wins, as
MATLAB's ``min`` (the paper's implementation) and ``numpy.argmin`` return the first minimum.
"""

from __future__ import annotations

import bisect
import dataclasses
import hashlib
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot.files import write_atomically
from sim_bridge.dynamics import (
    N_STATE,
    X_P,
    X_Q,
    X_V,
    X_W,
    state_derivative,
    state_derivative_into,
)
from sim_bridge.frames import euler_to_quat
from sim_bridge.jit import njit
from sim_bridge.noamay import N_ACTUATORS, U_ELEVATOR, U_RUDDER, U_THRUST, U_TILT, AirshipParams

_log = logging.getLogger(__name__)

# Bump when the trim definition, the solver or the file layout changes: old cache files then miss.
TRIM_FORMAT_VERSION = 1

# The paper (§V-C): "74 different airspeeds - between [0.3-15] m/s - that are used as trim points".
DEFAULT_TRIM_AIRSPEEDS_MPS = np.linspace(0.3, 15.0, 74)
DEFAULT_TRIM_AIRSPEEDS_MPS.setflags(write=False)

# Regularisation of the trim solve: the weight, in N of generalised-force imbalance, of a tilt of
# 90 deg or an elevator at full throw. Small enough that the regularised minimum lies within ~1e-3 N
# of the trim family (the Gauss-Newton polish closes that gap) and that the polished trim is within
# 0.02 deg of the exact minimiser of (tilt / 90 deg)^2 + (elevator / surface_max)^2 over the family
# (checked against SLSQP on the heavy variant); large enough that least_squares converges in a few
# iterations (at 0.01 N it needs four times as many, for 0.0001 deg).
TRIM_REGULARISATION_N = 0.1
TRIM_ALPHA_BOUND_RAD = math.radians(60.0)  # beyond this the "trim" would be a stall, not flight
_MOMENT_ARM_M = 5.0  # half the hull length: q_dot's moment is divided by it to compare with forces
_FD_STEP = 1e-5  # relative step of the central differences (times max(1, |value|))
_POLISH_TOL_MPS2 = 1e-13  # Gauss-Newton stops once the acceleration norm is below this

# The 12-state of the linearisation, Euler-angle attitude: indices into euler_state_derivative.
E_U, E_V, E_W, E_P, E_Q, E_R, E_PHI, E_THETA, E_PSI, E_N, E_E, E_D = range(12)
N_EULER_STATE = 12
LAT_STATES = (E_V, E_P, E_R, E_PHI)  # the paper's eq. latModel
LONG_STATES = (E_U, E_W, E_Q, E_THETA)  # the paper's eq. longModel

# The combined inputs of the linear models, indices into the columns of Linearisation.B.
C_ELEVATOR, C_RUDDER, C_TT, C_FB, C_CD, C_VT = range(6)
N_COMBINED_INPUTS = 6
LAT_INPUTS = (C_RUDDER, C_CD)  # [delta_r (rad), delta_cd (N)]
# [delta_e (rad), delta_tt (N), delta_fb (N), delta_vt (rad)]
LONG_INPUTS = (C_ELEVATOR, C_TT, C_FB, C_VT)

# Thrusters 1 front right, 2 rear left, 3 rear right, 4 front left (docs/conventions.md).
# Rows: delta_tt, delta_fb, delta_cd and the diagonal combination d1 + d2 - d3 - d4; columns d1..d4.
THRUST_TO_COMBINATION = np.array(
    [
        [1.0, 1.0, 1.0, 1.0],  # delta_tt: total
        [1.0, -1.0, -1.0, 1.0],  # delta_fb: front minus back
        [1.0, -1.0, 1.0, -1.0],  # delta_cd: right minus left
        [1.0, 1.0, -1.0, -1.0],  # diagonal: front-right + rear-left - rear-right - front-left
    ]
)
# Its inverse, written out: rows d1..d4, columns tt, fb, cd, diag. The map's rows are orthogonal
# with squared norm 4 and the matrix is symmetric, so the inverse is the same pattern over 4:
# d1 = (tt + fb + cd + diag)/4, d2 = (tt - fb - cd + diag)/4,
# d3 = (tt - fb + cd - diag)/4, d4 = (tt + fb - cd - diag)/4.
COMBINATION_TO_THRUST = np.array(
    [
        [0.25, 0.25, 0.25, 0.25],  # d1, front right
        [0.25, -0.25, -0.25, 0.25],  # d2, rear left
        [0.25, -0.25, 0.25, -0.25],  # d3, rear right
        [0.25, 0.25, -0.25, -0.25],  # d4, front left
    ]
)
THRUST_TO_COMBINATION.setflags(write=False)
COMBINATION_TO_THRUST.setflags(write=False)


def _combined_input_map() -> np.ndarray:
    """G (10 x 6): the actuator change for a unit change of each combined input (diag held at 0)."""
    G = np.zeros((N_ACTUATORS, N_COMBINED_INPUTS))
    G[U_ELEVATOR, C_ELEVATOR] = 1.0
    G[U_RUDDER, C_RUDDER] = 1.0
    G[U_THRUST, C_TT] = COMBINATION_TO_THRUST[:, 0]
    G[U_THRUST, C_FB] = COMBINATION_TO_THRUST[:, 1]
    G[U_THRUST, C_CD] = COMBINATION_TO_THRUST[:, 2]
    G[U_TILT, C_VT] = 1.0
    G.setflags(write=False)
    return G


COMBINED_INPUT_MAP = _combined_input_map()
_U_THRUST0 = U_THRUST.start  # plain ints for the compiled kernel
_U_TILT0 = U_TILT.start


def _read_only(a, shape: tuple[int, ...], name: str) -> np.ndarray:
    out = np.array(a, dtype=np.float64)  # always a private copy
    if out.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {out.shape}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, slots=True, eq=False)
class TrimPoint:
    """Steady level flight at one airspeed and the paper's linear models about it.

    A_lat over [v (m/s), p (rad/s), r (rad/s), phi (rad)], B_lat over [delta_r (rad), delta_cd (N)];
    A_long over [u (m/s), w (m/s), q (rad/s), theta (rad)], B_long over
    [delta_e (rad), delta_tt (N), delta_fb (N), delta_vt (rad, common tilt)]. Body axes FRD.
    """

    airspeed_mps: float
    alpha_rad: float  # angle of attack, atan(w/u)
    theta_rad: float  # pitch; equal to alpha (flight-path angle 0)
    elevator_rad: float
    thrust_total_n: float  # the four thrusters share it equally
    tilt_rad: float  # common tilt of the four thrusters
    residual: float  # norm of the six body accelerations at the trim (m/s^2 and rad/s^2)
    A_lat: np.ndarray
    B_lat: np.ndarray
    A_long: np.ndarray
    B_long: np.ndarray

    def __post_init__(self) -> None:
        for name in (
            "airspeed_mps",
            "alpha_rad",
            "theta_rad",
            "elevator_rad",
            "thrust_total_n",
            "tilt_rad",
            "residual",
        ):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "A_lat", _read_only(self.A_lat, (4, 4), "A_lat"))
        object.__setattr__(self, "B_lat", _read_only(self.B_lat, (4, 2), "B_lat"))
        object.__setattr__(self, "A_long", _read_only(self.A_long, (4, 4), "A_long"))
        object.__setattr__(self, "B_long", _read_only(self.B_long, (4, 4), "B_long"))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TrimPoint):
            return NotImplemented
        return all(np.array_equal(getattr(self, f), getattr(other, f)) for f in _TRIM_POINT_FIELDS)

    __hash__ = None  # type: ignore[assignment]  # holds arrays

    def state_vector(self, p_ned_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> np.ndarray:
        """The 13-state of ``sim_bridge.dynamics`` flying this trim (still air) at a position and heading."""
        x = np.zeros(N_STATE)
        x[X_V] = self.airspeed_mps * math.cos(self.alpha_rad)
        x[X_V + 2] = self.airspeed_mps * math.sin(self.alpha_rad)
        x[X_Q : X_Q + 4] = euler_to_quat(0.0, self.theta_rad, yaw_rad)
        x[X_P : X_P + 3] = p_ned_m
        return x

    def actuator_vector(self) -> np.ndarray:
        """The 10 actuator values of this trim: [elevator, rudder 0, four equal thrusts, four equal tilts]."""
        return _actuators(self.elevator_rad, self.thrust_total_n, self.tilt_rad)

    def eigenvalues_long(self) -> np.ndarray:
        """Eigenvalues of A_long (1/s), sorted by real part, most stable first."""
        return _sorted_eigenvalues(self.A_long)

    def eigenvalues_lat(self) -> np.ndarray:
        """Eigenvalues of A_lat (1/s), sorted by real part, most stable first."""
        return _sorted_eigenvalues(self.A_lat)


_TRIM_POINT_FIELDS = tuple(TrimPoint.__dataclass_fields__)


def _sorted_eigenvalues(A: np.ndarray) -> np.ndarray:
    ev = np.linalg.eigvals(A)
    return ev[np.lexsort((ev.imag, ev.real))]


@dataclass(frozen=True, slots=True, eq=False)
class TrimTable:
    """Trim points at increasing airspeeds (the paper's 74, 0.3 to 15 m/s) for one parameter set."""

    points: tuple[TrimPoint, ...]
    airspeeds_mps: np.ndarray
    params_key: str  # trim_table_key(params, airspeeds_mps): the cache key of this table
    _grid: tuple[float, ...] = field(default=(), init=False, repr=False)  # the airspeeds as floats

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", tuple(self.points))
        v = np.array(self.airspeeds_mps, dtype=np.float64)
        if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
            raise ValueError("airspeeds_mps must be a non-empty 1-D array of finite values")
        if v.size > 1 and not np.all(np.diff(v) > 0.0):
            raise ValueError("airspeeds_mps must be strictly increasing")
        if len(self.points) != v.size:
            raise ValueError(f"{len(self.points)} trim points for {v.size} airspeeds")
        if any(pt.airspeed_mps != s for pt, s in zip(self.points, v, strict=True)):
            raise ValueError("each trim point's airspeed must equal its entry in airspeeds_mps")
        v.setflags(write=False)
        object.__setattr__(self, "airspeeds_mps", v)
        object.__setattr__(self, "_grid", tuple(float(a) for a in v))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TrimTable):
            return NotImplemented
        return (
            self.params_key == other.params_key
            and np.array_equal(self.airspeeds_mps, other.airspeeds_mps)
            and self.points == other.points
        )

    __hash__ = None  # type: ignore[assignment]  # holds arrays

    def __len__(self) -> int:
        return len(self.points)

    def nearest_index(self, airspeed_ref_mps: float) -> int:
        """The paper's trimMinimization: the index I of min |V_te - V_ref|.

        Ties (two trim airspeeds exactly equally far, in floating point) go to the lower index, as
        MATLAB's ``min`` and ``numpy.argmin`` return the first minimum. A reference below the first
        trim airspeed gives 0, above the last gives the last index (also for +-inf); NaN raises
        ValueError. (The default grid's spacing, 14.7/73 m/s, is not a binary fraction, so a
        computed midpoint 0.5 (V_i + V_i+1) is an exact tie for only some pairs; for the others
        rounding puts it an ulp nearer one side, and that side wins.)
        """
        v_ref = float(airspeed_ref_mps)
        if math.isnan(v_ref):
            raise ValueError("the airspeed reference is NaN")
        # Clamping changes no finite answer (outside the grid the end point is the nearest) and
        # makes +-inf well defined (|inf - V_te| would be inf everywhere).
        grid = self._grid
        v_ref = min(max(v_ref, grid[0]), grid[-1])
        # The grid is sorted, so the minimum of |V_te - V_ref| is at one of the two neighbours of
        # the insertion point: the same index as argmin over the grid, at a bisection's cost.
        k = bisect.bisect_left(grid, v_ref)
        if k == 0:
            return 0
        if k == len(grid) or abs(grid[k - 1] - v_ref) <= abs(grid[k] - v_ref):
            return k - 1
        return k

    def nearest(self, airspeed_ref_mps: float) -> TrimPoint:
        """The trim point trimMinimization selects for this airspeed reference."""
        return self.points[self.nearest_index(airspeed_ref_mps)]


# --------------------------------------------------------------------------- model in Euler angles


def _actuators(elevator_rad: float, thrust_total_n: float, tilt_rad: float) -> np.ndarray:
    u = np.zeros(N_ACTUATORS)
    u[U_ELEVATOR] = elevator_rad
    u[U_THRUST] = 0.25 * thrust_total_n
    u[U_TILT] = tilt_rad
    return u


def euler_to_state13(x12: np.ndarray) -> np.ndarray:
    """[u v w p q r phi theta psi N E D] -> the 13-state [v_frd, w_frd, q_wxyz, p_ned]."""
    x = np.empty(N_STATE)
    x[X_V : X_V + 3] = x12[E_U : E_W + 1]
    x[X_W : X_W + 3] = x12[E_P : E_R + 1]
    x[X_Q : X_Q + 4] = euler_to_quat(x12[E_PHI], x12[E_THETA], x12[E_PSI])
    x[X_P : X_P + 3] = x12[E_N : E_D + 1]
    return x


def euler_state_derivative(
    x12: np.ndarray, u: np.ndarray, wind_ned: np.ndarray, params: AirshipParams
) -> np.ndarray:
    """d/dt [u v w p q r phi theta psi N E D] from the full nonlinear ``state_derivative``.

    Velocities, rates and position from the 6-DOF model; the attitude rates from the 3-2-1
    kinematic relation (the Euler-angle form of its quaternion rate q_dot = 1/2 q * (0, w)):
    phi_dot = p + (q sin phi + r cos phi) tan theta, theta_dot = q cos phi - r sin phi,
    psi_dot = (q sin phi + r cos phi) / cos theta.
    """
    x_dot13 = state_derivative(0.0, euler_to_state13(x12), u, wind_ned, params)
    out = np.empty(N_EULER_STATE)
    out[E_U : E_R + 1] = x_dot13[X_V : X_W + 3]
    p, q, r = x12[E_P], x12[E_Q], x12[E_R]
    phi, theta = x12[E_PHI], x12[E_THETA]
    s_phi, c_phi = math.sin(phi), math.cos(phi)
    out[E_PHI] = p + (q * s_phi + r * c_phi) * math.tan(theta)
    out[E_THETA] = q * c_phi - r * s_phi
    out[E_PSI] = (q * s_phi + r * c_phi) / math.cos(theta)
    out[E_N : E_D + 1] = x_dot13[X_P : X_P + 3]
    return out


def trim_state12(point: TrimPoint) -> np.ndarray:
    """The Euler-angle 12-state of a trim point (heading north, at the origin)."""
    x12 = np.zeros(N_EULER_STATE)
    x12[E_U] = point.airspeed_mps * math.cos(point.alpha_rad)
    x12[E_W] = point.airspeed_mps * math.sin(point.alpha_rad)
    x12[E_THETA] = point.theta_rad
    return x12


@dataclass(frozen=True, slots=True)
class Linearisation:
    """The full linear model about a trim: x12_dot ~ A x12 + B [de, dr, tt, fb, cd, vt].

    States as ``euler_state_derivative``; inputs the combined ones (``C_*`` columns), the diagonal
    thrust combination held at 0.
    """

    A: np.ndarray  # (12, 12)
    B: np.ndarray  # (12, 6)


def _central_jacobian(f, x0: np.ndarray, steps: np.ndarray) -> np.ndarray:
    cols = []
    for j, h in enumerate(steps):
        dx = np.zeros_like(x0)
        dx[j] = h
        cols.append((f(x0 + dx) - f(x0 - dx)) / (2.0 * h))
    return np.column_stack(cols)


def linearise(params: AirshipParams, point: TrimPoint) -> Linearisation:
    """Central finite differences of ``euler_state_derivative`` at a trim, steps 1e-5 max(1, |value|)."""
    x0 = trim_state12(point)
    u0 = point.actuator_vector()
    wind = np.zeros(3)
    A = _central_jacobian(
        lambda x: euler_state_derivative(x, u0, wind, params),
        x0,
        _FD_STEP * np.maximum(1.0, np.abs(x0)),
    )
    # Inputs: perturb along each combined input's direction in actuator space.
    thrust_scale = max(1.0, abs(point.thrust_total_n))
    c_steps = _FD_STEP * np.array(
        [1.0, 1.0, thrust_scale, thrust_scale, thrust_scale, max(1.0, abs(point.tilt_rad))]
    )
    B = _central_jacobian(
        lambda c: euler_state_derivative(x0, u0 + COMBINED_INPUT_MAP @ c, wind, params),
        np.zeros(N_COMBINED_INPUTS),
        c_steps,
    )
    A.setflags(write=False)
    B.setflags(write=False)
    return Linearisation(A=A, B=B)


def _blocks(lin: Linearisation) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    lat, lon = list(LAT_STATES), list(LONG_STATES)
    return (
        lin.A[np.ix_(lat, lat)],
        lin.B[np.ix_(lat, list(LAT_INPUTS))],
        lin.A[np.ix_(lon, lon)],
        lin.B[np.ix_(lon, list(LONG_INPUTS))],
    )


def coupling_norm(params: AirshipParams, point: TrimPoint) -> float:
    """Frobenius norm of the lateral-longitudinal cross terms the paper's split drops.

    The blocks A[long, lat], A[lat, long], B[long, lateral inputs], B[lat, longitudinal inputs], in
    SI units. Zero up to finite-difference noise (< 1e-9) for this laterally symmetric airship in
    straight, wings-level flight.
    """
    lin = linearise(params, point)
    lat, lon = list(LAT_STATES), list(LONG_STATES)
    cross = (
        lin.A[np.ix_(lon, lat)],
        lin.A[np.ix_(lat, lon)],
        lin.B[np.ix_(lon, list(LAT_INPUTS))],
        lin.B[np.ix_(lat, list(LONG_INPUTS))],
    )
    return float(math.sqrt(sum(float(np.sum(c * c)) for c in cross)))


# --------------------------------------------------------------------------------------- trim solve


@njit(cache=True)
def _level_flight_accelerations(z: np.ndarray, airspeed_mps: float, p: AirshipParams) -> np.ndarray:
    """The six body accelerations [u_dot v_dot w_dot p_dot q_dot r_dot] of level flight in still air.

    z = (alpha, elevator, total thrust, common tilt); pitch = alpha, roll 0, heading north, rates 0.
    One compiled call per evaluation: the trim solve makes thousands.
    """
    x = np.zeros(N_STATE)
    x[X_V] = airspeed_mps * math.cos(z[0])
    x[X_V + 2] = airspeed_mps * math.sin(z[0])
    x[X_Q : X_Q + 4] = euler_to_quat(0.0, z[0], 0.0)
    u = np.zeros(N_ACTUATORS)
    u[U_ELEVATOR] = z[1]
    for i in range(4):
        u[_U_THRUST0 + i] = 0.25 * z[2]
        u[_U_TILT0 + i] = z[3]
    x_dot = np.empty(N_STATE)
    state_derivative_into(x, u, np.zeros(3), p, x_dot)
    return x_dot[X_V : X_W + 3].copy()


def _accelerations(z: np.ndarray, airspeed_mps: float, params: AirshipParams) -> np.ndarray:
    return _level_flight_accelerations(np.asarray(z, dtype=np.float64), float(airspeed_mps), params)


@njit(cache=True)
def _trim_equations(z: np.ndarray, airspeed_mps: float, p: AirshipParams) -> np.ndarray:
    """(F_x, F_z, M_y / 5 m) in N: the generalised-force imbalance the trim sets to zero.

    M (v_dot, w_dot) rather than the accelerations, so that the three equations weigh alike.
    """
    acc = _level_flight_accelerations(z, airspeed_mps, p)
    out = np.zeros(3)
    for j in range(6):
        m_rb_a_0 = p.M_rb[0, j] + p.M_a[0, j]
        m_rb_a_2 = p.M_rb[2, j] + p.M_a[2, j]
        m_rb_a_4 = p.M_rb[4, j] + p.M_a[4, j]
        out[0] += m_rb_a_0 * acc[j]
        out[1] += m_rb_a_2 * acc[j]
        out[2] += m_rb_a_4 * acc[j] / _MOMENT_ARM_M
    return out


@njit(cache=True)
def _trim_jacobian(z: np.ndarray, airspeed_mps: float, p: AirshipParams) -> np.ndarray:
    """Central differences of _trim_equations (3 x 4); steps 1e-5, thrust's 1e-5 max(1, |T|)."""
    J = np.empty((3, 4))
    for j in range(4):
        h = _FD_STEP * (max(1.0, abs(z[2])) if j == 2 else 1.0)
        zp = z.copy()
        zm = z.copy()
        zp[j] += h
        zm[j] -= h
        J[:, j] = (_trim_equations(zp, airspeed_mps, p) - _trim_equations(zm, airspeed_mps, p)) / (
            2.0 * h
        )
    return J


def _bounds(params: AirshipParams) -> tuple[np.ndarray, np.ndarray]:
    """Box of (alpha, elevator, total thrust, tilt)."""
    a_max, e_max = TRIM_ALPHA_BOUND_RAD, params.surface_max_rad
    lo = np.array([-a_max, -e_max, 0.0, params.tilt_min_rad])
    hi = np.array([a_max, e_max, 4.0 * params.thrust_max_n, params.tilt_max_rad])
    return lo, hi


def _starting_points(
    airspeed_mps: float, params: AirshipParams, previous: np.ndarray | None
) -> list[np.ndarray]:
    drag = 0.5 * params.rho_air_kgpm3 * airspeed_mps**2 * params.s_ref_m2 * params.cx0
    heavy_n = (params.mass_kg - params.displaced_mass_kg) * params.g_mps2
    starts = [np.array([0.0, 0.0, drag, 0.0])]
    if heavy_n != 0.0:  # thrust tilted to carry the static heaviness (or push down a light ship)
        starts.append(np.array([0.0, 0.0, math.hypot(drag, heavy_n), math.atan2(heavy_n, drag)]))
    if previous is not None:
        starts.insert(0, np.array(previous, dtype=np.float64))
    return starts


def _polish(z: np.ndarray, airspeed_mps: float, params: AirshipParams, lo, hi) -> np.ndarray:
    """Minimum-norm Gauss-Newton steps onto the trim family (three equations, four unknowns).

    Thrust is measured in units of max(1 N, |T|) and the angles in rad, so the minimum-norm step
    moves each unknown in proportion to its size.
    """
    z = np.array(z, dtype=np.float64)
    r = _trim_equations(z, airspeed_mps, params)
    for _ in range(20):
        if np.linalg.norm(_accelerations(z, airspeed_mps, params)) < _POLISH_TOL_MPS2:
            break
        scale = np.array([1.0, 1.0, max(1.0, abs(z[2])), 1.0])
        J = _trim_jacobian(z, airspeed_mps, params) * scale
        z_new = np.clip(z - scale * (np.linalg.pinv(J) @ r), lo, hi)
        r_new = _trim_equations(z_new, airspeed_mps, params)
        if np.linalg.norm(r_new) >= np.linalg.norm(r):
            break  # no further progress (at machine precision, or against a bound)
        z, r = z_new, r_new
    return z


def solve_trim(
    params: AirshipParams,
    airspeed_mps: float,
    guess: np.ndarray | None = None,
    regularisation_n: float = TRIM_REGULARISATION_N,
) -> tuple[np.ndarray, float]:
    """(alpha, elevator, total thrust, tilt) of level trim at an airspeed, and its residual.

    ``guess`` (the same four numbers, e.g. the previous airspeed's trim) is tried first among the
    starting points. The residual is the norm of the six body accelerations at the answer.
    """
    if not (math.isfinite(airspeed_mps) and airspeed_mps > 0.0):
        raise ValueError(f"the trim airspeed must be finite and positive, got {airspeed_mps}")
    v = float(airspeed_mps)
    lo, hi = _bounds(params)
    # Tilt and elevator, each as a fraction of its range (90 deg, surface_max), times the weight.
    w_tilt = regularisation_n / (0.5 * math.pi)
    w_elev = regularisation_n / params.surface_max_rad
    reg_jac = np.array([[0.0, 0.0, 0.0, w_tilt], [0.0, w_elev, 0.0, 0.0]])

    def augmented(z):
        return np.concatenate((_trim_equations(z, v, params), (w_tilt * z[3], w_elev * z[1])))

    def augmented_jac(z):
        return np.vstack((_trim_jacobian(z, v, params), reg_jac))

    from scipy import optimize  # here, not at the top: loading a cached table needs no solver

    best = None
    for z0 in _starting_points(v, params, guess):
        sol = optimize.least_squares(
            augmented,
            np.clip(z0, lo, hi),
            jac=augmented_jac,
            bounds=(lo, hi),
            method="trf",
            x_scale="jac",
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
            max_nfev=1000,
        )
        if best is None or sol.cost < best.cost:
            best = sol
    z = _polish(best.x, v, params, lo, hi)
    residual = float(np.linalg.norm(_accelerations(z, v, params)))
    return z, residual


def trim_point(
    params: AirshipParams, airspeed_mps: float, guess: np.ndarray | None = None
) -> TrimPoint:
    """Solve the trim at one airspeed and linearise about it (see the module docstring)."""
    z, residual = solve_trim(params, airspeed_mps, guess)
    alpha, elevator, thrust, tilt = (float(v) for v in z)
    bare = TrimPoint(
        airspeed_mps=float(airspeed_mps),
        alpha_rad=alpha,
        theta_rad=alpha,
        elevator_rad=elevator,
        thrust_total_n=thrust,
        tilt_rad=tilt,
        residual=residual,
        A_lat=np.zeros((4, 4)),
        B_lat=np.zeros((4, 2)),
        A_long=np.zeros((4, 4)),
        B_long=np.zeros((4, 4)),
    )
    A_lat, B_lat, A_long, B_long = _blocks(linearise(params, bare))
    return dataclasses.replace(bare, A_lat=A_lat, B_lat=B_lat, A_long=A_long, B_long=B_long)


def compute_trim_table(
    params: AirshipParams, airspeeds_mps: np.ndarray = DEFAULT_TRIM_AIRSPEEDS_MPS
) -> TrimTable:
    """Trim and linearise at every airspeed, each solve warm-started from the previous one."""
    v = np.asarray(airspeeds_mps, dtype=np.float64)
    points = []
    guess = None
    for airspeed in v:
        pt = trim_point(params, float(airspeed), guess)
        guess = np.array([pt.alpha_rad, pt.elevator_rad, pt.thrust_total_n, pt.tilt_rad])
        points.append(pt)
    return TrimTable(points=tuple(points), airspeeds_mps=v, params_key=trim_table_key(params, v))


# -------------------------------------------------------------------------------------------- cache


def trim_table_key(
    params: AirshipParams, airspeeds_mps: np.ndarray = DEFAULT_TRIM_AIRSPEEDS_MPS
) -> str:
    """SHA-256 (hex) of every AirshipParams field, the airspeed grid and TRIM_FORMAT_VERSION.

    Each value enters as its field name, dtype, shape and raw bytes, so any change of any number
    (or a new field) gives a new key.
    """
    h = hashlib.sha256()
    h.update(f"airswarm.autopilot.trim v{TRIM_FORMAT_VERSION}\n".encode())
    named = [(name, getattr(params, name)) for name in AirshipParams._fields]
    named.append(("__airspeeds_mps__", airspeeds_mps))
    for name, value in named:
        a = np.ascontiguousarray(np.asarray(value))
        if a.dtype == object:
            raise TypeError(f"field {name} is not numeric")
        h.update(f"{name}:{a.dtype.str}:{a.shape}:".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def default_cache_dir() -> Path:
    """$AIRSWARM_CACHE if set, else $XDG_CACHE_HOME/airswarm, else ~/.cache/airswarm."""
    explicit = os.environ.get("AIRSWARM_CACHE")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "airswarm"


def cache_path(params: AirshipParams, cache_dir: Path | None = None) -> Path:
    """Where ``load_trim_table`` keeps the table of these parameters."""
    directory = default_cache_dir() if cache_dir is None else Path(cache_dir)
    return directory / f"trim-{trim_table_key(params)}.npz"


_MEMO: dict[str, TrimTable] = {}


def clear_trim_memo() -> None:
    """Forget the tables ``load_trim_table`` holds in this process (the disk cache stays)."""
    _MEMO.clear()


_SCALARS = ("alpha_rad", "elevator_rad", "thrust_total_n", "tilt_rad", "residual")
_MATRICES = {"A_lat": (4, 4), "B_lat": (4, 2), "A_long": (4, 4), "B_long": (4, 4)}


def _table_arrays(table: TrimTable) -> dict[str, np.ndarray]:
    arrays = {
        "format_version": np.array(TRIM_FORMAT_VERSION, dtype=np.int64),
        "params_key": np.array(table.params_key),
        "airspeeds_mps": np.asarray(table.airspeeds_mps),
    }
    for name in (*_SCALARS, *_MATRICES):
        arrays[name] = np.array([getattr(pt, name) for pt in table.points])
    return arrays


def _write_atomically(path: Path, table: TrimTable) -> None:
    write_atomically(path, lambda f: np.savez(f, **_table_arrays(table)))


def _read(path: Path, key: str) -> TrimTable:
    """The table in a cache file; raises on anything unexpected (the caller recomputes)."""
    with np.load(path, allow_pickle=False) as data:
        if int(data["format_version"]) != TRIM_FORMAT_VERSION:
            raise ValueError("cache file of another format version")
        if str(data["params_key"]) != key:
            raise ValueError("cache file of another parameter set")
        v = np.array(data["airspeeds_mps"], dtype=np.float64)
        if not np.array_equal(v, DEFAULT_TRIM_AIRSPEEDS_MPS):
            raise ValueError("cache file of another airspeed grid")
        n = v.size
        cols = {}
        for name in _SCALARS:
            cols[name] = np.array(data[name], dtype=np.float64)
            if cols[name].shape != (n,):
                raise ValueError(f"{name} has shape {cols[name].shape}")
        for name, shape in _MATRICES.items():
            cols[name] = np.array(data[name], dtype=np.float64)
            if cols[name].shape != (n, *shape):
                raise ValueError(f"{name} has shape {cols[name].shape}")
    if not all(np.all(np.isfinite(c)) for c in cols.values()):
        raise ValueError("non-finite values in the cache file")
    points = tuple(
        TrimPoint(
            airspeed_mps=v[i],
            alpha_rad=cols["alpha_rad"][i],
            theta_rad=cols["alpha_rad"][i],
            elevator_rad=cols["elevator_rad"][i],
            thrust_total_n=cols["thrust_total_n"][i],
            tilt_rad=cols["tilt_rad"][i],
            residual=cols["residual"][i],
            A_lat=cols["A_lat"][i],
            B_lat=cols["B_lat"][i],
            A_long=cols["A_long"][i],
            B_long=cols["B_long"][i],
        )
        for i in range(n)
    )
    return TrimTable(points=points, airspeeds_mps=v, params_key=key)


def load_trim_table(params: AirshipParams, cache_dir: Path | None = None) -> TrimTable:
    """The trim table of ``params`` at the default airspeeds: from the memo, the disk, or computed.

    A missing, corrupt or mismatching cache file is recomputed and rewritten; a cache directory that
    cannot be written is logged and the computed table returned.
    """
    key = trim_table_key(params)
    table = _MEMO.get(key)
    if table is not None:
        return table
    path = cache_path(params, cache_dir)
    try:
        table = _read(path, key)
    except FileNotFoundError:
        table = None
    except Exception as exc:  # any defect of the file means: do not trust it, recompute
        _log.warning("trim cache %s unusable (%s); recomputing", path, exc)
        table = None
    if table is None:
        table = compute_trim_table(params)
        try:
            _write_atomically(path, table)
        except OSError as exc:
            _log.warning("cannot write the trim cache %s: %s", path, exc)
    _MEMO[key] = table
    return table
