"""Pose estimator benchmark: compute time per sample, round-trip accuracy, noise and lag.

``run()`` returns rows {'name', 'value', 'unit', 'target', 'note'}. Compute time is measured
on the paper's 0.25 Hz, 2 mm y sine with the description's sensor noise (2 um RMS, rounded to
1 um), 20 000 samples (BENCH_ESTIMATOR_SAMPLES to change), wall clock and thread CPU time, for
the compiled :class:`PoseEstimator` and the numpy oracle :class:`PoseEstimatorOracle`
interleaved sample by sample in the same run (same load on both). The node's per-message
overhead and the start-up costs (cold numba compile, warm import) are measured in fresh
child interpreters (``bench/estimator_startup.py``). The kinematic and the input-aware
('model') filter are timed side by side, and compared in the batch closed loop with the ASMC
on the lab plant (``bench/estimator_closed_loop.py``).
"""

from __future__ import annotations

import itertools
import math
import os
import tempfile
import time
from typing import Any

import numpy as np

from bench.estimator_startup import run_child
from positioner_control.estimation import (
    FILTER_KINDS,
    EstimatorConfig,
    PoseEstimator,
    frequency_response,
    make_estimator,
    solve_pose,
    warm_up,
)
from positioner_control.reference import PoseEstimatorOracle
from positioner_description import Stage, load_stage, sensor_readings

DT_S = 1e-3
SINE_HZ = 0.25
SINE_AMPLITUDE_M = 2e-3


def _sine_samples(stage: Stage, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    times = np.arange(count) * DT_S
    truth = np.tile(np.array(stage.operating_pose), (count, 1))
    truth[:, 1] = SINE_AMPLITUDE_M * np.sin(2.0 * math.pi * SINE_HZ * times)
    clean = np.array([sensor_readings(stage, pose) for pose in truth])
    noisy = clean + rng.normal(0.0, stage.sensor_noise_rms_m, clean.shape)
    return truth, np.round(noisy / stage.sensor_resolution_m) * stage.sensor_resolution_m


def _timed_run(
    stage: Stage, readings: np.ndarray, status: np.ndarray, reference: bool = False
) -> list[dict[str, Any]]:
    """The estimator (and the reference, interleaved sample by sample) on the samples."""
    estimators = [PoseEstimator(stage)] + ([PoseEstimatorOracle(stage)] if reference else [])
    count = len(readings)
    runs = [
        {
            'wall_us': np.empty(count),
            'cpu_us': np.empty(count),
            'poses': np.empty((count, 6)),
            'velocities': np.empty((count, 6)),
            'iterations': np.empty(count, dtype=int),
        }
        for _ in estimators
    ]
    for k in range(count):
        for estimator, run in zip(estimators, runs, strict=True):
            wall_start, cpu_start = time.perf_counter_ns(), time.thread_time_ns()
            estimate = estimator.update(readings[k], status, k * DT_S)
            run['cpu_us'][k] = (time.thread_time_ns() - cpu_start) / 1e3
            run['wall_us'][k] = (time.perf_counter_ns() - wall_start) / 1e3
            run['poses'][k] = estimate.pose
            run['velocities'][k] = estimate.velocity
            run['iterations'][k] = estimate.iterations
    return runs


def _round_trip_error(stage: Stage) -> tuple[float, float, int]:
    axes = [
        np.linspace(lo, hi, 3)
        for lo, hi in zip(stage.travel_lower, stage.travel_upper, strict=True)
    ]
    worst_m = worst_rad = 0.0
    most_iterations = 0
    for values in itertools.product(*axes):
        pose = np.array(values)
        solved, _, iterations = solve_pose(stage, sensor_readings(stage, pose))
        worst_m = max(worst_m, float(np.max(np.abs(solved[:3] - pose[:3]))))
        worst_rad = max(worst_rad, float(np.max(np.abs(solved[3:] - pose[3:]))))
        most_iterations = max(most_iterations, iterations)
    return worst_m, worst_rad, most_iterations


def _timing_rows(
    stage: Stage, readings: np.ndarray
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    ok = np.zeros(6, dtype=np.uint8)
    warm_up(stage)
    (nominal,) = _timed_run(stage, readings, ok)
    interleaved, reference = _timed_run(stage, readings, ok, reference=True)
    flagged = ok.copy()
    flagged[2] = 3
    coasting, coasting_reference = _timed_run(stage, readings[:5000], flagged, reference=True)
    count = len(readings)
    agreement = float(np.max(np.abs(interleaved['poses'] - reference['poses'])))
    speed_up = np.median(reference['cpu_us']) / np.median(interleaved['cpu_us'])
    share_two = float(np.mean(nominal['iterations'] >= 2) * 100)
    load = f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores'

    def stats(run: dict[str, Any], key: str) -> str:
        return f'{np.median(run[key]):.2f} / {np.percentile(run[key], 99):.1f}'

    rows = [
        {
            'name': 'update median (thread CPU)',
            'value': float(np.median(nominal['cpu_us'])),
            'unit': 'us',
            'target': '<= 12',
            'note': f'compiled kernel alone, time.thread_time_ns, {count} samples, all OK',
        },
        {
            'name': 'update p99 (thread CPU)',
            'value': float(np.percentile(nominal['cpu_us'], 99)),
            'unit': 'us',
            'target': '< 50',
            'note': 'includes Jacobian refreshes',
        },
        {
            'name': 'update median / p99 (wall)',
            'value': stats(nominal, 'wall_us'),
            'unit': 'us',
            'target': '< 50',
            'note': f'shared machine, {load}: p99 includes preemption',
        },
        {
            'name': 'interleaved: kernel / numpy reference median (thread CPU)',
            'value': f'{np.median(interleaved["cpu_us"]):.2f} / '
            f'{np.median(reference["cpu_us"]):.2f}',
            'unit': 'us',
            'target': '',
            'note': 'kernel and PoseEstimatorOracle (the previous implementation) on the same '
            f'samples, alternating: kernel {speed_up:.1f}x faster',
        },
        {
            'name': 'interleaved: kernel / numpy reference p99 (thread CPU)',
            'value': f'{np.percentile(interleaved["cpu_us"], 99):.1f} / '
            f'{np.percentile(reference["cpu_us"], 99):.1f}',
            'unit': 'us',
            'target': '',
            'note': "same run; the reference's allocations and cache use inflate both p99",
        },
        {
            'name': 'numpy reference update median / p99 (wall)',
            'value': stats(reference, 'wall_us'),
            'unit': 'us',
            'target': '',
            'note': 'same run',
        },
        {
            'name': 'kernel vs reference, worst pose difference',
            'value': agreement,
            'unit': 'm / rad',
            'target': '<= 1e-12',
            'note': f'{count} filtered poses of the run above',
        },
        {
            'name': 'samples needing 2+ Gauss-Newton steps',
            'value': share_two,
            'unit': '%',
            'target': '',
            'note': 'tolerance 10 nm, then one unevaluated polishing step',
        },
        {
            'name': 'update median, one sensor flagged (thread CPU)',
            'value': float(np.median(coasting['cpu_us'])),
            'unit': 'us',
            'target': '< 50',
            'note': 'coasting path (no solve); numpy reference '
            f'{np.median(coasting_reference["cpu_us"]):.1f} us',
        },
    ]
    return rows + _node_rows() + _startup_rows(), nominal


def _node_rows() -> list[dict[str, Any]]:
    node = run_child('node')
    return [
        {
            'name': 'node callback median / p99 without publish (thread CPU)',
            'value': f'{node["without_publish_p50"]:.2f} / {node["without_publish_p99"]:.1f}',
            'unit': 'us',
            'target': '',
            'note': 'PoseEstimatorNode._on_sensors: SensorReadings -> update -> PlatenState; '
            f'update alone {node["update_p50"]:.2f} us in the same process',
        },
        {
            'name': 'node callback median / p99 with publish (thread CPU)',
            'value': f'{node["with_publish_p50"]:.2f} / {node["with_publish_p99"]:.1f}',
            'unit': 'us',
            'target': '',
            'note': "the same plus rclpy's publish (no subscriber): the difference is rclpy",
        },
    ]


def _startup_rows() -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory(prefix='numba_cold_') as empty_cache:
        cold = run_child('startup', {'NUMBA_CACHE_DIR': empty_cache})
        warm = run_child('startup', {'NUMBA_CACHE_DIR': empty_cache})
    return [
        {
            'name': 'cold numba compile: first update / the rest of warm_up()',
            'value': f'{cold["first_s"]:.1f} / {cold["warm_up_s"]:.1f}',
            'unit': 's',
            'target': '',
            'note': 'empty NUMBA_CACHE_DIR: PoseEstimator() + first update compile the kernels; '
            'warm_up() adds the other argument types (8 signatures)',
        },
        {
            'name': 'warm start: import node module / first update',
            'value': f'{warm["import_s"]:.2f} / {warm["first_s"]:.2f}',
            'unit': 's',
            'target': '',
            'note': 'numba cache filled: the first update only loads it; import includes '
            f'rclpy, numpy, scipy, numba (warm_up() then {warm["warm_up_s"]:.2f} s)',
        },
    ]


def _accuracy_rows(
    stage: Stage, truth: np.ndarray, nominal: dict[str, Any], estimator: PoseEstimator
) -> list[dict[str, Any]]:
    settled = slice(500, None)
    pose_rms = np.sqrt(np.mean((nominal['poses'][settled] - truth[settled]) ** 2, axis=0))
    omega = 2.0 * math.pi * SINE_HZ
    times = np.arange(len(truth)) * DT_S
    velocity_true = SINE_AMPLITUDE_M * omega * np.cos(omega * times)
    velocity_rms = float(
        np.sqrt(np.mean((nominal['velocities'][settled, 1] - velocity_true[settled]) ** 2))
    )
    gain = estimator.filter_gain[:, 1]
    response = frequency_response(gain, DT_S, SINE_HZ)
    lag_us = float(-np.angle(response[1] / (1j * omega)) / omega * 1e6)
    frequencies = np.linspace(1.0, 200.0, 4000)
    magnitude = np.array([abs(frequency_response(gain, DT_S, f)[0]) for f in frequencies])
    bandwidth = float(frequencies[np.argmax(magnitude < 1.0 / math.sqrt(2.0))])
    worst_m, worst_rad, most_iterations = _round_trip_error(stage)
    return [
        {
            'name': 'round trip worst error, translation',
            'value': worst_m * 1e9,
            'unit': 'nm',
            'target': '< 1',
            'note': f'3^6 grid over the travel, <= {most_iterations} steps',
        },
        {
            'name': 'round trip worst error, rotation',
            'value': worst_rad * 1e9,
            'unit': 'nrad',
            'target': '< 1',
            'note': 'same grid',
        },
        {
            'name': 'single-sample pose noise y',
            'value': estimator.pose_noise_std[1] * 1e6,
            'unit': 'um',
            'target': '',
            'note': 'sqrt(2^2 + 1/12) um through J^-1 (s6 alone)',
        },
        {
            'name': 'filtered pose RMS error y',
            'value': float(pose_rms[1] * 1e6),
            'unit': 'um',
            'target': '< 1',
            'note': '2 mm 0.25 Hz y sine, 20 Hz corner',
        },
        {
            'name': 'filtered pose RMS error x / z',
            'value': f'{pose_rms[0] * 1e6:.2f} / {pose_rms[2] * 1e6:.2f}',
            'unit': 'um',
            'target': '',
            'note': 'same run',
        },
        {
            'name': 'filtered rotation RMS psi / phi / theta',
            'value': ' / '.join(f'{v * 1e6:.1f}' for v in pose_rms[3:]),
            'unit': 'urad',
            'target': '',
            'note': 'same run',
        },
        {
            'name': 'velocity RMS error y',
            'value': velocity_rms * 1e6,
            'unit': 'um/s',
            'target': '',
            'note': f'peak velocity {SINE_AMPLITUDE_M * omega * 1e6:.0f} um/s',
        },
        {
            'name': 'velocity lag at 0.25 Hz (filter response)',
            'value': lag_us,
            'unit': 'us',
            'target': '',
            'note': 'phase of v_est / v_true',
        },
        {
            'name': 'position bandwidth (-3 dB)',
            'value': bandwidth,
            'unit': 'Hz',
            'target': '',
            'note': '20 Hz corner: third-order type-3 filter, peak ~1.5 near 30 Hz',
        },
    ]


def _filter_timing_rows(stage: Stage, readings: np.ndarray) -> list[dict[str, Any]]:
    """``update`` + ``apply`` of the kinematic and the input-aware ('model') filter, the two
    interleaved sample by sample, thread CPU time (the currents: the bias)."""
    from positioner_control.control.model import nominal_model

    estimators = {k: make_estimator(stage, EstimatorConfig(filter=k)) for k in FILTER_KINDS}
    bias = nominal_model(stage).bias_currents
    status = np.zeros(6, dtype=np.uint8)
    times: dict[str, list[int]] = {kind: [] for kind in estimators}
    clock = time.thread_time_ns
    for k, sample in enumerate(readings):
        for kind, estimator in estimators.items():
            start = clock()
            estimator.update(sample, status, k * DT_S)
            estimator.apply(bias)
            times[kind].append(clock() - start)
    return [
        {
            'name': f'{kind} filter: update + apply median',
            'value': round(float(np.median(times[kind])) / 1e3, 2),
            'unit': 'us',
            'target': '',
            'note': f'{len(readings)} samples of the y sine, the filters interleaved; the '
            'model filter runs the kinematic measurement step plus its own compiled step',
        }
        for kind in estimators
    ]


def run() -> list[dict[str, Any]]:
    """Measure the estimator; see the module docstring."""
    from bench.estimator_closed_loop import rows as closed_loop_rows

    stage = load_stage()
    count = int(os.environ.get('BENCH_ESTIMATOR_SAMPLES', '20000'))
    truth, readings = _sine_samples(stage, count, seed=1)
    rows, nominal = _timing_rows(stage, readings)
    return (
        rows
        + _filter_timing_rows(stage, readings)
        + _accuracy_rows(stage, truth, nominal, PoseEstimator(stage))
        + closed_loop_rows()
    )


if __name__ == '__main__':
    for row in run():
        print(row)
