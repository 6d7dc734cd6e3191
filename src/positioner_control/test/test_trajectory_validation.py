"""Profiles by name and the check against the travel and motion limits before moving."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from positioner_control.errors import ControlError, TrajectoryError
from positioner_control.trajectory import (
    PAPER_METRICS,
    build_profile,
    experiment_presets,
    profile_names,
    profile_parameters,
    stage_rest_pose,
    validate_trajectory,
)
from positioner_description import ConfigError, coil_power, default_stage_path, load_stage

STAGE = load_stage()


def test_an_unknown_profile_is_rejected_listing_the_known_ones() -> None:
    with pytest.raises(TrajectoryError, match='unknown profile .sinus.; known profiles: hold, '):
        build_profile('sinus', STAGE)
    assert set(profile_names()) == {
        'hold',
        'takeoff',
        'landing',
        'step',
        'ramp',
        'sine',
        'spiral',
        'lissajous',
        'waypoints',
    }


def test_an_unknown_parameter_is_rejected_listing_the_accepted_ones() -> None:
    with pytest.raises(TrajectoryError, match='no parameter amplitude; accepted: axis, ampl'):
        build_profile('sine', STAGE, amplitude=1e-3)
    assert 'amplitude_m' in profile_parameters('sine')


@pytest.mark.parametrize(
    ('name', 'params', 'message'),
    [
        ('sine', {'axis': 'w'}, 'sine axis: expected one of'),
        ('sine', {'frequency_hz': -1.0}, 'sine frequency_hz: must be positive'),
        ('sine', {'amplitude_m': 'big'}, 'amplitude_m: expected a number'),
        ('sine', {'amplitude_m': True}, 'amplitude_m: expected a number'),
        ('hold', {'pose': [0.0, 0.0]}, 'expected six numbers'),
        ('hold', {'pose': 'home'}, 'expected six numbers, "operating" or "rest"'),
        ('hold', {'duration_s': 0.0}, 'hold duration_s must be positive'),
        ('ramp', {}, 'ramp: needs end, or axis and distance_m'),
        ('ramp', {'end': 'rest', 'axis': 'z', 'distance_m': 1e-3}, 'not both'),
        ('ramp', {'end': 'rest', 'blend_s': 1.5}, r'blend_s must lie in \(0, duration_s / 2'),
        ('takeoff', {'duration_s': 'inf'}, 'takeoff duration_s: must be positive and finite'),
        ('waypoints', {}, 'needs file'),
    ],
)
def test_invalid_parameters_are_rejected_with_the_reason(
    name: str, params: dict[str, object], message: str
) -> None:
    with pytest.raises(TrajectoryError, match=message):
        build_profile(name, STAGE, **params)


def test_numbers_given_as_text_are_accepted() -> None:
    # YAML 1.1 reads 1e-3 (no dot) as a string
    trajectory = build_profile('sine', STAGE, amplitude_m='1e-3', frequency_hz='0.25')
    assert trajectory.sample(5.0).pose[1] - STAGE.operating_pose[1] == pytest.approx(1e-3)


@pytest.mark.parametrize(
    ('params', 'message'),
    [
        (
            {'amplitude_m': 1.6e-3},
            r'sine above the travel upper bound: y = 0\.0015\d* m at t = \d+\.\d{4} s '
            r'\(limit 0\.0015 m\)',
        ),
        (
            {'amplitude_m': 1.0e-3, 'frequency_hz': 2.0},
            r'sine exceeds the velocity limit: \|velocity y\| = 0\.0100\d* m/s at t = .* '
            r'\(limit 0\.01 m/s\)',
        ),
        (
            {'amplitude_m': 0.5e-3, 'frequency_hz': 3.0},
            r'sine exceeds the acceleration limit: \|acceleration y\| = 0\.1\d* m/s\^2 at t = ',
        ),
        (
            {'axis': 'psi', 'amplitude_m': 6e-3, 'frequency_hz': 0.1},
            r'above the travel upper bound: psi = 0\.00[5-6]\d* rad',
        ),
    ],
)
def test_a_sine_beyond_the_limits_is_rejected_naming_axis_time_and_value(
    params: dict[str, object], message: str
) -> None:
    trajectory = build_profile('sine', STAGE, axis=params.pop('axis', 'y'), **params)
    with pytest.raises(TrajectoryError, match=message):
        validate_trajectory(STAGE, trajectory, 1e-3, name='sine')


def test_a_step_below_the_rest_height_is_rejected() -> None:
    trajectory = build_profile('step', STAGE, start='rest', axis='z', distance_m=-1e-4)
    # the first sample below z = 0 is 1 ms into the move (delay 0.5 s)
    message = r'step below the travel lower bound: z = -\d.*e-12 m at t = 0\.5010 s \(limit 0 m\)'
    with pytest.raises(TrajectoryError, match=message):
        validate_trajectory(STAGE, trajectory, 1e-3, name='step')


def test_the_validation_time_is_the_first_violation() -> None:
    trajectory = build_profile(
        'step', STAGE, axis='x', distance_m=2e-3, delay_s=1.0, transition_s=1.0
    )
    with pytest.raises(TrajectoryError, match='at t = 1.6') as error:
        validate_trajectory(STAGE, trajectory, 1e-3)
    # x = 2 mm * s(u) passes 1.5 mm at s(u) = 0.75, u = 0.6114
    assert 'x = 0.0015' in str(error.value)


def test_trajectory_errors_are_control_errors() -> None:
    assert issubclass(TrajectoryError, ControlError)


def test_an_endless_hold_is_checked_over_the_horizon() -> None:
    report = validate_trajectory(STAGE, build_profile('hold', STAGE), 0.01, horizon_s=2.0)
    assert report.checked_s == 2.0 and report.samples == 201
    assert np.array_equal(report.pose_max, STAGE.operating_pose)


@pytest.mark.parametrize('name', ['z_ramp', 'y_sine', 'spiral'])
def test_the_paper_presets_stay_inside_the_travel_and_the_limits(name: str) -> None:
    preset = experiment_presets()[name]
    trajectory = preset.factory(STAGE)
    assert trajectory.duration_s == pytest.approx(preset.duration_s)
    report = validate_trajectory(STAGE, trajectory, 1e-3, name=name)
    assert np.all(report.pose_min >= STAGE.travel_lower)
    assert np.all(report.pose_max <= STAGE.travel_upper)
    assert np.array_equal(trajectory.sample(0.0).pose, stage_rest_pose(STAGE))
    assert preset.paper_metrics == PAPER_METRICS[name]
    start, end = preset.metric_window_s
    assert 0.0 <= start < end <= preset.duration_s


def test_the_y_sine_preset_swings_two_millimetres_peak_to_peak_at_a_quarter_hertz() -> None:
    preset = experiment_presets()['y_sine']
    trajectory = preset.factory(STAGE)
    start, end = preset.metric_window_s
    y = trajectory.sample_many(np.arange(start, end, 1e-3)).pose[:, 1]
    assert y.max() - y.min() == pytest.approx(2e-3, rel=1e-6)
    crossings = np.count_nonzero(np.diff(np.sign(y)) > 0)
    assert crossings == 3  # 3 periods in 12 s: 0.25 Hz


def test_the_z_ramp_preset_holds_the_operating_pose_in_its_metric_window() -> None:
    preset = experiment_presets()['z_ramp']
    trajectory = preset.factory(STAGE)
    window = trajectory.sample_many(np.linspace(*preset.metric_window_s, 100))
    assert np.allclose(window.pose, STAGE.operating_pose, atol=1e-15)


def test_the_hover_power_figure_matches_the_description() -> None:
    currents = np.zeros(8)
    currents[4:] = STAGE.vertical_hover_current_a
    assert coil_power(STAGE, currents) == pytest.approx(
        PAPER_METRICS['z_ramp']['hover_power_w'], abs=5e-5
    )


def test_motion_limits_come_from_the_description() -> None:
    limits = STAGE.motion_limits
    assert limits.max_velocity.shape == (6,) and limits.max_acceleration.shape == (6,)
    assert np.all(limits.max_velocity > 0.0) and np.all(limits.max_acceleration > 0.0)


@pytest.mark.parametrize(
    ('key', 'values', 'message'),
    [
        ('max_acceleration', [2.0, 0.1, 0.1, 5.0, 5.0, 5.0], 'more than the coils can give'),
        ('max_acceleration', [0.1, 0.1, 0.1, 5.0, 5.0, 200.0], 'more than the coils can give'),
        ('max_velocity', [0.01, 0.0, 0.01, 0.05, 0.05, 0.05], 'must be positive'),
        ('max_velocity', [0.01, 0.01], 'expected shape'),
    ],
)
def test_motion_limits_the_coils_cannot_deliver_are_rejected(
    tmp_path: Path, key: str, values: list[float], message: str
) -> None:
    raw = yaml.safe_load(default_stage_path().read_text())
    raw['motion_limits'][key] = values
    path = tmp_path / 'stage.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=message):
        load_stage(path)
