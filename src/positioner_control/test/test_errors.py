"""Errors of the estimator and controllers: one base class; configuration and input errors
are ValueErrors naming the key."""

from __future__ import annotations

import pytest

from positioner_control.control.config import ControllerConfig
from positioner_control.errors import (
    ConfigError,
)
from positioner_control.estimation.config import EstimatorConfig


def test_an_unknown_controller_gain_names_the_gain() -> None:
    with pytest.raises(ConfigError) as caught:
        ControllerConfig().replaced(kp_gain=1.0)
    assert str(caught.value) == 'kp_gain: unknown controller gain'


def test_a_bad_estimator_setting_names_the_key_and_the_reason() -> None:
    with pytest.raises(ConfigError) as caught:
        EstimatorConfig(dt_s=-1.0)
    assert str(caught.value).startswith('dt_s: must be a positive finite number'), caught.value
