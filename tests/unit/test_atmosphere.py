"""ISA against the U.S. Standard Atmosphere 1976 tables."""

from __future__ import annotations

import pytest

from sim_bridge.atmosphere import helium_density_kgpm3, isa

# U.S. Standard Atmosphere 1976, Table I (geopotential altitude): T [K], p [Pa], rho [kg/m^3]
TABLE = [
    (0.0, 288.150, 101325.0, 1.2250),
    (1000.0, 281.650, 89874.6, 1.1117),
    (2000.0, 275.150, 79495.2, 1.0065),
    (5000.0, 255.650, 54019.9, 0.73612),
    (11000.0, 216.650, 22632.1, 0.36392),
]


@pytest.mark.parametrize(("h", "t", "p", "rho"), TABLE)
def test_isa_matches_the_1976_table(h, t, p, rho):
    a = isa(h)
    assert a.temperature_k == pytest.approx(t, abs=1e-3)
    assert a.pressure_pa == pytest.approx(p, rel=2e-5)
    assert a.density_kgpm3 == pytest.approx(rho, rel=2e-4)


def test_isa_refuses_altitudes_outside_the_troposphere():
    with pytest.raises(ValueError, match="11000"):
        isa(20000.0)


def test_helium_is_about_a_seventh_of_air():
    a = isa(0.0)
    assert helium_density_kgpm3(a) / a.density_kgpm3 == pytest.approx(4.0026 / 28.9644, rel=1e-4)
    assert helium_density_kgpm3(a, 0.9) > helium_density_kgpm3(a)
