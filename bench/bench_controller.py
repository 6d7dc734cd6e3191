"""Controller benchmark: step time (law + adaptation + allocation) and a long sigma-mod run.

``run()`` returns rows {'name', 'value', 'unit', 'target', 'note'}. Set BENCH_LONG_S to the
simulated length of the sigma-modification boundedness run (default 60 s; the brief's 10 min
is BENCH_LONG_S=600).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from positioner_control.control import SetpointSample, make_controller
from positioner_description import load_stage


def _step_times(kind: str, steps: int = 5000) -> tuple[float, float]:
    stage = load_stage()
    controller = make_controller(kind, stage)
    rng = np.random.default_rng(0)
    poses = stage.operating_pose + rng.normal(0.0, 2e-6, (steps, 6))
    rates = rng.normal(0.0, 1e-4, (steps, 6))
    setpoint = SetpointSample.hold(stage.operating_pose)
    times = np.empty(steps)
    for k in range(steps):
        start = time.perf_counter()
        controller.step(poses[k], rates[k], setpoint)
        times[k] = time.perf_counter() - start
    return float(np.median(times) * 1e6), float(np.percentile(times, 99) * 1e6)


def _long_hold(seconds: float) -> dict[str, float]:
    from positioner_control.estimation import PoseEstimator
    from positioner_sim.config import SimConfig
    from positioner_sim.simulator import Simulator

    stage = load_stage()
    sim = Simulator(stage, SimConfig(initial_pose=tuple(stage.operating_pose)))
    estimator = PoseEstimator(stage)
    controller = make_controller('asmc', stage)
    setpoint = SetpointSample.hold(stage.operating_pose)
    sample = sim.sample()
    steps = int(seconds * 1000)
    norms = np.empty((steps, 4))
    errors = np.empty((steps, 6))
    for k in range(steps):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, setpoint, est.valid)
        sample = sim.step(out.currents)
        norms[k] = out.estimate_norms
        errors[k] = sim.true_pose - setpoint.pose
    half = steps // 2
    return {
        'norm_growth': float(np.max(norms[half:].max(axis=0) / norms[:half].max(axis=0))),
        'xy_rms_um': float(np.sqrt(np.mean(errors[half:, :2] ** 2)) * 1e6),
    }


def run() -> list[dict[str, Any]]:
    """The benchmark rows."""
    rows: list[dict[str, Any]] = []
    for kind in ('asmc', 'smc', 'pid'):
        median, p99 = _step_times(kind)
        rows.append({'name': f'controller step {kind} median', 'value': round(median, 1),
                     'unit': 'us', 'target': '< 50', 'note': 'law + adaptation + allocation'})
        rows.append({'name': f'controller step {kind} p99', 'value': round(p99, 1),
                     'unit': 'us', 'target': '', 'note': 'shared 2-core machine'})
    seconds = float(os.environ.get('BENCH_LONG_S', '60'))
    long = _long_hold(seconds)
    rows.append({'name': 'asmc hold: late/early max estimate norm', 'value':
                 round(long['norm_growth'], 3), 'unit': '1', 'target': '<= 1.1',
                 'note': f'{seconds:.0f} s simulated hold, sigma-modification boundedness'})
    rows.append({'name': 'asmc hold: XY RMS error (second half)', 'value':
                 round(long['xy_rms_um'], 2), 'unit': 'um', 'target': '<= 4',
                 'note': f'{seconds:.0f} s, simulator + estimator, default noise'})
    return rows


if __name__ == '__main__':
    for row in run():
        print(row)
