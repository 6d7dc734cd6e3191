"""Baselines' trade-off curves: hold noise vs the peak of a 20 mN force step, per control law.

For each law (ASMC, PID with anti-windup 'pid_aw', LQG) one aggressiveness knob is swept:

* ASMC: ``lambda_gain`` and ``k_gain`` scaled together (the closed-loop bandwidth, eq. 17-19);
* PID: ``pid_bandwidth``, the triple pole of the pole-placement rule (control/pid.py);
* LQG: ``lqg_observer_bandwidth`` omega_o with the LQR corner ``lqg_bandwidth`` = omega_o / 4
  (control/lqg.py).

Each point is one batch closed loop (no ROS): the simulator (``SimConfig`` defaults: its
default plant and sensor noise, seed fixed) at 1 kHz, the pose estimator, the controller,
starting at the operating pose. After ``SETTLE_S`` the hold noise is the RMS true y error
over ``HOLD_S``; then a 20 mN force step on the platen in +y (the simulator's public
``WrenchDisturbance('step', ...)``) and its response's peak |true y error| over ``AFTER_S``.

``run()`` returns the rows (one per point, and per law the step peak interpolated at the
ASMC's default hold noise). ``python -m bench.bench_baselines [--png PATH]`` prints the
Markdown table of docs/control.md and draws the curves.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_description import Stage, load_stage

SETTLE_S = 0.5
HOLD_S = 3.0
AFTER_S = 1.5
STEP_FORCE_N = 0.02
SEED = 1
DEFAULTS = ControllerConfig()


@dataclass(frozen=True)
class Point:
    """One closed-loop run: the law, its knob's value, the config and the results [um]."""

    kind: str
    knob: float
    hold_y_um: float
    hold_xyz_um: float
    peak_y_um: float
    settled_y_um: float


def _asmc(scale: float) -> ControllerConfig:
    return DEFAULTS.replaced(
        lambda_gain=tuple(scale * v for v in DEFAULTS.lambda_gain),
        k_gain=tuple(scale * v for v in DEFAULTS.k_gain),
    )


def _pid(bandwidth: float) -> ControllerConfig:
    return DEFAULTS.replaced(pid_bandwidth=bandwidth)


def _lqg(observer_bandwidth: float) -> ControllerConfig:
    return DEFAULTS.replaced(
        lqg_observer_bandwidth=observer_bandwidth, lqg_bandwidth=observer_bandwidth / 4.0
    )


SWEEPS: dict[str, tuple[str, Any, tuple[float, ...]]] = {
    'asmc': ('Lambda, K scale', _asmc, (0.7, 0.85, 1.0, 1.2, 1.5)),
    'pid_aw': ('pid_bandwidth [rad/s]', _pid, (12.0, 14.0, 16.0, 18.0, 20.0, 22.0)),
    'lqg': ('lqg_observer_bandwidth [rad/s]', _lqg, (50.0, 60.0, 70.0, 80.0, 100.0, 120.0)),
}
"""Per law: the knob's name, config of a knob value, the values swept."""


def closed_loop(stage: Stage, kind: str, config: ControllerConfig, knob: float) -> Point:
    """One hold + force-step run (module docstring)."""
    from positioner_control.estimation import PoseEstimator
    from positioner_sim import SimConfig, Simulator, WrenchDisturbance

    step_s = SETTLE_S + HOLD_S
    step = WrenchDisturbance('step', (0.0, STEP_FORCE_N, 0.0, 0.0, 0.0, 0.0), start_s=step_s)
    sim = Simulator(
        stage,
        SimConfig(seed=SEED, initial_pose=tuple(stage.operating_pose), disturbances=(step,)),
    )
    estimator = PoseEstimator(stage)
    controller = make_controller(kind, stage, config)
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    steps = int(round((step_s + AFTER_S) * 1000))
    errors = np.empty((steps, 3))
    sample = sim.sample()
    for k in range(steps):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, setpoint, est.valid)
        sample = sim.step(out.currents)
        errors[k] = (sim.true_pose - setpoint.pose)[:3]
    errors *= 1e6
    hold = errors[int(SETTLE_S * 1000) : int(step_s * 1000)]
    after = errors[int(step_s * 1000) :]
    return Point(
        kind=kind,
        knob=knob,
        hold_y_um=float(np.sqrt(np.mean(hold[:, 1] ** 2))),
        hold_xyz_um=float(np.sqrt(np.mean(np.sum(hold**2, axis=1)))),
        peak_y_um=float(np.max(np.abs(after[:, 1]))),
        settled_y_um=float(np.mean(after[-200:, 1])),
    )


def curves(stage: Stage | None = None) -> list[Point]:
    """Every point of every sweep."""
    stage = stage or load_stage()
    return [
        closed_loop(stage, kind, make_config(knob), knob)
        for kind, (_, make_config, knobs) in SWEEPS.items()
        for knob in knobs
    ]


def peak_at_hold(points: list[Point], kind: str, hold_um: float) -> float:
    """The law's step peak at hold noise ``hold_um``, interpolated on its curve (nan outside)."""
    curve = sorted((p.hold_y_um, p.peak_y_um) for p in points if p.kind == kind)
    holds = np.array([c[0] for c in curve])
    peaks = np.array([c[1] for c in curve])
    if not holds[0] <= hold_um <= holds[-1]:
        return float('nan')
    return float(np.interp(hold_um, holds, peaks))


def reference_hold(points: list[Point]) -> float:
    """The ASMC's hold noise at its default gains (knob 1.0) [um]."""
    return next(p.hold_y_um for p in points if p.kind == 'asmc' and p.knob == 1.0)


def markdown(points: list[Point]) -> str:
    """The curves as a Markdown table."""
    lines = [
        '| law | knob | value | hold y RMS [um] | hold xyz RMS [um] | 20 mN step peak y [um] '
        '| y after 1.5 s [um] |',
        '|---|---|---|---|---|---|---|',
    ]
    for p in points:
        lines.append(
            f'| {p.kind} | {SWEEPS[p.kind][0]} | {p.knob:g} | {p.hold_y_um:.3f} | '
            f'{p.hold_xyz_um:.3f} | {p.peak_y_um:.1f} | {p.settled_y_um:.2f} |'
        )
    return '\n'.join(lines)


def plot(points: list[Point], path: str) -> None:
    """Hold noise vs step peak, one curve per law, knob values labelled (PNG)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    for kind in SWEEPS:
        curve = [p for p in points if p.kind == kind]
        axes.plot([p.hold_y_um for p in curve], [p.peak_y_um for p in curve], 'o-', label=kind)
        for p in curve:
            axes.annotate(f'{p.knob:g}', (p.hold_y_um, p.peak_y_um), fontsize=7)
    axes.set_xlabel('hold noise: RMS true y error [um]')
    axes.set_ylabel('20 mN y force step: peak true y error [um]')
    axes.set_yscale('log')
    axes.grid(True, which='both', alpha=0.3)
    axes.legend()
    axes.set_title('Trade-off at 1 kHz, default sensor noise (batch closed loop)')
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def run() -> list[dict[str, Any]]:
    """The benchmark rows."""
    points = curves()
    rows: list[dict[str, Any]] = [
        {
            'name': f'{p.kind} {SWEEPS[p.kind][0]} = {p.knob:g}: hold y RMS / 20 mN step peak',
            'value': f'{p.hold_y_um:.3f} / {p.peak_y_um:.1f}',
            'unit': 'um',
            'target': '',
            'note': f'true errors; hold xyz RMS {p.hold_xyz_um:.3f} um; y {AFTER_S:g} s after '
            f'the step {p.settled_y_um:.2f} um; seed {SEED}',
        }
        for p in points
    ]
    hold = reference_hold(points)
    for kind in SWEEPS:
        rows.append(
            {
                'name': f'{kind}: 20 mN step peak at the ASMC default hold noise',
                'value': round(peak_at_hold(points, kind, hold), 1),
                'unit': 'um',
                'target': '<= 25 (hold <= 0.5 um)',
                'note': f'interpolated on the curve at hold y RMS {hold:.3f} um',
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench.bench_baselines', description=__doc__)
    parser.add_argument('--png', default='', help='write the curves to this PNG')
    args = parser.parse_args(argv)
    points = curves()
    print(markdown(points))
    hold = reference_hold(points)
    print(f'\nstep peak at the ASMC default hold noise ({hold:.3f} um):')
    for kind in SWEEPS:
        print(f'- {kind}: {peak_at_hold(points, kind, hold):.1f} um')
    if args.png:
        plot(points, args.png)
        print(f'wrote {args.png}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
