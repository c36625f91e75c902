"""Frame and attitude conventions, once (see docs/conventions.md).

* Earth frame: NED (north, east, down), flat-earth tangent plane at the scenario's home.
* Body frame: FRD (forward, right, down), origin at the hull's centre of volume (CV).
* ``R_a2b`` maps a vector's components in frame a to its components in frame b:
  ``v_ned = R_frd2ned @ v_frd``.
* Quaternions are scalar-first, ``q_wxyz``, Hamilton product, and rotate body to earth:
  ``R_frd2ned = quat_to_dcm(q_wxyz)``.
* Euler angles are the aerospace 3-2-1 sequence (yaw psi, pitch theta, roll phi).
* Angles are wrapped to [-pi, pi).

Every function is a small pure function, compiled with numba so that the physics kernels can call
it, and callable from plain Python on numpy arrays.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.jit import njit

_jit = njit(cache=True, fastmath=False)


@_jit
def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@_jit
def quat_multiply(a_wxyz: np.ndarray, b_wxyz: np.ndarray) -> np.ndarray:
    """Hamilton product a * b."""
    aw, ax, ay, az = a_wxyz[0], a_wxyz[1], a_wxyz[2], a_wxyz[3]
    bw, bx, by, bz = b_wxyz[0], b_wxyz[1], b_wxyz[2], b_wxyz[3]
    out = np.empty(4)
    out[0] = aw * bw - ax * bx - ay * by - az * bz
    out[1] = aw * bx + ax * bw + ay * bz - az * by
    out[2] = aw * by - ax * bz + ay * bw + az * bx
    out[3] = aw * bz + ax * by - ay * bx + az * bw
    return out


@_jit
def quat_to_dcm(q_wxyz: np.ndarray) -> np.ndarray:
    """R_frd2ned from a unit quaternion (scalar first)."""
    w, x, y, z = q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@_jit
def euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """q_wxyz of the 3-2-1 (yaw, pitch, roll) rotation body -> NED."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q


@_jit
def quat_to_euler(q_wxyz: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians, 3-2-1, from q_wxyz; pitch clamped at +-pi/2."""
    w, x, y, z = q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    s = min(1.0, max(-1.0, s))
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


@_jit
def quat_normalise(q_wxyz: np.ndarray) -> np.ndarray:
    """The unit quaternion of q, with a non-negative scalar part (one sign per rotation)."""
    n = math.sqrt(q_wxyz[0] ** 2 + q_wxyz[1] ** 2 + q_wxyz[2] ** 2 + q_wxyz[3] ** 2)
    s = 1.0 / n if q_wxyz[0] >= 0.0 else -1.0 / n
    return q_wxyz * s


@_jit
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (numba-friendly, no allocation beyond the result)."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


def skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) @ b == a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
