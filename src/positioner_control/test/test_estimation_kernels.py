"""Compiled estimator kernels: same numbers as the description's model and the numpy reference.

The kernel path (:class:`PoseEstimator`) is held to the numpy oracle
:class:`PoseEstimatorOracle` on whole sample sequences (noisy sine, travel grid, flagged
sensors, jumps, garbage), and the same kernels run interpreted (``NUMBA_DISABLE_JIT=1``, in a
subprocess) must give the compiled results.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import positioner_control
import positioner_description
from positioner_control.estimation import (
    Estimate,
    PoseEstimator,
    SensorModel,
    pose_update,
    warm_up,
)
from positioner_control.estimation.pose_update import (
    geometry_table,
    invert,
    readings,
    readings_and_jacobian,
)
from positioner_control.reference import PoseEstimatorOracle
from positioner_description import SensorStatus, load_stage, sensor_jacobian, sensor_readings
from positioner_runtime.jit import HAVE_NUMBA, run_interpreted

STAGE = load_stage()
DT_S = 1e-3
TOLERANCE = 1e-12  # m, rad: new path vs reference


def _random_poses(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(STAGE.travel_lower, STAGE.travel_upper, (count, 6))


def _travel_grid(points_per_axis: int) -> list[np.ndarray]:
    axes = [
        np.linspace(lo, hi, points_per_axis)
        for lo, hi in zip(STAGE.travel_lower, STAGE.travel_upper, strict=True)
    ]
    return [np.array(p) for p in itertools.product(*axes)]


def _poses_to_check() -> list[np.ndarray]:
    return [*_random_poses(100, 0), *_travel_grid(3)]


def test_kernel_readings_and_jacobian_reproduce_the_description_model() -> None:
    geo, rot = geometry_table(STAGE), np.empty((4, 3, 3))
    out, both, jacobian = np.empty(6), np.empty(6), np.empty((6, 6))
    reference = SensorModel(STAGE)
    for pose in _poses_to_check():
        readings(pose, geo, rot, out)
        readings_and_jacobian(pose, geo, rot, both, jacobian)
        expected = sensor_readings(STAGE, pose)
        assert np.max(np.abs(out - expected)) < 1e-15
        assert np.max(np.abs(both - expected)) < 1e-15
        _, analytic = reference.readings_and_jacobian(pose)
        assert np.max(np.abs(jacobian - analytic)) < 1e-13
    for pose in _random_poses(10, 1):
        readings_and_jacobian(pose, geo, rot, both, jacobian)
        assert np.max(np.abs(jacobian - sensor_jacobian(STAGE, pose))) < 1e-8


def test_kernel_inverse_matches_numpy_and_refuses_a_singular_matrix() -> None:
    rng = np.random.default_rng(3)
    inverse = np.empty((6, 6))
    for _ in range(20):
        matrix = rng.normal(size=(6, 6))
        invert(matrix, inverse)
        assert np.max(np.abs(inverse @ matrix - np.eye(6))) < 1e-12
        assert np.allclose(inverse, np.linalg.inv(matrix), rtol=1e-10, atol=1e-12)
    with pytest.raises(ZeroDivisionError):
        invert(np.zeros((6, 6)), inverse)


def _noisy(clean: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    noisy = clean + rng.normal(0.0, STAGE.sensor_noise_rms_m, 6)
    return np.round(noisy / STAGE.sensor_resolution_m) * STAGE.sensor_resolution_m


def _scenario(seed: int) -> Iterator[tuple[np.ndarray, np.ndarray, float]]:
    """A sample sequence touching every branch: noisy motion over the travel grid, flagged
    sensors, garbage values, single jumps, a lasting step, lost samples, repeated stamps."""
    rng = np.random.default_rng(seed)
    choices = np.array([0.01, np.nan, np.inf, -np.inf, 0.0, 1e9, -0.01])
    grid = _travel_grid(2)
    time_s, k = 0.0, 0
    start = np.array(STAGE.operating_pose)
    for corner in (grid[i] for i in rng.permutation(len(grid))[:8]):
        for step in range(400):
            k += 1
            time_s += DT_S * (3 if k % 97 == 0 else 0 if k % 89 == 0 else 1)
            pose = start + (corner - start) * 0.5 * (
                1.0 - math.cos(math.pi * min(1.0, step / 300))
            )
            distance = _noisy(sensor_readings(STAGE, pose), rng)
            status = np.zeros(6, dtype=np.uint8)
            if 60 <= step < 70:
                status[rng.integers(6)] = SensorStatus.DROPOUT
            elif step == 80:
                distance[rng.integers(6)] += 200e-6
            elif 310 <= step < 340 and seed % 2:
                distance += 0.4e-3  # a lasting step: coast, then re-acquire
            elif step > 380:
                garbage = rng.random(6) < 0.2
                distance[garbage] = rng.choice(choices, int(garbage.sum()))
                status = np.where(rng.random(6) < 0.1, rng.integers(0, 9, 6), 0).astype(np.uint8)
            yield distance, status, time_s
        start = corner


def _differences(new: Estimate, ref: Estimate) -> float:
    assert new.valid == ref.valid and new.accepted == ref.accepted
    assert new.iterations == ref.iterations
    assert np.array_equal(new.sensor_status, ref.sensor_status)
    assert new.time_s == ref.time_s
    return max(
        float(np.max(np.abs(new.pose - ref.pose))),
        float(np.max(np.abs(new.measured_pose - ref.measured_pose))),
        float(np.max(np.abs(new.velocity - ref.velocity))) * DT_S,
        float(np.max(np.abs(new.acceleration - ref.acceleration))) * DT_S * DT_S,
        abs(new.fit_residual_m - ref.fit_residual_m),
    )


@pytest.mark.parametrize('seed', [0, 1, 2, 3])
def test_compiled_estimator_gives_the_numpy_reference_results_sample_for_sample(
    seed: int,
) -> None:
    new, ref = PoseEstimator(STAGE), PoseEstimatorOracle(STAGE)
    worst, accepted, relinearized = 0.0, 0, 0
    for distance, status, time_s in _scenario(seed):
        a, b = new.update(distance, status, time_s), ref.update(distance, status, time_s)
        worst = max(worst, _differences(a, b))
        accepted += a.accepted
        relinearized += a.iterations >= 2
    assert worst <= TOLERANCE, worst
    # the scenario went through both paths (3200 samples: ~2600-3000 accepted, ~600-1200
    # needing a second Gauss-Newton step)
    assert 2000 < accepted < 3100 and relinearized > 300
    np.testing.assert_allclose(new.filter_gain, ref.filter_gain, rtol=0, atol=0)


def test_reset_to_a_pose_and_list_inputs_agree_with_the_reference() -> None:
    new, ref = PoseEstimator(STAGE), PoseEstimatorOracle(STAGE)
    pose = np.array(STAGE.operating_pose) + 1e-4
    new.reset(pose)
    ref.reset(pose)
    worst = 0.0
    for k in range(50):
        distance = sensor_readings(STAGE, pose + 1e-6 * k).tolist()
        status = [0, 0, 0, 0, 0, 3 if k % 7 == 0 else 0]
        worst = max(
            worst, _differences(new.update(distance, status, k), ref.update(distance, status, k))
        )
    assert worst <= TOLERANCE


def test_warm_up_compiles_the_update_for_every_argument_type_callers_pass() -> None:
    assert HAVE_NUMBA, 'numba is required (ros2_ws/requirements-python.txt)'
    warm_up(STAGE)
    compiled = pose_update.pose_update_step.signatures
    signatures = {tuple(str(t) for t in sig[:2]) for sig in compiled}
    for distance in ('array(float64, 1d, C)', 'readonly array(float64, 1d, C)'):
        for status in ('uint8', 'int64'):
            for writable in ('', 'readonly '):
                signature = (distance, f'{writable}array({status}, 1d, C)')
                assert signature in signatures, sorted(signatures)


_INTERPRETED = """
import json, sys
import numpy as np
from numba.core import config
sys.path.insert(0, sys.argv[1])
from test_estimation_kernels import STAGE, _scenario
from positioner_control.estimation import PoseEstimator
estimator = PoseEstimator(STAGE)
rows = []
for k, (distance, status, time_s) in enumerate(_scenario(1)):
    if k >= 400:
        break
    e = estimator.update(distance, status, time_s)
    rows.append([*e.pose, *e.velocity, *e.measured_pose, e.fit_residual_m, e.valid, e.accepted,
                 e.iterations, *e.sensor_status.tolist()])
json.dump({'disabled': bool(config.DISABLE_JIT), 'rows': rows}, sys.stdout)
"""


def test_compiled_kernels_agree_with_the_interpreted_python() -> None:
    assert HAVE_NUMBA, 'numba is required (ros2_ws/requirements-python.txt)'
    out = run_interpreted(
        _INTERPRETED, (positioner_control, positioner_description), [str(Path(__file__).parent)]
    )
    interpreted = json.loads(out)
    assert interpreted['disabled']
    estimator = PoseEstimator(STAGE)
    compiled = []
    for k, (distance, status, time_s) in enumerate(_scenario(1)):
        if k >= 400:
            break
        e = estimator.update(distance, status, time_s)
        compiled.append(
            [*e.pose, *e.velocity, *e.measured_pose, e.fit_residual_m, e.valid, e.accepted]
            + [e.iterations, *e.sensor_status.tolist()]
        )
    compiled_rows, interpreted_rows = np.array(compiled), np.array(interpreted['rows'])
    assert compiled_rows.shape == interpreted_rows.shape == (400, 28)
    scale = np.r_[np.ones(6), np.full(6, DT_S), np.ones(6), 1.0, np.ones(9)]
    worst = np.max(np.abs(compiled_rows - interpreted_rows) * scale)
    assert worst <= TOLERANCE, worst
    assert math.isfinite(worst) and np.any(compiled_rows[:, 20] == 0)  # some samples coasted
