"""Baselines' trade-off curves: hold noise vs the peak of a 20 mN force step, per control law.

For each law (ASMC, PID with anti-windup 'pid_aw', LQG) one aggressiveness knob is swept:

* ASMC: ``lambda_gain`` and ``k_gain`` scaled together (the closed-loop bandwidth, eq. 17-19);
* PID: ``pid_bandwidth``, the triple pole of the pole-placement rule (control/pid.py);
* LQG: ``lqg_observer_bandwidth`` omega_o with the LQR corner ``lqg_bandwidth`` = omega_o / 4
  (control/lqg.py).

Each point is one batch closed loop (no ROS): the simulator (default sensor noise, seed
fixed) at 1 kHz, the pose estimator, the controller, starting at the operating pose, on each
plant profile of ``PLANTS`` ('ideal': commands applied at once, no process disturbance;
'lab': the simulator's lab-realistic profile, one period of actuation delay among others; the
LQG's model then carries the profile's delay). ``BENCH_BASELINES_PLANTS`` (comma-separated)
selects the profiles. After ``SETTLE_S`` the hold noise is the RMS true y error
over ``HOLD_S``; then a 20 mN force step on the platen in +y (the simulator's public
``WrenchDisturbance('step', ...)``) and its response's peak |true y error| over ``AFTER_S``.

``run()`` returns the rows: one per point, and per plant and law the lowest step peak among
its points as quiet as the ASMC with its default gains (``HOLD_TOLERANCE``) and among those
with hold noise <= ``TARGET_HOLD_UM``. ``python -m bench.bench_baselines [--png PATH]`` prints the
Markdown table of docs/control.md and draws the curves.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_description import Stage, load_stage

SETTLE_S = 0.5
HOLD_S = 3.0
AFTER_S = 1.5
STEP_FORCE_N = 0.02
HOLD_TOLERANCE = 1.05
"""Comparison at "the ASMC's hold noise": points up to 5 % noisier count (the knobs' grid)."""
TARGET_HOLD_UM = 0.5
"""The target's hold noise [um] (a 20 mN step peak <= 25 um at it)."""
SEED = 1
DEFAULTS = ControllerConfig()
PLANTS = ('ideal', 'lab')


@dataclass(frozen=True)
class Point:
    """One closed-loop run: plant profile, law, its knob's value and the results [um]."""

    plant: str
    kind: str
    knob: float
    hold_y_um: float
    hold_xyz_um: float
    peak_y_um: float
    settled_y_um: float


def _asmc(scale: float, delay: int) -> ControllerConfig:
    return DEFAULTS.replaced(
        lambda_gain=tuple(scale * v for v in DEFAULTS.lambda_gain),
        k_gain=tuple(scale * v for v in DEFAULTS.k_gain),
    )


def _pid(bandwidth: float, delay: int) -> ControllerConfig:
    return DEFAULTS.replaced(pid_bandwidth=bandwidth)


def _lqg(observer_bandwidth: float, delay: int) -> ControllerConfig:
    return DEFAULTS.replaced(
        lqg_observer_bandwidth=observer_bandwidth,
        lqg_bandwidth=observer_bandwidth / 4.0,
        lqg_delay_samples=delay,
    )


SWEEPS: dict[str, tuple[str, Any, tuple[float, ...]]] = {
    'asmc': ('Lambda, K scale', _asmc, (0.7, 0.85, 1.0, 1.2, 1.5)),
    'pid_aw': ('pid_bandwidth [rad/s]', _pid, (12.0, 14.0, 16.0, 18.0, 20.0, 22.0)),
    'lqg': ('lqg_observer_bandwidth [rad/s]', _lqg, (50.0, 60.0, 70.0, 80.0, 100.0, 120.0)),
}
"""Per law: the knob's name, config of (knob value, model delay [samples]), the values."""


def delay_samples(plant: str) -> int:
    """The plant profile's actuation delay in whole periods (the LQG's model delay)."""
    from positioner_sim.config import PROFILES

    return int(round(PROFILES[plant].actuation_delay_periods))


def closed_loop(
    stage: Stage, plant: str, kind: str, config: ControllerConfig, knob: float
) -> Point:
    """One hold + force-step run (module docstring)."""
    from positioner_control.estimation import PoseEstimator
    from positioner_sim import SimConfig, Simulator, WrenchDisturbance

    step_s = SETTLE_S + HOLD_S
    step = WrenchDisturbance('step', (0.0, STEP_FORCE_N, 0.0, 0.0, 0.0, 0.0), start_s=step_s)
    sim = Simulator(
        stage,
        SimConfig(
            seed=SEED,
            initial_pose=tuple(stage.operating_pose),
            disturbances=(step,),
            plant_profile=plant,
        ),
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
        plant=plant,
        kind=kind,
        knob=knob,
        hold_y_um=float(np.sqrt(np.mean(hold[:, 1] ** 2))),
        hold_xyz_um=float(np.sqrt(np.mean(np.sum(hold**2, axis=1)))),
        peak_y_um=float(np.max(np.abs(after[:, 1]))),
        settled_y_um=float(np.mean(after[-200:, 1])),
    )


def plants() -> tuple[str, ...]:
    """The profiles to measure (``BENCH_BASELINES_PLANTS``, default all of ``PLANTS``)."""
    chosen = os.environ.get('BENCH_BASELINES_PLANTS', ','.join(PLANTS))
    return tuple(name.strip() for name in chosen.split(',') if name.strip())


def curves(stage: Stage | None = None) -> list[Point]:
    """Every point of every sweep on every plant of :func:`plants`."""
    stage = stage or load_stage()
    return [
        closed_loop(stage, plant, kind, make_config(knob, delay_samples(plant)), knob)
        for plant in plants()
        for kind, (_, make_config, knobs) in SWEEPS.items()
        for knob in knobs
    ]


def best_peak(points: list[Point], plant: str, kind: str, hold_um: float) -> float:
    """The law's lowest step peak among its points with hold noise <= ``hold_um`` (nan: none).

    No interpolation: on a plant with process disturbances the hold noise is not monotonic in
    the knob (too little gain lets the disturbances through, too much passes sensor noise).
    """
    peaks = [
        p.peak_y_um
        for p in points
        if p.kind == kind and p.plant == plant and p.hold_y_um <= hold_um
    ]
    return min(peaks) if peaks else float('nan')


def reference_hold(points: list[Point], plant: str) -> float:
    """The ASMC's hold noise at its default gains (knob 1.0) on ``plant`` [um]."""
    return next(
        p.hold_y_um for p in points if p.kind == 'asmc' and p.knob == 1.0 and p.plant == plant
    )


def markdown(points: list[Point]) -> str:
    """The curves as a Markdown table."""
    lines = [
        '| plant | law | knob | value | hold y RMS [um] | hold xyz RMS [um] '
        '| 20 mN step peak y [um] | y after 1.5 s [um] |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for p in points:
        lines.append(
            f'| {p.plant} | {p.kind} | {SWEEPS[p.kind][0]} | {p.knob:g} | {p.hold_y_um:.3f} | '
            f'{p.hold_xyz_um:.3f} | {p.peak_y_um:.1f} | {p.settled_y_um:.2f} |'
        )
    return '\n'.join(lines)


def plot(points: list[Point], path: str) -> None:
    """Hold noise vs step peak, one panel per plant, one curve per law, knobs labelled (PNG)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    measured = [plant for plant in PLANTS if any(p.plant == plant for p in points)]
    figure, panels = plt.subplots(
        1, len(measured), figsize=(6.0 * len(measured), 4.4), squeeze=False, sharey=True
    )
    for axes, plant in zip(panels[0], measured, strict=True):
        for kind in SWEEPS:
            curve = [p for p in points if p.kind == kind and p.plant == plant]
            holds = [p.hold_y_um for p in curve]
            axes.plot(holds, [p.peak_y_um for p in curve], 'o-', label=kind)
            for p in curve:
                axes.annotate(f'{p.knob:g}', (p.hold_y_um, p.peak_y_um), fontsize=7)
        axes.set_xlabel('hold noise: RMS true y error [um]')
        axes.set_yscale('log')
        axes.grid(True, which='both', alpha=0.3)
        axes.legend()
        axes.set_title(f"plant '{plant}': 1 kHz, default sensor noise")
    panels[0][0].set_ylabel('20 mN y force step: peak true y error [um]')
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def run() -> list[dict[str, Any]]:
    """The benchmark rows."""
    points = curves()
    rows: list[dict[str, Any]] = [
        {
            'name': f'{p.plant} plant, {p.kind} {SWEEPS[p.kind][0]} = {p.knob:g}: '
            'hold y RMS / 20 mN step peak',
            'value': f'{p.hold_y_um:.3f} / {p.peak_y_um:.1f}',
            'unit': 'um',
            'target': '',
            'note': f'true errors; hold xyz RMS {p.hold_xyz_um:.3f} um; y {AFTER_S:g} s after '
            f'the step {p.settled_y_um:.2f} um; seed {SEED}',
        }
        for p in points
    ]
    for plant in plants():
        hold = reference_hold(points, plant)
        for kind in SWEEPS:
            rows.append(
                {
                    'name': f'{plant} plant, {kind}: lowest 20 mN step peak at the ASMC hold',
                    'value': round(best_peak(points, plant, kind, HOLD_TOLERANCE * hold), 1),
                    'unit': 'um',
                    'target': 'lowest of the laws',
                    'note': f'over the points with hold y RMS <= {HOLD_TOLERANCE:g} x '
                    f'{hold:.3f} um (the ASMC default gains); nan: none',
                }
            )
            rows.append(
                {
                    'name': f'{plant} plant, {kind}: lowest 20 mN step peak with hold <= '
                    f'{TARGET_HOLD_UM:g} um',
                    'value': round(best_peak(points, plant, kind, TARGET_HOLD_UM), 1),
                    'unit': 'um',
                    'target': '<= 25',
                    'note': 'over the swept points; nan: no point holds that quietly',
                }
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench.bench_baselines', description=__doc__)
    parser.add_argument('--png', default='', help='write the curves to this PNG')
    args = parser.parse_args(argv)
    points = curves()
    print(markdown(points))
    for plant in plants():
        hold = reference_hold(points, plant)
        print(f'\n{plant} plant, lowest step peak [um] with hold y RMS <= ', end='')
        print(f'{HOLD_TOLERANCE:g} x {hold:.3f} um (ASMC default) | <= {TARGET_HOLD_UM:g} um:')
        for kind in SWEEPS:
            print(
                f'- {kind}: {best_peak(points, plant, kind, HOLD_TOLERANCE * hold):.1f} | '
                f'{best_peak(points, plant, kind, TARGET_HOLD_UM):.1f}'
            )
    if args.png:
        plot(points, args.png)
        print(f'wrote {args.png}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
