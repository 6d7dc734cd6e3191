"""Steady-state constant-acceleration Kalman filter and the estimator's configuration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from positioner_control.errors import ConfigError
from positioner_control.estimation import EstimatorConfig, frequency_response, steady_state_gain
from positioner_control.estimation.kalman import (
    MEASUREMENT_ROW,
    PoseFilter,
    gain_periods,
    jerk_psd_for_bandwidth,
    periods_between,
    transition_matrix,
    white_jerk_covariance,
)

DT_S = 1e-3
SENSOR_VARIANCE = (2.0e-6) ** 2


def _iterated_riccati_gain(corner_hz: float, variance: float, steps: int = 20000) -> np.ndarray:
    """Gain of the time-varying Kalman filter after many steps (plain recursion, no scaling)."""
    transition = transition_matrix(DT_S)
    noise = white_jerk_covariance(DT_S, jerk_psd_for_bandwidth(corner_hz, variance, DT_S))
    covariance = np.diag([variance, 1e-6, 1e-2])
    gain = np.zeros(3)
    for _ in range(steps):
        prior = transition @ covariance @ transition.T + noise
        gain = prior[:, 0] / (prior[0, 0] + variance)
        covariance = prior - np.outer(gain, prior[0])
    return gain


@pytest.mark.parametrize('corner_hz', [5.0, 20.0, 50.0])
def test_steady_state_gain_is_the_limit_of_the_kalman_recursion(corner_hz: float) -> None:
    expected = _iterated_riccati_gain(corner_hz, SENSOR_VARIANCE)
    assert np.allclose(steady_state_gain(DT_S, SENSOR_VARIANCE, corner_hz), expected, rtol=1e-6)


@pytest.mark.parametrize('corner_hz', [5.0, 10.0, 20.0, 40.0])
def test_position_bandwidth_is_about_two_and_a_half_times_the_corner(corner_hz: float) -> None:
    gain = steady_state_gain(DT_S, SENSOR_VARIANCE, corner_hz)
    frequencies = np.linspace(0.5 * corner_hz, 5.0 * corner_hz, 4000)
    magnitude = np.array([abs(frequency_response(gain, DT_S, f)[0]) for f in frequencies])
    minus_3db = frequencies[np.argmax(magnitude < 1.0 / math.sqrt(2.0))]
    assert 2.3 * corner_hz < minus_3db < 2.9 * corner_hz


@pytest.mark.parametrize('corner_hz', [10.0, 20.0])
def test_filter_passes_slow_motion_with_unit_gain_and_microsecond_velocity_lag(
    corner_hz: float,
) -> None:
    gain = steady_state_gain(DT_S, SENSOR_VARIANCE, corner_hz)
    omega = 2.0 * math.pi * 0.25
    response = frequency_response(gain, DT_S, 0.25)
    velocity_ratio = response[1] / (1j * omega)
    assert abs(abs(response[0]) - 1.0) < 1e-4
    assert abs(abs(velocity_ratio) - 1.0) < 2e-3
    lag_s = -np.angle(velocity_ratio) / omega
    assert abs(lag_s) < 50e-6


def test_gain_does_not_depend_on_the_noise_scale_for_a_given_corner() -> None:
    # tuning by corner frequency: the gains are a property of the corner, not of r alone
    small = steady_state_gain(DT_S, (1e-7) ** 2, 20.0)
    large = steady_state_gain(DT_S, (1e-4) ** 2, 20.0)
    assert np.allclose(small, large, rtol=1e-9)


def test_default_config_is_valid_and_frozen() -> None:
    config = EstimatorConfig()
    assert config.filter_corner_hz == (20.0,) * 6
    with pytest.raises(AttributeError):
        config.dt_s = 2e-3  # type: ignore[misc]


@pytest.mark.parametrize(
    'overrides',
    [
        {'dt_s': 0.0},
        {'dt_s': float('nan')},
        {'filter_corner_hz': (20.0,) * 5},
        {'filter_corner_hz': (20.0,) * 5 + (-1.0,)},
        {'filter_corner_hz': (200.0,) * 6},
        {'innovation_gate_m': 0.0},
        {'invalid_after_s': -1.0},
        {'invalid_after_s': 1e-4},
        {'max_iterations': 0},
        {'max_iterations': 2.5},
        {'solver_tolerance_m': float('inf')},
        {'measurement_noise_rms_m': -1e-6},
        {'travel_margin_m': 0.0},
        {'relinearize_rotation_rad': -1.0},
    ],
)
def test_invalid_config_values_are_rejected_on_construction(overrides: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        EstimatorConfig(**overrides)  # type: ignore[arg-type]


def _spectral_radius(gain: np.ndarray, dt_s: float) -> float:
    closed_loop = (np.eye(3) - np.outer(gain, MEASUREMENT_ROW[0])) @ transition_matrix(dt_s)
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop))))


def test_a_correction_after_skipped_samples_uses_the_gain_of_the_longer_period() -> None:
    """One-period gain after an n-period prediction: spectral radius 0.957 at n = 2, > 1 from
    n = 4 (unstable); the gain of the n-period filter keeps the corner and stays stable."""
    periods = gain_periods(DT_S, EstimatorConfig().invalid_after_s)
    assert periods == 21
    std = np.full(6, 2.0e-6)
    pose_filter = PoseFilter(DT_S, std, np.full(6, 20.0), periods)
    assert pose_filter.gains.shape == (periods, 3, 6)
    np.testing.assert_array_equal(pose_filter.gain, pose_filter.gains[0])
    for n in range(1, periods + 1):
        expected = steady_state_gain(n * DT_S, SENSOR_VARIANCE, 20.0)
        np.testing.assert_allclose(pose_filter.gains[n - 1][:, 0], expected, rtol=1e-12)
        assert _spectral_radius(pose_filter.gains[n - 1][:, 0], n * DT_S) < 0.94
    assert _spectral_radius(pose_filter.gains[0][:, 0], 4 * DT_S) > 1.0


@pytest.mark.parametrize(
    ('elapsed_s', 'periods'),
    [(0.0, 1), (0.4e-3, 1), (1.0e-3, 1), (1.49e-3, 1), (1.51e-3, 2), (2.0e-3, 2), (1.0, 21)],
)
def test_elapsed_time_is_rounded_to_whole_periods_within_the_gain_table(
    elapsed_s: float, periods: int
) -> None:
    assert periods_between(elapsed_s, DT_S, 21) == periods
