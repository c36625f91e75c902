"""Mean wind models: one contract over every WindModel, then each model's own behaviour."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from sim_bridge import wind
from sim_bridge.wind import ConstantWind, LogProfileWind, WindFromDirection, WindModel

# One instance of every implementation; test_every_implementation_is_covered keeps this complete.
MODELS = [
    ConstantWind(),
    ConstantWind((1.5, -2.0, 0.3)),
    WindFromDirection(speed_mps=5.0, from_deg=270.0),
    WindFromDirection(speed_mps=0.0, from_deg=0.0),
    LogProfileWind(speed_at_ref_mps=4.0, from_deg=45.0),
    LogProfileWind(speed_at_ref_mps=6.0, from_deg=200.0, ref_height_m=30.0, roughness_m=0.5),
]

POINTS_NED_M = np.array(
    [
        [0.0, 0.0, 0.0],  # home, on the ground
        [120.0, -40.0, -50.0],  # 50 m up
        [-3000.0, 2500.0, -300.0],
        [10.0, 10.0, 5.0],  # below ground: models must still return finite values
    ]
)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: repr(m))
def test_wind_model_contract(model):
    assert isinstance(model, WindModel)
    for p in POINTS_NED_M:
        for t_s in (0.0, 12.5, 3600.0):
            v = model.wind_ned(t_s, p)
            assert isinstance(v, np.ndarray)
            assert v.shape == (3,)
            assert v.dtype == np.float64
            assert np.all(np.isfinite(v))
            np.testing.assert_array_equal(v, model.wind_ned(t_s, p.copy()))  # deterministic
    # Vectorised over (N, 3) positions, row by row the same as the single-point call.
    v_many = model.wind_ned(1.0, POINTS_NED_M)
    assert v_many.shape == POINTS_NED_M.shape
    for p, v in zip(POINTS_NED_M, v_many, strict=True):
        np.testing.assert_array_equal(v, model.wind_ned(1.0, p))
    # The result is a fresh array: writing to it changes nothing for the next caller.
    v = model.wind_ned(0.0, POINTS_NED_M[1])
    v[:] = 99.0
    assert not np.any(model.wind_ned(0.0, POINTS_NED_M[1]) == 99.0)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: repr(m))
def test_wind_model_refuses_bad_positions(model):
    with pytest.raises(ValueError):
        model.wind_ned(0.0, np.zeros(2))


def test_every_implementation_is_covered():
    implementations = {
        cls
        for _, cls in inspect.getmembers(wind, inspect.isclass)
        if cls.__module__ == wind.__name__ and cls is not WindModel and hasattr(cls, "wind_ned")
    }
    assert implementations == {type(m) for m in MODELS}


def test_models_are_frozen():
    with pytest.raises(AttributeError):
        MODELS[2].speed_mps = 1.0  # type: ignore[misc]


def test_constant_wind_returns_its_mean():
    np.testing.assert_array_equal(
        ConstantWind((1.5, -2.0, 0.3)).wind_ned(7.0, np.array([5.0, 6.0, -7.0])), [1.5, -2.0, 0.3]
    )


@pytest.mark.parametrize(
    ("from_deg", "expected_ne"),
    [
        (270.0, (0.0, 1.0)),  # from the west: toward the east
        (90.0, (0.0, -1.0)),  # from the east: toward the west
        (0.0, (-1.0, 0.0)),  # from the north: toward the south
        (180.0, (1.0, 0.0)),  # from the south: toward the north
        (45.0, (-math.sqrt(0.5), -math.sqrt(0.5))),  # from the north-east: toward the south-west
        (-90.0, (0.0, 1.0)),  # same as 270
    ],
)
def test_from_direction_is_meteorological(from_deg, expected_ne):
    v = WindFromDirection(speed_mps=5.0, from_deg=from_deg).wind_ned(0.0, np.zeros(3))
    np.testing.assert_allclose(v, [5.0 * expected_ne[0], 5.0 * expected_ne[1], 0.0], atol=1e-12)


def test_log_profile_equals_reference_speed_at_reference_height():
    model = LogProfileWind(speed_at_ref_mps=4.0, from_deg=270.0)
    v = model.wind_ned(0.0, np.array([0.0, 0.0, -10.0]))
    np.testing.assert_allclose(v, [0.0, 4.0, 0.0], atol=1e-12)


def test_log_profile_hand_value():
    # u(100 m) = 4 ln(100 / 0.03) / ln(10 / 0.03) = 4 * 8.111728 / 5.809143
    #          = 32.446912 / 5.809143 = 5.585490 m/s
    model = LogProfileWind(speed_at_ref_mps=4.0, from_deg=180.0)
    v = model.wind_ned(0.0, np.array([0.0, 0.0, -100.0]))
    np.testing.assert_allclose(v, [5.585490, 0.0, 0.0], rtol=1e-6, atol=1e-12)


def test_log_profile_grows_monotonically_with_height():
    model = LogProfileWind(speed_at_ref_mps=4.0, from_deg=30.0)
    heights_m = np.geomspace(0.05, 2000.0, 200)
    p = np.zeros((heights_m.size, 3))
    p[:, 2] = -heights_m
    speed = np.linalg.norm(model.wind_ned(0.0, p), axis=1)
    assert np.all(np.diff(speed) > 0.0)


def test_log_profile_is_zero_at_and_below_roughness_height():
    model = LogProfileWind(speed_at_ref_mps=4.0, from_deg=30.0, roughness_m=0.1)
    for down_m in (-0.1, -0.05, 0.0, 3.0):
        np.testing.assert_array_equal(model.wind_ned(0.0, np.array([0.0, 0.0, down_m])), 0.0)


@pytest.mark.parametrize(
    "make",
    [
        lambda: WindFromDirection(speed_mps=-1.0, from_deg=0.0),
        lambda: WindFromDirection(speed_mps=math.nan, from_deg=0.0),
        lambda: LogProfileWind(speed_at_ref_mps=3.0, from_deg=0.0, roughness_m=0.0),
        lambda: LogProfileWind(speed_at_ref_mps=3.0, from_deg=0.0, ref_height_m=0.01),
        lambda: LogProfileWind(speed_at_ref_mps=-3.0, from_deg=0.0),
        lambda: ConstantWind((1.0, 2.0)),  # type: ignore[arg-type]
        lambda: ConstantWind((1.0, math.inf, 0.0)),
    ],
)
def test_invalid_parameters_are_refused(make):
    with pytest.raises(ValueError):
        make()
