"""Frame conventions: hand cases for each rotation, and round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge.frames import (
    euler_to_quat,
    quat_multiply,
    quat_normalise,
    quat_to_dcm,
    quat_to_euler,
    wrap_pi,
)


def test_yaw_90_points_the_nose_east():
    R = quat_to_dcm(euler_to_quat(0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


def test_positive_pitch_raises_the_nose():
    R = quat_to_dcm(euler_to_quat(0.0, 0.3, 0.0))
    assert (R @ [1.0, 0.0, 0.0])[2] == pytest.approx(-math.sin(0.3))  # nose up is negative down


def test_positive_roll_puts_the_right_side_down():
    R = quat_to_dcm(euler_to_quat(0.3, 0.0, 0.0))
    assert (R @ [0.0, 1.0, 0.0])[2] == pytest.approx(math.sin(0.3))


@pytest.mark.parametrize("angles", [(0.1, -0.2, 0.3), (-1.0, 1.2, -3.0), (0.0, 0.0, 3.1)])
def test_euler_quaternion_round_trip_and_orthonormal_dcm(angles):
    q = euler_to_quat(*angles)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(quat_to_euler(q), angles, atol=1e-12)
    R = quat_to_dcm(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_quaternion_product_composes_rotations():
    a, b = euler_to_quat(0.1, 0.2, 0.3), euler_to_quat(-0.4, 0.1, 1.0)
    np.testing.assert_allclose(
        quat_to_dcm(quat_multiply(a, b)), quat_to_dcm(a) @ quat_to_dcm(b), atol=1e-14
    )


def test_normalise_keeps_the_scalar_part_non_negative():
    q = quat_normalise(np.array([-2.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(q, [1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("angle", "wrapped"), [(math.pi, -math.pi), (3 * math.pi / 2, -math.pi / 2), (-0.5, -0.5)]
)
def test_wrap_pi(angle, wrapped):
    assert wrap_pi(angle) == pytest.approx(wrapped)
