"""Controller benchmark: step time, mismatch robustness (ASMC vs PID vs SMC), long sigma-mod run.

``run()`` returns rows {'name', 'value', 'unit', 'target', 'note'}. Environment:

* ``BENCH_LONG_S``: simulated length of the sigma-modification boundedness hold (default 60 s;
  the brief's 10 min is ``BENCH_LONG_S=600``, about 5 min of wall time).
* ``BENCH_ROBUSTNESS=0`` skips the robustness table (30 short closed-loop runs, ~1 min).

``python -m bench.bench_controller`` prints the rows and the robustness table as Markdown
(the table in docs/control.md was made that way).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from positioner_control.control import SetpointSample, make_controller
from positioner_description import Stage, load_stage

KINDS = ('asmc', 'pid', 'smc')
RAMP_S = 1.0
RUN_S = 3.0


def _step_times(kind: str, steps: int = 5000) -> tuple[float, float]:
    stage = load_stage()
    controller = make_controller(kind, stage)
    rng = np.random.default_rng(0)
    poses = stage.operating_pose + rng.normal(0.0, 2e-6, (steps, 6))
    rates = rng.normal(0.0, 1e-4, (steps, 6))
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    times = np.empty(steps)
    for k in range(steps):
        start = time.perf_counter()
        controller.step(poses[k], rates[k], setpoint)
        times[k] = time.perf_counter() - start
    return float(np.median(times) * 1e6), float(np.percentile(times, 99) * 1e6)


def _cases() -> dict[str, Any]:
    from positioner_sim import Mismatch

    return {
        'nominal': Mismatch(),
        'mass +30 %': Mismatch(mass_scale=1.3),
        'damping x2': Mismatch(damping_scale=2.0),
        'k_u -20 %': Mismatch(k_u_scale=0.8),
        'all together': Mismatch(mass_scale=1.3, damping_scale=2.0, k_u_scale=0.8),
    }


def _setpoint(stage: Stage, trajectory: str, t: float) -> SetpointSample:
    pose, velocity, accel = np.zeros(6), np.zeros(6), np.zeros(6)
    if trajectory == 'ramp':
        z_final = float(stage.operating_pose[2])
        pose[2] = z_final * min(t / RAMP_S, 1.0)
        velocity[2] = z_final / RAMP_S if t < RAMP_S else 0.0
        return SetpointSample(pose, velocity, accel)
    omega = 2.0 * np.pi * 0.25
    pose[:] = stage.operating_pose
    pose[1] = 1e-3 * np.sin(omega * t)
    velocity[1] = 1e-3 * omega * np.cos(omega * t)
    accel[1] = -1e-3 * omega**2 * np.sin(omega * t)
    return SetpointSample(pose, velocity, accel)


def _closed_loop(stage: Stage, kind: str, trajectory: str, mismatch: Any) -> dict[str, float]:
    """``RUN_S`` at 1 kHz, simulator + estimator with default noise; errors [um], power [mW]."""
    from positioner_control.estimation import PoseEstimator
    from positioner_sim import SimConfig, Simulator

    start = np.zeros(6) if trajectory == 'ramp' else np.array(stage.operating_pose)
    sim = Simulator(stage, SimConfig(initial_pose=tuple(start), mismatch=mismatch))
    estimator = PoseEstimator(stage)
    controller = make_controller(kind, stage)
    steps = int(RUN_S * 1000)
    errors, power = np.empty((steps, 6)), np.empty(steps)
    sample = sim.sample()
    for k in range(steps):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(
            est.pose, est.velocity, _setpoint(stage, trajectory, sample.time_s), est.valid
        )
        sample = sim.step(out.currents)
        errors[k] = sim.true_pose - _setpoint(stage, trajectory, sample.time_s).pose
        power[k] = out.coil_power_w
    if trajectory == 'ramp':
        settled = errors[-1000:]
        return {
            'xy_max_um': float(np.max(np.abs(settled[:, :2])) * 1e6),
            'z_rms_um': float(np.sqrt(np.mean(settled[:, 2] ** 2)) * 1e6),
            'power_mw': float(np.mean(power[-1000:]) * 1e3),
        }
    return {'y_rms_um': float(np.sqrt(np.mean(errors[1000:, 1] ** 2)) * 1e6)}


def robustness() -> dict[tuple[str, str], dict[str, float]]:
    """{(kind, case): metrics} for every law and mismatch case (Z ramp and Y sine)."""
    stage = load_stage()
    table: dict[tuple[str, str], dict[str, float]] = {}
    for kind in KINDS:
        for case, mismatch in _cases().items():
            table[kind, case] = {
                **_closed_loop(stage, kind, 'ramp', mismatch),
                **_closed_loop(stage, kind, 'sine', mismatch),
            }
    return table


def _cell(value: float, nominal: float | None) -> str:
    return f'{value:.2f}' if nominal is None else f'{value:.2f} ({value / nominal:.1f}x)'


def robustness_markdown(table: dict[tuple[str, str], dict[str, float]]) -> str:
    """The table as Markdown; ratios to the same law's nominal run in parentheses."""
    lines = [
        '| law | case | X,Y max err [um] | Z RMS err [um] | hover power [mW] '
        '| Y sine RMS err [um] |',
        '|---|---|---|---|---|---|',
    ]
    for (kind, case), m in table.items():
        nom = None if case == 'nominal' else table[kind, 'nominal']
        cells = [
            _cell(m[name], None if nom is None else nom[name])
            for name in ('xy_max_um', 'z_rms_um')
        ]
        lines.append(
            f'| {kind.upper()} | {case} | {cells[0]} | {cells[1]} | '
            f'{m["power_mw"]:.0f} | '
            f'{_cell(m["y_rms_um"], None if nom is None else nom["y_rms_um"])} |'
        )
    return '\n'.join(lines)


def long_hold(seconds: float) -> dict[str, Any]:
    """ASMC holding the operating pose for ``seconds`` with default noise (batch, no ROS).

    Returns the Frobenius norms of (A0, B_d0, B_u0, W_c0) hats and of their distance from
    nominal at the start, 1 min, the end and their maxima, plus the XY RMS error.
    """
    from positioner_control.estimation import PoseEstimator
    from positioner_sim import SimConfig, Simulator

    stage = load_stage()
    sim = Simulator(stage, SimConfig(initial_pose=tuple(stage.operating_pose)))
    estimator = PoseEstimator(stage)
    controller = make_controller('asmc', stage)
    nominal = controller.adaptation.nominal
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    sample = sim.sample()
    steps = int(seconds * 1000)
    norms, drift = np.empty((steps, 4)), np.empty((steps, 4))
    errors = np.empty((steps, 2))
    for k in range(steps):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, setpoint, est.valid)
        sample = sim.step(out.currents)
        norms[k] = out.estimate_norms
        if k % 100 == 0 or k == steps - 1:
            e = controller.estimates
            drift[k] = [
                float(np.linalg.norm(getattr(e, n) - getattr(nominal, n)))
                for n in ('a0', 'bd0', 'bu0', 'wc0')
            ]
        else:
            drift[k] = drift[k - 1]
        errors[k] = sim.true_pose[:2] - setpoint.pose[:2]
    minute = min(steps - 1, 60_000)
    half = steps // 2
    return {
        'norm_start': norms[0].tolist(),
        'norm_1min': norms[minute].tolist(),
        'norm_end': norms[-1].tolist(),
        'norm_max': norms.max(axis=0).tolist(),
        'drift_1min': drift[minute].tolist(),
        'drift_end': drift[-1].tolist(),
        'drift_max': drift.max(axis=0).tolist(),
        'norm_growth': float(np.max(norms[half:].max(axis=0) / norms[:half].max(axis=0))),
        'xy_rms_um': float(np.sqrt(np.mean(errors[half:] ** 2)) * 1e6),
    }


def run() -> list[dict[str, Any]]:
    """The benchmark rows."""
    rows: list[dict[str, Any]] = []
    for kind in KINDS:
        median, p99 = _step_times(kind)
        rows.append(
            {
                'name': f'controller step {kind} median',
                'value': round(median, 1),
                'unit': 'us',
                'target': '< 50',
                'note': 'law + adaptation + allocation',
            }
        )
        rows.append(
            {
                'name': f'controller step {kind} p99',
                'value': round(p99, 1),
                'unit': 'us',
                'target': '',
                'note': 'shared 2-core machine',
            }
        )
    if os.environ.get('BENCH_ROBUSTNESS', '1') != '0':
        table = robustness()
        for (kind, case), m in table.items():
            rows.append(
                {
                    'name': f'{kind} {case}: ramp XY max / Z RMS / sine Y RMS',
                    'value': f'{m["xy_max_um"]:.2f} / {m["z_rms_um"]:.2f} / {m["y_rms_um"]:.2f}',
                    'unit': 'um',
                    'target': '<= 2x nominal (asmc)',
                    'note': f'hover {m["power_mw"]:.0f} mW; 3 s runs',
                }
            )
    seconds = float(os.environ.get('BENCH_LONG_S', '60'))
    long = long_hold(seconds)
    rows.append(
        {
            'name': 'asmc hold: late/early max estimate norm',
            'value': round(long['norm_growth'], 3),
            'unit': '1',
            'target': '<= 1.1',
            'note': f'{seconds:.0f} s simulated hold, sigma-modification boundedness',
        }
    )
    rows.append(
        {
            'name': 'asmc hold: max |hat - nominal| (A0, Bd0, Bu0, Wc0)',
            'value': ' / '.join(f'{v:.3g}' for v in long['drift_max']),
            'unit': 'SI',
            'target': 'bounded',
            'note': f'{seconds:.0f} s; end: ' + ' / '.join(f'{v:.3g}' for v in long['drift_end']),
        }
    )
    rows.append(
        {
            'name': 'asmc hold: XY RMS error (second half)',
            'value': round(long['xy_rms_um'], 2),
            'unit': 'um',
            'target': '<= 4',
            'note': f'{seconds:.0f} s, simulator + estimator, default noise',
        }
    )
    return rows


if __name__ == '__main__':
    import sys

    if sys.argv[1:] == ['long']:
        print(long_hold(float(os.environ.get('BENCH_LONG_S', '600'))))
    elif sys.argv[1:] == ['table']:
        print(robustness_markdown(robustness()))
    else:
        for row in run():
            print(row)
