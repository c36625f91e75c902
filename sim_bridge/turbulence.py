"""MIL-F-8785C Dryden turbulence: scale lengths, intensities, presets and the shaping filters.

Everything here is a pure function; the filter state is an explicit array that the caller owns and
the random numbers come in from the caller (a ``numpy.random.Generator`` or an array of standard
normal draws). There is no clock and no global RNG.

Spectra (Dryden form, MIL-F-8785C §3.7.2, MIL-HDBK-1797; temporal form with omega = Omega V)
---------------------------------------------------------------------------------------------
One-sided in omega [rad/s], i.e. ``integral_0^inf Phi(omega) d omega = sigma^2``, with
``tau = L / V``::

    Phi_u(omega) = sigma_u^2 (2 tau / pi) / (1 + (tau omega)^2)
    Phi_v(omega) = sigma_v^2 (tau / pi) (1 + 3 (tau omega)^2) / (1 + (tau omega)^2)^2
    Phi_w(omega) = the same as Phi_v with L_w, sigma_w

The shaping filters have ``|H(j omega)|^2 = Phi(omega)``::

    H_u(s) = sigma_u sqrt(2 tau / pi) / (1 + tau s)
    H_v(s) = sigma_v sqrt(tau / pi) (1 + sqrt(3) tau s) / (1 + tau s)^2

Driven by white noise xi of two-sided intensity q (E[xi(t) xi(t')] = q delta(t - t')) a filter's
output variance is (q / 2 pi) integral_-inf^inf |H|^2 d omega = (q / pi) integral_0^inf Phi
d omega = q sigma^2 / pi. So these filters need q = pi to give sigma^2; with unit-intensity noise
the sigmas come out low by sqrt(pi) (a trap: docs/contracts.md). Below, the factor sqrt(pi) is folded
into the filters and the noise has unit intensity.

Normalised states (the 5 numbers of ``state``)
----------------------------------------------
``state = [x_u, z1_v, z2_v, z1_w, z2_w]``, all dimensionless; the gust is the state times sigma.

* ``x_u = sqrt(2 tau) / (1 + tau s) xi``, i.e. the Ornstein-Uhlenbeck process
  ``tau dx/dt = -x + sqrt(2 tau) xi``, stationary variance 1; ``u_g = sigma_u x_u``.
* ``sqrt(pi) H_v = sigma_v sqrt(tau) (1 + sqrt(3) tau s) / (1 + tau s)^2`` and, in partial
  fractions, ``(1 + sqrt(3) tau s) / (1 + tau s)^2 = sqrt(3) / (1 + tau s) + (1 - sqrt(3)) /
  (1 + tau s)^2``. With ``z1 = sqrt(2 tau) / (1 + tau s) xi`` (unit-variance OU, as x_u) and
  ``z2 = z1 / (1 + tau s)`` (``tau dz2/dt = z1 - z2``)::

      v_g = (sigma_v / sqrt(2)) (sqrt(3) z1 + (1 - sqrt(3)) z2)

  In state-space form d(z1, z2)/dt = A (z1, z2) + B xi with A = (1/tau) [[-1, 0], [1, -1]] and
  B = [sqrt(2/tau), 0]^T. The Lyapunov equation A P + P A^T + B B^T = 0 gives the stationary
  covariance P = [[1, 1/2], [1/2, 1/2]], whatever tau is. Then var(sqrt(3) z1 + (1 - sqrt(3)) z2)
  = 3 + (1 - sqrt(3))^2 / 2 + sqrt(3) (1 - sqrt(3)) = 2, so var(v_g) = sigma_v^2 exactly.

Because P does not depend on tau and sigma only scales the output, the state stays stationary when
airspeed or altitude change between steps: it simply carries over, with no variance transient.

Exact discretisation over a step dt (r = dt / tau = dt V_eff / L)
-----------------------------------------------------------------
A = (-I + N) / tau with N = [[0, 0], [1, 0]] nilpotent (N^2 = 0), so::

    e^{A dt} = e^{-r} (I + r N) = e^{-r} [[1, 0], [r, 1]]

The exact covariance of the noise accumulated over the step is
Q = integral_0^dt e^{A s} B B^T e^{A^T s} ds with e^{A s} B = sqrt(2/tau) e^{-s/tau} [1, s/tau]^T;
substituting u = s / tau, Q = 2 integral_0^r e^{-2u} [[1, u], [u, u^2]] du, and with
integral_0^r e^{-2u} du = (1 - e^{-2r}) / 2,
integral_0^r u e^{-2u} du = (1 - e^{-2r} (1 + 2r)) / 4,
integral_0^r u^2 e^{-2u} du = (1 - e^{-2r} (1 + 2r + 2r^2)) / 4::

    Q11 = 1 - e^{-2r}
    Q12 = (1 - e^{-2r} (1 + 2r)) / 2
    Q22 = (1 - e^{-2r} (1 + 2r + 2r^2)) / 2

One checks Q = P - e^{A dt} P e^{A^T dt}: the stationary covariance is preserved exactly for any
dt. Written with x = 2r these are P(1, x), P(2, x) / 2 and P(3, x) / 2, where
P(n, x) = 1 - e^{-x} sum_{k<n} x^k / k! = e^{-x} sum_{k>=n} x^k / k! is the regularised lower
incomplete gamma function. For small x the closed forms cancel catastrophically
(Q22 ~ 2 r^3 / 3), so below x = 0.25 the series form is used instead. The noise is sampled as
L n, with n standard normal and L the Cholesky factor of Q: l11 = sqrt(Q11), l21 = Q12 / l11,
l22 = sqrt(Q22 - l21^2) (~ sqrt(r^3 / 6) for small r). The first-order filter is the z1 row alone:
x_u <- e^{-r} x_u + sqrt(1 - e^{-2r}) n.

The discrete sequence is therefore the continuous Dryden process sampled at the step times: its
variance and autocorrelation are exact for any dt, and its spectrum is the Dryden spectrum folded
at the Nyquist frequency. The world may therefore step the turbulence more slowly than the rigid
body (the gust bandwidth is V/L, below 1 rad/s for an airship) and hold the gust in between, with no
error in its variance.

Frozen turbulence and the airspeed clamp
----------------------------------------
The Dryden model assumes a frozen field swept past the vehicle at airspeed V (Taylor's hypothesis),
so tau = L / V. At airship speeds this breaks down: at 0.3 m/s and L_u ~ 260 m (100 m above ground)
tau is ~900 s and a hovering airship would sit in a gust that never changes, whereas real eddies
decay on their own turnover time, roughly L / sigma, with sigma_u ~ 1.3-4 m/s from light to
severe turbulence at 100 m. Taylor's hypothesis needs sigma << V, which fails below a few m/s.
This module takes the *clamp* option (not sampling the field along the path):
``V_eff = max(|V|, v_min_mps)`` with v_min_mps = 3 m/s by default, so the correlation time never
exceeds L / (3 m/s) (at most ~180 s, for L = 1750 ft). Set v_min_mps = 0 to recover the pure
frozen-field model.

Axes
----
In MIL-F-8785C the low-altitude components are along the mean wind (u_g horizontal along it, v_g
horizontal across it, w_g vertical) and the medium/high-altitude ones along the body axes. This
module returns the three components; the world applies them along the **mean-wind axes**, as the
low-altitude model specifies (``sim_bridge.world``; along the airship's heading when there is no mean
wind). Body axes would be wrong for an airship: it yaws through any angle while hovering, and gusts
that turned with its nose would make the wind it tries to face turn with it.

(The kernels' ``gust_frd`` names are historical: the triple is (u_g, v_g, w_g) in turbulence axes.)

Scale lengths and intensities: see :func:`turbulence_scales`.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from sim_bridge.jit import njit

_jit = njit(cache=True, fastmath=False)

# Units. Both are exact by definition.
FT_TO_M = 0.3048  # m/ft, international foot (1959)
KT_TO_MPS = 1852.0 / 3600.0  # (m/s)/kt = 0.514444..., international nautical mile of 1852 m

# MIL-F-8785C §3.7.2.3 (low altitude, h < 1000 ft) and §3.7.2 (medium/high altitude, h > 2000 ft);
# the same numbers are in MIL-HDBK-1797.
_H_MIN_FT = 10.0  # ft; the low-altitude model is undefined below 10 ft: clamp
_H_LOW_MAX_FT = 1000.0  # ft; top of the low-altitude model
_H_HIGH_MIN_FT = 2000.0  # ft; bottom of the medium/high-altitude model
_L_HIGH_FT = 1750.0  # ft; L_u = L_v = L_w above 2000 ft (Dryden form, §3.7.2)
_SCALE_A = 0.177  # dimensionless; L_u = h / (0.177 + 0.000823 h)^1.2, h in ft (§3.7.2.3)
_SCALE_B = 0.000823  # 1/ft; same formula
_SIGMA_EXPONENT = 0.4  # dimensionless; sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4 (§3.7.2.3)
_SIGMA_W_PER_W20 = 0.1  # dimensionless; sigma_w = 0.1 W20 (§3.7.2.3)

_SQRT3 = math.sqrt(3.0)
_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_SERIES_X_MAX = 0.25  # below x = 2 r = 0.25 the noise covariance uses the series form (see above);
# above, the closed forms lose at most ~1e-13 of Q22 (~ x^3 / 12) to cancellation
_SERIES_RTOL = 1e-17  # stop the series when a term no longer changes the sum in double precision

DRYDEN_STATE_SIZE = 5  # [x_u, z1_v, z2_v, z1_w, z2_w]
DEFAULT_V_MIN_MPS = 3.0  # m/s; airspeed clamp for the frozen-field time scale (see module doc)


class TurbulenceSeverity(enum.Enum):
    """Turbulence presets: the wind speed at 20 ft, W20 (MIL-F-8785C §3.7.2.3, MIL-HDBK-1797)."""

    NONE = "none"
    LIGHT = "light"
    MODERATE = "moderate"
    SEVERE = "severe"


# kt; W20 of each preset (MIL-F-8785C §3.7.2.3, MIL-HDBK-1797: light 15, moderate 30, severe 45 kt)
_W20_KT = {
    TurbulenceSeverity.NONE: 0.0,
    TurbulenceSeverity.LIGHT: 15.0,
    TurbulenceSeverity.MODERATE: 30.0,
    TurbulenceSeverity.SEVERE: 45.0,
}


def w20_for(severity: TurbulenceSeverity) -> float:
    """W20, the wind speed at 20 ft above ground, of a turbulence preset, in m/s."""
    return _W20_KT[TurbulenceSeverity(severity)] * KT_TO_MPS


W20_HEIGHT_M = 20.0 * FT_TO_M  # m; 6.096, the height W20 is measured at (MIL-F-8785C §3.7.2.3)
# m; aerodynamic roughness length of open flat terrain, grass with isolated obstacles (class "open"
# of the Davenport-Wieringa classification, WMO-No. 8, Part I, ch. 5, annex): the same default as
# sim_bridge.wind.LogProfileWind. MIL-F-8785C's own mean-wind profile (the one its wind-shear model
# uses, u = W20 ln(h / z0) / ln(20 ft / z0)) takes z0 = 0.15 ft = 0.046 m for terminal flight
# phases, which gives a W20 3 % lower at 150 m.
OPEN_TERRAIN_ROUGHNESS_M = 0.03


def w20_from_mean_wind(
    speed_mps: float, height_m: float, roughness_m: float = OPEN_TERRAIN_ROUGHNESS_M
) -> float:
    """W20 in m/s of a mean wind of ``speed_mps`` blowing at ``height_m`` above ground.

    The neutral surface-layer log profile u(h) = u* / kappa ln(h / z0), taken down from height_m
    to 20 ft: ``W20 = speed ln(6.096 m / z0) / ln(height_m / z0)``. This is what ties the Dryden
    intensities to the scenario's own wind: a 3 m/s wind at 150 m over open ground (z0 = 0.03 m)
    gives W20 = 3 x ln(203.2) / ln(5000) = 1.87 m/s, hence sigma_w = 0.19 m/s and sigma_u =
    0.23 m/s at 150 m, 0.08 of the mean wind there (the presets' "moderate", W20 = 15.4 m/s,
    gives sigma_u = 1.9 m/s, 0.64 of it). A height below 20 ft counts as 20 ft (W20 is then the
    wind given): the log profile would only extrapolate upward from a wind measured too low.
    """
    for name, value in (("speed_mps", speed_mps), ("height_m", height_m),
                        ("roughness_m", roughness_m)):  # fmt: skip
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
    if speed_mps < 0.0:
        raise ValueError(f"speed_mps must be >= 0, got {speed_mps}")
    if not 0.0 < roughness_m < W20_HEIGHT_M:
        raise ValueError(f"roughness_m must be in (0, {W20_HEIGHT_M:g}) m, got {roughness_m}")
    height_m = max(height_m, W20_HEIGHT_M)
    return speed_mps * math.log(W20_HEIGHT_M / roughness_m) / math.log(height_m / roughness_m)


@_jit
def turbulence_scales(
    altitude_m: float, w20_mps: float
) -> tuple[float, float, float, float, float, float]:
    """(L_u_m, L_v_m, L_w_m, sigma_u_mps, sigma_v_mps, sigma_w_mps) at an altitude above ground.

    MIL-F-8785C §3.7.2.3 low-altitude model, with h the altitude in feet:
    ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``, ``sigma_w = 0.1 W20``,
    ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``.

    * h is clamped to at least 10 ft: the model is undefined below.
    * At 1000 ft the low-altitude model is isotropic (0.177 + 0.823 = 1): L = 1000 ft and
      sigma = 0.1 W20 for all three components.
    * Above 2000 ft the medium/high-altitude Dryden scale applies, L_u = L_v = L_w = 1750 ft
      (§3.7.2); between 1000 and 2000 ft L is interpolated linearly from 1000 to 1750 ft.
    * The intensities above 1000 ft stay at the isotropic sigma = 0.1 W20, continuous with the
      low-altitude model. This is a simplification: §3.7.2 takes sigma from Fig. 7 as a
      function of the probability of exceedance, which W20 does not carry; at 2000 ft Fig. 7 gives
      about 7, 9.7 and 18 ft/s for light, moderate and severe, i.e. 2 to 3 times 0.1 W20. NOAMAY
      airships fly well below 1000 ft, where the model is the specification's.
    """
    if not w20_mps >= 0.0:
        raise ValueError("w20_mps must be >= 0")
    h_ft = altitude_m / FT_TO_M
    sigma_w_mps = _SIGMA_W_PER_W20 * w20_mps
    if h_ft < _H_LOW_MAX_FT:
        h_ft = max(h_ft, _H_MIN_FT)
        d = _SCALE_A + _SCALE_B * h_ft  # dimensionless
        d_04 = d**_SIGMA_EXPONENT
        L_uv_ft = h_ft / (d_04 * d_04 * d_04)  # d^1.2 = (d^0.4)^3: one pow instead of two
        sigma_uv_mps = sigma_w_mps / d_04
        L_w_ft = h_ft
    else:
        frac = min((h_ft - _H_LOW_MAX_FT) / (_H_HIGH_MIN_FT - _H_LOW_MAX_FT), 1.0)
        L_uv_ft = _H_LOW_MAX_FT + frac * (_L_HIGH_FT - _H_LOW_MAX_FT)
        L_w_ft = L_uv_ft
        sigma_uv_mps = sigma_w_mps
    return (
        L_uv_ft * FT_TO_M,
        L_uv_ft * FT_TO_M,
        L_w_ft * FT_TO_M,
        sigma_uv_mps,
        sigma_uv_mps,
        sigma_w_mps,
    )


@_jit
def _lag_pair_coefficients(r: float) -> tuple[float, float, float, float]:
    """(a, l11, l21, l22) of two cascaded unit-variance lags over a step r = dt / tau.

    Transition e^{A dt} = a [[1, 0], [r, 1]] with a = e^{-r}; noise Cholesky factor
    [[l11, 0], [l21, l22]] of Q = [[P(1,x), P(2,x)/2], [P(2,x)/2, P(3,x)/2]], x = 2r.
    """
    a = math.exp(-r)
    e = a * a  # e^{-x}
    x = 2.0 * r
    if x < _SERIES_X_MAX:
        # P(n, x) = e^{-x} sum_{k>=n} x^k / k!, summed from k = 3 upwards so nothing cancels.
        t1 = x
        t2 = t1 * x / 2.0
        term = t2 * x / 3.0
        s3 = 0.0
        k = 3.0
        while term > _SERIES_RTOL * s3:
            s3 += term
            k += 1.0
            term *= x / k
        p3 = e * s3
        p2 = e * (t2 + s3)
        p1 = e * (t1 + t2 + s3)
    else:
        p1 = 1.0 - e
        p2 = 1.0 - e * (1.0 + x)
        p3 = 1.0 - e * (1.0 + x + 0.5 * x * x)
    q11 = p1
    q12 = 0.5 * p2
    q22 = 0.5 * p3
    if q11 <= 0.0:  # r == 0: no time passes, no noise
        return a, 0.0, 0.0, 0.0
    l11 = math.sqrt(q11)
    l21 = q12 / l11
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return a, l11, l21, l22


@_jit
def dryden_step_kernel(
    state: np.ndarray,
    airspeed_mps: float,
    dt_s: float,
    L_u_m: float,
    L_v_m: float,
    L_w_m: float,
    sigma_u_mps: float,
    sigma_v_mps: float,
    sigma_w_mps: float,
    v_min_mps: float,
    noise: np.ndarray,
) -> tuple[float, float, float]:
    """Advance the Dryden filters by dt_s; update ``state`` IN PLACE and return the gust.

    For use inside compiled physics loops: no allocation, no Python objects. The scales are passed
    in (see :func:`turbulence_scales`, whose output order they follow, or use
    :func:`dryden_step_at_altitude_kernel`).

    state: float64 (5,), [x_u, z1_v, z2_v, z1_w, z2_w] (normalised, see the module doc); modified.
    airspeed_mps: speed through the air; its magnitude, clamped to v_min_mps, sets tau = L / V_eff.
    noise: float64 (5,) independent standard normal draws (noise[0] drives u, [1:3] v, [3:5] w).
    Returns (u_g, v_g, w_g) in m/s along body FRD at the end of the step.
    """
    if not dt_s >= 0.0:
        raise ValueError("dt_s must be >= 0")
    v_eff_mps = max(abs(airspeed_mps), v_min_mps)
    r_v = dt_s * v_eff_mps / L_v_m
    a_v, l11_v, l21_v, l22_v = _lag_pair_coefficients(r_v)
    if L_u_m == L_v_m:  # always so in MIL-F-8785C: share the exponential
        a_u, l_u = a_v, l11_v
    else:
        r_u = dt_s * v_eff_mps / L_u_m
        a_u = math.exp(-r_u)
        l_u = math.sqrt(-math.expm1(-2.0 * r_u))
    r_w = dt_s * v_eff_mps / L_w_m
    a_w, l11_w, l21_w, l22_w = _lag_pair_coefficients(r_w)

    state[0] = a_u * state[0] + l_u * noise[0]

    z1, z2 = state[1], state[2]
    state[1] = a_v * z1 + l11_v * noise[1]
    state[2] = a_v * (r_v * z1 + z2) + l21_v * noise[1] + l22_v * noise[2]

    z1, z2 = state[3], state[4]
    state[3] = a_w * z1 + l11_w * noise[3]
    state[4] = a_w * (r_w * z1 + z2) + l21_w * noise[3] + l22_w * noise[4]

    u_g = sigma_u_mps * state[0]
    v_g = sigma_v_mps * _INV_SQRT2 * (_SQRT3 * state[1] + (1.0 - _SQRT3) * state[2])
    w_g = sigma_w_mps * _INV_SQRT2 * (_SQRT3 * state[3] + (1.0 - _SQRT3) * state[4])
    return u_g, v_g, w_g


@_jit
def dryden_step_at_altitude_kernel(
    state: np.ndarray,
    airspeed_mps: float,
    altitude_m: float,
    dt_s: float,
    w20_mps: float,
    v_min_mps: float,
    noise: np.ndarray,
) -> tuple[float, float, float]:
    """:func:`dryden_step_kernel` with the MIL-F-8785C scales at ``altitude_m`` (above ground).

    Updates ``state`` in place; returns (u_g, v_g, w_g) in m/s, body FRD.
    """
    L_u, L_v, L_w, s_u, s_v, s_w = turbulence_scales(altitude_m, w20_mps)
    return dryden_step_kernel(
        state, airspeed_mps, dt_s, L_u, L_v, L_w, s_u, s_v, s_w, v_min_mps, noise
    )


@_jit
def dryden_step_many(
    states: np.ndarray,
    airspeeds_mps: np.ndarray,
    altitudes_m: np.ndarray,
    dt_s: float,
    noise: np.ndarray,
    w20_mps: float,
    v_min_mps: float,
) -> np.ndarray:
    """Step N airships' filters: states (N, 5) updated IN PLACE; returns gusts (N, 3), FRD, m/s.

    airspeeds_mps, altitudes_m: (N,); noise: (N, 5) independent standard normal draws.
    """
    n = states.shape[0]
    gusts_frd_mps = np.empty((n, 3))
    for i in range(n):
        u_g, v_g, w_g = dryden_step_at_altitude_kernel(
            states[i], airspeeds_mps[i], altitudes_m[i], dt_s, w20_mps, v_min_mps, noise[i]
        )
        gusts_frd_mps[i, 0] = u_g
        gusts_frd_mps[i, 1] = v_g
        gusts_frd_mps[i, 2] = w_g
    return gusts_frd_mps


def dryden_step(
    state: np.ndarray,
    airspeed_mps: float,
    altitude_m: float,
    dt_s: float,
    rng: np.random.Generator,
    w20_mps: float,
    v_min_mps: float = DEFAULT_V_MIN_MPS,
) -> tuple[np.ndarray, np.ndarray]:
    """(new_state, gust_frd_mps): one Dryden step, drawing its 5 normals from ``rng``.

    Pure: ``state`` (5,) is not modified. gust_frd_mps is (u_g, v_g, w_g) along body FRD, m/s, at
    the end of the step. See the module doc for the filters, the state and the airspeed clamp.
    """
    state = np.array(state, dtype=np.float64)  # a copy: the kernel works in place
    if state.shape != (DRYDEN_STATE_SIZE,):
        raise ValueError(f"state must have shape ({DRYDEN_STATE_SIZE},), got {state.shape}")
    if not dt_s >= 0.0:
        raise ValueError(f"dt_s must be >= 0, got {dt_s}")
    if not v_min_mps >= 0.0:
        raise ValueError(f"v_min_mps must be >= 0, got {v_min_mps}")
    noise = rng.standard_normal(DRYDEN_STATE_SIZE)
    gust = dryden_step_at_altitude_kernel(
        state,
        float(airspeed_mps),
        float(altitude_m),
        float(dt_s),
        float(w20_mps),
        float(v_min_mps),
        noise,
    )
    return state, np.array(gust)


def dryden_stationary_state(rng: np.random.Generator) -> np.ndarray:
    """A filter state (5,) drawn from the stationary distribution, to start without a transient.

    x_u ~ N(0, 1); each (z1, z2) ~ N(0, [[1, 1/2], [1/2, 1/2]]), whose Cholesky factor is
    [[1, 0], [1/2, 1/2]]. ``np.zeros(5)`` is the other natural start (calm air, then it builds).
    """
    n = rng.standard_normal(DRYDEN_STATE_SIZE)
    return np.array([n[0], n[1], 0.5 * (n[1] + n[2]), n[3], 0.5 * (n[3] + n[4])])


def dryden_psd_longitudinal(
    omega_rad_s: np.ndarray, L_m: float, sigma_mps: float, airspeed_mps: float
) -> np.ndarray:
    """Phi_u(omega), one-sided in omega: (m/s)^2 / (rad/s), integrating to sigma^2 over [0, inf)."""
    tau_s = L_m / airspeed_mps
    w = np.asarray(omega_rad_s) * tau_s
    return sigma_mps**2 * (2.0 * tau_s / math.pi) / (1.0 + w**2)


def dryden_psd_lateral(
    omega_rad_s: np.ndarray, L_m: float, sigma_mps: float, airspeed_mps: float
) -> np.ndarray:
    """Phi_v(omega) (also Phi_w), one-sided in omega, (m/s)^2 / (rad/s), integral sigma^2."""
    tau_s = L_m / airspeed_mps
    w = np.asarray(omega_rad_s) * tau_s
    return sigma_mps**2 * (tau_s / math.pi) * (1.0 + 3.0 * w**2) / (1.0 + w**2) ** 2
