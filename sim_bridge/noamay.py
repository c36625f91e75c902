"""A NOAMAY-class airship: every number of the 6-DOF model, derived from geometry.

No NOAMAY or AURORA parameter table is published in a form available here, so the model is built
the way a designer sizes a small non-rigid airship, from the few facts the paper gives (10 m long,
four electric tilting thrusters, tail surfaces, 0.3 to 15 m/s) and from textbook methods:

1. Hull: a prolate spheroid, 10 m long, fineness ratio 4 (Hoerner, *Fluid-Dynamic Drag*, 1965,
   ch. 6: streamlined bodies of revolution have least drag per volume near l/d = 4 to 5).
   Volume (4/3) pi a b^2 = 32.7 m^3.
2. Air at the operating altitude from the ISA (atmosphere.py); lifting gas 95 % helium by volume.
3. Masses: envelope fabric by area, fins by area, four thruster pods, and a gondola whose mass makes
   the airship statically neutral (total mass = displaced air mass) plus an optional static heaviness;
   the gondola is placed fore-aft so the centre of gravity (CG) lies directly below the centre of
   volume (CV), as a ballasted airship is trimmed.
4. Inertia: the gas as a solid ellipsoid, the envelope as a thin spheroidal shell (in closed
   form), the pods and fins as point masses, the gondola as a box; all about the CV.
5. Added mass and inertia: Lamb's factors k1, k2, k' of a prolate spheroid (H. Lamb, *Hydrodynamics*,
   6th ed., 1932, §373; tabulated by Munk, NACA TR 184, 1924), tested against the published table.
6. Aerodynamics, after Jones & DeLaurier (J. Aircraft 20(2), 1983) and Li & Nahon (J. Guidance 30(1),
   2007), in the structure of Gomes & Ramos (1998): axial drag C_X0 on V^(2/3); the potential-flow
   (Munk) moment comes from the added-mass Coriolis terms, relieved by the hull efficiency factor eta_k
   for flow separation over the aft body; viscous cross-flow drag integrated along the hull in strips;
   four fins (cruciform tail) with a low-aspect-ratio lift slope (Helmbold), body carry-over factor,
   flap effectiveness from thin-aerofoil theory, and a flat-plate limit beyond stall.
7. Thrusters: 30 N static each, falling linearly with the axial inflow to zero at the propeller's
   pitch speed (30 m/s), the behaviour of a fixed-pitch propeller at constant rpm; full thrust then
   equals drag at 15.9 m/s, just above the paper's 15 m/s top speed. First-order motor lag, tilt
   range and rate; tail surfaces with deflection and rate limits.

All quantities SI; positions in the body FRD frame with origin at the CV.
``AirshipParams`` is a NamedTuple so that the numba-compiled dynamics can take it as one argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sim_bridge.atmosphere import G0_MPS2, helium_density_kgpm3, isa
from sim_bridge.frames import skew
from sim_bridge.jit import njit

# Indices into the actuator vector u (length 10), the paper's input order:
# u = [delta_e, delta_r, delta_1..delta_4 (thrusts), delta_v1..delta_v4 (tilt angles)].
U_ELEVATOR = 0
U_RUDDER = 1
U_THRUST = slice(2, 6)
U_TILT = slice(6, 10)
N_ACTUATORS = 10

# Fin kinds in AirshipParams.fin_kind.
FIN_HORIZONTAL = 0  # lies in the body x-y plane, carries the elevator, normal force along z
FIN_VERTICAL = 1  # lies in the body x-z plane, carries the rudder, normal force along y


class AirshipParams(NamedTuple):
    """Everything the 6-DOF dynamics needs, in SI units, positions in FRD about the CV."""

    # geometry
    length_m: float
    semi_axis_a_m: float  # half length
    semi_axis_b_m: float  # max radius
    volume_m3: float
    s_ref_m2: float  # volume^(2/3), the airship reference area
    # air and gravity
    rho_air_kgpm3: float
    g_mps2: float
    # mass properties
    mass_kg: float  # total, gas included
    displaced_mass_kg: float  # rho_air * volume; buoyancy = displaced_mass * g
    r_cg_frd_m: np.ndarray  # (3,)
    M_rb: np.ndarray  # (6, 6) rigid-body mass matrix about the CV
    M_a: np.ndarray  # (6, 6) added mass matrix
    M_inv: np.ndarray  # (6, 6) inverse of M_rb + M_a
    # aerodynamics
    cx0: float  # axial drag coefficient on s_ref
    cdc: float  # cross-flow drag coefficient of a circular cylinder section
    eta_cf: float  # cross-flow efficiency factor (finite-length correction)
    eta_k: float  # hull efficiency for the potential-flow (Munk) moment
    strip_x_m: np.ndarray  # (n,) hull stations for cross-flow integration
    strip_w_m: np.ndarray  # (n,) quadrature weight times local diameter, m^2
    fin_pos_frd_m: np.ndarray  # (4, 3) centres of pressure
    fin_kind: np.ndarray  # (4,) FIN_HORIZONTAL or FIN_VERTICAL
    fin_area_m2: float
    fin_cla_per_rad: float  # normal-force slope of one fin on the hull, per rad
    fin_alpha_stall_rad: float
    fin_cn_flat_plate: float  # normal force coefficient of a flat plate normal to the flow
    flap_tau: float  # flap effectiveness, d(alpha_eff)/d(delta)
    # propulsion
    thruster_pos_frd_m: np.ndarray  # (4, 3)
    thrust_min_n: float
    thrust_max_n: float  # static thrust limit of one thruster (no inflow)
    prop_zero_thrust_mps: float  # axial inflow at which the propeller's thrust falls to zero
    motor_tau_s: float
    tilt_min_rad: float
    tilt_max_rad: float
    tilt_rate_radps: float
    # tail surfaces
    surface_max_rad: float
    surface_rate_radps: float


def lamb_factors(fineness_ratio: float) -> tuple[float, float, float]:
    """Lamb's inertia coefficients (k1 axial, k2 lateral, k' rotational) of a prolate spheroid.

    Lamb, *Hydrodynamics* §373: with e the eccentricity and
    alpha0 = 2 (1 - e^2)/e^3 (artanh e - e), beta0 = 1/e^2 - (1 - e^2)/e^3 artanh e,
    k1 = alpha0/(2 - alpha0), k2 = beta0/(2 - beta0),
    k' = e^4 (beta0 - alpha0) / ((2 - e^2) (2 e^2 - (2 - e^2)(beta0 - alpha0))).
    A sphere (fineness 1) has k1 = k2 = 1/2, k' = 0.
    """
    if fineness_ratio < 1.0:
        raise ValueError(f"a prolate spheroid has fineness ratio >= 1, got {fineness_ratio}")
    if fineness_ratio < 1.0 + 1e-6:
        return 0.5, 0.5, 0.0
    e = math.sqrt(1.0 - 1.0 / fineness_ratio**2)
    atanh_e = math.atanh(e)
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (atanh_e - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / e**3 * atanh_e
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    k_rot = (
        e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    )
    return k1, k2, k_rot


def helmbold_lift_slope(aspect_ratio: float) -> float:
    """Lift-curve slope (per rad) of a low-aspect-ratio wing, Helmbold's equation.

    a = 2 pi A / (2 + sqrt(A^2 + 4)); tends to pi A / 2 (slender wing) as A -> 0 and 2 pi as A -> inf.
    """
    return 2.0 * math.pi * aspect_ratio / (2.0 + math.sqrt(aspect_ratio**2 + 4.0))


def flap_effectiveness(flap_chord_ratio: float) -> float:
    """Thin-aerofoil flap effectiveness tau = 1 - (theta_f - sin theta_f)/pi, cos theta_f = 2 E - 1.

    E is the flap chord over the fin chord (Abbott & von Doenhoff, *Theory of Wing Sections*, §8.4).
    """
    theta_f = math.acos(2.0 * flap_chord_ratio - 1.0)
    return 1.0 - (theta_f - math.sin(theta_f)) / math.pi


@dataclass(frozen=True, slots=True)
class NoamayDesign:
    """The design choices the derivation starts from, each with its unit and reason."""

    length_m: float = 10.0  # the paper: "The 10m long aircraft"
    fineness_ratio: float = 4.0  # Hoerner ch. 6, least drag per volume near 4..5
    operating_altitude_amsl_m: float = 700.0  # 100 m above the default home at 600 m AMSL
    helium_purity: float = 0.95  # by volume; a field-filled envelope after some use
    envelope_areal_density_kgpm2: float = 0.15  # coated polyester/TPU laminate, 130..200 g/m^2
    fin_span_m: float = 1.0  # exposed span of each of the four fins
    fin_chord_m: float = 1.5  # mean chord, so each fin is 1.5 m^2
    fin_areal_density_kgpm2: float = 0.6  # foam-and-rib fin with fabric skin
    fin_centre_x_m: float = -3.9  # fin centre of pressure, aft of the CV
    flap_chord_ratio: float = 0.3  # elevator/rudder chord over fin chord
    fin_carry_over: float = 1.4  # body-fin interference K_W(B), slender-body theory at r/s ~ 0.43
    thruster_pod_mass_kg: float = 1.5  # motor, propeller, tilt servo, outrigger arm
    thruster_x_m: float = 2.0  # front pair at +x, rear pair at -x
    thruster_outrigger_m: float = 0.6  # pod distance outside the hull surface
    gondola_size_m: tuple[float, float, float] = (1.2, 0.5, 0.4)  # length, width, height
    gondola_clearance_m: float = 0.3  # gondola centroid below the hull bottom
    static_heaviness_kg: float = 0.0  # weight minus buoyancy, as ballast in the gondola
    cx0: float = 0.038  # hull 0.024 + fins 0.006 + gondola and pods 0.008 (Hoerner ch. 6, 13)
    cdc: float = 1.2  # subcritical circular cylinder in cross-flow (Hoerner ch. 3)
    eta_cf: float = 0.6  # Allen & Perkins (NACA TR 1048) efficiency for l/d ~ 4
    eta_k: float = 0.6  # Jones & DeLaurier's hull efficiency on the potential-flow moment
    fin_alpha_stall_deg: float = 22.0  # low-aspect-ratio fins stall late
    fin_cn_flat_plate: float = 1.2  # flat plate normal to the flow (Hoerner ch. 3)
    # static thrust per thruster (~350 W electric with a 0.6 m propeller)
    thrust_max_n: float = 30.0
    # pitch speed of the propeller: thrust falls linearly to 0 there
    prop_zero_thrust_mps: float = 30.0
    # reversible ESC: a fixed-pitch propeller gives about half its thrust spun backwards
    reverse_thrust_fraction: float = 0.5
    motor_tau_s: float = 0.25  # electric motor and large propeller spin-up
    tilt_min_deg: float = -120.0  # thrust down and partly backwards
    tilt_max_deg: float = 120.0  # thrust up and partly backwards, for braking
    tilt_rate_degps: float = 60.0  # servo-driven tilt shaft
    surface_max_deg: float = 25.0  # elevator and rudder throw
    surface_rate_degps: float = 90.0  # hobby-class servo under load
    hull_strips: int = 16  # Gauss-Legendre stations for the cross-flow integral


def _envelope_shell_inertia(
    a_m: float, b_m: float, areal_kgpm2: float
) -> tuple[float, float, float]:
    """Mass and (I_xx, I_yy) of a thin spheroidal shell about its centre, in closed form.

    On the spheroid r(x) = b sqrt(1 - x^2/a^2) the area element is dA = 2 pi r sqrt(1 + r'^2) dx
    = 2 pi b sqrt(1 - e^2 x^2/a^2) dx, e^2 = 1 - b^2/a^2, so with s = x/a and
    I0 = int_-1^1 sqrt(1 - e^2 s^2) ds, I2 = int_-1^1 s^2 sqrt(1 - e^2 s^2) ds:
    area = 2 pi a b I0 (the prolate spheroid's 2 pi b^2 (1 + a arcsin(e)/(b e))),
    I_xx / sigma = int r^2 dA = 2 pi a b^3 (I0 - I2), I_yy / sigma = int (x^2 + r^2/2) dA
    = 2 pi a b (a^2 I2 + b^2 (I0 - I2)/2). Adaptive quadrature of the same integrals agrees to
    about 1e-13 for fineness 1 to 10 (tests/unit/test_noamay.py); the closed form needs no
    integrator (nor scipy) in the processes that load the model, such as every live autopilot.
    """
    i0, i2 = _spheroid_integrals(math.sqrt(max(0.0, 1.0 - (b_m / a_m) ** 2)))
    area = 2.0 * math.pi * a_m * b_m * i0
    ixx = 2.0 * math.pi * a_m * b_m**3 * (i0 - i2)
    iyy = 2.0 * math.pi * a_m * b_m * (a_m * a_m * i2 + 0.5 * b_m * b_m * (i0 - i2))
    return areal_kgpm2 * area, areal_kgpm2 * ixx, areal_kgpm2 * iyy


# Below this eccentricity the closed form of I2 loses digits (arcsin e ~ e): the series instead.
_SERIES_MAX_ECCENTRICITY = 0.5
_SERIES_TERMS = 40  # the j-th term is below e^(2j) = 4^-j: 1e-24 at j = 40


def _spheroid_integrals(e: float) -> tuple[float, float]:
    """(I0, I2) of `_envelope_shell_inertia` for eccentricity 0 <= e < 1.

    Closed form: I0 = sqrt(1 - e^2) + arcsin(e)/e, I2 = (arcsin e - e sqrt(1 - e^2)(1 - 2 e^2)) / (4 e^3)
    (the antiderivatives of sqrt(1 - u^2) and u^2 sqrt(1 - u^2)). Near a sphere the second loses
    digits to cancellation, so there the binomial series sqrt(1 - y) = sum c_j y^j, c_0 = 1,
    c_j = c_(j-1) (2j - 3) / (2j), integrated term by term: I0 = sum 2 c_j e^2j / (2j + 1),
    I2 = sum 2 c_j e^2j / (2j + 3). A sphere (e = 0) has I0 = 2, I2 = 2/3.
    """
    if e < _SERIES_MAX_ECCENTRICITY:
        i0 = i2 = 0.0
        c, e2j = 1.0, 1.0
        for j in range(_SERIES_TERMS):
            if j:
                c *= (2.0 * j - 3.0) / (2.0 * j)
                e2j *= e * e
            i0 += 2.0 * c * e2j / (2 * j + 1)
            i2 += 2.0 * c * e2j / (2 * j + 3)
        return i0, i2
    root = math.sqrt(1.0 - e * e)
    asin_e = math.asin(e)
    return root + asin_e / e, (asin_e - e * root * (1.0 - 2.0 * e * e)) / (4.0 * e**3)


def _xyz(r: np.ndarray) -> tuple[float, float, float]:
    return float(r[0]), float(r[1]), float(r[2])


def _point_inertia(mass_kg: float, r_m: np.ndarray) -> np.ndarray:
    return mass_kg * (float(r_m @ r_m) * np.eye(3) - np.outer(r_m, r_m))


@dataclass(frozen=True, slots=True)
class MassItem:
    """One line of the mass breakdown, for the model's documentation."""

    name: str
    mass_kg: float
    r_frd_m: tuple[float, float, float]


def noamay_params(design: NoamayDesign | None = None) -> AirshipParams:
    """The NOAMAY-class parameter set derived from ``design`` (see the module docstring)."""
    return _derive(design or NoamayDesign())[0]


def mass_breakdown(design: NoamayDesign | None = None) -> list[MassItem]:
    """The mass items behind ``noamay_params``, for reports and docs."""
    return _derive(design or NoamayDesign())[1]


def _derive(d: NoamayDesign) -> tuple[AirshipParams, list[MassItem]]:
    a = 0.5 * d.length_m
    b = a / d.fineness_ratio
    volume = 4.0 / 3.0 * math.pi * a * b * b
    air = isa(d.operating_altitude_amsl_m)
    rho = air.density_kgpm3
    displaced = rho * volume

    # --- masses
    gas_mass = helium_density_kgpm3(air, d.helium_purity) * volume
    env_mass, env_ixx, env_iyy = _envelope_shell_inertia(a, b, d.envelope_areal_density_kgpm2)
    fin_area = d.fin_span_m * d.fin_chord_m
    fin_mass = d.fin_areal_density_kgpm2 * fin_area
    r_hull_fin = b * math.sqrt(max(0.0, 1.0 - (d.fin_centre_x_m / a) ** 2))
    fin_radial = (
        r_hull_fin + 0.45 * d.fin_span_m
    )  # centre of pressure near 45 % of the exposed span
    fin_pos = np.array(
        [
            [d.fin_centre_x_m, fin_radial, 0.0],  # right horizontal
            [d.fin_centre_x_m, -fin_radial, 0.0],  # left horizontal
            [d.fin_centre_x_m, 0.0, -fin_radial],  # top vertical
            [d.fin_centre_x_m, 0.0, fin_radial],  # bottom vertical
        ]
    )
    fin_kind = np.array(
        [FIN_HORIZONTAL, FIN_HORIZONTAL, FIN_VERTICAL, FIN_VERTICAL], dtype=np.int64
    )
    r_hull_thr = b * math.sqrt(max(0.0, 1.0 - (d.thruster_x_m / a) ** 2))
    y_thr = r_hull_thr + d.thruster_outrigger_m
    # Numbering after the paper's combinations: delta_fb = d1 - d2 - d3 + d4 (front minus back),
    # delta_cd = d1 - d2 + d3 - d4 (right minus left): 1 front right, 2 rear left, 3 rear right,
    # 4 front left. Thrust lines at the CV's height, so level thrust makes no pitching moment.
    thruster_pos = np.array(
        [
            [d.thruster_x_m, y_thr, 0.0],
            [-d.thruster_x_m, -y_thr, 0.0],
            [-d.thruster_x_m, y_thr, 0.0],
            [d.thruster_x_m, -y_thr, 0.0],
        ]
    )
    fixed = [
        MassItem("lifting gas", gas_mass, (0.0, 0.0, 0.0)),
        MassItem("envelope", env_mass, (0.0, 0.0, 0.0)),
        *(MassItem(f"fin {i + 1}", fin_mass, _xyz(fin_pos[i])) for i in range(4)),
        *(
            MassItem(f"thruster {i + 1}", d.thruster_pod_mass_kg, _xyz(thruster_pos[i]))
            for i in range(4)
        ),
    ]
    total_mass = displaced + d.static_heaviness_kg
    gondola_mass = total_mass - sum(item.mass_kg for item in fixed)
    if gondola_mass <= 0.0:
        raise ValueError(f"design too heavy: no mass left for the gondola ({gondola_mass:.2f} kg)")
    # Fore-aft: balance the first moment so the CG is below the CV.
    x_gondola = -sum(item.mass_kg * item.r_frd_m[0] for item in fixed) / gondola_mass
    z_gondola = b + d.gondola_clearance_m
    items = [
        *fixed,
        MassItem(
            "gondola, avionics, batteries, payload",
            gondola_mass,
            (float(x_gondola), 0.0, z_gondola),
        ),
    ]

    r_cg = sum(item.mass_kg * np.asarray(item.r_frd_m) for item in items) / total_mass
    inertia = np.zeros((3, 3))
    inertia += np.diag([2.0 * b * b, a * a + b * b, a * a + b * b]) * gas_mass / 5.0
    inertia += np.diag([env_ixx, env_iyy, env_iyy])
    for item in items[2:]:
        inertia += _point_inertia(item.mass_kg, np.asarray(item.r_frd_m))
    gl, gw, gh = d.gondola_size_m
    inertia += gondola_mass / 12.0 * np.diag([gw**2 + gh**2, gl**2 + gh**2, gl**2 + gw**2])

    M_rb = np.zeros((6, 6))
    M_rb[:3, :3] = total_mass * np.eye(3)
    M_rb[:3, 3:] = -total_mass * skew(r_cg)
    M_rb[3:, :3] = total_mass * skew(r_cg)
    M_rb[3:, 3:] = inertia

    k1, k2, k_rot = lamb_factors(d.fineness_ratio)
    i_displaced = displaced * (a * a + b * b) / 5.0  # transverse inertia of the displaced air
    M_a = np.diag(
        [
            k1 * displaced,
            k2 * displaced,
            k2 * displaced,
            0.0,
            k_rot * i_displaced,
            k_rot * i_displaced,
        ]
    )
    M_inv = np.linalg.inv(M_rb + M_a)

    nodes, weights = np.polynomial.legendre.leggauss(d.hull_strips)
    strip_x = a * nodes
    strip_w = a * weights * 2.0 * b * np.sqrt(np.clip(1.0 - nodes**2, 0.0, None))

    # Fin pair (left + right, or top + bottom) as one wing of span 2 s and area 2 S: A = 2 s^2 / S.
    aspect = 2.0 * d.fin_span_m**2 / fin_area
    fin_cla = helmbold_lift_slope(aspect) * d.fin_carry_over

    params = AirshipParams(
        length_m=d.length_m,
        semi_axis_a_m=a,
        semi_axis_b_m=b,
        volume_m3=volume,
        s_ref_m2=volume ** (2.0 / 3.0),
        rho_air_kgpm3=rho,
        g_mps2=G0_MPS2,
        mass_kg=total_mass,
        displaced_mass_kg=displaced,
        r_cg_frd_m=r_cg,
        M_rb=M_rb,
        M_a=M_a,
        M_inv=M_inv,
        cx0=d.cx0,
        cdc=d.cdc,
        eta_cf=d.eta_cf,
        eta_k=d.eta_k,
        strip_x_m=strip_x,
        strip_w_m=strip_w,
        fin_pos_frd_m=fin_pos,
        fin_kind=fin_kind,
        fin_area_m2=fin_area,
        fin_cla_per_rad=fin_cla,
        fin_alpha_stall_rad=math.radians(d.fin_alpha_stall_deg),
        fin_cn_flat_plate=d.fin_cn_flat_plate,
        flap_tau=flap_effectiveness(d.flap_chord_ratio),
        thruster_pos_frd_m=thruster_pos,
        thrust_min_n=-d.reverse_thrust_fraction * d.thrust_max_n,
        thrust_max_n=d.thrust_max_n,
        prop_zero_thrust_mps=d.prop_zero_thrust_mps,
        motor_tau_s=d.motor_tau_s,
        tilt_min_rad=math.radians(d.tilt_min_deg),
        tilt_max_rad=math.radians(d.tilt_max_deg),
        tilt_rate_radps=math.radians(d.tilt_rate_degps),
        surface_max_rad=math.radians(d.surface_max_deg),
        surface_rate_radps=math.radians(d.surface_rate_degps),
    )
    return params, items


def without_aerodynamics(p: AirshipParams) -> AirshipParams:
    """The same airship in an ideal fluid: added mass stays, every viscous and fin force goes."""
    return p._replace(cx0=0.0, cdc=0.0, fin_area_m2=0.0, eta_k=1.0)


def without_gravity(p: AirshipParams) -> AirshipParams:
    """The same airship with neither weight nor buoyancy."""
    return p._replace(g_mps2=0.0)


def predicted_pendulum_periods_s(p: AirshipParams) -> tuple[float, float]:
    """Small-oscillation roll and pitch periods of the airship at rest (CG below CV, no aero).

    Linearised about rest, the restoring moment is -W z_cg phi (roll) or -W z_cg theta (pitch), with W
    the weight; the inertia that resists it is the effective rotational inertia once the coupled
    translation is eliminated (Schur complement of the full mass matrix M = M_rb + M_a):
    I_eff = M_rr - M_rf M_ff^-1 M_fr, where f are the free coordinates (the three translations and
    yaw, which feel no restoring force). T = 2 pi sqrt(I_eff / (W z_cg)).
    """
    M = p.M_rb + p.M_a
    free = [0, 1, 2, 5]
    stiffness = p.mass_kg * p.g_mps2 * p.r_cg_frd_m[2]
    periods = []
    for axis in (3, 4):
        coupling = M[free, axis]
        i_eff = M[axis, axis] - coupling @ np.linalg.solve(M[np.ix_(free, free)], coupling)
        periods.append(2.0 * math.pi * math.sqrt(i_eff / stiffness))
    return periods[0], periods[1]


@njit(cache=True)
def propeller_thrust_limit_n(
    static_thrust_n: float, zero_thrust_inflow_mps: float, axial_inflow_mps: float
) -> float:
    """T_static (1 - V / V_zero), never negative, never above static thrust (see thrust_limit_n)."""
    return static_thrust_n * min(1.0, max(0.0, 1.0 - axial_inflow_mps / zero_thrust_inflow_mps))


def thrust_limit_n(p: AirshipParams, axial_inflow_mps: float) -> float:
    """Most thrust one propeller gives with this inflow along its axis: T_static (1 - V / V_zero).

    Linear in the advance ratio, as a fixed-pitch propeller at constant rpm behaves below its pitch
    speed (McCormick, *Aerodynamics, Aeronautics and Flight Mechanics*, ch. 6); no more than static
    thrust with reversed inflow.
    """
    return propeller_thrust_limit_n(p.thrust_max_n, p.prop_zero_thrust_mps, axial_inflow_mps)


def reverse_thrust_limit_n(p: AirshipParams) -> float:
    """Most reverse thrust (a positive number) one propeller gives, spun backwards."""
    return -p.thrust_min_n


def predicted_terminal_airspeed_mps(p: AirshipParams, total_thrust_n: float) -> float:
    """Airspeed at which level thrust equals axial drag, 1/2 rho V^2 S_ref C_X0 = T(V).

    The commanded ``total_thrust_n`` holds while the propellers can give it, T <= 4 T_static (1 - V/V0);
    beyond, the thrust follows that limit: the smaller of the two balances is the answer.
    """
    k = 0.5 * p.rho_air_kgpm3 * p.s_ref_m2 * p.cx0
    at_command = math.sqrt(total_thrust_n / k)
    t_static, v0 = 4.0 * p.thrust_max_n, p.prop_zero_thrust_mps
    at_limit = (-t_static / v0 + math.sqrt((t_static / v0) ** 2 + 4.0 * k * t_static)) / (2.0 * k)
    return min(at_command, at_limit)


def parameter_table_markdown(design: NoamayDesign | None = None) -> str:
    """The derived numbers as a Markdown table (docs/airship-model.md embeds it; a test keeps it current)."""
    d = design or NoamayDesign()
    p, items = _derive(d)
    k1, k2, k_rot = lamb_factors(d.fineness_ratio)
    roll_s, pitch_s = predicted_pendulum_periods_s(p)
    i_cv = p.M_rb[3:, 3:]
    rows = [
        ("length, max diameter", f"{p.length_m:.2f} m, {2 * p.semi_axis_b_m:.2f} m"),
        ("hull volume, reference area V^(2/3)", f"{p.volume_m3:.2f} m^3, {p.s_ref_m2:.2f} m^2"),
        (
            "air density at the operating altitude",
            f"{p.rho_air_kgpm3:.4f} kg/m^3 (ISA, {d.operating_altitude_amsl_m:g} m)",
        ),
        (
            "total mass (gas included), displaced air",
            f"{p.mass_kg:.2f} kg, {p.displaced_mass_kg:.2f} kg",
        ),
        ("CG below the CV", f"{p.r_cg_frd_m[2]:.3f} m"),
        (
            # the product of inertia I_xz = integral of x z dm is positive (the gondola is forward
            # and below the CV); the inertia matrix holds -I_xz off its diagonal
            "I_xx, I_yy, I_zz about the CV; product I_xz = integral x z dm (matrix entry -I_xz)",
            f"{i_cv[0, 0]:.1f}, {i_cv[1, 1]:.1f}, {i_cv[2, 2]:.1f} kg m^2; "
            f"I_xz = {-i_cv[0, 2]:.1f} kg m^2 (entry {i_cv[0, 2]:.1f})",
        ),
        ("Lamb k1, k2, k'", f"{k1:.4f}, {k2:.4f}, {k_rot:.4f}"),
        (
            "added mass X, Y=Z; added inertia M=N",
            f"{p.M_a[0, 0]:.2f} kg, {p.M_a[1, 1]:.2f} kg; {p.M_a[4, 4]:.1f} kg m^2",
        ),
        ("axial drag C_X0 (on V^(2/3))", f"{p.cx0:.3f}"),
        (
            "cross-flow C_dc x eta, Munk efficiency eta_k",
            f"{p.cdc:.2f} x {p.eta_cf:.2f}, {p.eta_k:.2f}",
        ),
        (
            "fin area (each of 4), normal-force slope",
            f"{p.fin_area_m2:.2f} m^2, {p.fin_cla_per_rad:.3f} /rad",
        ),
        (
            "fin centre of pressure",
            f"x = {p.fin_pos_frd_m[0, 0]:.2f} m, {p.fin_pos_frd_m[0, 1]:.2f} m off axis",
        ),
        ("flap effectiveness tau", f"{p.flap_tau:.3f}"),
        (
            "static thrust per thruster, zero-thrust inflow, motor lag",
            f"0..{p.thrust_max_n:g} N, {p.prop_zero_thrust_mps:g} m/s, {p.motor_tau_s:g} s",
        ),
        (
            "thruster positions (x, +-y)",
            f"+-{p.thruster_pos_frd_m[0, 0]:.2f} m, {p.thruster_pos_frd_m[0, 1]:.2f} m",
        ),
        (
            "tilt range, rate",
            f"{math.degrees(p.tilt_min_rad):g}..{math.degrees(p.tilt_max_rad):g} deg, "
            f"{math.degrees(p.tilt_rate_radps):g} deg/s",
        ),
        (
            "elevator/rudder throw, rate",
            f"+-{math.degrees(p.surface_max_rad):g} deg, {math.degrees(p.surface_rate_radps):g} deg/s",
        ),
        ("roll and pitch pendulum periods at rest", f"{roll_s:.2f} s, {pitch_s:.2f} s"),
        (
            "terminal airspeed at full thrust",
            f"{predicted_terminal_airspeed_mps(p, 4 * p.thrust_max_n):.2f} m/s",
        ),
    ]
    lines = ["| quantity | value |", "|---|---|", *(f"| {a} | {b} |" for a, b in rows)]
    lines += ["", "| mass item | mass [kg] | x, y, z [m] |", "|---|---|---|"]
    lines += [
        f"| {it.name} | {it.mass_kg:.2f} | {it.r_frd_m[0]:.2f}, {it.r_frd_m[1]:.2f}, {it.r_frd_m[2]:.2f} |"
        for it in items
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(parameter_table_markdown())
