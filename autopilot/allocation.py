"""Control allocation: a virtual wrench (surge force, vertical force, pitch and yaw moments) onto the
paper's actuators (elevator, rudder, four thrusts, four tilt angles), with saturation handled.

The SMC asks for four things: X (surge force along body x), Z (force along body z, negative is up),
M (pitching moment) and N (yawing moment). Roll is left to the pendulum stability of the hull (CG
below CV), so left and right thrusters share vertical force equally and make no rolling moment.

Order of work, and why:

1. **Surfaces first.** The elevator and rudder cost no energy; they take as much of M and N as their
   authority at the present airspeed allows, keeping a margin (``surface_share``). Their effectiveness
   is the model's: two fins, dynamic pressure, fin slope, flap effectiveness, arm.
2. **Thrusters for the rest.** Each thruster i makes a force (X_i, Z_i) in the body x-z plane. The
   paper's combinations do this: differential surge X_i between the sides (delta_cd) makes N,
   differential vertical Z_i between front and back (delta_fb with vectored thrust) makes M, the
   common parts (delta_tt, delta_vt) make X and Z.
3. **Saturation with priorities.** A thruster gives at most its limit at the present airspeed
   (static thrust falling with the inflow, ``noamay.thrust_limit_n``). A share of every
   thruster (``vertical_reserve``, 30 % by default) is kept for vertical force, so that a downdraft
   cannot take the height away while the airship cruises; then yaw and surge share what is left (the
   common surge part is moved into the interval every thruster can still give, and if even the yaw
   differential does not fit it is scaled down until it does); then the rest of the vertical demand
   gets whatever surge left over.
4. **Tilting takes time.** Each thruster's tilt is commanded toward its force direction (or the
   opposite one, with the propeller reversed, whichever is reachable and nearer), and its thrust is
   the projection of the wanted force on the direction the thruster points *now*, forward or reverse
   within the propeller's limits: while a thruster swings round it never pushes the wrong way. With
   almost no force wanted, the tilt holds (no chattering of the tilt servos about a meaningless
   direction).
5. **Reachable directions.** Tilt is limited (-120..120 deg); a direction reachable neither forward
   nor reversed is replaced by the nearest reachable one, and the thrust by the projection on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim_bridge.messages import ActuatorCommand
from sim_bridge.noamay import AirshipParams, reverse_thrust_limit_n, thrust_limit_n

TILT_HOLD_FORCE_N = (
    0.3  # below this wanted force a thruster keeps its tilt (about 2 % of full thrust)
)


@dataclass(frozen=True, slots=True)
class VirtualCommand:
    """What the inner loop wants from the actuators, body FRD axes about the CV."""

    x_force_n: float = 0.0
    z_force_n: float = 0.0  # negative: upward
    pitch_moment_nm: float = 0.0  # positive: nose up
    yaw_moment_nm: float = 0.0  # positive: nose right


@dataclass(frozen=True, slots=True)
class AllocationResult:
    command: ActuatorCommand
    achieved: VirtualCommand  # what the command gives at the current tilts (steady state)
    surge_limited: bool  # the surge demand did not fit
    yaw_limited: bool  # the yaw differential was scaled down
    vertical_limited: bool  # some thruster's vertical demand was clipped


def surface_moment_per_rad(params: AirshipParams, airspeed_mps: float) -> float:
    """|dN/d(rudder)| = |dM/d(elevator)| in N m per rad, linear range: 2 fins x q S a tau |x_fin|."""
    q_dyn = 0.5 * params.rho_air_kgpm3 * airspeed_mps * airspeed_mps
    return (
        2.0
        * q_dyn
        * params.fin_area_m2
        * params.fin_cla_per_rad
        * params.flap_tau
        * abs(params.fin_pos_frd_m[0, 0])
    )


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class Allocator:
    """Geometry and limits taken once from the airship parameters; ``allocate`` is then pure."""

    def __init__(
        self, params: AirshipParams, surface_share: float = 0.8, vertical_reserve: float = 0.3
    ) -> None:
        self.params = params
        self.surface_share = surface_share
        self.vertical_reserve = vertical_reserve
        pos = params.thruster_pos_frd_m
        self.x_m = [float(pos[i, 0]) for i in range(4)]
        self.y_m = [float(pos[i, 1]) for i in range(4)]
        self.sum_x2 = sum(x * x for x in self.x_m)
        self.sum_y2 = sum(y * y for y in self.y_m)
        self.t_max = params.thrust_max_n
        self.tilt_min = params.tilt_min_rad
        self.tilt_max = params.tilt_max_rad
        self.surface_max = params.surface_max_rad

    def allocate(self, want: VirtualCommand, airspeed_mps: float, tilt_now_rad: tuple[float, ...],
                 tilt_prev_cmd_rad: tuple[float, ...]) -> AllocationResult:  # fmt: skip
        """Actuator command for ``want`` at this airspeed, given the tilts now and last commanded."""
        self.t_max = thrust_limit_n(self.params, max(airspeed_mps, 0.0))  # at the present airspeed
        # 1. surfaces
        per_rad = surface_moment_per_rad(self.params, airspeed_mps)
        authority = self.surface_share * per_rad * self.surface_max
        # positive elevator pitches nose down, positive rudder yaws nose left: both negative slopes
        m_surface = _clip(want.pitch_moment_nm, -authority, authority)
        n_surface = _clip(want.yaw_moment_nm, -authority, authority)
        elevator = -m_surface / per_rad if per_rad > 1e-9 else 0.0
        rudder = -n_surface / per_rad if per_rad > 1e-9 else 0.0
        m_rest = want.pitch_moment_nm - m_surface
        n_rest = want.yaw_moment_nm - n_surface

        # 2. thrusters: N = sum(-y_i X_i), M = sum(-x_i Z_i)
        z_want = [want.z_force_n / 4.0 - x * m_rest / self.sum_x2 for x in self.x_m]
        d_i = [-y * n_rest / self.sum_y2 for y in self.y_m]
        # 3. priorities: a reserved share of each thruster for vertical force first, then yaw and
        #    surge in what is left, then the rest of the vertical demand in what surge left over.
        reserve = self.vertical_reserve * self.t_max
        z_i = [_clip(z, -reserve, reserve) for z in z_want]
        x_lim = [math.sqrt(max(self.t_max * self.t_max - z * z, 0.0)) for z in z_i]
        yaw_scale = 1.0
        lo, hi = self._surge_interval(x_lim, d_i, 1.0)
        if lo > hi:
            a, b = 0.0, 1.0
            for _ in range(30):
                mid = 0.5 * (a + b)
                lo_m, hi_m = self._surge_interval(x_lim, d_i, mid)
                a, b = (mid, b) if lo_m <= hi_m else (a, mid)
            yaw_scale = a
            lo, hi = self._surge_interval(x_lim, d_i, yaw_scale)
        x_common = _clip(want.x_force_n / 4.0, lo, hi)
        surge_limited = abs(x_common - want.x_force_n / 4.0) > 1e-9
        x_i = [x_common + yaw_scale * d for d in d_i]
        vertical_limited = False
        for i in range(4):
            room = math.sqrt(max(self.t_max * self.t_max - x_i[i] * x_i[i], 0.0))
            z = _clip(z_want[i], -room, room)
            vertical_limited = vertical_limited or abs(z - z_want[i]) > 1e-9
            z_i[i] = z

        # 4./5. tilt toward the wanted direction (reachable), thrust = projection on the present tilt
        thrust = [0.0] * 4
        tilt_cmd = [0.0] * 4
        ax = az = am = an = 0.0
        t_rev = reverse_thrust_limit_n(self.params)
        for i in range(4):
            fx, fz = x_i[i], z_i[i]
            magnitude = math.hypot(fx, fz)
            now = tilt_now_rad[i]
            if magnitude < TILT_HOLD_FORCE_N:
                tilt_cmd[i] = tilt_prev_cmd_rad[i]
            else:
                tilt_cmd[i] = self._tilt_for(math.atan2(-fz, fx), now, t_rev > 0.0)
            along = fx * math.cos(now) - fz * math.sin(now)
            thrust[i] = _clip(along, -t_rev, self.t_max)
            gx, gz = thrust[i] * math.cos(now), -thrust[i] * math.sin(now)
            ax += gx
            az += gz
            am -= self.x_m[i] * gz
            an -= self.y_m[i] * gx
        command = ActuatorCommand(
            elevator_rad=_clip(elevator, -self.surface_max, self.surface_max),
            rudder_rad=_clip(rudder, -self.surface_max, self.surface_max),
            thrust_n=thrust,
            tilt_rad=tilt_cmd,
        )
        achieved = VirtualCommand(ax, az, am + m_surface, an + n_surface)
        return AllocationResult(command, achieved, surge_limited, yaw_scale < 1.0, vertical_limited)

    def _tilt_for(self, direction_rad: float, now_rad: float, reversible: bool) -> float:
        """The tilt that makes a force along ``direction_rad``: the direction itself (forward thrust)
        or its opposite (reverse thrust), whichever is reachable and nearer the present tilt."""
        options = [direction_rad]
        if reversible:
            options.append(
                direction_rad - math.pi if direction_rad > 0.0 else direction_rad + math.pi
            )
        reachable = [a for a in options if self.tilt_min <= a <= self.tilt_max]
        if reachable:
            return min(reachable, key=lambda a: abs(a - now_rad))
        return min(
            (_clip(a, self.tilt_min, self.tilt_max) for a in options),
            key=lambda a: abs(a - now_rad),
        )

    @staticmethod
    def _surge_interval(x_lim: list[float], d_i: list[float], scale: float) -> tuple[float, float]:
        lo = max(-x_lim[i] - scale * d_i[i] for i in range(4))
        hi = min(x_lim[i] - scale * d_i[i] for i in range(4))
        return lo, hi
