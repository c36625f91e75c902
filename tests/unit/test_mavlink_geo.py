"""Local NED <-> WGS-84: standard radii, round trips, degE7 resolution, and distances against an
independent geodesic (Vincenty's inverse on the WGS-84 ellipsoid)."""

from __future__ import annotations

import math

import pytest

from autopilot.mavlink.geo import (
    WGS84_A_M,
    WGS84_F,
    Home,
    deg_to_e7,
    e7_to_deg,
    ecef_to_geodetic,
    geodetic_to_ecef_m,
    geodetic_to_ned,
    m_to_mm,
    mm_to_m,
    ned_to_geodetic,
    ned_to_global_int,
    radii_of_curvature_m,
)

HOME = Home()  # near Campinas, -22.8184, -47.0647, 600 m AMSL


def vincenty_m(lat1_deg, lon1_deg, lat2_deg, lon2_deg):
    """Geodesic distance on WGS-84 (T. Vincenty, Survey Review 23(176), 1975), to 0.1 mm."""
    a, f = WGS84_A_M, WGS84_F
    b = a * (1.0 - f)
    L = math.radians(lon2_deg - lon1_deg)
    U1 = math.atan((1.0 - f) * math.tan(math.radians(lat1_deg)))
    U2 = math.atan((1.0 - f) * math.tan(math.radians(lat2_deg)))
    sU1, cU1, sU2, cU2 = math.sin(U1), math.cos(U1), math.sin(U2), math.cos(U2)
    lam = L
    for _ in range(100):
        sl, cl = math.sin(lam), math.cos(lam)
        s_sig = math.hypot(cU2 * sl, cU1 * sU2 - sU1 * cU2 * cl)
        if s_sig == 0.0:
            return 0.0
        c_sig = sU1 * sU2 + cU1 * cU2 * cl
        sig = math.atan2(s_sig, c_sig)
        s_alpha = cU1 * cU2 * sl / s_sig
        c2_alpha = 1.0 - s_alpha * s_alpha
        c2sm = c_sig - 2.0 * sU1 * sU2 / c2_alpha if c2_alpha else 0.0
        C = f / 16.0 * c2_alpha * (4.0 + f * (4.0 - 3.0 * c2_alpha))
        previous = lam
        lam = L + (1.0 - C) * f * s_alpha * (
            sig + C * s_sig * (c2sm + C * c_sig * (-1.0 + 2.0 * c2sm * c2sm))
        )
        if abs(lam - previous) < 1e-13:
            break
    u2 = c2_alpha * (a * a - b * b) / (b * b)
    A = 1.0 + u2 / 16384.0 * (4096.0 + u2 * (-768.0 + u2 * (320.0 - 175.0 * u2)))
    B = u2 / 1024.0 * (256.0 + u2 * (-128.0 + u2 * (74.0 - 47.0 * u2)))
    d_sig = (
        B
        * s_sig
        * (
            c2sm
            + B
            / 4.0
            * (
                c_sig * (-1.0 + 2.0 * c2sm * c2sm)
                - B / 6.0 * c2sm * (-3.0 + 4.0 * s_sig * s_sig) * (-3.0 + 4.0 * c2sm * c2sm)
            )
        )
    )
    return b * A * (sig - d_sig)


# --- radii and ECEF -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "lat_deg, m_m, n_m",
    [  # WGS-84 textbook values (e.g. NIMA TR8350.2; Torge & Mueller, Geodesy, 4th ed., table 4.1)
        (0.0, 6335439.327, 6378137.000),
        (45.0, 6367381.816, 6388838.290),
        (90.0, 6399593.626, 6399593.626),
    ],
)
def test_radii_of_curvature_match_the_standard_values(lat_deg, m_m, n_m):
    assert radii_of_curvature_m(lat_deg) == (
        pytest.approx(m_m, abs=1e-3),
        pytest.approx(n_m, abs=1e-3),
    )


@pytest.mark.parametrize(
    "lat, lon, h", [(-22.8184, -47.0647, 600.0), (51.5, -0.1, 0.0), (89.0, 179.9, -50.0)]
)
def test_ecef_round_trip(lat, lon, h):
    back = ecef_to_geodetic(*geodetic_to_ecef_m(lat, lon, h))
    assert back == (
        pytest.approx(lat, abs=1e-12),
        pytest.approx(lon, abs=1e-12),
        pytest.approx(h, abs=1e-6),
    )


# --- the chart ------------------------------------------------------------------------------------


def test_home_is_the_origin():
    assert ned_to_geodetic(0.0, 0.0, 0.0, HOME) == pytest.approx(
        (HOME.lat_deg, HOME.lon_deg, 600.0)
    )
    assert geodetic_to_ned(HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m, HOME) == pytest.approx(
        (0, 0, 0)
    )


@pytest.mark.parametrize(
    "home", [HOME, Home(0.0, 0.0, 0.0), Home(60.0, 179.99, 10.0), Home(-45.0, -179.99, 1200.0)]
)
@pytest.mark.parametrize(
    "ned", [(0.0, 0.0, 0.0), (1234.5, -678.9, -150.0), (-10e3, 10e3, -3.0), (3e4, 2e4, 5.0)]
)
def test_round_trip_is_exact(home, ned):
    back = geodetic_to_ned(*ned_to_geodetic(*ned, home), home)
    assert back == pytest.approx(ned, abs=1e-6)


def test_antimeridian_wraps_longitude():
    home = Home(10.0, 179.999, 0.0)
    _, lon, _ = ned_to_geodetic(0.0, 1000.0, 0.0, home)
    assert -180.0 <= lon < -179.99  # across the antimeridian, wrapped
    assert geodetic_to_ned(10.0, lon, 0.0, home)[1] == pytest.approx(1000.0, abs=1e-6)


def test_altitude_is_flat_earth():
    _, _, alt = ned_to_geodetic(9000.0, 9000.0, -120.0, HOME)
    assert alt == pytest.approx(720.0)  # home 600 m AMSL + 120 m, no curvature drop
    assert geodetic_to_ned(HOME.lat_deg, HOME.lon_deg, 500.0, HOME)[2] == pytest.approx(100.0)


def test_first_order_is_m_and_n():
    """For small offsets: dlat = north / M and dlon = east / (N cos lat)."""
    M, N = radii_of_curvature_m(HOME.lat_deg)
    lat, _, _ = ned_to_geodetic(10.0, 0.0, 0.0, HOME)
    _, lon, _ = ned_to_geodetic(0.0, 10.0, 0.0, HOME)
    assert math.radians(lat - HOME.lat_deg) * M == pytest.approx(10.0, abs=1e-6)
    east_m = math.radians(lon - HOME.lon_deg) * N * math.cos(math.radians(HOME.lat_deg))
    assert east_m == pytest.approx(10.0, abs=1e-6)


def test_one_e7_degree_is_about_1_1_cm():
    north_m, east_m, _ = geodetic_to_ned(HOME.lat_deg + 1e-7, HOME.lon_deg + 1e-7, 600.0, HOME)
    M, N = radii_of_curvature_m(HOME.lat_deg)
    assert north_m == pytest.approx(M * math.radians(1e-7), rel=1e-6)  # 1.107 cm here
    assert north_m == pytest.approx(0.01107, abs=1e-5)
    assert east_m == pytest.approx(0.01107 * math.cos(math.radians(HOME.lat_deg)) * N / M, abs=1e-5)


@pytest.mark.parametrize(
    "north_m, east_m",
    [
        (10e3, 0.0),
        (0.0, 10e3),
        (-10e3, 0.0),
        (7071.0, 7071.0),
        (-7071.0, 7071.0),
        (10e3, -10e3),
        (1.0, 1.0),
    ],
)
def test_distance_from_home_matches_the_geodesic(north_m, east_m):
    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, HOME)
    geodesic = vincenty_m(HOME.lat_deg, HOME.lon_deg, lat, lon)
    assert abs(geodesic - math.hypot(north_m, east_m)) < 0.03  # < 0.1 m asked; ~2 cm at 14 km


def test_distance_between_points_within_10_km_matches_the_geodesic():
    points = [(-7000.0, -7000.0), (7000.0, 7000.0), (6000.0, -7000.0), (-3000.0, 5000.0)]
    for i, p in enumerate(points):
        for q in points[i + 1 :]:
            a = ned_to_geodetic(*p, 0.0, HOME)
            b = ned_to_geodetic(*q, 0.0, HOME)
            geodesic = vincenty_m(a[0], a[1], b[0], b[1])
            assert abs(geodesic - math.hypot(p[0] - q[0], p[1] - q[1])) < 0.1


def test_the_plain_m_n_formula_would_not_do():
    """Why the chart goes through ECEF: keeping the east scale of the home latitude is off by
    tan(lat) * dlat, metres at 10 km north and 10 km east of Campinas."""
    M, N = radii_of_curvature_m(HOME.lat_deg)
    lat = HOME.lat_deg + math.degrees(10e3 / M)
    lon = HOME.lon_deg + math.degrees(10e3 / (N * math.cos(math.radians(HOME.lat_deg))))
    error = vincenty_m(HOME.lat_deg, HOME.lon_deg, lat, lon) - math.hypot(10e3, 10e3)
    assert 2.0 < abs(error) < 2.6


# --- MAVLink units --------------------------------------------------------------------------------


def test_deg_e7_and_mm():
    assert deg_to_e7(-22.8184) == -228184000
    assert deg_to_e7(180.0) == 1_800_000_000 < 2**31
    assert deg_to_e7(1.23456785e-7 * 10) == 12  # rounded, not truncated
    assert e7_to_deg(-228184000) == pytest.approx(-22.8184, abs=1e-12)
    assert (m_to_mm(1.2345), m_to_mm(-0.0006), mm_to_m(600000)) == (1234, -1, 600.0)


def test_global_position_int_fields():
    g = ned_to_global_int((100.0, -50.0, -80.0), HOME)
    lat, lon, _ = ned_to_geodetic(100.0, -50.0, -80.0, HOME)
    assert (g.lat_e7, g.lon_e7) == (deg_to_e7(lat), deg_to_e7(lon))
    assert (g.alt_amsl_mm, g.relative_alt_mm) == (680000, 80000)


@pytest.mark.parametrize(
    "bad", [(91.0, 0.0, 0.0), (89.5, 0.0, 0.0), (0.0, 181.0, 0.0), (0.0, 0.0, math.nan)]
)
def test_home_out_of_range_is_refused(bad):
    with pytest.raises(ValueError):
        Home(*bad)
