"""The world: N airships (6-DOF or pseudo-kinematic), the wind, and ground targets, stepped together.

One world step advances the physics by ``dt_s``: per airship, the Dryden filter (independent noise
per airship from the world's seeded Generator), the actuators toward their commands, and one RK4 step
of the rigid body with the wind held over the step. Targets move on the ground at the same rate.
Every step counts a frame; ``sensors(i)`` reports airship i's truth at the current frame.

Two compiled drivers share one per-airship body: a serial loop (fastest for a handful of airships)
and a ``prange`` loop over airships for large fleets. The world never reads the wall clock.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sim_bridge import kinematic
from sim_bridge.dynamics import (
    N_STATE,
    X_P,
    X_Q,
    X_V,
    X_W,
    actuator_step_into,
    dcm_rows,
    rk4_step_into,
    rows_t_vec,
)
from sim_bridge.frames import euler_to_quat, quat_to_dcm
from sim_bridge.jit import njit, prange, python_function
from sim_bridge.messages import AirshipSensors
from sim_bridge.noamay import N_ACTUATORS, AirshipParams, noamay_params
from sim_bridge.targets import TargetPlan, TargetState, target_init, target_step
from sim_bridge.turbulence import (
    DRYDEN_STATE_SIZE,
    dryden_stationary_state,
    dryden_step_at_altitude_kernel,
    dryden_step_many,
)
from sim_bridge.vec3 import mat_t_vec, mat_vec

PARALLEL_MIN_AIRSHIPS = 16  # below this the thread start-up costs more than it saves (measured)
N_TURBULENCE_STATES = DRYDEN_STATE_SIZE  # the Dryden filter's 5 normalised states per airship
# Each airship's turbulence row holds the 5 filter states and then the speed the filter's time
# constants tau = L / V use (6-DOF airships; the kinematic ones use their airspeed state, which
# no gust moves): the airship's speed relative to the mean wind, low-passed with this time constant.
# Why: the gust itself moves the airship through the air mass. Fed the raw speed, a strong gust
# speeds the airship up, shortens tau and so makes the filter forget that very gust sooner: the
# state-dependent decay skews the stationary distribution (for dx = -x dt / tau + sqrt(2 / tau) dW
# with tau depending on x, the density is proportional to tau(x) exp(-x^2 / 2): thin where the
# speed is high), so that a hovering airship in severe turbulence saw sigma_u and sigma_v about
# 10 % low. The low-pass must be slower than every gust it would otherwise follow: below 1000 ft
# the longest Dryden time scale with the 3 m/s floor (v_min_mps) is L_u / v_min ~ 300 m / 3 m/s
# = 100 s, hence 300 s. Measured on the kernel alone, with the speed equal to the gust's own (an
# airship carried along entirely, the worst case), severe turbulence at 150 m: sigma_u 13 % low
# unfiltered, 4 % low with 120 s, 2.2 % low with 300 s. The price: after a change of cruise speed
# the gusts take some minutes to quicken. It starts at the start airspeed.
DRYDEN_SPEED_TIME_CONSTANT_S = 300.0
COL_DRYDEN_SPEED = DRYDEN_STATE_SIZE  # the column of the low-passed speed in the turbulence rows
MIN_MEAN_WIND_FOR_AXES_MPS = 0.1  # below this the mean wind has no direction to align gusts with


class AirshipModel(enum.Enum):
    """Which dynamics the world flies: the paper's 6-DOF model or its pseudo-kinematic one."""

    SIX_DOF = "6dof"
    KINEMATIC = "kinematic"


@dataclass(frozen=True, slots=True)
class AirshipStart:
    """Where an airship starts: position NED from home, heading, forward airspeed."""

    p_ned_m: tuple[float, float, float] = (0.0, 0.0, -100.0)
    yaw_rad: float = 0.0
    airspeed_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """Everything the world needs to start."""

    starts: tuple[AirshipStart, ...]
    model: AirshipModel = AirshipModel.SIX_DOF
    dt_s: float = 0.01  # physics step: 100 Hz
    mean_wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    w20_mps: float = 0.0  # MIL-F-8785C wind speed at 20 ft; 0 means no turbulence
    turbulence_v_min_mps: float = 3.0  # Dryden's frozen-turbulence clamp (turbulence.py)
    targets: tuple[TargetPlan, ...] = ()
    seed: int = 0
    params: AirshipParams = field(default_factory=noamay_params)
    kinematic_params: kinematic.KinematicParams = kinematic.DEFAULT_PARAMS


@njit(cache=True, inline="always")
def _turbulence_axes(wind_mean_ned, R_frd2ned) -> tuple[float, float]:
    """(cos, sin) of the direction the low-altitude Dryden axes point: along the mean wind
    (MIL-F-8785C), or along the airship's heading when there is no mean wind to speak of.
    R_frd2ned as `dynamics.dcm_rows` gives it."""
    speed = math.hypot(wind_mean_ned[0], wind_mean_ned[1])
    if speed > MIN_MEAN_WIND_FOR_AXES_MPS:
        return wind_mean_ned[0] / speed, wind_mean_ned[1] / speed
    h = math.hypot(R_frd2ned[0][0], R_frd2ned[1][0])
    return (R_frd2ned[0][0] / h, R_frd2ned[1][0] / h) if h > 1e-9 else (1.0, 0.0)


@njit(cache=True)
def _advance_one(
    i, X, A, U_cmd, wind_mean_ned, turb, noise_k, wind_out, dt_s, w20_mps, v_min_mps, p, work
):
    x = X[i]
    R = dcm_rows(x[X_Q : X_Q + 4])
    wind_mean = (wind_mean_ned[i, 0], wind_mean_ned[i, 1], wind_mean_ned[i, 2])
    v_rel = rows_t_vec(R, wind_mean)
    airspeed = math.sqrt((x[0] - v_rel[0]) ** 2 + (x[1] - v_rel[1]) ** 2 + (x[2] - v_rel[2]) ** 2)
    height_m = max(-x[X_P + 2], 0.0)
    if w20_mps > 0.0:
        # the filter's speed: low-passed (see DRYDEN_SPEED_TIME_CONSTANT_S), exact for a held input
        gain = -math.expm1(-dt_s / DRYDEN_SPEED_TIME_CONSTANT_S)
        turb[i, COL_DRYDEN_SPEED] += gain * (airspeed - turb[i, COL_DRYDEN_SPEED])
        u_g, v_g, w_g = dryden_step_at_altitude_kernel(
            turb[i], turb[i, COL_DRYDEN_SPEED], height_m, dt_s, w20_mps, v_min_mps, noise_k[i]
        )
        c, s = _turbulence_axes(wind_mean, R)
        gust_ned = (c * u_g - s * v_g, s * u_g + c * v_g, w_g)
    else:
        gust_ned = (0.0, 0.0, 0.0)
    for j in range(3):
        wind_out[i, j] = wind_mean[j] + gust_ned[j]
    actuator_step_into(A[i], U_cmd[i], dt_s, p)
    rk4_step_into(x, A[i], wind_out[i], dt_s, p, work)
    # Ground: the airship cannot sink below home ground level (down = 0); it rests there.
    if x[X_P + 2] > 0.0:
        x[X_P + 2] = 0.0
        R_ground = quat_to_dcm(x[X_Q : X_Q + 4])
        v_ned = mat_vec(R_ground, (x[X_V], x[X_V + 1], x[X_V + 2]))
        if v_ned[2] > 0.0:
            v_frd = mat_t_vec(R_ground, (v_ned[0], v_ned[1], 0.0))
            x[X_V], x[X_V + 1], x[X_V + 2] = v_frd


# The serial driver takes the body inlined (no call, with the parameter record, per airship and
# step); the parallel one calls it, as numba's parfor analysis cannot take the inlined tuples.
_advance_one_inlined = njit(cache=True, inline="always")(python_function(_advance_one))


@njit(cache=True)
def _advance_serial(
    X, A, U_cmd, wind_mean_ned, turb, noise, wind_out, dt_s, n_steps, w20_mps, v_min_mps, p, work
):
    for k in range(n_steps):
        for i in range(X.shape[0]):
            _advance_one_inlined(
                i,
                X,
                A,
                U_cmd,
                wind_mean_ned,
                turb,
                noise[k],
                wind_out,
                dt_s,
                w20_mps,
                v_min_mps,
                p,
                work[i],
            )


@njit(cache=True, parallel=True)
def _advance_parallel(
    X, A, U_cmd, wind_mean_ned, turb, noise, wind_out, dt_s, n_steps, w20_mps, v_min_mps, p, work
):
    for k in range(n_steps):
        for i in prange(X.shape[0]):
            _advance_one(
                i,
                X,
                A,
                U_cmd,
                wind_mean_ned,
                turb,
                noise[k],
                wind_out,
                dt_s,
                w20_mps,
                v_min_mps,
                p,
                work[i],
            )


@njit(cache=True)
def _sensor_block_6dof(x, wind_ned, actuators):
    """p_ned, v_ned, q_wxyz, w_frd, v_air_frd, wind_ned, actuators: the 29 numbers of a 6-DOF message."""
    out = np.empty(29)
    R = quat_to_dcm(x[X_Q : X_Q + 4])
    v_frd = (x[X_V], x[X_V + 1], x[X_V + 2])
    v_ned = mat_vec(R, v_frd)
    wind_frd = mat_t_vec(R, (wind_ned[0], wind_ned[1], wind_ned[2]))
    for j in range(3):
        out[j] = x[X_P + j]
        out[3 + j] = v_ned[j]
        out[10 + j] = x[X_W + j]
        out[13 + j] = v_frd[j] - wind_frd[j]
        out[16 + j] = wind_ned[j]
    for j in range(4):
        out[6 + j] = x[X_Q + j]
    for j in range(10):
        out[19 + j] = actuators[j]
    return out


@njit(cache=True)
def _sensor_blocks_6dof(X, wind_ned, A):
    """`_sensor_block_6dof` of every airship, one row each (one call per frame, not per airship)."""
    out = np.empty((X.shape[0], 29))
    for i in range(X.shape[0]):
        out[i] = _sensor_block_6dof(X[i], wind_ned[i], A[i])
    return out


class World:
    """N airships, the wind and the targets, advanced in fixed steps on a frame counter."""

    def __init__(self, config: WorldConfig, parallel: bool = True) -> None:
        """``parallel``: step a fleet of PARALLEL_MIN_AIRSHIPS or more with a parallel loop over
        the airships (the batch host, which has the cores to itself). The live world server
        steps serially: it shares the cores with an autopilot process per airship, and a
        parallel loop ends at a barrier that waits for every one of its threads, each behind a
        hundred autopilots in the kernel's queue (with 100 airships the world spent three
        quarters of its wall time in a 1 ms step, and the fleet held 0.4 of real time)."""
        if not config.starts:
            raise ValueError("a world needs at least one airship")
        if not (math.isfinite(config.dt_s) and 0.0 < config.dt_s <= 0.1):
            raise ValueError(f"physics step must be in (0, 0.1] s, got {config.dt_s}")
        self.config = config
        self.parallel = parallel
        self.model = config.model
        self.params = config.params
        self.dt_s = config.dt_s
        self.frame = 0
        self.t_s = 0.0
        self._rng = np.random.default_rng(config.seed)
        n = len(config.starts)
        self.n_airships = n
        self.wind_mean_ned_mps = np.tile(np.asarray(config.mean_wind_ned_mps, dtype=float), (n, 1))
        self.wind_ned_mps = self.wind_mean_ned_mps.copy()
        # Dryden filter states, one row per airship, drawn from the stationary distribution so the
        # run starts in developed turbulence rather than in calm air; then the filter's low-passed
        # speed (COL_DRYDEN_SPEED), from the start airspeed.
        self._turb = np.zeros((n, N_TURBULENCE_STATES + 1))
        self._turb[:, COL_DRYDEN_SPEED] = [s.airspeed_mps for s in config.starts]
        if config.w20_mps > 0.0:
            for i in range(n):
                self._turb[i, :N_TURBULENCE_STATES] = dryden_stationary_state(self._rng)
        if self.model is AirshipModel.SIX_DOF:
            self.X = np.zeros((n, N_STATE))
            for i, s in enumerate(config.starts):
                self.X[i, X_Q : X_Q + 4] = euler_to_quat(0.0, 0.0, s.yaw_rad)
                self.X[i, X_P : X_P + 3] = s.p_ned_m
                # Start moving with the air, at the given airspeed along the nose.
                R = quat_to_dcm(self.X[i, X_Q : X_Q + 4])
                self.X[i, X_V : X_V + 3] = R.T @ self.wind_mean_ned_mps[i] + np.array(
                    [s.airspeed_mps, 0.0, 0.0]
                )
            self.A = np.zeros((n, N_ACTUATORS))
            self.U_cmd = np.zeros((n, N_ACTUATORS))
            self._work = np.zeros((n, 5, N_STATE))
        else:
            self.K = np.zeros((n, kinematic.STATE_SIZE))
            for i, s in enumerate(config.starts):
                self.K[i, kinematic.COL_NORTH_M : kinematic.COL_DOWN_M + 1] = s.p_ned_m
                self.K[i, kinematic.COL_YAW_RAD] = s.yaw_rad
                self.K[i, kinematic.COL_AIRSPEED_MPS] = s.airspeed_mps
            self.U_cmd = np.zeros((n, kinematic.COMMAND_SIZE))
            self.U_cmd[:, kinematic.CMD_AIRSPEED_MPS] = [s.airspeed_mps for s in config.starts]
        self.targets: list[TargetState] = [target_init(plan) for plan in config.targets]
        self._sensor_cache: dict[int, AirshipSensors] = {}
        self._sensor_blocks: tuple[int, np.ndarray] | None = None  # (frame, every airship's block)

    # --- commands -------------------------------------------------------------------------------
    def command(self, i: int, u: np.ndarray) -> None:
        """Set airship i's actuator command (6-DOF: the 10 actuators; kinematic: u, r, vd)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (self.U_cmd.shape[1],):
            raise ValueError(
                f"airship {i} command needs {self.U_cmd.shape[1]} values, got {u.shape}"
            )
        self.U_cmd[i] = u

    # --- stepping -------------------------------------------------------------------------------
    def step(self, n_steps: int = 1) -> None:
        """Advance n_steps physics steps (frames)."""
        if n_steps < 1:
            return
        if self.model is AirshipModel.SIX_DOF:
            self._step_6dof(n_steps)
        else:
            self._step_kinematic(n_steps)
        self._step_targets(n_steps)
        self.frame += n_steps
        self.t_s = self.frame * self.dt_s

    def _step_6dof(self, n_steps: int) -> None:
        c = self.config
        noise = self._rng.standard_normal((n_steps, self.n_airships, N_TURBULENCE_STATES))
        many = self.parallel and self.n_airships >= PARALLEL_MIN_AIRSHIPS
        driver = _advance_parallel if many else _advance_serial
        driver(
            self.X,
            self.A,
            self.U_cmd,
            self.wind_mean_ned_mps,
            self._turb,
            noise,
            self.wind_ned_mps,
            self.dt_s,
            n_steps,
            c.w20_mps,
            c.turbulence_v_min_mps,
            self.params,
            self._work,
        )

    def _step_kinematic(self, n_steps: int) -> None:
        # The kinematic model and the Dryden filters are both exact for any step with the command
        # and the wind held, so the frames between two command changes are taken as one step.
        c = self.config
        dt = n_steps * self.dt_s
        if c.w20_mps > 0.0:
            self.wind_ned_mps = self.wind_mean_ned_mps + self._kinematic_gusts(dt)
        self.K = kinematic.kinematic_step(
            self.K, self.U_cmd, self.wind_ned_mps, dt, c.kinematic_params
        )

    def _kinematic_gusts(self, dt_s: float) -> np.ndarray:
        noise = self._rng.standard_normal((self.n_airships, N_TURBULENCE_STATES))
        airspeed = self.K[:, kinematic.COL_AIRSPEED_MPS]
        height = np.maximum(-self.K[:, kinematic.COL_DOWN_M], 0.0)
        gust = dryden_step_many(
            self._turb,
            airspeed,
            height,
            dt_s,
            noise,
            self.config.w20_mps,
            self.config.turbulence_v_min_mps,
        )
        mean = self.wind_mean_ned_mps
        speed = np.hypot(mean[:, 0], mean[:, 1])
        yaw = self.K[:, kinematic.COL_YAW_RAD]
        along_wind = speed > MIN_MEAN_WIND_FOR_AXES_MPS  # the axes of _turbulence_axes
        safe = np.where(along_wind, speed, 1.0)
        c = np.where(along_wind, mean[:, 0] / safe, np.cos(yaw))
        s = np.where(along_wind, mean[:, 1] / safe, np.sin(yaw))
        return np.stack(
            [c * gust[:, 0] - s * gust[:, 1], s * gust[:, 0] + c * gust[:, 1], gust[:, 2]], axis=1
        )

    def _step_targets(self, n_steps: int) -> None:
        if not self.targets:
            return
        dt = n_steps * self.dt_s
        self.targets = [
            target_step(state, plan, dt, self._rng)
            for state, plan in zip(self.targets, self.config.targets, strict=True)
        ]

    # --- truth out ------------------------------------------------------------------------------
    def sensors(self, i: int) -> AirshipSensors:
        """Airship i's truth at the current frame (built once per frame and airship)."""
        cached = self._sensor_cache.get(i)
        if cached is not None and cached.frame == self.frame:
            return cached
        s = self._make_sensors(i)
        self._sensor_cache[i] = s
        return s

    def _make_sensors(self, i: int) -> AirshipSensors:
        if self.model is AirshipModel.SIX_DOF:
            # one read-only row per airship, worked out for all at the first request of a frame;
            # the message's fields are views of it (one allocation per frame, not seven per airship)
            blocks = self._sensor_blocks
            if blocks is None or blocks[0] != self.frame:
                rows = _sensor_blocks_6dof(self.X, self.wind_ned_mps, self.A)
                rows.setflags(write=False)
                blocks = self._sensor_blocks = (self.frame, rows)
            b = blocks[1][i]
            # frame, t_s, p_ned_m, v_ned_mps, q_wxyz, w_frd_radps, v_air_frd_mps, wind_ned_mps,
            # actuators (positional: a keyword call costs a quarter more, per airship and frame)
            return AirshipSensors(self.frame, self.t_s, b[0:3], b[3:6], b[6:10], b[10:13],
                                  b[13:16], b[16:19], b[19:29])  # fmt: skip
        k = self.K[i]
        yaw = float(k[kinematic.COL_YAW_RAD])
        u = float(k[kinematic.COL_AIRSPEED_MPS])
        vd = float(k[kinematic.COL_VD_AIR_MPS])
        v_air_ned = np.array([u * math.cos(yaw), u * math.sin(yaw), vd])
        q = euler_to_quat(0.0, 0.0, yaw)
        R = quat_to_dcm(q)
        return AirshipSensors(
            frame=self.frame,
            t_s=self.t_s,
            p_ned_m=_ro(k[kinematic.COL_NORTH_M : kinematic.COL_DOWN_M + 1]),
            v_ned_mps=_ro(v_air_ned + self.wind_ned_mps[i]),
            q_wxyz=_ro(q),
            w_frd_radps=_ro([0.0, 0.0, k[kinematic.COL_YAW_RATE_RADPS]]),
            v_air_frd_mps=_ro(R.T @ v_air_ned),
            wind_ned_mps=_ro(self.wind_ned_mps[i]),
            actuators=_ro(self.U_cmd[i]),
        )

    def positions_ned_m(self) -> np.ndarray:
        """(N, 3) positions, a copy."""
        if self.model is AirshipModel.SIX_DOF:
            return self.X[:, X_P : X_P + 3].copy()
        return self.K[:, kinematic.COL_NORTH_M : kinematic.COL_DOWN_M + 1].copy()


def _ro(values: Sequence[float] | np.ndarray) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a
