"""Setpoint profiles: analytic derivatives, smooth starts and ends, the paper's shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory import (
    Hold,
    Move,
    SetpointSample,
    Trajectory,
    build_profile,
    chain,
    experiment_presets,
    stage_rest_pose,
)
from positioner_description import Stage, load_stage

STAGE = load_stage()

PROFILE_CASES = {
    'hold': {'duration_s': 3.0},
    'takeoff': {},
    'landing': {},
    'step': {'axis': 'x', 'distance_m': 0.4e-3},
    'ramp': {'axis': 'z', 'distance_m': 1.0e-3, 'duration_s': 3.0, 'blend_s': 0.5},
    'sine': {},
    'spiral': {},
    'lissajous': {},
}


def _all_trajectories(stage: Stage) -> dict[str, Trajectory]:
    built = {name: build_profile(name, stage, **params) for name, params in PROFILE_CASES.items()}
    built.update({f'preset {n}': p.factory(stage) for n, p in experiment_presets().items()})
    return built


TRAJECTORIES = _all_trajectories(STAGE)


@pytest.mark.parametrize('name', list(TRAJECTORIES))
def test_velocity_and_acceleration_are_the_derivatives_of_the_pose(name: str) -> None:
    trajectory = TRAJECTORIES[name]
    rng = np.random.default_rng(7)
    h = 1e-5
    times = rng.uniform(h, trajectory.duration_s - h, 2000)
    mid = trajectory.sample_many(times)
    ahead, behind = trajectory.sample_many(times + h), trajectory.sample_many(times - h)
    velocity_fd = (ahead.pose - behind.pose) / (2.0 * h)
    acceleration_fd = (ahead.velocity - behind.velocity) / (2.0 * h)
    v_scale = max(float(np.abs(mid.velocity).max()), 1e-12)
    a_scale = max(float(np.abs(mid.acceleration).max()), 1e-12)
    assert np.abs(velocity_fd - mid.velocity).max() <= 1e-6 * v_scale
    assert np.abs(acceleration_fd - mid.acceleration).max() <= 1e-6 * a_scale


@pytest.mark.parametrize('name', list(TRAJECTORIES))
def test_every_profile_starts_and_ends_at_rest(name: str) -> None:
    trajectory = TRAJECTORIES[name]
    for t_s in (0.0, trajectory.duration_s):
        sample = trajectory.sample(t_s)
        assert np.abs(sample.velocity).max() < 1e-15
        assert np.abs(sample.acceleration).max() < 1e-12


@pytest.mark.parametrize('name', list(TRAJECTORIES))
def test_times_outside_the_profile_hold_its_end_setpoints(name: str) -> None:
    trajectory = TRAJECTORIES[name]
    before, after = trajectory.sample_many([-1.0, trajectory.duration_s + 5.0])
    assert np.array_equal(before.pose, trajectory.sample(0.0).pose)
    assert np.array_equal(after.pose, trajectory.sample(trajectory.duration_s).pose)
    assert not before.velocity.any() and not after.acceleration.any()


@pytest.mark.parametrize('name', list(TRAJECTORIES))
def test_sample_and_sample_many_agree(name: str) -> None:
    trajectory = TRAJECTORIES[name]
    times = np.linspace(0.0, trajectory.duration_s, 37)
    series = trajectory.sample_many(times)
    for k in (0, 11, 36):
        single = trajectory.sample(float(times[k]))
        assert np.array_equal(single.pose, series.pose[k])
        assert np.array_equal(single.velocity, series.velocity[k])


def test_takeoff_lifts_from_rest_to_the_operating_pose() -> None:
    trajectory = build_profile('takeoff', STAGE, duration_s=2.0)
    assert np.array_equal(trajectory.sample(0.0).pose, stage_rest_pose(STAGE))
    assert np.allclose(trajectory.sample(2.0).pose, STAGE.operating_pose, atol=1e-15)
    assert trajectory.sample(1.0).pose[2] == pytest.approx(0.5 * STAGE.operating_pose[2])
    # minimum jerk: peak speed 1.875 h / T at mid-move
    assert trajectory.sample(1.0).velocity[2] == pytest.approx(1.875 * 2e-3 / 2.0)


def test_landing_returns_to_rest() -> None:
    trajectory = build_profile('landing', STAGE)
    assert np.allclose(trajectory.sample(trajectory.duration_s).pose, stage_rest_pose(STAGE))


def test_ramp_moves_at_constant_speed_between_its_blends() -> None:
    trajectory = build_profile(
        'ramp', STAGE, start='rest', end='operating', duration_s=2.0, blend_s=0.25
    )
    middle = trajectory.sample_many(np.linspace(0.3, 1.7, 50))
    speed = 2e-3 / (2.0 - 0.25)
    assert np.allclose(middle.velocity[:, 2], speed, rtol=1e-12)
    assert np.allclose(middle.acceleration, 0.0, atol=1e-15)


@pytest.mark.parametrize(('axis', 'index'), [('x', 0), ('y', 1), ('z', 2), ('theta', 5), (3, 3)])
def test_sine_reaches_its_amplitude_at_its_frequency_on_its_axis(axis: object, index: int) -> None:
    amplitude = 4e-3 if index >= 3 else 0.8e-3
    trajectory = build_profile(
        'sine', STAGE, axis=axis, amplitude_m=amplitude, frequency_hz=0.5, cycles=2, fade_s=1.0
    )
    assert trajectory.duration_s == pytest.approx(6.0)
    # full amplitude from 1 s to 5 s: a peak at t = 1.5 s (sin(2 pi 0.5 1.5) = -1)
    at_peak = trajectory.sample(1.5)
    assert at_peak.pose[index] - STAGE.operating_pose[index] == pytest.approx(-amplitude)
    others = np.delete(at_peak.pose - STAGE.operating_pose, index)
    assert not others.any()
    assert trajectory.sample(2.5).pose[index] - STAGE.operating_pose[index] == pytest.approx(
        amplitude
    )


def test_spiral_grows_to_its_final_amplitude_at_a_tenth_of_a_hertz() -> None:
    trajectory = build_profile(
        'spiral',
        STAGE,
        frequency_hz=0.1,
        final_amplitude_m=0.5e-3,
        turns=3,
        z_rise_m=1e-3,
        brake_s=2.0,
    )
    assert trajectory.duration_s == pytest.approx(32.0)
    center = STAGE.operating_pose
    times = np.arange(0.0, 30.0, 1e-3)
    pose = trajectory.sample_many(times).pose
    radius = np.hypot(pose[:, 0] - center[0], pose[:, 1] - center[1])
    assert radius[0] == 0.0 and radius.max() == pytest.approx(0.5e-3, rel=1e-6)
    assert np.all(np.diff(radius) >= -1e-15)  # the radius only grows
    angle = np.unwrap(np.arctan2(pose[:, 1] - center[1], pose[:, 0] - center[0])[1:])
    turns = (angle[-1] - angle[0]) / (2.0 * math.pi)
    assert turns == pytest.approx(3.0, abs=1e-3)  # 3 turns in 30 s: 0.1 Hz
    assert pose[0, 2] == pytest.approx(center[2] - 0.5e-3)
    assert trajectory.sample(30.0).pose[2] == pytest.approx(center[2] + 0.5e-3)


def test_lissajous_traces_its_two_frequencies() -> None:
    trajectory = build_profile(
        'lissajous',
        STAGE,
        frequency_x_hz=0.2,
        frequency_y_hz=0.4,
        phase_rad=0.0,
        cycles=1,
        fade_s=2.0,
    )
    full = trajectory.sample_many(np.linspace(2.0, 7.0, 5001)).pose - STAGE.operating_pose
    spectrum_x = np.abs(np.fft.rfft(full[:-1, 0]))
    spectrum_y = np.abs(np.fft.rfft(full[:-1, 1]))
    assert int(np.argmax(spectrum_x)) == 1 and int(np.argmax(spectrum_y)) == 2


def test_a_chain_with_a_jump_is_rejected_naming_the_axis() -> None:
    start = STAGE.operating_pose
    moved = start + np.array([0.0, 1e-4, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(TrajectoryError, match='pose of y jumps by 1.000e-04'):
        chain(Hold(start, 1.0), Move(moved, start, 1.0))


def test_only_the_last_segment_of_a_chain_may_be_endless() -> None:
    with pytest.raises(TrajectoryError, match='only the last segment'):
        chain(Hold(STAGE.operating_pose), Hold(STAGE.operating_pose, 1.0))


@pytest.mark.parametrize('field', ['pose', 'velocity', 'acceleration'])
def test_setpoint_samples_must_have_six_finite_values(field: str) -> None:
    values = {'pose': np.zeros(6), 'velocity': np.zeros(6), 'acceleration': np.zeros(6)}
    values[field] = np.zeros(5)
    with pytest.raises(TrajectoryError, match=f'SetpointSample.{field}'):
        SetpointSample(**values)
    values[field] = np.array([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])
    with pytest.raises(TrajectoryError, match='finite'):
        SetpointSample(**values)


def test_setpoint_samples_are_read_only_copies() -> None:
    pose = np.ones(6)
    sample = SetpointSample.at_rest(pose)
    pose[0] = 5.0
    assert sample.pose[0] == 1.0
    with pytest.raises(ValueError, match='read-only'):
        sample.pose[0] = 2.0


@pytest.mark.parametrize('t_s', [0.0, 0.3, 1.7])
def test_the_steady_sine_is_the_analytic_wave_and_its_rates_on_one_axis(t_s: float) -> None:
    from positioner_control.trajectory import steady_sine

    center = np.array([1e-4, 2e-4, 2e-3, 0.0, 0.0, 0.0])
    out = steady_sine(center, 1, 1e-3, 0.25, t_s)
    omega = 2.0 * np.pi * 0.25
    expected = center.copy()
    expected[1] += 1e-3 * np.sin(omega * t_s)
    np.testing.assert_allclose(out.pose, expected, rtol=0, atol=1e-15)
    assert out.velocity[1] == pytest.approx(1e-3 * omega * np.cos(omega * t_s), abs=1e-15)
    assert out.acceleration[1] == pytest.approx(-1e-3 * omega**2 * np.sin(omega * t_s), abs=1e-15)
    assert not np.any(np.delete(out.velocity, 1)) and not np.any(np.delete(out.acceleration, 1))
