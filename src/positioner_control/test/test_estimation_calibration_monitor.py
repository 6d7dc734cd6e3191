"""The online sensor-calibration monitor: its statistics on synthetic inputs, and in the batch
closed loop on the lab plant (healthy: no warning; a gain error on s4, s5 or s6 during the y
sine: named, s4 and s5 together; s1..s3: not excited).
"""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from positioner_control.errors import ConfigError, EstimationError
from positioner_control.estimation import EstimatorConfig, ModelPoseEstimator
from positioner_control.estimation.calibration_monitor import (
    CalibrationMonitor,
    CalibrationMonitorConfig,
)
from positioner_control.estimation.calibration_statistics import gain_suspects, signature_fit
from positioner_description import load_stage

STAGE = load_stage()
DESIGN = ModelPoseEstimator(STAGE, EstimatorConfig(filter='model')).design
COVARIANCE = DESIGN.innovation_covariance
COVARIANCE_R = np.diag(
    ModelPoseEstimator(STAGE, EstimatorConfig(filter='model')).pose_noise_std ** 2
)
INERTIA = np.diag(np.asarray(STAGE.mass_matrix))
NAMES = [s.name for s in STAGE.sensors]
SHORT = CalibrationMonitorConfig(window_s=4.0, block_s=0.1)


def _monitor(config: CalibrationMonitorConfig = SHORT) -> CalibrationMonitor:
    return CalibrationMonitor(STAGE, DESIGN, config)


def _feed(
    monitor: CalibrationMonitor,
    seconds: float,
    seed: int,
    sensor_bias_m: np.ndarray | None = None,
    motion_m: np.ndarray | None = None,
    gains: np.ndarray | None = None,
    noise_m_s2: float = 1e-3,
    pose_motion: np.ndarray | None = None,
) -> None:
    """White innovations of the design's covariance (plus a sensor-space bias), a disturbance
    of white noise (``noise_m_s2`` per sensor, plus what each gain error leaves in it: its
    signature times the pose acceleration) and a pose whose sensor readings move as
    ``motion_m`` (amplitudes of sines of 0.5..1 Hz), or whose axes move as ``pose_motion``."""
    rng = np.random.default_rng(seed)
    chol = np.linalg.cholesky(COVARIANCE)
    jac = monitor.jacobian
    inverse = np.linalg.inv(jac)
    bias = inverse @ (sensor_bias_m if sensor_bias_m is not None else np.zeros(6))
    amplitude = motion_m if motion_m is not None else np.zeros(6)
    if pose_motion is not None:
        amplitude = pose_motion
        inverse = np.eye(6)
    gain = gains if gains is not None else np.zeros(6)
    signature = np.einsum('i,ikj->kj', gain, monitor.signatures)
    omega = 2.0 * math.pi * np.linspace(0.5, 1.0, 6)
    phase = np.arange(6.0)
    x0 = np.array(STAGE.operating_pose)
    for k in range(int(round(seconds * 1000.0))):
        t = k * 1e-3
        motion = amplitude * np.sin(omega * t + phase)
        pose = x0 + inverse @ motion
        accel = inverse @ (-(omega**2) * motion)
        unexplained = signature @ accel + noise_m_s2 * rng.standard_normal(6)
        disturbance = INERTIA * np.linalg.solve(jac, unexplained)
        monitor.update(chol @ rng.standard_normal(6) + bias, disturbance, pose)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_white_innovations_and_no_motion_raise_no_warning(seed: int) -> None:
    monitor = _monitor()
    _feed(monitor, 4.5, seed)
    report = monitor.report
    assert report.ready
    assert report.suspect is None, report.message
    assert np.all(np.abs(report.offset_z) < 4.0)
    assert np.all(report.gain_error == 0.0)  # nothing moves: no gain is judged
    assert np.all(report.offset_step_m == 0.0)


def test_the_report_is_not_ready_before_a_whole_window() -> None:
    monitor = _monitor()
    _feed(monitor, 3.5, 0)
    assert not monitor.report.ready
    assert monitor.report.message == 'window not full'


@pytest.mark.parametrize('sensor', range(6))
def test_an_innovation_bias_on_a_sensor_is_named_with_its_size(sensor: int) -> None:
    monitor = _monitor()
    bias = np.zeros(6)
    bias[sensor] = 0.2 * monitor.sensor_std[sensor]  # z = 0.2 sqrt(4000) = 12.6
    _feed(monitor, 4.5, sensor, sensor_bias_m=bias)
    report = monitor.report
    assert (report.suspect, report.kind) == (NAMES[sensor], 'offset'), report.message
    assert report.bias_m[sensor] == pytest.approx(bias[sensor], rel=0.3)
    others = np.delete(np.abs(report.offset_z), sensor)
    assert np.all(others < 5.0)


@pytest.mark.parametrize('sensor', range(6))
@pytest.mark.parametrize('gain', [0.05, -0.05])
def test_a_gain_error_of_a_moving_sensor_is_named_alone_with_its_size(
    sensor: int, gain: float
) -> None:
    monitor = _monitor()
    gains = np.zeros(6)
    gains[sensor] = gain
    _feed(monitor, 4.5, 10 + sensor, motion_m=np.full(6, 1e-3), gains=gains)
    report = monitor.report
    assert (report.suspect, report.kind) == (NAMES[sensor], 'gain'), report.message
    assert report.candidates == (NAMES[sensor],), report.message
    assert report.gain_error[sensor] == pytest.approx(gain, abs=0.01)
    others = np.delete(report.gain_fit_ratio, sensor)
    assert report.gain_fit_ratio[sensor] < 0.9 * others.min()  # the best fit, by a margin


@pytest.mark.parametrize('sensor', [2, 3, 4, 5])
def test_a_gain_error_the_motion_does_not_excite_is_not_judged(sensor: int) -> None:
    monitor = _monitor()
    columns = np.linalg.norm(monitor.signatures[sensor][:, :3], axis=0)
    motion, gains = np.where(columns < 1e-9, 1e-3, 0.0), np.zeros(6)
    assert motion.any()  # s3: x; s4, s5: z; s6: x and z
    gains[sensor] = 0.05
    _feed(monitor, 4.5, 20 + sensor, gains=gains, pose_motion=np.concatenate([motion, [0.0] * 3]))
    report = monitor.report
    assert report.suspect is None, report.message
    assert not report.excited[sensor]
    assert report.gain_error[sensor] == 0.0
    assert report.excitation_m_s2[sensor] < SHORT.min_excitation_m_s2


@pytest.mark.parametrize(('scale', 'together'), [(-1.1, True), (0.9, True), (0.0, False)])
def test_hypotheses_whose_signatures_are_collinear_are_named_together(
    scale: float, together: bool
) -> None:
    rng = np.random.default_rng(3)
    signatures = 1e-3 * rng.standard_normal((6, 160, 6))
    if scale:
        signatures[4] = scale * signatures[3]
    unexplained = 0.05 * signatures[3] + 1e-5 * rng.standard_normal((160, 6))
    gain, t, ratio, cosine = signature_fit(unexplained, signatures)
    assert gain[3] == pytest.approx(0.05, rel=0.02)
    named = gain_suspects(gain, t, ratio, cosine, 3.0, 0.03)
    assert set(named) == ({3, 4} if together else {3})
    if together:
        assert gain[4] == pytest.approx(0.05 / scale, rel=0.02)


def _filtered_run(
    monitor: CalibrationMonitor, seconds: float, seed: int, step_m: np.ndarray, step_at_s: float
) -> list[bool]:
    """The numpy model filter at rest on noisy solved poses (the design's pose noise), the
    sensor-space offset ``step_m`` added from ``step_at_s``; per sample whether an offset
    change has been detected."""
    from positioner_control.estimation import ModelFilter

    rng = np.random.default_rng(seed)
    noise = np.sqrt(np.diag(COVARIANCE_R))
    model = ModelFilter(DESIGN)
    x0 = np.array(STAGE.operating_pose)
    model.reset(x0)
    offset = np.linalg.solve(monitor.jacobian, step_m)
    detected = []
    for k in range(int(round(seconds * 1000.0))):
        model.predict(1)
        measured = x0 + noise * rng.standard_normal(6) + (offset if k * 1e-3 >= step_at_s else 0)
        innovation = model.correct(measured)
        disturbance = INERTIA * model.disturbance_acceleration
        monitor.update(innovation, disturbance, model.pose)
        detected.append(bool(np.any(monitor.report.offset_step_m != 0.0)))
    return detected


@pytest.mark.parametrize('sensor', range(6))
def test_an_offset_appearing_on_a_sensor_is_named_at_once_with_its_size(sensor: int) -> None:
    monitor = _monitor()
    step = np.zeros(6)
    step[sensor] = 20e-6
    detected = _filtered_run(monitor, 1.0, 30 + sensor, step, 0.5)
    assert not any(detected[:500])  # quiet before the change
    assert detected[520]  # detected within 20 ms
    report = monitor.report
    assert (report.suspect, report.kind) == (NAMES[sensor], 'offset'), report.message
    assert report.offset_step_m[sensor] == pytest.approx(20e-6, rel=0.35)
    assert np.all(np.delete(report.offset_step_m, sensor) == 0.0)
    monitor.reset()
    assert monitor.report.suspect is None


@pytest.mark.parametrize('seed', [0, 1])
def test_the_filter_at_rest_on_white_noise_raises_no_offset_change(seed: int) -> None:
    monitor = _monitor()
    _filtered_run(monitor, 5.0, seed, np.zeros(6), math.inf)
    report = monitor.report
    assert report.suspect is None, report.message
    assert np.all(report.offset_step_m == 0.0)


def test_reset_forgets_the_window() -> None:
    monitor = _monitor()
    _feed(monitor, 4.5, 0)
    assert monitor.report.ready
    monitor.reset()
    assert not monitor.report.ready


@pytest.mark.parametrize(
    ('field', 'value'),
    [
        ('window_s', 0.0),
        ('threshold', -1.0),
        ('gain_threshold', math.nan),
        ('gain_tolerance', 0.9),
        ('min_excitation_m_s2', -1.0),
        ('block_s', 0.0),
    ],
)
def test_a_config_value_out_of_range_is_refused_with_its_name(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        CalibrationMonitorConfig(**{field: value})


def test_a_window_shorter_than_four_blocks_is_refused() -> None:
    with pytest.raises(ConfigError, match='block_s'):
        CalibrationMonitorConfig(window_s=0.3, block_s=0.1)


@pytest.mark.parametrize('bad', [np.zeros(5), np.zeros((6, 1)), 0.0])
def test_a_sample_that_is_not_six_values_is_refused(bad: np.ndarray) -> None:
    with pytest.raises(EstimationError, match='six values'):
        _monitor().update(bad, np.zeros(6), np.array(STAGE.operating_pose))


@pytest.mark.parametrize('argument', range(3))
def test_a_block_with_a_sample_that_is_not_finite_is_left_out(argument: int) -> None:
    monitor = _monitor()
    pose = np.array(STAGE.operating_pose)
    values = [np.zeros(6), np.zeros(6), pose.copy()]
    values[argument][2] = math.nan
    ended = [monitor.update(*values)]
    ended += [monitor.update(np.zeros(6), np.zeros(6), pose) for _ in range(99)]
    assert not any(ended)
    assert monitor.dropped_blocks == 1
    ended = [monitor.update(np.zeros(6), np.zeros(6), pose) for _ in range(100)]
    assert ended == [False] * 99 + [True]
    assert monitor.dropped_blocks == 1


def test_the_monitor_imports_without_rclpy() -> None:
    code = (
        'import sys; import positioner_control.estimation.calibration_monitor; '
        "assert 'rclpy' not in sys.modules, 'rclpy imported'"
    )
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def _closed_loop(
    sensor: int | None,
    gain: float,
    seconds: float,
    offset_m: float = 0.0,
    offset_at_s: float = math.inf,
    seed: int = 1,
    axis: int = 1,
) -> list[tuple[float, Any]]:
    """The batch closed loop of bench.calibration_monitor (lab plant, ASMC, model filter, y
    sine, or the same sine on ``axis``; simulator ``seed``), the simulator's gain error on
    ``sensor`` or ``offset_m`` added to its readings from ``offset_at_s``; every report after
    the first whole window, or (with an offset) every report that names a sensor."""
    from positioner_control.control import ControllerConfig, SetpointSample, make_controller
    from positioner_sim import SimConfig, Simulator

    gains = [0.0] * 6
    if sensor is not None:
        gains[sensor] = gain
    sim = Simulator(
        STAGE,
        SimConfig(seed=seed, initial_pose=tuple(STAGE.operating_pose), sensor_gain_error=gains),
    )
    estimator = ModelPoseEstimator(STAGE, EstimatorConfig(filter='model'))
    monitor = CalibrationMonitor(STAGE, estimator.design, LOOP)
    controller = make_controller('asmc', STAGE, ControllerConfig())
    omega, x0 = 2.0 * math.pi * 0.25, np.array(STAGE.operating_pose)
    reports = []
    sample = sim.sample()
    for _ in range(int(seconds * 1000.0)):
        t = sample.time_s
        pose, velocity, accel = x0.copy(), np.zeros(6), np.zeros(6)
        pose[axis] += 1e-3 * math.sin(omega * t)
        velocity[axis] = 1e-3 * omega * math.cos(omega * t)
        accel[axis] = -1e-3 * omega**2 * math.sin(omega * t)
        distance = sample.distance
        if sensor is not None and t >= offset_at_s:
            distance = distance + offset_m * np.eye(6)[sensor]
        est = estimator.update(distance, sample.status, t)
        out = controller.step(est.pose, est.velocity, SetpointSample(pose, velocity, accel), True)
        estimator.apply(out.currents)
        if est.valid and est.accepted:
            if monitor.update(est.innovation, est.disturbance, est.pose) and (
                monitor.report.ready or monitor.report.suspect is not None
            ):
                reports.append((t, monitor.report))
        sample = sim.step(out.currents)
    return reports


LOOP = CalibrationMonitorConfig(window_s=40.0)
"""The default window and thresholds (bench.calibration_monitor measures the same)."""


@pytest.mark.parametrize(('sensor', 'gain'), [(None, 0.0), (5, 0.05), (5, -0.05)])
def test_in_the_y_sine_a_healthy_run_is_quiet_and_an_s6_gain_error_is_named(
    sensor: int | None, gain: float
) -> None:
    reports = _closed_loop(sensor, gain, 44.0)
    assert reports, 'no whole window'
    for _, report in reports:
        if sensor is None:
            assert report.suspect is None, report.message
        else:
            assert (report.suspect, report.kind) == ('s6', 'gain'), report.message
            assert report.candidates == ('s6',), report.message
            assert report.gain_error[5] == pytest.approx(gain, abs=0.015)


@pytest.mark.parametrize('seed', [0, 2, 3])
def test_in_the_y_sine_healthy_runs_raise_nothing_and_s1_to_s3_are_not_excited(seed: int) -> None:
    reports = _closed_loop(None, 0.0, 42.0, seed=seed)
    assert reports, 'no whole window'
    for _, report in reports:
        assert report.suspect is None, report.message
        assert report.excited.tolist() == [False] * 3 + [True] * 3
        assert np.all(report.gain_error[:3] == 0.0)
        assert np.all(np.abs(report.gain_t) < 1.5)


@pytest.mark.parametrize(('sensor', 'other'), [(3, 4), (4, 3)])
def test_in_the_y_sine_an_s4_or_s5_gain_error_is_named_with_the_one_it_turns_the_platen_as(
    sensor: int, other: int
) -> None:
    reports = _closed_loop(sensor, 0.05, 42.0)
    assert reports, 'no whole window'
    for _, report in reports:
        assert report.kind == 'gain', report.message
        assert sorted(report.candidates) == ['s4', 's5'], report.message
        assert report.message.endswith('this motion does not tell them apart)'), report.message
        assert report.gain_error[sensor] == pytest.approx(0.05, rel=0.3)
        assert report.gain_error[other] == pytest.approx(-0.05, rel=0.3)
        assert abs(report.gain_t[sensor]) > 3.0


@pytest.mark.parametrize('sensor', range(6))
def test_in_the_y_sine_a_20_um_offset_appearing_on_a_sensor_is_named_at_once(
    sensor: int,
) -> None:
    reports = _closed_loop(sensor, 0.0, 2.5, offset_m=20e-6, offset_at_s=2.0)
    assert reports, 'no warning'
    when, report = reports[0]
    assert 2.0 <= when < 2.02
    assert (report.suspect, report.kind) == (NAMES[sensor], 'offset'), report.message
    assert report.offset_step_m[sensor] == pytest.approx(20e-6, rel=0.2)


def test_in_an_x_sine_an_s4_gain_error_is_named_alone() -> None:
    # the x offset of s4's error changes the x coils' gaps: x motion tells s4 from s5
    reports = _closed_loop(3, 0.05, 42.0, axis=0)
    assert reports, 'no whole window'
    for _, report in reports:
        assert (report.suspect, report.kind, report.candidates) == ('s4', 'gain', ('s4',))
        assert report.gain_error[3] == pytest.approx(0.05, rel=0.3)
