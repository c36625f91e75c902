"""MIL-F-8785C Dryden turbulence: scales against hand values, statistics, spectra, exactness."""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np
import pytest
from scipy import signal

from sim_bridge.turbulence import (
    DRYDEN_STATE_SIZE,
    FT_TO_M,
    KT_TO_MPS,
    TurbulenceSeverity,
    dryden_psd_lateral,
    dryden_psd_longitudinal,
    dryden_stationary_state,
    dryden_step,
    dryden_step_at_altitude_kernel,
    dryden_step_kernel,
    dryden_step_many,
    turbulence_scales,
    w20_for,
    w20_from_mean_wind,
)

W20_MODERATE_MPS = 30.0 * KT_TO_MPS  # 15.4333 m/s


# --------------------------------------------------------------------------------------------------
# Helpers: long runs inside compiled code, started from the stationary distribution.


@numba.njit(cache=True)
def _run_chunk(states, airspeeds_mps, altitudes_m, dt_s, w20_mps, v_min_mps, noise, out, start):
    """Step every series through noise (steps, N, 5), writing gusts into out[start + k, i, :]."""
    for k in range(noise.shape[0]):
        for i in range(states.shape[0]):
            u_g, v_g, w_g = dryden_step_at_altitude_kernel(
                states[i],
                airspeeds_mps[k, i],
                altitudes_m[k, i],
                dt_s,
                w20_mps,
                v_min_mps,
                noise[k, i],
            )
            out[start + k, i, 0] = u_g
            out[start + k, i, 1] = v_g
            out[start + k, i, 2] = w_g


def _simulate(
    seed: int,
    n_series: int,
    n_steps: int,
    dt_s: float,
    airspeed_mps: float | np.ndarray,
    altitude_m: float | np.ndarray,
    w20_mps: float = W20_MODERATE_MPS,
    v_min_mps: float = 3.0,
    chunk: int = 4096,
) -> np.ndarray:
    """Gusts (n_steps, n_series, 3) of independent series; V and h scalars or (n_steps,)."""
    rng = np.random.default_rng(seed)
    states = np.array([dryden_stationary_state(rng) for _ in range(n_series)])
    V = np.broadcast_to(np.asarray(airspeed_mps, dtype=float).reshape(-1, 1), (n_steps, n_series))
    h = np.broadcast_to(np.asarray(altitude_m, dtype=float).reshape(-1, 1), (n_steps, n_series))
    out = np.empty((n_steps, n_series, 3))
    for start in range(0, n_steps, chunk):
        stop = min(start + chunk, n_steps)
        noise = rng.standard_normal((stop - start, n_series, DRYDEN_STATE_SIZE))
        _run_chunk(
            states,
            np.ascontiguousarray(V[start:stop]),
            np.ascontiguousarray(h[start:stop]),
            dt_s,
            w20_mps,
            v_min_mps,
            noise,
            out,
            start,
        )
    return out


def _discrete_matrices(r: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(Phi, L) of the (z1_v, z2_v) pair and (a, l) of x_u for a step r = dt/tau, via the kernel.

    The kernel is linear in (state, noise): columns of the transition from unit states with zero
    noise, columns of the noise factor from zero state with unit noise. L = V = 1 m, 1 m/s.
    """

    def step(state: np.ndarray, noise: np.ndarray) -> np.ndarray:
        s = state.astype(float).copy()
        dryden_step_kernel(s, 1.0, r, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, noise.astype(float))
        return s

    zero = np.zeros(DRYDEN_STATE_SIZE)
    e = np.eye(DRYDEN_STATE_SIZE)
    Phi = np.column_stack([step(e[1], zero)[1:3], step(e[2], zero)[1:3]])
    L = np.column_stack([step(zero, e[1])[1:3], step(zero, e[2])[1:3]])
    return Phi, L, step(e[0], zero)[0], step(zero, e[0])[0]


P_PAIR = np.array([[1.0, 0.5], [0.5, 0.5]])  # stationary covariance of (z1, z2), module doc


# --------------------------------------------------------------------------------------------------
# (1) Scales against MIL-F-8785C §3.7.2.3 by hand.


@pytest.mark.parametrize(
    ("h_ft", "L_u_ft", "sigma_u_mps"),
    [
        # h = 100 ft: d = 0.177 + 0.000823 * 100 = 0.2593, ln d = -1.349770
        # L_u = 100 / d^1.2 = 100 * exp(1.2 * 1.349770) = 100 * exp(1.619723) = 505.169 ft
        # sigma_w = 0.1 * 30 kt = 3 kt = 3 * 0.514444 = 1.543333 m/s
        # sigma_u = sigma_w / d^0.4 = 1.543333 * exp(0.539908) = 1.543333 * 1.715849 = 2.648127
        (100.0, 505.169, 2.648127),
        # h = 500 ft: d = 0.177 + 0.4115 = 0.5885, ln d = -0.530178
        # L_u = 500 * exp(1.2 * 0.530178) = 500 * exp(0.636214) = 500 * 1.889314 = 944.657 ft
        # sigma_u = 1.543333 * exp(0.4 * 0.530178) = 1.543333 * 1.236236 = 1.907924 m/s
        (500.0, 944.657, 1.907924),
    ],
)
def test_scales_match_hand_computed_low_altitude_values(h_ft, L_u_ft, sigma_u_mps):
    L_u, L_v, L_w, s_u, s_v, s_w = turbulence_scales(h_ft * FT_TO_M, W20_MODERATE_MPS)
    assert L_u == pytest.approx(L_u_ft * 0.3048, rel=2e-6)
    assert L_v == L_u
    assert L_w == pytest.approx(h_ft * 0.3048, rel=1e-12)
    assert s_w == pytest.approx(1.543333, rel=1e-6)
    assert s_u == pytest.approx(sigma_u_mps, rel=1e-6)
    assert s_v == s_u


def test_scales_clamp_below_10_ft():
    assert turbulence_scales(0.0, W20_MODERATE_MPS) == turbulence_scales(
        10.0 * FT_TO_M, W20_MODERATE_MPS
    )
    assert turbulence_scales(-5.0, W20_MODERATE_MPS) == turbulence_scales(
        10.0 * FT_TO_M, W20_MODERATE_MPS
    )


def test_scales_isotropic_at_1000_ft_and_continuous():
    # 0.177 + 0.000823 * 1000 = 1: L = 1000 ft, sigma = 0.1 W20 for all three components.
    below = np.array(turbulence_scales(999.999 * FT_TO_M, W20_MODERATE_MPS))
    at = np.array(turbulence_scales(1000.0 * FT_TO_M, W20_MODERATE_MPS))
    expected = np.array([304.8, 304.8, 304.8, 1.543333, 1.543333, 1.543333])
    np.testing.assert_allclose(at, expected, rtol=1e-6)
    np.testing.assert_allclose(below, expected, rtol=1e-5)


@pytest.mark.parametrize(
    ("h_ft", "L_ft"),
    [(1500.0, 1375.0), (2000.0, 1750.0), (5000.0, 1750.0), (40000.0, 1750.0)],
)
def test_scales_medium_altitude_interpolation(h_ft, L_ft):
    L_u, L_v, L_w, s_u, s_v, s_w = turbulence_scales(h_ft * FT_TO_M, W20_MODERATE_MPS)
    np.testing.assert_allclose([L_u, L_v, L_w], L_ft * 0.3048, rtol=1e-12)
    np.testing.assert_allclose([s_u, s_v, s_w], 0.1 * W20_MODERATE_MPS, rtol=1e-12)


def test_w20_presets_in_mps():
    assert w20_for(TurbulenceSeverity.NONE) == 0.0
    assert w20_for(TurbulenceSeverity.LIGHT) == pytest.approx(15 * 0.514444, rel=1e-6)
    assert w20_for(TurbulenceSeverity.MODERATE) == pytest.approx(30 * 0.514444, rel=1e-6)
    assert w20_for(TurbulenceSeverity.SEVERE) == pytest.approx(45 * 0.514444, rel=1e-6)
    assert w20_for(TurbulenceSeverity("moderate")) == w20_for(TurbulenceSeverity.MODERATE)


def test_w20_from_a_3_mps_wind_at_150_m_is_the_hand_computed_one():
    # ln(6.096 / 0.03) = ln(203.2) = 5.314191; ln(150 / 0.03) = ln(5000) = 8.517193;
    # W20 = 3 x 5.314191 / 8.517193 = 1.871811 m/s (3.64 kt, below the light preset's 15 kt)
    assert w20_from_mean_wind(3.0, 150.0, 0.03) == pytest.approx(1.871811, rel=1e-6)
    # the default roughness is open grassland, 0.03 m
    assert w20_from_mean_wind(3.0, 150.0) == w20_from_mean_wind(3.0, 150.0, 0.03)
    # at 20 ft the wind is W20; below it counts as 20 ft; no wind, no W20
    assert w20_from_mean_wind(3.0, 20 * FT_TO_M) == pytest.approx(3.0, rel=1e-12)
    assert w20_from_mean_wind(3.0, 2.0) == pytest.approx(3.0, rel=1e-12)
    assert w20_from_mean_wind(0.0, 150.0) == 0.0
    # rougher ground slows the wind near the surface more: a lower W20 for the same wind aloft
    assert w20_from_mean_wind(3.0, 150.0, 0.3) < w20_from_mean_wind(3.0, 150.0, 0.03)


def test_turbulence_from_the_mean_wind_is_in_the_standards_proportion():
    """MIL-F-8785C low altitude: sigma_w = 0.1 W20 and sigma_u = sigma_w / (0.177 + 0.000823
    h)^0.4, so sigma_u / W20 runs from 0.1 (1000 ft) to 0.2 (near 20 ft). With W20 taken from a
    3 m/s wind at 150 m: h = 492.1 ft, d = 0.582020, d^0.4 = 0.805332, sigma_u = 0.187181 /
    0.805332 = 0.232427 m/s, 0.0775 of the 3 m/s mean wind there (the wind grows with height, so
    below the 0.1-0.2 of W20). The preset moderate (W20 = 15.4 m/s) gives 0.64 of it."""
    w20 = w20_from_mean_wind(3.0, 150.0)
    for h_m in (20 * FT_TO_M, 50.0, 150.0, 1000 * FT_TO_M):
        s_u = turbulence_scales(h_m, w20_from_mean_wind(3.0, h_m))[3]
        assert 0.1 - 1e-9 <= s_u / w20_from_mean_wind(3.0, h_m) <= 0.2 + 1e-9
    _, _, _, s_u, s_v, s_w = turbulence_scales(150.0, w20)
    assert s_w == pytest.approx(0.1 * 1.871811, rel=1e-6)
    assert s_u == pytest.approx(0.232427, rel=1e-5) and s_v == s_u
    assert 0.05 < s_u / 3.0 < 0.1
    assert turbulence_scales(150.0, W20_MODERATE_MPS)[3] / 3.0 == pytest.approx(0.639, abs=0.001)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"speed_mps": -1.0, "height_m": 150.0},
        {"speed_mps": math.nan, "height_m": 150.0},
        {"speed_mps": 3.0, "height_m": math.inf},
        {"speed_mps": 3.0, "height_m": 150.0, "roughness_m": 0.0},
        {"speed_mps": 3.0, "height_m": 150.0, "roughness_m": 7.0},
    ],
)
def test_w20_from_mean_wind_refuses_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        w20_from_mean_wind(**kwargs)


def test_negative_w20_is_refused():
    with pytest.raises(ValueError):
        turbulence_scales(30.0, -1.0)


# --------------------------------------------------------------------------------------------------
# (2), (3) Statistics and spectra of long moderate runs at V = 10 m/s, h = 100 m.

V_MPS, H_M = 10.0, 100.0


@pytest.fixture(scope="module")
def moderate_run() -> np.ndarray:
    """dt = 0.05 s: 32 independent series of 65536 steps (3277 s, 126 tau_u, 328 tau_w) each."""
    return _simulate(
        seed=20240611, n_series=32, n_steps=65536, dt_s=0.05, airspeed_mps=V_MPS, altitude_m=H_M
    )


def test_stationary_std_matches_sigma(moderate_run):
    sigmas = np.array(turbulence_scales(H_M, W20_MODERATE_MPS)[3:])
    ratios = moderate_run.reshape(-1, 3).std(axis=0) / sigmas
    print("std / sigma (u, v, w), dt = 0.05 s:", ratios)
    np.testing.assert_allclose(ratios, 1.0, atol=0.05)
    np.testing.assert_allclose(moderate_run.reshape(-1, 3).mean(axis=0) / sigmas, 0.0, atol=0.05)


def test_psd_follows_dryden_spectrum():
    """Welch PSD, band-averaged, against the analytic Dryden spectrum over 0.3 to 10 V/L rad/s.

    scipy's welch(fs=1/dt) returns the ONE-sided density in (m/s)^2/Hz, integrating to the variance
    over [0, fs/2] Hz. The Dryden spectra in the module are one-sided in omega, (m/s)^2/(rad/s),
    integrating to sigma^2 over [0, inf) rad/s. With omega = 2 pi f and d omega = 2 pi df:
    G_f(f) = 2 pi Phi(2 pi f).

    dt = 0.2 s (Nyquist 15.7 rad/s) buys a long record (64 series of 6554 s, 4.2e5 s in all) for
    the low bands of u and v (V/L_u = 0.038 rad/s) at little cost. The sequence is the process
    sampled exactly, so its spectrum is the Dryden one folded at Nyquist; the folded part is
    1.1e-3 of Phi_w at 10 V/L_w = 1 rad/s and less elsewhere in the bands.
    """
    dt_s, n_steps = 0.2, 32768
    run = _simulate(
        seed=20240612, n_series=64, n_steps=n_steps, dt_s=dt_s, airspeed_mps=V_MPS, altitude_m=H_M
    )
    L_u, L_v, L_w, s_u, s_v, s_w = turbulence_scales(H_M, W20_MODERATE_MPS)
    f_hz, G_f = signal.welch(run, fs=1.0 / dt_s, nperseg=n_steps, detrend=False, axis=0)
    G_f = G_f.mean(axis=1)  # average over the independent series: (n_freq, 3)
    omega = 2.0 * np.pi * f_hz
    components = [
        ("u", 0, dryden_psd_longitudinal, L_u, s_u),
        ("v", 1, dryden_psd_lateral, L_v, s_v),
        ("w", 2, dryden_psd_lateral, L_w, s_w),
    ]
    edges = np.geomspace(0.3, 10.0, 7)  # 6 bands in omega L / V
    for name, c, psd, L, sigma in components:
        analytic_f = 2.0 * np.pi * psd(omega, L, sigma, V_MPS)
        ratios = []
        for lo, hi in itertools.pairwise(edges):
            band = (omega * L / V_MPS >= lo) & (omega * L / V_MPS < hi)
            assert band.sum() >= 10
            ratios.append(G_f[band, c].mean() / analytic_f[band].mean())
        ratios = np.array(ratios)
        print(f"PSD {name}: welch / Dryden per band:", np.round(ratios, 3))
        assert np.all(np.abs(ratios - 1.0) < 0.2), (name, ratios)
        assert np.mean(np.abs(ratios - 1.0)) < 0.1, (name, ratios)


def test_psd_functions_integrate_to_sigma_squared():
    omega = np.linspace(0.0, 2000.0, 2_000_001)  # rad/s; tau = 10 s: tail beyond ~ 1e-4 sigma^2
    for psd in (dryden_psd_longitudinal, dryden_psd_lateral):
        var = np.trapezoid(psd(omega, 100.0, 2.0, 10.0), omega)
        assert var == pytest.approx(4.0, rel=1e-3)


# --------------------------------------------------------------------------------------------------
# (4) Reproducibility, (5) no turbulence.


def _sequence(seed: int, n: int = 200) -> np.ndarray:
    rng = np.random.default_rng(seed)
    state = np.zeros(DRYDEN_STATE_SIZE)
    gusts = []
    for _ in range(n):
        state, gust = dryden_step(state, 10.0, 100.0, 0.05, rng, W20_MODERATE_MPS)
        gusts.append(gust)
    return np.array(gusts)


def test_same_seed_same_sequence_different_seed_different():
    a, b, c = _sequence(7), _sequence(7), _sequence(8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_none_severity_gives_zero_gusts():
    rng = np.random.default_rng(1)
    state = dryden_stationary_state(rng)
    w20 = w20_for(TurbulenceSeverity.NONE)
    for _ in range(100):
        state, gust = dryden_step(state, 10.0, 50.0, 0.01, rng, w20)
        np.testing.assert_array_equal(gust, np.zeros(3))


def test_dryden_step_does_not_mutate_its_input_and_returns_frd_gust():
    rng = np.random.default_rng(3)
    state = dryden_stationary_state(rng)
    before = state.copy()
    new_state, gust = dryden_step(state, 10.0, 50.0, 0.01, rng, W20_MODERATE_MPS)
    np.testing.assert_array_equal(state, before)
    assert new_state.shape == (DRYDEN_STATE_SIZE,)
    assert gust.shape == (3,)
    assert np.all(np.isfinite(gust))
    assert not np.array_equal(new_state, before)


@pytest.mark.parametrize(
    "kwargs",
    [{"dt_s": -0.01}, {"v_min_mps": -1.0}, {"state": np.zeros(4)}],
)
def test_dryden_step_refuses_bad_arguments(kwargs):
    args = {
        "state": np.zeros(5),
        "airspeed_mps": 5.0,
        "altitude_m": 50.0,
        "dt_s": 0.01,
        "rng": np.random.default_rng(0),
        "w20_mps": W20_MODERATE_MPS,
    } | kwargs
    with pytest.raises(ValueError):
        dryden_step(**args)


def test_zero_dt_leaves_state_unchanged():
    rng = np.random.default_rng(4)
    state = dryden_stationary_state(rng)
    new_state, _ = dryden_step(state, 10.0, 50.0, 0.0, rng, W20_MODERATE_MPS)
    np.testing.assert_array_equal(new_state, state)


def test_many_matches_the_single_airship_kernel():
    rng = np.random.default_rng(5)
    n = 7
    states = np.array([dryden_stationary_state(rng) for _ in range(n)])
    airspeeds = rng.uniform(0.0, 15.0, n)
    altitudes = rng.uniform(5.0, 800.0, n)
    noise = rng.standard_normal((n, DRYDEN_STATE_SIZE))
    singles = states.copy()
    expected = np.array(
        [
            dryden_step_at_altitude_kernel(
                singles[i], airspeeds[i], altitudes[i], 0.02, W20_MODERATE_MPS, 3.0, noise[i]
            )
            for i in range(n)
        ]
    )
    gusts = dryden_step_many(states, airspeeds, altitudes, 0.02, noise, W20_MODERATE_MPS, 3.0)
    np.testing.assert_array_equal(gusts, expected)
    np.testing.assert_array_equal(states, singles)


# --------------------------------------------------------------------------------------------------
# (6) Exact discretisation.


def test_stationary_std_exact_for_coarse_dt():
    dt_s = 0.5  # r_w = dt V / L_w = 0.05, r_u = 0.019
    run = _simulate(
        seed=99, n_series=32, n_steps=16384, dt_s=dt_s, airspeed_mps=V_MPS, altitude_m=H_M
    )
    sigmas = np.array(turbulence_scales(H_M, W20_MODERATE_MPS)[3:])
    ratios = run.reshape(-1, 3).std(axis=0) / sigmas
    print("std / sigma (u, v, w), dt = 0.5 s:", ratios)
    np.testing.assert_allclose(ratios, 1.0, atol=0.05)


def test_stationary_std_exact_for_dt_longer_than_tau():
    # dt = 30 s > tau_w = 10 s: consecutive samples nearly independent, variance still sigma^2.
    run = _simulate(
        seed=11, n_series=16, n_steps=4096, dt_s=30.0, airspeed_mps=V_MPS, altitude_m=H_M
    )
    sigmas = np.array(turbulence_scales(H_M, W20_MODERATE_MPS)[3:])
    ratios = run.reshape(-1, 3).std(axis=0) / sigmas
    np.testing.assert_allclose(ratios, 1.0, atol=0.05)


@pytest.mark.parametrize(
    "r", [1e-9, 1e-6, 1e-3, 0.1, 0.1249999, 0.125, 0.1250001, 0.5, 1.0, 5.0, 80.0]
)
def test_one_step_preserves_stationary_covariance(r):
    """Phi P Phi^T + L L^T = P (Q = P - Phi P Phi^T, module doc), for every step size."""
    Phi, L, a_u, l_u = _discrete_matrices(r)
    np.testing.assert_allclose(Phi, math.exp(-r) * np.array([[1.0, 0.0], [r, 1.0]]), rtol=1e-14)
    np.testing.assert_allclose(Phi @ P_PAIR @ Phi.T + L @ L.T, P_PAIR, rtol=0, atol=2e-15)
    assert a_u**2 + l_u**2 == pytest.approx(1.0, rel=1e-15)
    # The noise covariance against its closed form, where that has no cancellation (r >= 0.1).
    if r >= 0.1:
        e = math.exp(-2.0 * r)
        Q = np.array(
            [
                [1.0 - e, 0.5 * (1.0 - e * (1.0 + 2.0 * r))],
                [0.5 * (1.0 - e * (1.0 + 2.0 * r)), 0.5 * (1.0 - e * (1.0 + 2.0 * r + 2 * r * r))],
            ]
        )
        np.testing.assert_allclose(L @ L.T, Q, rtol=1e-13)


@pytest.mark.parametrize("r", [1e-9, 1e-6, 1e-4])
def test_noise_factor_small_step_asymptotics(r):
    """For r -> 0 (hand expansion of Q): Q11 ~ 2r, Q12 ~ r^2, Q22 ~ 2r^3/3, so l11 ~ sqrt(2r),
    l21 ~ r^1.5 / sqrt(2) and l22 ~ sqrt(2r^3/3 - r^3/2) = sqrt(r^3/6); corrections are O(r)."""
    _, L, _, _ = _discrete_matrices(r)
    tol = 3.0 * r
    assert L[0, 0] == pytest.approx(math.sqrt(2.0 * r), rel=tol)
    assert L[1, 0] == pytest.approx(r**1.5 / math.sqrt(2.0), rel=tol)
    assert L[1, 1] == pytest.approx(math.sqrt(r**3 / 6.0), rel=tol)
    assert L[0, 1] == 0.0


def test_state_carries_over_when_airspeed_and_altitude_change():
    """Normalised states are stationary for every tau: gust / sigma(h) keeps unit variance."""
    n_steps = 16384
    k = np.arange(n_steps)
    V = np.where(k % 2 == 0, 4.0, 14.0)  # m/s, alternating each step
    h = 60.0 + 40.0 * np.sin(2.0 * np.pi * k / 977.0)  # m, 20 to 100 m
    run = _simulate(seed=5, n_series=32, n_steps=n_steps, dt_s=0.2, airspeed_mps=V, altitude_m=h)
    sig = np.array([turbulence_scales(hk, W20_MODERATE_MPS)[3:] for hk in h])  # (n_steps, 3)
    ratios = (run / sig[:, None, :]).reshape(-1, 3).std(axis=0)
    np.testing.assert_allclose(ratios, 1.0, atol=0.05)


# --------------------------------------------------------------------------------------------------
# (7) The airspeed clamp for frozen turbulence.


def test_slow_airship_decorrelates_on_L_over_v_min():
    L_u, L_v, L_w, s_u, s_v, s_w = turbulence_scales(H_M, W20_MODERATE_MPS)
    dt_s = 1.0
    state = np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    dryden_step_kernel(state, 0.3, dt_s, L_u, L_v, L_w, s_u, s_v, s_w, 3.0, np.zeros(5))
    assert state[0] == pytest.approx(math.exp(-dt_s * 3.0 / L_u), rel=1e-14)  # tau = L / v_min
    state = np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    dryden_step_kernel(state, 0.3, dt_s, L_u, L_v, L_w, s_u, s_v, s_w, 0.0, np.zeros(5))
    assert state[0] == pytest.approx(math.exp(-dt_s * 0.3 / L_u), rel=1e-14)  # clamp off


def test_slow_airship_sees_the_same_turbulence_as_one_at_v_min():
    a = _simulate(seed=21, n_series=2, n_steps=500, dt_s=0.1, airspeed_mps=0.3, altitude_m=H_M)
    b = _simulate(seed=21, n_series=2, n_steps=500, dt_s=0.1, airspeed_mps=3.0, altitude_m=H_M)
    c = _simulate(seed=21, n_series=2, n_steps=500, dt_s=0.1, airspeed_mps=6.0, altitude_m=H_M)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_slow_airship_autocorrelation_at_L_over_v_min_is_one_over_e():
    """x_u's autocorrelation is exp(-lag V_eff / L_u): at lag L_u / v_min it is 1/e (0.368); a
    frozen field at 0.3 m/s would give exp(-0.1) = 0.905."""
    L_u = turbulence_scales(H_M, W20_MODERATE_MPS)[0]
    dt_s = 1.0
    lag = round(L_u / 3.0 / dt_s)  # 88 steps
    run = _simulate(
        seed=31, n_series=64, n_steps=8192, dt_s=dt_s, airspeed_mps=0.3, altitude_m=H_M
    )[:, :, 0]
    rho = np.mean(run[lag:] * run[:-lag]) / np.mean(run * run)
    assert rho == pytest.approx(math.exp(-lag * dt_s * 3.0 / L_u), abs=0.05)


# --------------------------------------------------------------------------------------------------
# The filter's speed and the gust it drives (sim_bridge/world.py, DRYDEN_SPEED_TIME_CONSTANT_S).


@numba.njit(cache=True)
def _carried_along(h_m, w20_mps, dt_s, time_constant_s, noise, out):
    """Series whose filter speed is the gust's own speed, low-passed (0: unfiltered): an airship
    carried along by every gust, the worst case of the coupling. out (n, steps, 3)."""
    state = np.zeros(DRYDEN_STATE_SIZE)
    for i in range(noise.shape[0]):
        state[:] = 0.0
        speed_mps = 3.0
        for k in range(noise.shape[1]):
            u, v, w = dryden_step_at_altitude_kernel(
                state, speed_mps, h_m, dt_s, w20_mps, 3.0, noise[i, k]
            )
            gust_speed = math.sqrt(u * u + v * v + w * w)
            if time_constant_s > 0.0:
                speed_mps += -math.expm1(-dt_s / time_constant_s) * (gust_speed - speed_mps)
            else:
                speed_mps = gust_speed
            out[i, k, 0], out[i, k, 1], out[i, k, 2] = u, v, w


def test_a_gust_that_drives_the_filter_speed_skews_sigma_unless_the_speed_is_low_passed():
    """Fed the raw speed the gust gives an airship, the filter forgets strong gusts sooner and
    sigma_u comes out more than 8 % low in severe turbulence at 150 m; through the world's low-pass
    (300 s) it is within 5 %. 20 series of 3 h at 1 Hz, seeded (some 2000 correlation times:
    relative error of the estimates about 1.5 %)."""
    from sim_bridge.world import DRYDEN_SPEED_TIME_CONSTANT_S

    w20 = w20_for(TurbulenceSeverity.SEVERE)
    sigmas = np.array(turbulence_scales(150.0, w20)[3:])
    noise = np.random.default_rng(1).standard_normal((20, 10800, DRYDEN_STATE_SIZE))
    out = np.empty((20, 10800, 3))
    ratios = {}
    for time_constant_s in (0.0, DRYDEN_SPEED_TIME_CONSTANT_S):
        _carried_along(150.0, w20, 1.0, time_constant_s, noise, out)
        ratios[time_constant_s] = out[:, 300:].reshape(-1, 3).std(axis=0) / sigmas
    assert ratios[0.0][0] < 0.92 and ratios[0.0][1] < 0.92
    np.testing.assert_allclose(ratios[DRYDEN_SPEED_TIME_CONSTANT_S], 1.0, atol=0.05)
