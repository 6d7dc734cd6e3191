"""Pose estimator benchmark: compute time per sample, round-trip accuracy, noise and lag.

``run()`` returns rows {'name', 'value', 'unit', 'target', 'note'}. Compute time is measured
on the paper's 0.25 Hz, 2 mm y sine with the description's sensor noise (2 um RMS, rounded to
1 um), 20 000 samples (BENCH_ESTIMATOR_SAMPLES to change), wall clock and thread CPU time.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from typing import Any

import numpy as np

from positioner_control.estimation import PoseEstimator, frequency_response, solve_pose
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


def _timed_run(stage: Stage, readings: np.ndarray, status: np.ndarray) -> dict[str, Any]:
    estimator = PoseEstimator(stage)
    count = len(readings)
    wall = np.empty(count)
    cpu = np.empty(count)
    poses = np.empty((count, 6))
    velocities = np.empty((count, 6))
    iterations = np.empty(count, dtype=int)
    for k in range(count):
        wall_start, cpu_start = time.perf_counter_ns(), time.thread_time_ns()
        estimate = estimator.update(readings[k], status, k * DT_S)
        cpu[k] = time.thread_time_ns() - cpu_start
        wall[k] = time.perf_counter_ns() - wall_start
        poses[k], velocities[k], iterations[k] = (
            estimate.pose,
            estimate.velocity,
            estimate.iterations,
        )
    return {
        'wall_us': wall / 1e3,
        'cpu_us': cpu / 1e3,
        'poses': poses,
        'velocities': velocities,
        'iterations': iterations,
    }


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
    nominal = _timed_run(stage, readings, ok)
    flagged = ok.copy()
    flagged[2] = 3
    coasting = _timed_run(stage, readings[:5000], flagged)
    count = len(readings)
    share_two = float(np.mean(nominal['iterations'] >= 2) * 100)
    rows = [
        {
            'name': 'update median (wall)',
            'value': float(np.median(nominal['wall_us'])),
            'unit': 'us',
            'target': '< 50',
            'note': f'{count} samples, all sensors OK',
        },
        {
            'name': 'update p99 (wall)',
            'value': float(np.percentile(nominal['wall_us'], 99)),
            'unit': 'us',
            'target': '< 50',
            'note': f'shared machine, load average {os.getloadavg()[0]:.1f} on '
            f'{os.cpu_count()} cores: includes preemption',
        },
        {
            'name': 'update median (thread CPU)',
            'value': float(np.median(nominal['cpu_us'])),
            'unit': 'us',
            'target': '< 50',
            'note': 'time.thread_time_ns',
        },
        {
            'name': 'update p99 (thread CPU)',
            'value': float(np.percentile(nominal['cpu_us'], 99)),
            'unit': 'us',
            'target': '< 50',
            'note': 'includes Jacobian refreshes',
        },
        {
            'name': 'samples needing 2+ Gauss-Newton steps',
            'value': share_two,
            'unit': '%',
            'target': '',
            'note': 'tolerance 10 nm, then one unevaluated polishing step',
        },
        {
            'name': 'update median, one sensor flagged',
            'value': float(np.median(coasting['wall_us'])),
            'unit': 'us',
            'target': '< 50',
            'note': 'coasting path (no solve)',
        },
    ]
    return rows, nominal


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


def run() -> list[dict[str, Any]]:
    """Measure the estimator; see the module docstring."""
    stage = load_stage()
    count = int(os.environ.get('BENCH_ESTIMATOR_SAMPLES', '20000'))
    truth, readings = _sine_samples(stage, count, seed=1)
    rows, nominal = _timing_rows(stage, readings)
    return rows + _accuracy_rows(stage, truth, nominal, PoseEstimator(stage))


if __name__ == '__main__':
    for row in run():
        print(row)
