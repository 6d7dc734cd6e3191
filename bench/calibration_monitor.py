"""The online calibration monitor in the batch closed loop: detection of each sensor's error.

Each case is one batch closed loop (no ROS), as ``bench.estimator_closed_loop``: the simulator
on its default plant profile ('lab'), seed fixed, 1 kHz, from the operating pose; the 'model'
estimator at its default corner; the ASMC with its default gains; the paper's 2 mm p-p,
0.25 Hz y sine (or the hold). The simulator's sensor calibration error
(``SimConfig.sensor_gain_error`` / ``sensor_offset_error_m``: the sensor reads ``(1 + g) d +
b``) is on one sensor from t = 0. The monitor (``estimation.calibration_monitor``, default
config) takes every corrected sample; a case reports the first warning (time, named sensor,
kind, estimate) and, at the end, the named sensor's statistics.

``python -m bench.calibration_monitor [--seconds S] [--seed N]`` prints the Markdown table of
docs/estimation.md.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.estimator_closed_loop import SINE_AMPLITUDE_M, SINE_HZ
from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_control.estimation import EstimatorConfig, ModelPoseEstimator
from positioner_control.estimation.calibration_monitor import (
    CalibrationMonitor,
    CalibrationMonitorConfig,
)
from positioner_control.trajectory import steady_sine
from positioner_description import Stage, load_stage

SEED = 1
SECONDS = 60.0
GAIN_ERROR = 0.05
OFFSET_ERROR_M = 20e-6


@dataclass(frozen=True)
class Fault:
    """One sensor's calibration error (index 0..5; gain [1], offset [m]); with ``step_at_s``
    the offset is added to the sensor's readings from then on (a sensor knocked during the
    run), else the simulator's calibration error holds from t = 0."""

    sensor: int | None = None
    gain: float = 0.0
    offset_m: float = 0.0
    step_at_s: float = 0.0

    @property
    def label(self) -> str:
        if self.sensor is None:
            return 'healthy'
        name = f's{self.sensor + 1}'
        if self.gain:
            return f'{name} gain {self.gain:+.0%}'
        when = f' from {self.step_at_s:g} s' if self.step_at_s else ''
        return f'{name} offset {1e6 * self.offset_m:+.0f} um{when}'


def run(
    stage: Stage,
    fault: Fault,
    sine: bool = True,
    seconds: float = SECONDS,
    seed: int = SEED,
    config: CalibrationMonitorConfig | None = None,
) -> dict[str, Any]:
    """One closed loop with the monitor; the first warning and the final report."""
    from positioner_sim import SimConfig, Simulator

    gains, offsets = [0.0] * 6, [0.0] * 6
    step = np.zeros(6)
    if fault.sensor is not None and fault.step_at_s:
        step[fault.sensor] = fault.offset_m
    elif fault.sensor is not None:
        gains[fault.sensor], offsets[fault.sensor] = fault.gain, fault.offset_m
    sim = Simulator(
        stage,
        SimConfig(
            seed=seed,
            initial_pose=tuple(stage.operating_pose),
            sensor_gain_error=tuple(gains),
            sensor_offset_error_m=tuple(offsets),
        ),
    )
    estimator = ModelPoseEstimator(stage, EstimatorConfig(filter='model'))
    monitor = CalibrationMonitor(stage, estimator.design, config)
    controller = make_controller('asmc', stage, ControllerConfig())
    rest = SetpointSample.at_rest(stage.operating_pose)
    first: dict[str, Any] | None = None
    warned_blocks = blocks = 0
    sample = sim.sample()
    disturbance = []
    peak = np.zeros(3)
    for _ in range(int(round(seconds * 1000.0))):
        setpoint = (
            steady_sine(stage.operating_pose, 1, SINE_AMPLITUDE_M, SINE_HZ, sample.time_s)
            if sine
            else rest
        )
        distance = sample.distance
        if fault.step_at_s and sample.time_s >= fault.step_at_s:
            distance = distance + step
        est = estimator.update(distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, setpoint, est.valid)
        estimator.apply(out.currents)
        if est.valid and est.accepted:
            disturbance.append(est.disturbance)
            if monitor.update(est.innovation, est.disturbance, est.pose):
                report = monitor.report
                blocks += report.ready
                peak = np.maximum(
                    peak,
                    [
                        np.max(np.abs(report.offset_z)),
                        np.max(np.abs(report.gain_t)),
                        np.max(report.offset_cusum),
                    ],
                )
                if report.suspect is not None:
                    warned_blocks += 1
                    if first is None:
                        first = {'time_s': sample.time_s, 'report': report}
        sample = sim.step(out.currents)
    return {
        'fault': fault,
        'first': first,
        'final': monitor.report,
        'warned_fraction': warned_blocks / max(blocks, 1),
        'peak': peak,
        'disturbance_mean': np.mean(disturbance[2000:], axis=0),
    }


def markdown(results: list[dict[str, Any]], healthy: dict[str, Any]) -> str:
    """The detection table of docs/estimation.md."""
    lines = [
        '| error | motion | first warning [s] | named | estimate | final g, t of the sensor '
        '| final z, bias of the sensor | peak z, t, CUSUM (all) | windows warning '
        '| mean disturbance change [mN, mN m] |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in results:
        fault, final = r['fault'], r['final']
        i = fault.sensor if fault.sensor is not None else 0
        first = r['first']
        when = f'{first["time_s"]:.1f}' if first else 'none'
        named = f'{first["report"].suspect} ({first["report"].kind})' if first else '-'
        estimate = first['report'].message.split(': ', 1)[-1] if first else '-'
        change = 1e3 * (r['disturbance_mean'] - healthy['disturbance_mean'])
        lines.append(
            f'| {fault.label} | {r["motion"]} | {when} | {named} | {estimate} | '
            f'{final.gain_error[i]:+.3f}, {final.gain_t[i]:.1f} | '
            f'{final.offset_z[i]:+.1f}, {1e6 * final.bias_m[i]:+.3f} um | '
            f'{r["peak"][0]:.1f}, {r["peak"][1]:.1f}, {r["peak"][2]:.1f} | '
            f'{100 * r["warned_fraction"]:.0f} % | '
            f'{", ".join(f"{v:+.3f}" for v in change)} |'
        )
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench.calibration_monitor')
    parser.add_argument('--seconds', type=float, default=SECONDS, help='run length [s]')
    parser.add_argument('--seed', type=int, default=SEED, help='simulator seed')
    parser.add_argument('--hold', action='store_true', help='hold the pose (no y sine)')
    parser.add_argument(
        '--only', default='all', choices=('all', 'gain', 'offset', 'step', 'healthy')
    )
    parser.add_argument('--step-at', type=float, default=45.0, help="'step': offset from [s]")
    args = parser.parse_args(argv)
    stage = load_stage()
    motion = 'hold' if args.hold else 'y sine'
    faults = [Fault()]
    if args.only in ('all', 'gain'):
        faults += [Fault(i, gain=GAIN_ERROR) for i in range(6)] + [Fault(5, gain=-GAIN_ERROR)]
    if args.only in ('all', 'offset'):
        faults += [Fault(i, offset_m=OFFSET_ERROR_M) for i in range(6)]
    if args.only == 'step':
        faults += [Fault(i, offset_m=OFFSET_ERROR_M, step_at_s=args.step_at) for i in range(6)]
    results = []
    for fault in faults:
        result = run(stage, fault, not args.hold, args.seconds, args.seed)
        result['motion'] = motion
        results.append(result)
        print(markdown([result], results[0]).splitlines()[-1], flush=True)
    print(markdown(results, results[0]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
