"""Errors of the estimator and controllers: one base class; configuration and input errors
are ValueErrors naming the key."""

from __future__ import annotations

import inspect

import pytest

import positioner_control.errors as errors
from positioner_control.control.config import ControllerConfig
from positioner_control.errors import (
    ConfigError,
    ControlError,
    EstimationError,
    TrajectoryError,
)
from positioner_control.estimation.config import EstimatorConfig

ERROR_CLASSES = [
    cls
    for _, cls in inspect.getmembers(errors, inspect.isclass)
    if issubclass(cls, BaseException) and cls.__module__ == errors.__name__
]


@pytest.mark.parametrize('cls', ERROR_CLASSES, ids=lambda cls: cls.__name__)
def test_every_control_error_derives_from_control_error(cls: type) -> None:
    assert issubclass(cls, ControlError)


@pytest.mark.parametrize(
    'cls', [ConfigError, EstimationError, TrajectoryError], ids=lambda cls: cls.__name__
)
def test_a_control_config_or_input_error_is_a_value_error(cls: type) -> None:
    assert issubclass(cls, ValueError)


def test_an_unknown_controller_gain_names_the_gain() -> None:
    with pytest.raises(ConfigError) as caught:
        ControllerConfig().replaced(kp_gain=1.0)
    assert str(caught.value) == 'kp_gain: unknown controller gain'


def test_a_bad_estimator_setting_names_the_key_and_the_reason() -> None:
    with pytest.raises(ConfigError) as caught:
        EstimatorConfig(dt_s=-1.0)
    assert str(caught.value).startswith('dt_s: must be a positive finite number'), caught.value
