"""Typed messages at the world's seam: what goes into an airship, and what comes out.

Frozen, slotted dataclasses with unit and frame in every field name. Arrays inside them are
read-only copies, so a message can be handed across threads or processes safely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim_bridge.noamay import N_ACTUATORS, U_ELEVATOR, U_RUDDER, U_THRUST, U_TILT

_FLOAT64 = np.dtype(np.float64)


def _frozen(values, size: int, name: str) -> np.ndarray:
    if type(values) is np.ndarray and values.dtype is _FLOAT64 and values.shape == (size,):
        a = values.copy()  # the common case, at a third of the cost (messages are built per step)
    else:
        a = np.array(values, dtype=float).reshape(-1)
        if a.shape != (size,):
            raise ValueError(f"{name} needs {size} values, got {a.shape[0]}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """Commanded actuator positions for one 6-DOF airship (the paper's input vector u)."""

    elevator_rad: float = 0.0  # positive: trailing edge down, nose-down moment
    rudder_rad: float = 0.0  # positive: trailing edge left, nose-left (negative yaw) moment
    # (4,) thrusters 1 front right, 2 rear left, 3 rear right, 4 front left
    thrust_n: np.ndarray = field(default_factory=lambda: np.zeros(4))
    tilt_rad: np.ndarray = field(default_factory=lambda: np.zeros(4))  # (4,) 0 forward, +pi/2 up

    def __post_init__(self) -> None:
        object.__setattr__(self, "thrust_n", _frozen(self.thrust_n, 4, "thrust_n"))
        object.__setattr__(self, "tilt_rad", _frozen(self.tilt_rad, 4, "tilt_rad"))

    def to_array(self) -> np.ndarray:
        u = np.empty(N_ACTUATORS)
        u[U_ELEVATOR] = self.elevator_rad
        u[U_RUDDER] = self.rudder_rad
        u[U_THRUST] = self.thrust_n
        u[U_TILT] = self.tilt_rad
        return u

    @classmethod
    def from_array(cls, u: np.ndarray) -> ActuatorCommand:
        return cls(float(u[U_ELEVATOR]), float(u[U_RUDDER]), u[U_THRUST], u[U_TILT])

    @classmethod
    def from_frozen_row(cls, row: np.ndarray) -> ActuatorCommand:
        """The command of a read-only float64 (10,) row in `to_array`'s order that nobody writes
        again: its slices become the arrays, with no copies (an inner loop makes one per step)."""
        if row.shape != (N_ACTUATORS,) or row.dtype is not _FLOAT64 or row.flags.writeable:
            raise ValueError("from_frozen_row needs a read-only float64 row of 10 actuators")
        command = object.__new__(cls)
        elevator, rudder = row[U_ELEVATOR : U_RUDDER + 1].tolist()
        setattr_ = object.__setattr__
        setattr_(command, "elevator_rad", elevator)
        setattr_(command, "rudder_rad", rudder)
        setattr_(command, "thrust_n", row[U_THRUST])
        setattr_(command, "tilt_rad", row[U_TILT])
        return command


@dataclass(frozen=True, slots=True)
class AirshipSensors:
    """One airship's truth after a world frame (an autopilot's sensors, noise-free for now)."""

    frame: int  # world frame counter
    t_s: float  # simulation time at the end of the frame
    p_ned_m: np.ndarray  # (3,) position of the CV, NED from home
    v_ned_mps: np.ndarray  # (3,) velocity over ground, NED
    q_wxyz: np.ndarray  # (4,) attitude, body FRD to NED
    w_frd_radps: np.ndarray  # (3,) body rates
    v_air_frd_mps: np.ndarray  # (3,) velocity relative to the air, body axes
    wind_ned_mps: np.ndarray  # (3,) wind at the airship (mean + turbulence)
    actuators: np.ndarray  # (10,) actual actuator positions, the order of ActuatorCommand.to_array

    # The properties take .tolist(): arithmetic on Python floats is several times quicker than on
    # numpy scalars, and gives the same numbers.
    @property
    def airspeed_mps(self) -> float:
        u, v, w = self.v_air_frd_mps.tolist()
        return math.sqrt(u * u + v * v + w * w)

    @property
    def sideslip_rad(self) -> float:
        u, v, w = self.v_air_frd_mps.tolist()
        speed = math.sqrt(u * u + v * v + w * w)
        return math.asin(v / speed) if speed > 1e-6 else 0.0

    @property
    def angle_of_attack_rad(self) -> float:
        u, _, w = self.v_air_frd_mps.tolist()
        return math.atan2(w, u) if abs(u) + abs(w) > 1e-6 else 0.0
