"""PoseEstimator: noise and lag at the paper's 0.25 Hz y sine, flagged sensors, jumps, NaN."""

from __future__ import annotations

import math

import numpy as np
import pytest

from positioner_control.errors import EstimationError
from positioner_control.estimation import EstimatorConfig, PoseEstimator
from positioner_description import SensorStatus, load_stage, sensor_readings

STAGE = load_stage()
DT_S = 1e-3
ALL_OK = np.zeros(6, dtype=np.uint8)
SINE_AMPLITUDE_M = 2e-3  # paper sec. 5.2 (beyond the description's +-1.5 mm y travel!)
SINE_HZ = 0.25


def _sine_pose(time_s: float) -> np.ndarray:
    pose = np.array(STAGE.operating_pose, dtype=np.float64)
    pose[1] = SINE_AMPLITUDE_M * math.sin(2.0 * math.pi * SINE_HZ * time_s)
    return pose


def _sine_velocity_y(time_s: float) -> float:
    omega = 2.0 * math.pi * SINE_HZ
    return SINE_AMPLITUDE_M * omega * math.cos(omega * time_s)


def _noisy(readings: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The description's sensor noise: Gaussian RMS plus rounding to the resolution."""
    noisy = readings + rng.normal(0.0, STAGE.sensor_noise_rms_m, readings.shape)
    return np.round(noisy / STAGE.sensor_resolution_m) * STAGE.sensor_resolution_m


def _run_sine(seconds: float, seed: int) -> tuple[np.ndarray, ...]:
    estimator = PoseEstimator(STAGE)
    rng = np.random.default_rng(seed)
    steps = int(seconds / DT_S)
    errors, measured_errors, velocity_errors, velocity_true = [], [], [], []
    for k in range(steps):
        time_s = k * DT_S
        truth = _sine_pose(time_s)
        estimate = estimator.update(_noisy(sensor_readings(STAGE, truth), rng), ALL_OK, time_s)
        assert estimate.accepted and (estimate.valid or k == 0)
        if time_s >= 0.5:  # after the filter settled
            errors.append(estimate.pose - truth)
            measured_errors.append(estimate.measured_pose - truth)
            velocity_errors.append(estimate.velocity[1] - _sine_velocity_y(time_s))
            velocity_true.append(_sine_velocity_y(time_s))
    return (
        np.array(errors),
        np.array(measured_errors),
        np.array(velocity_errors),
        np.array(velocity_true),
    )


@pytest.fixture(scope='module')
def sine_run() -> tuple[np.ndarray, ...]:
    return _run_sine(8.5, seed=7)


def test_solved_pose_noise_matches_the_sensor_noise_mapped_through_the_geometry(
    sine_run: tuple[np.ndarray, ...],
) -> None:
    _, measured_errors, _, _ = sine_run
    predicted = PoseEstimator(STAGE).pose_noise_std  # sqrt(2^2 + 1^2/12) um through J^-1
    measured = np.sqrt(np.mean(measured_errors**2, axis=0))
    assert np.all(np.abs(measured / predicted - 1.0) < 0.05), measured / predicted
    assert measured[1] == pytest.approx(2.02e-6, rel=0.05)  # y: one sensor (s6)


def test_filtered_pose_noise_is_below_half_the_single_sample_noise(
    sine_run: tuple[np.ndarray, ...],
) -> None:
    errors, _, _, _ = sine_run
    rms = np.sqrt(np.mean(errors**2, axis=0))
    ratio = rms / PoseEstimator(STAGE).pose_noise_std
    # 20 Hz corner: theory 0.436 of the single-sample noise on every DOF
    assert np.all((ratio > 0.36) & (ratio < 0.5)), ratio
    assert rms[1] < 1.0e-6  # y: < 1 um RMS against 2 um sensor noise


def test_velocity_on_the_y_sine_has_low_noise_and_negligible_lag(
    sine_run: tuple[np.ndarray, ...],
) -> None:
    _, _, velocity_errors, velocity_true = sine_run
    rms = float(np.sqrt(np.mean(velocity_errors**2)))
    assert rms < 125e-6  # theory 107 um/s RMS at a 20 Hz corner (3.4 % of the 3.1 mm/s peak)
    # lag by least squares: v_est(t) ~ v(t - tau)  =>  error ~ -tau * a(t)
    acceleration_shape = np.gradient(velocity_true) / DT_S
    tau = -float(velocity_errors @ acceleration_shape / (acceleration_shape @ acceleration_shape))
    assert abs(tau) < 1e-3  # theory 3.4 us; the noise bounds what 8 s can resolve to ~0.3 ms
    gain = 1.0 + float(velocity_errors @ velocity_true / (velocity_true @ velocity_true))
    assert abs(gain - 1.0) < 0.01


def test_noise_free_readings_give_the_exact_pose_through_the_estimator() -> None:
    estimator = PoseEstimator(STAGE)
    worst = 0.0
    for k in range(2000):
        truth = _sine_pose(k * DT_S) + np.array([0, 0, 0, 2e-3, -1e-3, 3e-3]) * math.sin(k / 300)
        estimate = estimator.update(sensor_readings(STAGE, truth), ALL_OK, k * DT_S)
        worst = max(worst, float(np.max(np.abs(estimate.measured_pose - truth))))
    assert worst < 1e-9


def _settled_estimator(seed: int, steps: int = 300) -> tuple[PoseEstimator, np.random.Generator]:
    estimator = PoseEstimator(STAGE)
    rng = np.random.default_rng(seed)
    for k in range(steps):
        time_s = k * DT_S
        estimator.update(_noisy(sensor_readings(STAGE, _sine_pose(time_s)), rng), ALL_OK, time_s)
    return estimator, rng


@pytest.mark.parametrize('sensor', range(6))
@pytest.mark.parametrize(
    ('status', 'reading'),
    [
        (SensorStatus.DROPOUT, float('nan')),
        (SensorStatus.STALE, None),
        (SensorStatus.FAULT, 0.0),
        (SensorStatus.OUT_OF_RANGE, 0.02),
        (SensorStatus.OK, float('nan')),
        (SensorStatus.OK, float('inf')),
        (SensorStatus.OK, 0.03),  # outside the sensor range, although flagged OK
    ],
)
def test_flagged_sensor_coasts_without_a_jump_then_goes_invalid_on_time(
    sensor: int, status: SensorStatus, reading: float | None
) -> None:
    estimator, rng = _settled_estimator(seed=sensor)
    invalid_after_s = estimator.config.invalid_after_s
    start_k = 300
    previous = estimator.update(
        _noisy(sensor_readings(STAGE, _sine_pose(start_k * DT_S)), rng), ALL_OK, start_k * DT_S
    )
    flagged = np.zeros(6, dtype=np.uint8)
    flagged[sensor] = status
    for k in range(start_k + 1, start_k + 60):
        time_s = k * DT_S
        readings = _noisy(sensor_readings(STAGE, _sine_pose(time_s)), rng)
        if reading is not None:
            readings[sensor] = reading
        estimate = estimator.update(readings, flagged, time_s)
        assert np.all(np.isfinite(estimate.pose)) and np.all(np.isfinite(estimate.velocity))
        assert np.isfinite(estimate.fit_residual_m)
        assert not estimate.accepted and estimate.iterations == 0
        assert estimate.sensor_status[sensor] != SensorStatus.OK
        step = np.abs(estimate.pose - previous.pose)
        assert np.max(step[:3]) < 5e-6  # the sine moves 3 um per sample at most
        silent_s = time_s - start_k * DT_S
        assert estimate.valid == (silent_s <= invalid_after_s + 1e-9), silent_s
        previous = estimate


@pytest.mark.parametrize('sensor', [0, 3, 5])
def test_short_dropout_resumes_without_a_jump_and_stays_valid(sensor: int) -> None:
    estimator, rng = _settled_estimator(seed=10 + sensor)
    previous = None
    for k in range(300, 420):
        time_s = k * DT_S
        readings = _noisy(sensor_readings(STAGE, _sine_pose(time_s)), rng)
        status = ALL_OK.copy()
        if 320 <= k < 335:  # 15 ms < invalid_after_s
            status[sensor] = SensorStatus.DROPOUT
            readings[sensor] = float('nan')
        estimate = estimator.update(readings, status, time_s)
        assert estimate.valid
        if previous is not None:
            assert np.max(np.abs(estimate.pose - previous.pose)[:3]) < 5e-6
        previous = estimate
    assert np.max(np.abs(previous.pose - _sine_pose(419 * DT_S))[:3]) < 5e-6


@pytest.mark.parametrize(('sensor', 'jump_m'), [(0, 200e-6), (3, -80e-6), (5, 1e-3)])
def test_a_single_sample_jump_is_gated_and_does_not_move_the_pose(
    sensor: int, jump_m: float
) -> None:
    estimator, rng = _settled_estimator(seed=20 + sensor)
    before = estimator.update(_noisy(sensor_readings(STAGE, _sine_pose(0.3)), rng), ALL_OK, 0.3)
    readings = _noisy(sensor_readings(STAGE, _sine_pose(0.301)), rng)
    readings[sensor] += jump_m
    estimate = estimator.update(readings, ALL_OK, 0.301)
    assert not estimate.accepted and estimate.valid
    assert estimate.sensor_status[sensor] == SensorStatus.FAULT
    assert estimate.fit_residual_m > abs(jump_m) / math.sqrt(6) * 0.9
    assert np.max(np.abs(estimate.pose - before.pose)[:3]) < 5e-6


def test_a_lasting_step_is_reacquired_after_the_invalid_time() -> None:
    estimator, rng = _settled_estimator(seed=30)
    offset = np.array([0.0, 0.0, 0.5e-3, 0.0, 0.0, 0.0])  # a real 0.5 mm drop, say
    outputs = []
    for k in range(300, 400):
        time_s = k * DT_S
        truth = _sine_pose(time_s) - offset
        outputs.append(
            estimator.update(_noisy(sensor_readings(STAGE, truth), rng), ALL_OK, time_s)
        )
    rejected = [e for e in outputs if not e.accepted]
    assert outputs[0].valid and not outputs[0].accepted
    invalid = [e for e in outputs if not e.valid]
    assert len(invalid) == 1  # the first sample past invalid_after_s, which re-initialises
    assert invalid[0].accepted
    assert len(rejected) == round(estimator.config.invalid_after_s / DT_S)  # coasted 20 ms
    final = outputs[-1]
    assert final.valid and final.accepted
    assert np.max(np.abs(final.pose - (_sine_pose(0.399) - offset))[:3]) < 5e-6


def test_estimate_before_any_sample_and_after_reset_is_invalid_but_finite() -> None:
    estimator = PoseEstimator(STAGE)
    flagged = np.full(6, SensorStatus.DROPOUT, dtype=np.uint8)
    estimate = estimator.update(np.full(6, np.nan), flagged, 0.0)
    assert not estimate.valid and np.all(np.isfinite(estimate.pose))
    first = estimator.update(sensor_readings(STAGE, STAGE.travel_upper), ALL_OK, 0.001)
    assert first.accepted and not first.valid  # initialising sample: velocity still unknown
    assert np.max(np.abs(first.pose - STAGE.travel_upper)) < 1e-9
    second = estimator.update(sensor_readings(STAGE, STAGE.travel_upper), ALL_OK, 0.002)
    assert second.valid
    estimator.reset()
    assert not estimator.update(np.full(6, np.nan), flagged, 0.003).valid


def test_reset_to_a_pose_starts_there_at_rest() -> None:
    estimator = PoseEstimator(STAGE)
    pose = np.array(STAGE.operating_pose) + 1e-4
    estimator.reset(pose)
    estimate = estimator.update(np.full(6, np.nan), np.full(6, 3, dtype=np.uint8), 5.0)
    assert estimate.valid  # the reset pose counts as accepted at the first update
    assert np.allclose(estimate.pose, pose) and np.all(estimate.velocity == 0.0)


@pytest.mark.parametrize('seed', range(4))
def test_random_garbage_never_produces_nan(seed: int) -> None:
    rng = np.random.default_rng(seed)
    estimator = PoseEstimator(STAGE)
    choices = np.array([0.01, np.nan, np.inf, -np.inf, 0.0, 1e9, -0.01])
    for k in range(2000):
        readings = sensor_readings(STAGE, _sine_pose(k * DT_S)) + rng.normal(0, 2e-6, 6)
        garbage = rng.random(6) < 0.2
        readings[garbage] = rng.choice(choices, garbage.sum())
        status = np.where(rng.random(6) < 0.1, rng.integers(0, 9, 6), 0)
        estimate = estimator.update(readings, status, k * DT_S)
        for array in (estimate.pose, estimate.velocity, estimate.acceleration):
            assert np.all(np.isfinite(array))
        assert math.isfinite(estimate.fit_residual_m)
        assert np.all(estimate.sensor_status <= SensorStatus.FAULT)


@pytest.mark.parametrize(
    ('distance', 'status', 'time_s'),
    [
        (np.zeros(5), ALL_OK, 0.0),
        (np.zeros(6), np.zeros(5), 0.0),
        (np.zeros(6), ALL_OK, float('nan')),
        ('nonsense', ALL_OK, 0.0),
    ],
)
def test_malformed_input_raises_estimation_error(
    distance: object, status: object, time_s: float
) -> None:
    with pytest.raises(EstimationError):
        PoseEstimator(STAGE).update(distance, status, time_s)  # type: ignore[arg-type]


def test_lost_samples_are_bridged_by_predicting_over_the_real_time_step() -> None:
    estimator, rng = _settled_estimator(seed=40)
    for k in range(300, 700, 3):  # every third sample only
        time_s = k * DT_S
        estimate = estimator.update(
            _noisy(sensor_readings(STAGE, _sine_pose(time_s)), rng), ALL_OK, time_s
        )
        assert estimate.accepted and estimate.valid
    assert abs(estimate.velocity[1] - _sine_velocity_y(699 * DT_S)) < 3e-4


def test_every_second_sample_at_1_khz_gives_the_estimates_of_a_500_hz_estimator() -> None:
    """A correction two periods after the previous one uses the two-period gain: the same
    filter as one configured for 500 Hz (the one-period gain gave a different, worse-damped
    filter that lost the platen in closed loop, test_control_simulated)."""
    every_other = PoseEstimator(STAGE)
    at_500_hz = PoseEstimator(STAGE, EstimatorConfig(dt_s=2 * DT_S))
    rng = np.random.default_rng(41)
    for k in range(0, 1200, 2):
        time_s = k * DT_S
        readings = _noisy(sensor_readings(STAGE, _sine_pose(time_s)), rng)
        a = every_other.update(readings, ALL_OK, time_s)
        b = at_500_hz.update(readings, ALL_OK, time_s)
        assert a.accepted and b.accepted
        np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.velocity, b.velocity, rtol=0, atol=1e-9)
    assert abs(a.velocity[1] - _sine_velocity_y(time_s)) < 3e-4


def test_estimate_arrays_are_read_only() -> None:
    estimate = PoseEstimator(STAGE).update(
        sensor_readings(STAGE, STAGE.operating_pose), ALL_OK, 0.0
    )
    with pytest.raises(ValueError):
        estimate.pose[0] = 1.0
    assert EstimatorConfig().invalid_after_s == 0.02
