"""The input-aware ('model') pose estimator: design, kernels, disturbance, closed loop."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_control.control.lqg import zero_order_hold
from positioner_control.errors import ConfigError, EstimationError
from positioner_control.estimation import (
    EstimatorConfig,
    ModelFilter,
    ModelPoseEstimator,
    PoseEstimator,
    make_estimator,
    model_filter_design,
)
from positioner_control.estimation.estimator import pose_noise_std
from positioner_control.estimation.model_filter import disturbance_observer_gain
from positioner_description import SensorStatus, load_stage, sensor_readings
from positioner_sim import SimConfig, Simulator, WrenchDisturbance

STAGE = load_stage()
DT_S = 1e-3
ALL_OK = np.zeros(6, dtype=np.uint8)
_BUILT: dict[EstimatorConfig, PoseEstimator | ModelPoseEstimator] = {}


def _estimator(config: EstimatorConfig) -> PoseEstimator | ModelPoseEstimator:
    """A fresh estimator of ``config``: a copy of one built once (its gains take seconds)."""
    if config not in _BUILT:
        _BUILT[config] = make_estimator(STAGE, config)
    return copy.deepcopy(_BUILT[config])


def _model(config: EstimatorConfig | None = None) -> ModelPoseEstimator:
    estimator = _estimator(config or EstimatorConfig(filter='model'))
    assert isinstance(estimator, ModelPoseEstimator)
    return estimator


def _butterworth(order: int, omega: float) -> np.ndarray:
    k = np.arange(order)
    return omega * np.exp(1j * np.pi * (2 * k + order + 1) / (2 * order))


@pytest.mark.parametrize('corner_hz', [5.0, 20.0, 60.0])
def test_observer_poles_are_the_butterworth_set_of_the_corner_on_the_triple_integrator(
    corner_hz: float,
) -> None:
    # the analytic case: disturbance -> velocity -> pose, no damping, no stiffness
    phi, _ = zero_order_hold(np.diag([1.0, 1.0], 1), np.zeros((3, 1)), DT_S)
    c = np.array([[1.0, 0.0, 0.0]])
    noise = 2e-6
    gain, _ = disturbance_observer_gain(phi, c, np.array([noise]), np.array([corner_hz]), DT_S)
    poles = np.log(np.linalg.eigvals((np.eye(3) - gain @ c) @ phi)) / DT_S
    expected = _butterworth(3, 2.0 * math.pi * corner_hz)
    assert np.sort_complex(poles) == pytest.approx(np.sort_complex(expected), rel=0.03)


@pytest.mark.parametrize('delay', [0, 1, 2])
@pytest.mark.parametrize('corner_hz', [5.0, 30.0])
def test_stage_filter_error_dynamics_are_stable_for_every_delay(
    delay: int, corner_hz: float
) -> None:
    design = model_filter_design(
        STAGE, DT_S, pose_noise_std(STAGE, EstimatorConfig()), np.full(6, corner_hz), delay
    )
    radius = np.max(np.abs(np.linalg.eigvals(design.error_matrix)))
    # the slowest pole sits near the corner: exp(-omega dt cos 60 deg) for the complex pair
    assert radius < 1.0
    assert radius == pytest.approx(math.exp(-math.pi * corner_hz * DT_S), abs=0.01)
    # the command history is known exactly: no gain on it
    assert np.all(design.gain[18:] == 0.0)


def test_bias_currents_predict_no_acceleration() -> None:
    from positioner_control.control.model import nominal_model

    estimator = _model()

    estimator.apply(nominal_model(STAGE).bias_currents)
    assert np.max(np.abs(estimator.command)) < 1e-12


def _sequence(seed: int, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses near the operating pose, their noisy readings, random currents near the bias."""
    from positioner_control.control.model import nominal_model

    rng = np.random.default_rng(seed)
    poses = np.array(STAGE.operating_pose) + np.cumsum(
        rng.normal(0.0, 1e-7, (steps, 6)) * [1, 1, 1, 1e-2, 1e-2, 1e-2], axis=0
    )
    readings = np.array([sensor_readings(STAGE, p) for p in poses])
    readings += rng.normal(0.0, STAGE.sensor_noise_rms_m, readings.shape)
    currents = nominal_model(STAGE).bias_currents + rng.normal(0.0, 0.01, (steps, 8))
    return poses, readings, currents


@pytest.mark.parametrize('delay', [0, 1])
def test_compiled_step_matches_the_numpy_filter(delay: int) -> None:
    config = EstimatorConfig(filter='model', model_delay_periods=delay)
    estimator = _model(config)
    oracle = ModelFilter(estimator.design)
    _, readings, currents = _sequence(seed=3, steps=400)
    worst = 0.0
    for k in range(len(readings)):
        estimate = estimator.update(readings[k], ALL_OK, k * DT_S)
        if k == 0:
            oracle.reset(estimate.measured_pose)
        else:
            oracle.predict()
            innovation = oracle.correct(estimate.measured_pose)
            assert estimate.innovation == pytest.approx(innovation, abs=1e-15)
        worst = max(
            worst,
            float(np.max(np.abs(estimate.pose - oracle.pose))),
            float(np.max(np.abs(estimate.velocity - oracle.velocity))) * DT_S,
            float(np.max(np.abs(estimate.acceleration - oracle.acceleration))) * DT_S**2,
        )
        estimator.apply(currents[k])
        oracle.apply(currents[k])
    assert worst < 1e-12


def _closed_loop(
    config: EstimatorConfig,
    seconds: float,
    plant: str = 'lab',
    force_n: tuple[float, ...] = (0.0,) * 6,
    gains: ControllerConfig | None = None,
    sine: bool = False,
) -> dict[str, np.ndarray]:
    disturbances = (WrenchDisturbance('constant', force_n),) if any(force_n) else ()
    sim = Simulator(
        STAGE,
        SimConfig(
            seed=5,
            initial_pose=tuple(STAGE.operating_pose),
            disturbances=disturbances,
            plant_profile=plant,
        ),
    )
    estimator = _estimator(config)
    controller = make_controller('asmc', STAGE, gains)
    steps = int(seconds / DT_S)
    out = {name: np.empty((steps, 6)) for name in ('error', 'disturbance', 'innovation')}
    sample = sim.sample()
    omega = 2.0 * math.pi * 0.25
    for k in range(steps):
        t = sample.time_s
        pose, velocity, accel = np.array(STAGE.operating_pose), np.zeros(6), np.zeros(6)
        if sine:
            pose[1] += 1e-3 * math.sin(omega * t)
            velocity[1] = 1e-3 * omega * math.cos(omega * t)
            accel[1] = -1e-3 * omega**2 * math.sin(omega * t)
        setpoint = SetpointSample(pose, velocity, accel)
        est = estimator.update(sample.distance, sample.status, t)
        command = controller.step(est.pose, est.velocity, setpoint, est.valid)
        estimator.apply(command.currents)
        sample = sim.step(command.currents)
        out['error'][k] = sim.true_pose - pose
        out['disturbance'][k] = est.disturbance
        out['innovation'][k] = est.innovation
    return out


@pytest.mark.parametrize(
    'force_n',
    [(0.0, 0.02, 0.0, 0.0, 0.0, 0.0), (-0.015, 0.0, 0.01, 0.0, 0.0, 0.0)],
)
def test_disturbance_state_converges_to_an_applied_constant_force(
    force_n: tuple[float, ...],
) -> None:
    run = _closed_loop(EstimatorConfig(filter='model'), 2.0, 'ideal', force_n)
    settled = run['disturbance'][-500:].mean(axis=0)
    assert settled[:3] == pytest.approx(force_n[:3], abs=0.2e-3)  # N, of 10-20 mN (1-2 %)
    # and the pose is not biased by it: the true error settles to ~0
    assert np.max(np.abs(run['error'][-500:, :3].mean(axis=0))) < 0.5e-6


@pytest.mark.parametrize('sine', [False, True])
def test_a_five_hertz_corner_keeps_the_closed_loop_stable(sine: bool) -> None:
    config = EstimatorConfig(filter='model', model_corner_hz=(5.0,) * 6)
    run = _closed_loop(config, 4.0, 'lab', sine=sine)
    late = run['error'][1000:]
    rms = np.sqrt(np.mean(late**2, axis=0))
    assert np.all(np.isfinite(late))
    assert np.all(rms[:3] < 2e-6), rms  # um-level, as with the kinematic filter
    assert np.all(rms[3:] < 50e-6), rms
    # no growth: the last second no worse than the second before it
    last, before = late[-1000:], late[-2000:-1000]
    assert np.max(np.abs(last)) < 2.0 * np.max(np.abs(before)) + 1e-6


@pytest.mark.parametrize('plant', ['ideal', 'lab'])
def test_innovations_are_zero_mean_on_a_healthy_plant(plant: str) -> None:
    run = _closed_loop(EstimatorConfig(filter='model'), 3.0, plant)
    innovation = run['innovation'][500:]
    mean, std = innovation.mean(axis=0), innovation.std(axis=0)
    assert np.all(std > 0.0)
    assert np.all(np.abs(mean) < 0.02 * std), mean / std


def test_innovation_spread_matches_the_designed_covariance_on_the_ideal_plant() -> None:
    config = EstimatorConfig(filter='model')
    run = _closed_loop(config, 3.0, 'ideal')
    predicted = _model(config).innovation_std
    measured = run['innovation'][500:].std(axis=0)
    assert measured == pytest.approx(predicted, rel=0.05)


@pytest.mark.parametrize(
    'changes',
    [
        {'filter': 'dynamic'},
        {'model_corner_hz': (5.0,) * 5},
        {'model_corner_hz': (0.0,) * 6},
        {'model_corner_hz': (150.0,) * 6},
        {'model_delay_periods': -1},
        {'model_delay_periods': 1.5},
    ],
)
def test_bad_model_filter_settings_are_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        EstimatorConfig(**changes)  # type: ignore[arg-type]


@pytest.mark.parametrize('currents', [np.full(7, 0.1), np.full(8, np.nan), [0.1] * 9])
def test_bad_currents_are_refused(currents: object) -> None:
    with pytest.raises(EstimationError):
        _model().apply(currents)  # type: ignore[arg-type]


@pytest.mark.parametrize(('kind', 'cls'), [('kinematic', PoseEstimator), ('model', None)])
def test_the_config_selects_the_filter(kind: str, cls: type | None) -> None:
    estimator = _estimator(EstimatorConfig(filter=kind))
    assert isinstance(estimator, cls or ModelPoseEstimator)
    assert EstimatorConfig().filter == 'kinematic'  # the default is unchanged


@pytest.mark.parametrize('steps', [0, 50])
def test_a_deep_copy_runs_as_the_original_and_apart_from_it(steps: int) -> None:
    original = _model()
    _, readings, currents = _sequence(seed=4, steps=steps + 50)
    for k in range(steps):
        original.update(readings[k], ALL_OK, k * DT_S)
        original.apply(currents[k])
    twin = copy.deepcopy(original)
    for k in range(steps, steps + 50):
        a = original.update(readings[k], ALL_OK, k * DT_S)
        b = twin.update(readings[k], ALL_OK, k * DT_S)
        assert np.array_equal(a.pose, b.pose) and np.array_equal(a.velocity, b.velocity)
        original.apply(currents[k])
        twin.apply(currents[k])
    command, state = original.command, original.state
    twin.apply(currents[0] + 0.01)  # a different input and sample move only the twin
    twin.update(readings[0], ALL_OK, (steps + 50) * DT_S)
    assert np.array_equal(original.command, command) and np.array_equal(original.state, state)
    assert not np.array_equal(twin.command, command)


@pytest.mark.parametrize('gap', [2, 3, 5])
def test_lost_samples_are_predicted_over_the_whole_gap(gap: int) -> None:
    estimator = _model()
    oracle = ModelFilter(estimator.design)
    _, readings, currents = _sequence(seed=6, steps=60)
    times = [k * DT_S for k in range(30)] + [(29 + gap + k) * DT_S for k in range(30)]
    for k, time_s in enumerate(times):
        estimate = estimator.update(readings[k], ALL_OK, time_s)
        if k == 0:
            oracle.reset(estimate.measured_pose)
        else:
            oracle.predict(gap if k == 30 else 1)
            oracle.correct(estimate.measured_pose)
        assert np.max(np.abs(estimate.pose - oracle.pose)) < 1e-12
        estimator.apply(currents[k])
        oracle.apply(currents[k])


@pytest.mark.parametrize('sensor', [0, 3, 5])
def test_a_flagged_sensor_coasts_without_a_jump_and_goes_invalid_on_time(sensor: int) -> None:
    estimator = _model()
    _, readings, _ = _sequence(seed=sensor, steps=100)
    for k in range(50):
        previous = estimator.update(readings[k], ALL_OK, k * DT_S)
    flagged = ALL_OK.copy()
    flagged[sensor] = SensorStatus.FAULT
    invalid_after = round(estimator.config.invalid_after_s / DT_S)
    for k in range(50, 100):
        estimate = estimator.update(readings[k], flagged, k * DT_S)
        assert not estimate.accepted and np.all(estimate.innovation == 0.0)
        assert np.max(np.abs(estimate.pose[:3] - previous.pose[:3])) < 5e-6  # no jump (50 um gate)
        assert estimate.valid == (k - 49 <= invalid_after)
        previous = estimate
