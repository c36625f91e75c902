"""The parameter derivation against published values and its own bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge.noamay import (
    NoamayDesign,
    _envelope_shell_inertia,
    flap_effectiveness,
    helmbold_lift_slope,
    lamb_factors,
    mass_breakdown,
    noamay_params,
)

# Lamb, Hydrodynamics (6th ed.) §373, inertia coefficients of prolate spheroids, as tabulated by
# Munk (NACA TR 184): fineness a/b -> (k1, k2, k').
LAMB_TABLE = {
    1.0: (0.500, 0.500, 0.000),
    2.0: (0.209, 0.702, 0.240),
    3.0: (0.122, 0.803, 0.465),
    4.0: (0.082, 0.860, 0.608),
    5.0: (0.059, 0.895, 0.701),
    6.0: (0.045, 0.918, 0.764),
    8.0: (0.029, 0.945, 0.840),
    10.0: (0.021, 0.960, 0.883),
}


@pytest.mark.parametrize(("fineness", "expected"), sorted(LAMB_TABLE.items()))
def test_lamb_factors_match_the_published_table(fineness, expected):
    np.testing.assert_allclose(lamb_factors(fineness), expected, atol=0.003)


def test_lamb_factors_tend_to_the_slender_body_limit():
    k1, k2, k_rot = lamb_factors(1000.0)
    assert (
        k1 < 1e-4 and k2 == pytest.approx(1.0, abs=1e-3) and k_rot == pytest.approx(1.0, abs=1e-2)
    )


def test_helmbold_lift_slope_limits():
    assert helmbold_lift_slope(1e-4) == pytest.approx(math.pi * 1e-4 / 2, rel=1e-3)  # slender wing
    assert helmbold_lift_slope(1e4) == pytest.approx(2 * math.pi, rel=1e-3)  # thin aerofoil


def test_flap_effectiveness_limits_and_a_hand_value():
    assert flap_effectiveness(1.0) == pytest.approx(1.0)  # all-moving surface
    assert flap_effectiveness(0.0) == pytest.approx(0.0)
    # E = 0.3: cos(theta) = -0.4, theta = 1.98231, sin = 0.91652 -> 1 - 1.06579/pi = 0.66075
    assert flap_effectiveness(0.3) == pytest.approx(0.66075, abs=1e-4)


def test_neutral_buoyancy_by_construction():
    p = noamay_params()
    assert p.mass_kg == pytest.approx(p.displaced_mass_kg)
    assert sum(item.mass_kg for item in mass_breakdown()) == pytest.approx(p.mass_kg)
    heavy = noamay_params(NoamayDesign(static_heaviness_kg=1.5))
    assert heavy.mass_kg - heavy.displaced_mass_kg == pytest.approx(1.5)


def test_geometry_of_a_10_m_fineness_4_spheroid():
    p = noamay_params()
    assert p.length_m == 10.0 and p.semi_axis_b_m == pytest.approx(1.25)
    assert p.volume_m3 == pytest.approx(4 / 3 * math.pi * 5.0 * 1.25**2)
    # quadrature of the hull diameter integrates the side area 2 * integral r dx = pi a b
    assert p.strip_w_m.sum() == pytest.approx(math.pi * 5.0 * 1.25, rel=1e-3)


def test_cg_directly_below_cv_and_mass_matrix_is_symmetric_positive_definite():
    p = noamay_params()
    assert abs(p.r_cg_frd_m[0]) < 1e-12 and abs(p.r_cg_frd_m[1]) < 1e-12 and p.r_cg_frd_m[2] > 0.2
    M = p.M_rb + p.M_a
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    np.testing.assert_allclose(p.M_inv @ M, np.eye(6), atol=1e-10)


@pytest.mark.parametrize("fineness", [1.0, 1.0001, 1.1547, 1.16, 2.0, 4.0, 10.0])
def test_envelope_shell_closed_form_matches_quadrature(fineness):
    """The shell's area and moments in closed form (series near a sphere, e < 0.5 at fineness
    1.1547) against scipy's adaptive quadrature of the surface integrals as first written."""
    from scipy import integrate

    a = 5.0
    b = a / fineness

    def radius(x):
        return b * math.sqrt(max(0.0, 1.0 - (x / a) ** 2))

    def area_element(x):
        dr_dx = -b * x / (a * a * math.sqrt(max(1e-12, 1.0 - (x / a) ** 2)))
        return 2.0 * math.pi * radius(x) * math.sqrt(1.0 + dr_dx**2)

    quad = [
        integrate.quad(f, -a, a, limit=200, epsabs=0.0, epsrel=1e-13)[0]
        for f in (
            area_element,
            lambda x: radius(x) ** 2 * area_element(x),
            lambda x: (x * x + 0.5 * radius(x) ** 2) * area_element(x),
        )
    ]
    got = _envelope_shell_inertia(a, b, 1.0)
    np.testing.assert_allclose(got, quad, rtol=1e-12)
    if fineness == 1.0:  # a spherical shell: area 4 pi R^2, every moment (2/3) m R^2
        np.testing.assert_allclose(
            got, [4.0 * math.pi * a**2, *(2.0 / 3.0 * 4.0 * math.pi * a**4,) * 2]
        )


def test_inertia_is_physical():
    inertia = noamay_params().M_rb[3:, 3:]
    ixx, iyy, izz = np.diag(inertia)
    # triangle inequality of principal moments, and the hull is long: pitch and yaw dominate roll
    assert ixx + iyy > izz and iyy + izz > ixx and ixx + izz > iyy
    assert iyy > 2 * ixx and izz > 2 * ixx


def test_too_heavy_a_design_is_refused_with_a_reason():
    with pytest.raises(ValueError, match="too heavy"):
        noamay_params(NoamayDesign(envelope_areal_density_kgpm2=2.0))


def test_the_documented_parameter_table_is_current():
    from pathlib import Path

    from sim_bridge.noamay import parameter_table_markdown

    doc = (Path(__file__).resolve().parents[2] / "docs" / "airship-model.md").read_text()
    assert parameter_table_markdown() in doc, "regenerate with: python -m sim_bridge.noamay"
