"""Allocation-free 3-vector arithmetic on tuples, for the compiled physics kernels.

A 3-vector is a ``(x, y, z)`` tuple of floats; numba keeps such tuples in registers, where small numpy
arrays would each cost a heap allocation (measured: allocations made up three quarters of the cost of
a 6-DOF step before this module existed). Never use ``+`` on these tuples: that concatenates.
"""

from __future__ import annotations

from sim_bridge.jit import njit

Vec3 = tuple[float, float, float]

_jit = njit(cache=True, inline="always")


@_jit
def add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@_jit
def sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@_jit
def scale(s: float, a: Vec3) -> Vec3:
    return (s * a[0], s * a[1], s * a[2])


@_jit
def dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@_jit
def cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@_jit
def row(A, i: int) -> Vec3:
    """Row i of a 3-column array as a vector."""
    return (A[i, 0], A[i, 1], A[i, 2])


@_jit
def mat_vec(R, a: Vec3) -> Vec3:
    """R @ a for a 3x3 array R."""
    return (
        R[0, 0] * a[0] + R[0, 1] * a[1] + R[0, 2] * a[2],
        R[1, 0] * a[0] + R[1, 1] * a[1] + R[1, 2] * a[2],
        R[2, 0] * a[0] + R[2, 1] * a[1] + R[2, 2] * a[2],
    )


@_jit
def mat_t_vec(R, a: Vec3) -> Vec3:
    """R.T @ a for a 3x3 array R."""
    return (
        R[0, 0] * a[0] + R[1, 0] * a[1] + R[2, 0] * a[2],
        R[0, 1] * a[0] + R[1, 1] * a[1] + R[2, 1] * a[2],
        R[0, 2] * a[0] + R[1, 2] * a[1] + R[2, 2] * a[2],
    )
