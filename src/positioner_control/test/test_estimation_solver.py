"""Sensor model and pose solver: forward model agreement, exact round trip over the travel."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from positioner_control.errors import EstimationError
from positioner_control.estimation import (
    PoseSolver,
    SensorModel,
    linear_pose,
    raw_poses,
    solve_pose,
)
from positioner_description import (
    load_stage,
    rotation_matrix,
    sensor_jacobian,
    sensor_readings,
)

STAGE = load_stage()


def _travel_grid(points_per_axis: int) -> list[np.ndarray]:
    """Poses on a grid over the whole travel, all 64 corners included."""
    axes = [
        np.linspace(lo, hi, points_per_axis)
        for lo, hi in zip(STAGE.travel_lower, STAGE.travel_upper, strict=True)
    ]
    return [np.array(p) for p in itertools.product(*axes)]


def _random_poses(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(STAGE.travel_lower, STAGE.travel_upper, (count, 6))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_sensor_model_reproduces_the_description_forward_model(seed: int) -> None:
    model = SensorModel(STAGE)
    for pose in _random_poses(50, seed):
        assert np.max(np.abs(model.readings(pose) - sensor_readings(STAGE, pose))) < 1e-15
        readings, _ = model.readings_and_jacobian(pose)
        assert np.max(np.abs(readings - sensor_readings(STAGE, pose))) < 1e-15


@pytest.mark.parametrize('seed', [0, 1])
def test_analytic_jacobian_matches_central_differences(seed: int) -> None:
    model = SensorModel(STAGE)
    for pose in _random_poses(30, seed):
        _, jacobian = model.readings_and_jacobian(pose)
        assert np.max(np.abs(jacobian - sensor_jacobian(STAGE, pose))) < 1e-8


def test_sensor_model_rotation_follows_the_description_convention() -> None:
    from positioner_control.estimation.sensor_model import body_rotation

    for pose in _random_poses(20, 3):
        assert np.allclose(body_rotation(pose[3:]), rotation_matrix(pose[3:]), atol=1e-15)


@pytest.mark.parametrize('points_per_axis', [2, 3])
def test_round_trip_pose_to_readings_to_pose_is_exact_over_the_whole_travel(
    points_per_axis: int,
) -> None:
    worst_translation = worst_rotation = 0.0
    for pose in _travel_grid(points_per_axis):
        solved, residual, iterations = solve_pose(STAGE, sensor_readings(STAGE, pose))
        worst_translation = max(worst_translation, float(np.max(np.abs(solved[:3] - pose[:3]))))
        worst_rotation = max(worst_rotation, float(np.max(np.abs(solved[3:] - pose[3:]))))
        assert residual < 1e-12
        assert iterations <= 8
    assert worst_translation < 1e-9  # < 1 nm
    assert worst_rotation < 1e-9  # < 1 nrad


def test_linear_solution_is_exact_at_the_operating_point_but_not_at_the_corners() -> None:
    at_operating = linear_pose(STAGE, sensor_readings(STAGE, STAGE.operating_pose))
    assert np.max(np.abs(at_operating - STAGE.operating_pose)) < 1e-15
    corner = np.array(STAGE.travel_upper)
    linear_error = np.abs(linear_pose(STAGE, sensor_readings(STAGE, corner)) - corner)
    assert np.max(linear_error[:3]) > 1e-6  # micrometres off: the refinement is needed


def test_warm_start_from_a_nearby_pose_needs_fewer_steps_than_a_cold_start() -> None:
    pose = np.array(STAGE.travel_upper)
    readings = sensor_readings(STAGE, pose)
    _, _, cold = solve_pose(STAGE, readings)
    _, _, warm = solve_pose(STAGE, readings, initial_pose=pose + 2e-6)
    assert warm < cold


@pytest.mark.parametrize('seed', [0, 1])
def test_any_finite_readings_fit_with_zero_residual_because_the_system_is_square(
    seed: int,
) -> None:
    # Inconsistent readings (one sensor off by 30 um) still fit exactly: the residual cannot
    # detect a bad reading; the estimator's innovation gate has to.
    rng = np.random.default_rng(seed)
    readings = sensor_readings(STAGE, STAGE.operating_pose)
    readings[rng.integers(6)] += 30e-6
    _, residual, _ = solve_pose(STAGE, readings)
    assert residual < 1e-12


@pytest.mark.parametrize(
    'distance',
    [[0.01] * 5, [0.01] * 7, [0.01] * 5 + [float('nan')], [0.01] * 5 + [float('inf')], 'abc'],
)
def test_solve_pose_rejects_anything_but_six_finite_readings(distance: object) -> None:
    with pytest.raises(EstimationError):
        solve_pose(STAGE, distance)  # type: ignore[arg-type]


def test_solver_refreshes_a_stale_jacobian_and_still_converges() -> None:
    solver = PoseSolver(STAGE, tolerance_m=1e-12, linearization_pose=np.zeros(6))
    pose = np.array(STAGE.travel_upper)
    fit = solver.solve(sensor_readings(STAGE, pose), np.array(STAGE.travel_lower))
    assert fit.converged
    assert np.max(np.abs(fit.pose - pose)) < 1e-9


@pytest.mark.parametrize(('seed', 'bad_row', 'code'), [(3, 5, 1), (4, 0, 3), (5, 19, 0)])
def test_raw_poses_solve_each_sample_alone_and_blank_the_ones_with_a_bad_sensor(
    seed: int, bad_row: int, code: int
) -> None:
    poses = _random_poses(20, seed)
    distance = np.array([sensor_readings(STAGE, p) for p in poses])
    status = np.zeros((20, 6), dtype=np.uint8)
    status[bad_row, 2] = code
    if code == 0:
        distance[bad_row, 4] = np.nan
    solved = raw_poses(STAGE, distance, status)
    reversed_order = raw_poses(STAGE, distance[::-1], status[::-1])[::-1]
    good = np.arange(20) != bad_row
    assert np.max(np.abs(solved[good] - poses[good])) < 1e-12
    assert np.all(np.isnan(solved[bad_row]))
    assert np.array_equal(solved[good], reversed_order[good])  # no history between samples
