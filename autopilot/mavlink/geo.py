"""Local NED <-> WGS-84 around the home, and MAVLink's integer units (degE7, mm).

The world is flat (docs/conventions.md): NED metres on the tangent plane at the home, with
``down_m = 0`` the home's ground everywhere. Geodetic coordinates appear only at MAVLink's edge, so
this module is the whole of the chart between the two:

* **Horizontal.** A point ``(north_m, east_m)`` of the tangent plane touching the WGS-84 ellipsoid
  below the home maps to the latitude and longitude of the ellipsoid normal through it (the
  plane point is found in ECEF, then converted exactly). To first order this is the familiar
  ``dlat = north / M``, ``dlon = east / (N cos lat)`` with the meridional and prime-vertical radii
  of curvature ``M`` and ``N`` at the home latitude (:func:`radii_of_curvature_m`); the ECEF step
  adds the second-order terms. Those matter: the plain ``M, N`` formula keeps the east scale of the
  home latitude everywhere, which is off by ``tan(lat) * dlat`` away from it, 6.6e-4 at Campinas,
  so a point 10 km north and 10 km east lands 2.3 m too far from home. The tangent plane's scale
  error is second order: distances from home and between points within 10 km of it agree with
  the ellipsoid's geodesic distances to about 1 cm (tests/unit/test_mavlink_geo.py checks them
  against Vincenty's inverse). Distances are measured on the ellipsoid, as geodesic tools report
  them, not at the home's height (a 1e-4 difference at 600 m).
* **Vertical.** ``alt_amsl_m = home.alt_amsl_m - down_m``: flat earth, no curvature drop, the same
  ground height everywhere, as in the world model. The home altitude is taken as AMSL, as MAVLink's
  GLOBAL frames and GLOBAL_POSITION_INT.alt are; the geoid undulation (about -5 m near Campinas)
  is not modelled and does not change the horizontal chart.
* The round trip ``geodetic_to_ned(ned_to_geodetic(p))`` is exact up to float rounding (< 1e-6 m).
* The chart is meant for a few tens of kilometres around the home; it is undefined at the poles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

from sim_bridge.param_schema import check_bounds, spec

# WGS-84 defining constants (NIMA TR8350.2, 3rd ed., 2000, table 3.1).
WGS84_A_M = 6378137.0  # semi-major axis, m
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared

DEG_E7 = 1e7  # MAVLink's latitude and longitude unit is 1e-7 degree (about 1.1 cm of latitude)
INT32_MAX = 2**31 - 1  # MAVLink's "not set" for int32 coordinates in COMMAND_INT


@dataclass(frozen=True, slots=True)
class Home:
    """Where local NED starts: the home's ground, WGS-84 latitude/longitude and altitude AMSL.

    The one home of the project: a scenario's ``[home]`` table is parsed with these fields
    (airswarm/scenario.py), ``--home`` is checked with them (airswarm/live.py), and the MAVLink
    endpoint charts every position around it. The default is near Campinas (docs/contracts.md);
    the chart needs |lat| <= 89; the altitude is the range a scenario's home and ``--home`` have
    always accepted, from the Dead Sea shore (-400 m) to 9000 m.
    """

    lat_deg: float = field(
        default=-22.8184, metadata=spec(-89.0, 89.0, "deg", "home latitude, WGS-84")
    )
    lon_deg: float = field(
        default=-47.0647, metadata=spec(-180.0, 180.0, "deg", "home longitude, WGS-84")
    )
    alt_amsl_m: float = field(
        default=600.0,
        metadata=spec(-400.0, 9000.0, "m", "home ground altitude above mean sea level"),
    )

    def __post_init__(self) -> None:
        check_bounds(self)


def radii_of_curvature_m(lat_deg: float) -> tuple[float, float]:
    """(M, N): meridional and prime-vertical radii of curvature of WGS-84 at ``lat_deg``."""
    s = math.sin(math.radians(lat_deg))
    w2 = 1.0 - WGS84_E2 * s * s
    n = WGS84_A_M / math.sqrt(w2)
    return n * (1.0 - WGS84_E2) / w2, n


def geodetic_to_ecef_m(lat_deg: float, lon_deg: float, h_m: float) -> tuple[float, float, float]:
    """Earth-centred, earth-fixed coordinates of a point at ellipsoidal height ``h_m``."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    _, n = radii_of_curvature_m(lat_deg)
    r = (n + h_m) * math.cos(lat)
    return r * math.cos(lon), r * math.sin(lon), (n * (1.0 - WGS84_E2) + h_m) * math.sin(lat)


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, h_m) of an ECEF point; fixed-point iteration, exact to float rounding.

    The iteration ``lat <- atan2(z + e2 N(lat) sin(lat), p)`` contracts by about e2 (0.0067) per
    step, so a few steps reach 1e-15 rad from the spherical first guess; it stays well conditioned
    near the poles, where the ``p / cos(lat)`` form of the height does not.
    """
    p = math.hypot(x_m, y_m)
    lat = math.atan2(z_m, p * (1.0 - WGS84_E2))
    for _ in range(10):
        s = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
        new = math.atan2(z_m + WGS84_E2 * n * s, p)
        done = abs(new - lat) < 1e-15
        lat = new
        if done:
            break
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    h = p * c + z_m * s - WGS84_A_M * WGS84_A_M / n  # stable at any latitude
    return math.degrees(lat), math.degrees(math.atan2(y_m, x_m)), h


class TangentPlane:
    """The chart between local NED and WGS-84 for one home (build once, convert often)."""

    __slots__ = ("_east", "_home_ecef", "_north", "_up", "home")

    def __init__(self, home: Home) -> None:
        self.home = home
        lat, lon = math.radians(home.lat_deg), math.radians(home.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        self._home_ecef = geodetic_to_ecef_m(home.lat_deg, home.lon_deg, 0.0)
        self._north = (-sl * co, -sl * so, cl)  # unit vectors of the home's NED axes in ECEF
        self._east = (-so, co, 0.0)
        self._up = (cl * co, cl * so, sl)

    def to_geodetic(
        self, north_m: float, east_m: float, down_m: float
    ) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of a local NED point."""
        hx, hy, hz = self._home_ecef
        nx, ny, nz = self._north
        ex, ey, _ = self._east
        x = hx + north_m * nx + east_m * ex
        y = hy + north_m * ny + east_m * ey
        z = hz + north_m * nz
        lat_deg, lon_deg, _ = ecef_to_geodetic(x, y, z)
        return lat_deg, lon_deg, self.home.alt_amsl_m - down_m

    def to_ned(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float
    ) -> tuple[float, float, float]:
        """(north_m, east_m, down_m) of a geodetic point: where its ellipsoid normal meets the plane."""
        px, py, pz = geodetic_to_ecef_m(lat_deg, lon_deg, 0.0)
        hx, hy, hz = self._home_ecef
        dx, dy, dz = px - hx, py - hy, pz - hz
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        normal = (math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat))
        ux, uy, uz = self._up
        # slide along the point's normal until the height over the plane is zero
        t = -(ux * dx + uy * dy + uz * dz) / (ux * normal[0] + uy * normal[1] + uz * normal[2])
        dx, dy, dz = dx + t * normal[0], dy + t * normal[1], dz + t * normal[2]
        nx, ny, nz = self._north
        ex, ey, _ = self._east
        return nx * dx + ny * dy + nz * dz, ex * dx + ey * dy, self.home.alt_amsl_m - alt_amsl_m


@lru_cache(maxsize=64)
def tangent_plane(home: Home) -> TangentPlane:
    """The (cached) chart for ``home``."""
    return TangentPlane(home)


@lru_cache(maxsize=8)  # a frame's position goes out in GLOBAL_POSITION_INT, GPS_RAW_INT, the ULog
def ned_to_geodetic(
    north_m: float, east_m: float, down_m: float, home: Home
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED point around ``home``."""
    return tangent_plane(home).to_geodetic(north_m, east_m, down_m)


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, alt_amsl_m: float, home: Home
) -> tuple[float, float, float]:
    """(north_m, east_m, down_m) of a geodetic point, relative to ``home``."""
    return tangent_plane(home).to_ned(lat_deg, lon_deg, alt_amsl_m)


# --- MAVLink's integer units ----------------------------------------------------------------------


def deg_to_e7(deg: float) -> int:
    """Degrees to MAVLink's int32 degE7, rounded to the nearest (as MAVSDK and PX4 do)."""
    return round(deg * DEG_E7)


def e7_to_deg(value_e7: int) -> float:
    return value_e7 / DEG_E7


def m_to_mm(value_m: float) -> int:
    return round(value_m * 1000.0)


def mm_to_m(value_mm: int) -> float:
    return value_mm / 1000.0


@dataclass(frozen=True, slots=True)
class GlobalPositionInt:
    """A local position in GLOBAL_POSITION_INT's units."""

    lat_e7: int
    lon_e7: int
    alt_amsl_mm: int
    relative_alt_mm: int  # above home


def ned_to_global_int(p_ned_m: tuple[float, float, float], home: Home) -> GlobalPositionInt:
    lat_deg, lon_deg, alt_m = ned_to_geodetic(p_ned_m[0], p_ned_m[1], p_ned_m[2], home)
    return GlobalPositionInt(
        deg_to_e7(lat_deg), deg_to_e7(lon_deg), m_to_mm(alt_m), m_to_mm(-p_ned_m[2])
    )


__all__ = [
    "DEG_E7",
    "INT32_MAX",
    "WGS84_A_M",
    "WGS84_E2",
    "WGS84_F",
    "GlobalPositionInt",
    "Home",
    "TangentPlane",
    "deg_to_e7",
    "e7_to_deg",
    "ecef_to_geodetic",
    "geodetic_to_ecef_m",
    "geodetic_to_ned",
    "m_to_mm",
    "mm_to_m",
    "ned_to_geodetic",
    "ned_to_global_int",
    "radii_of_curvature_m",
    "tangent_plane",
]
