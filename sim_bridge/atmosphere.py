"""International Standard Atmosphere, troposphere (0 to 11 km).

Source: U.S. Standard Atmosphere 1976 (NOAA/NASA/USAF, NOAA-S/T 76-1562), identical to ICAO ISA below
11 km. Tested against its tabulated values in tests/unit/test_atmosphere.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G0_MPS2 = 9.80665  # standard gravity, m/s^2 (CGPM 1901, US Std Atm 1976)
# Molar gas constant as the 1976 standard defines it (CODATA 2018 gives 8.314462618); the standard's
# own value keeps its tables exact.
R_UNIVERSAL_JPMOLK = 8.31432  # J/(mol K)
M_AIR_KGPMOL = 0.0289644  # molar mass of dry air, kg/mol (US Std Atm 1976)
M_HELIUM_KGPMOL = 0.004002602  # molar mass of helium-4, kg/mol (IUPAC 2013)
R_AIR_JPKGK = R_UNIVERSAL_JPMOLK / M_AIR_KGPMOL  # specific gas constant of air, 287.05 J/(kg K)
T0_K = 288.15  # sea-level temperature, K (US Std Atm 1976)
P0_PA = 101325.0  # sea-level pressure, Pa (US Std Atm 1976)
LAPSE_KPM = 0.0065  # tropospheric lapse rate, K/m (US Std Atm 1976)
_P_EXPONENT = G0_MPS2 * M_AIR_KGPMOL / (R_UNIVERSAL_JPMOLK * LAPSE_KPM)  # 5.25588, dimensionless


@dataclass(frozen=True, slots=True)
class AtmosphereState:
    """Static air properties at one geopotential altitude."""

    altitude_amsl_m: float
    temperature_k: float
    pressure_pa: float
    density_kgpm3: float


def isa(altitude_amsl_m: float) -> AtmosphereState:
    """ISA troposphere at a geopotential altitude (valid from -500 m to 11 000 m)."""
    if not -500.0 <= altitude_amsl_m <= 11000.0:
        raise ValueError(
            f"ISA troposphere is defined from -500 to 11000 m, got {altitude_amsl_m} m"
        )
    temperature_k = T0_K - LAPSE_KPM * altitude_amsl_m
    pressure_pa = P0_PA * (temperature_k / T0_K) ** _P_EXPONENT
    density_kgpm3 = pressure_pa / (R_AIR_JPKGK * temperature_k)
    return AtmosphereState(altitude_amsl_m, temperature_k, pressure_pa, density_kgpm3)


def helium_density_kgpm3(atmosphere: AtmosphereState, purity: float = 1.0) -> float:
    """Density of lifting gas (helium diluted by air, by volume) at ambient pressure and temperature.

    The gas is taken at ambient temperature and pressure: a non-rigid envelope's superpressure
    (a few hundred Pa) changes the gas density by well under 1 % and is neglected.
    """
    if not 0.0 < purity <= 1.0:
        raise ValueError(f"helium purity is a volume fraction in (0, 1], got {purity}")
    rho_he = (
        atmosphere.pressure_pa * M_HELIUM_KGPMOL / (R_UNIVERSAL_JPMOLK * atmosphere.temperature_k)
    )
    return purity * rho_he + (1.0 - purity) * atmosphere.density_kgpm3


def speed_of_sound_mps(atmosphere: AtmosphereState) -> float:
    """Speed of sound in dry air (ratio of specific heats 1.4)."""
    return math.sqrt(1.4 * R_AIR_JPKGK * atmosphere.temperature_k)
