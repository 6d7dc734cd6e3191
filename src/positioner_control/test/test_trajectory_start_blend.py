"""Profiles start from the measured pose (pure): the start blend and its limits."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.trajectory import build_profile, experiment_presets, validate_trajectory
from positioner_control.trajectory.start_blend import MIN_BLEND_S, blend_duration_s, start_from
from positioner_description import Stage, load_stage

DT_S = 1e-3


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def _rest(stage: Stage) -> np.ndarray:
    pose = np.array(stage.operating_pose)
    pose[2] = stage.travel_lower[2]
    return pose


@pytest.mark.parametrize(
    ('profile', 'params'),
    [
        ('lissajous', {}),
        ('sine', {'axis': 'x'}),
        ('hold', {'duration_s': 3.0}),
        ('spiral', {}),
        ('step', {'axis': 'y', 'distance_m': 1e-3}),
    ],
)
def test_a_profile_starts_at_the_measured_pose_at_rest_and_blends_into_it_within_the_limits(
    stage: Stage, profile: str, params: dict[str, object]
) -> None:
    trajectory = build_profile(profile, stage, **params)
    measured = _rest(stage) + [3e-4, -2e-4, 0.0, 1e-3, 0.0, -2e-3]
    blended = start_from(stage, trajectory, measured, DT_S)
    first = blended.sample(0.0)
    assert np.array_equal(first.pose, measured)
    assert np.array_equal(first.velocity, np.zeros(6))
    assert np.array_equal(first.acceleration, np.zeros(6))
    validate_trajectory(stage, blended, DT_S)  # travel and motion limits hold throughout
    times = np.arange(blended.blend_s, trajectory.duration_s, 0.01)
    after, original = blended.sample_many(times), trajectory.sample_many(times)
    assert np.allclose(after.pose, original.pose, rtol=0.0, atol=1e-15)  # the profile itself
    assert blended.duration_s == max(trajectory.duration_s, blended.blend_s)


def test_the_lissajous_no_longer_steps_z_from_rest_to_the_operating_height(stage: Stage) -> None:
    trajectory = build_profile('lissajous', stage)
    assert trajectory.sample(0.0).pose[2] == stage.operating_pose[2]  # the profile's own start
    blended = start_from(stage, trajectory, _rest(stage), DT_S)
    z = blended.sample_many(np.arange(0.0, 2.0, DT_S)).pose[:, 2]
    assert z[0] == stage.travel_lower[2]
    assert np.max(np.abs(np.diff(z))) <= stage.motion_limits.max_velocity[2] * DT_S
    assert z[-1] == pytest.approx(stage.operating_pose[2], abs=1e-12)


@pytest.mark.parametrize(
    ('offset', 'expected_s'),
    [
        (np.zeros(6), MIN_BLEND_S),
        (np.array([0, 0, 2e-3, 0, 0, 0]), 1.875 * 2e-3 / 0.005),  # by z velocity: 0.75 s
        (np.array([1e-5, 0, 0, 0, 0, 0]), MIN_BLEND_S),
        (np.array([0, 0, 0, 0, 0, 0.02]), 1.875 * 0.02 / 0.025),  # by theta velocity: 1.5 s
    ],
)
def test_the_blend_is_the_shortest_within_half_the_motion_limits(
    stage: Stage, offset: np.ndarray, expected_s: float
) -> None:
    assert blend_duration_s(stage, offset) == pytest.approx(expected_s, rel=1e-12)


def test_a_measured_pose_outside_the_travel_starts_from_the_nearest_pose_inside(
    stage: Stage,
) -> None:
    measured = _rest(stage)
    measured[2] -= 3e-6  # a resting platen read a little below the travel's floor
    blended = start_from(stage, build_profile('hold', stage, duration_s=1.0), measured, DT_S)
    assert blended.sample(0.0).pose[2] == stage.travel_lower[2]


@pytest.mark.parametrize('preset', sorted(experiment_presets()))
def test_a_paper_experiment_started_from_its_own_first_pose_is_unchanged(
    stage: Stage, preset: str
) -> None:
    trajectory = experiment_presets()[preset].factory(stage)
    blended = start_from(stage, trajectory, trajectory.sample(0.0).pose, DT_S)
    times = np.arange(0.0, trajectory.duration_s, DT_S)
    assert np.array_equal(blended.sample_many(times).pose, trajectory.sample_many(times).pose)
