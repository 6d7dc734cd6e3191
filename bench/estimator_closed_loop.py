"""Kinematic vs input-aware ('model') pose estimator in the batch closed loop with the ASMC.

Each case is one batch closed loop (no ROS): the simulator on its default plant profile
('lab': one period of actuation delay, floor vibration, current noise, force ripple, drift),
default sensor noise, seed fixed, 1 kHz; the estimator of the case (``EstimatorConfig.filter``
and its corner); the ASMC with its default gains, or with ``lambda_gain`` and ``k_gain``
scaled together. Two runs per case, each from the operating pose:

* y sine: the paper's 2 mm p-p, 0.25 Hz y sine (sec. 5.2) for ``SINE_S``; RMS error of y and
  of psi, phi, theta after ``SETTLE_S``;
* hold then step: hold the operating pose, RMS y error over ``HOLD_S`` after ``SETTLE_S``;
  then a 20 mN +y force step on the platen (``WrenchDisturbance('step')``), the peak |y
  error| over ``AFTER_S``.

Every error from two sources (docs/bags.md): ``truth`` (the simulator's pose) and ``raw``
(the pose solved from each sample alone, no filter: the estimator's ``measured_pose``).
``python -m bench.estimator_closed_loop [--seed N]`` prints the Markdown table of
docs/estimation.md; ``python -m bench estimator`` adds :func:`rows` (seeds 0-2) to its own.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_control.estimation import EstimatorConfig, make_estimator
from positioner_control.trajectory import steady_sine
from positioner_description import Stage, load_stage

SETTLE_S = 1.0
SINE_S = 10.0
HOLD_S = 3.0
AFTER_S = 1.5
STEP_FORCE_N = 0.02
SINE_AMPLITUDE_M = 1e-3
SINE_HZ = 0.25
SEED = 1
RATE_HZ = 1000.0


@dataclass(frozen=True)
class Case:
    """One estimator and ASMC gain setting: the filter, its corner per DOF [Hz] and the factor
    on the default ``lambda_gain`` and ``k_gain`` per DOF."""

    filter: str
    corner_hz: tuple[float, ...]
    gain_scale: tuple[float, ...] = (1.0,) * 6

    @property
    def label(self) -> str:
        """The case's filter and corners."""
        return f'{self.filter} {_vector(self.corner_hz)} Hz'

    def estimator_config(self) -> EstimatorConfig:
        """The estimator of the case (the other fields at their defaults)."""
        if self.filter == 'model':
            return EstimatorConfig(filter='model', model_corner_hz=self.corner_hz)
        return EstimatorConfig(filter_corner_hz=self.corner_hz)

    def controller_config(self) -> ControllerConfig:
        """The ASMC default gains with Lambda and K scaled per DOF by ``gain_scale``."""
        defaults = ControllerConfig()
        scale = np.array(self.gain_scale)
        return defaults.replaced(
            lambda_gain=tuple(float(v) for v in scale * defaults.lambda_gain),
            k_gain=tuple(float(v) for v in scale * defaults.k_gain),
        )


def _vector(values: tuple[float, ...]) -> str:
    """``20`` when all six agree, else ``70/70/70/60/60/95``."""
    if len(set(values)) == 1:
        return f'{values[0]:g}'
    return '/'.join(f'{v:g}' for v in values)


RETUNED = (1.7, 1.7, 1.7, 2.0, 2.0, 1.5)
"""ASMC Lambda and K factors retuned for a fast estimator (translations x1.7, psi and phi x2,
theta x1.5), from sweeps of both filters on this loop."""
CASES = (
    Case('kinematic', (20.0,) * 6),
    Case('model', (20.0,) * 6),
    Case('model', (5.0,) * 6),
    Case('kinematic', (95.0,) * 6, RETUNED),
    Case('model', (95.0,) * 6, RETUNED),
    Case('model', (70.0, 70.0, 70.0, 60.0, 60.0, 95.0), RETUNED),
)
"""The cases of :func:`run`: today's default; the model filter at the default corner and at
5 Hz with the default gains; both filters fast with the ASMC retuned."""
SEEDS = (0, 1, 2)
"""The simulator seeds of every case (the table's figures: seed 1; the rows: the range)."""


def loop(
    stage: Stage,
    case: Case,
    sine: bool,
    seconds: float,
    step_at_s: float = math.inf,
    seed: int = SEED,
) -> dict[str, np.ndarray]:
    """One batch closed loop; per sample the true and raw pose errors (n, 6) and the step's
    CPU time of the estimator + controller [s] (n,)."""
    from positioner_sim import SimConfig, Simulator, WrenchDisturbance

    force = (0.0, STEP_FORCE_N, 0.0, 0.0, 0.0, 0.0)
    disturbances = (
        (WrenchDisturbance('step', force, start_s=step_at_s),) if math.isfinite(step_at_s) else ()
    )
    sim = Simulator(
        stage,
        SimConfig(seed=seed, initial_pose=tuple(stage.operating_pose), disturbances=disturbances),
    )
    estimator = make_estimator(stage, case.estimator_config())
    controller = make_controller('asmc', stage, case.controller_config())
    rest = SetpointSample.at_rest(stage.operating_pose)
    steps = int(round(seconds * RATE_HZ))
    truth, raw, cpu = np.empty((steps, 6)), np.empty((steps, 6)), np.empty(steps)
    sample = sim.sample()
    clock = time.thread_time
    wave = partial(steady_sine, stage.operating_pose, 1, SINE_AMPLITUDE_M, SINE_HZ)  # y sine
    for k in range(steps):
        setpoint = wave(sample.time_s) if sine else rest
        start = clock()
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, setpoint, est.valid)
        estimator.apply(out.currents)
        cpu[k] = clock() - start
        raw[k] = est.measured_pose - setpoint.pose
        sample = sim.step(out.currents)
        truth[k] = sim.true_pose - (wave(sample.time_s) if sine else rest).pose
    return {'truth': truth, 'raw': raw, 'cpu_s': cpu}


def _rms(values: np.ndarray) -> np.ndarray:
    return np.asarray(np.sqrt(np.mean(values**2, axis=0)), dtype=np.float64)


def measure(stage: Stage, case: Case, seed: int = SEED) -> dict[str, Any]:
    """The case's figures [um, urad, us] from both sources (module docstring)."""
    first = int(SETTLE_S * RATE_HZ)
    sine = loop(stage, case, True, SINE_S, seed=seed)
    step_at = SETTLE_S + HOLD_S
    held = loop(stage, case, False, step_at + AFTER_S, step_at, seed)
    cut = int(step_at * RATE_HZ)
    result: dict[str, Any] = {'case': case, 'seed': seed}
    for source in ('truth', 'raw'):
        rms = _rms(sine[source][first:])
        result[source] = {
            'sine_y_um': 1e6 * rms[1],
            'sine_rot_urad': tuple(1e6 * rms[3:]),
            'hold_y_um': 1e6 * float(_rms(held[source][first:cut])[1]),
            'step_peak_um': 1e6 * float(np.max(np.abs(held[source][cut:, 1]))),
        }
    result['cpu_us'] = 1e6 * float(np.median(np.concatenate([sine['cpu_s'], held['cpu_s']])))
    return result


def markdown(results: list[dict[str, Any]]) -> str:
    """The side-by-side table of docs/estimation.md."""
    lines = [
        '| case: filter, corner | ASMC Lambda, K factor | source | y sine RMS [um] '
        '| psi, phi, theta RMS in the sine [urad] | hold y RMS [um] | 20 mN step peak y [um] '
        '| estimator + ASMC [us] |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for r in results:
        for source in ('truth', 'raw'):
            m = r[source]
            rot = ', '.join(f'{v:.1f}' for v in m['sine_rot_urad'])
            lines.append(
                f'| {r["case"].label} | {_vector(r["case"].gain_scale)} | {source} | '
                f'{m["sine_y_um"]:.3f} | {rot} | '
                f'{m["hold_y_um"]:.3f} | {m["step_peak_um"]:.1f} | {r["cpu_us"]:.1f} |'
            )
    return '\n'.join(lines)


def _range(results: list[dict[str, Any]], key: str) -> str:
    values = [r['truth'][key] for r in results]
    return f'{min(values):.3g}-{max(values):.3g}'


def rows(cases: tuple[Case, ...] = CASES, seeds: tuple[int, ...] = SEEDS) -> list[dict[str, Any]]:
    """Benchmark rows: per case the true figures of seed ``SEED`` against the project's
    targets, the range over ``seeds`` and the raw figures in the note."""
    stage = load_stage()
    out: list[dict[str, Any]] = []
    for case in cases:
        results = [measure(stage, case, seed) for seed in seeds]
        result = next(r for r in results if r['seed'] == SEED)
        truth, raw = result['truth'], result['raw']
        rot = '/'.join(f'{v:.1f}' for v in truth['sine_rot_urad'])
        out.append(
            {
                'name': f'closed loop lab plant, {case.label}, ASMC x{_vector(case.gain_scale)}: '
                'y sine / hold RMS / 20 mN step peak (true)',
                'value': f'{truth["sine_y_um"]:.3f} / {truth["hold_y_um"]:.3f} / '
                f'{truth["step_peak_um"]:.1f}',
                'unit': 'um',
                'target': '<= 0.5 / <= 0.5 / <= 25',
                'note': f'seed {SEED}; seeds {seeds}: {_range(results, "sine_y_um")} / '
                f'{_range(results, "hold_y_um")} / {_range(results, "step_peak_um")}; '
                f'sine psi/phi/theta {rot} urad (target <= 5); raw: '
                f'{raw["sine_y_um"]:.2f} / {raw["hold_y_um"]:.2f} / {raw["step_peak_um"]:.1f} um; '
                f'estimator + ASMC {result["cpu_us"]:.1f} us median',
            }
        )
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench.estimator_closed_loop')
    parser.add_argument('--seed', type=int, default=SEED, help='simulator seed')
    args = parser.parse_args(argv)
    stage = load_stage()
    print(markdown([measure(stage, case, args.seed) for case in CASES]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
