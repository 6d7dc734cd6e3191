"""Coil-failure benchmark: each coil opening (or shorting) mid Y sine, without and with the
re-allocation.

The batch closed loop of the cores (simulator on the lab plant, pose estimator, ASMC) on the
paper's Y sine (1 mm amplitude, 0.25 Hz) for ``RUN_S``; one coil fails at ``FAULT_S``. Runs
per coil on the same seed: healthy, open without re-allocation (the controller keeps
commanding the dead coil), open with :class:`CoilFailover` (read-back detection, then eq. 6 /
9 over the seven coils) and shorted with :class:`CoilFailover` and the coil-force monitor
(the current flows and is read back, so only the force residual finds it; ``FAULT_S`` lies
after the monitor's settling). True errors over ``[SETTLED_S, RUN_S]``; the switch step is
the largest ``|e_failed - e_healthy|`` in x, y, z over the half second after the onset; the
tilt RMS is given again over ``[FAULT_S + SWITCH_S, RUN_S]``, without that half second. The
step-time rows time the compiled step on eight and on seven coils, interleaved.

``python -m bench coil_failure`` writes the rows to BENCHMARKS.md; ``python -m
bench.bench_coil_failure`` prints the per-coil table as Markdown (the table in docs/control.md).
"""

from __future__ import annotations

import copy
import math
import time
from functools import partial
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_control.control import SetpointSample, make_controller
from positioner_control.control.coil_failover import CoilFailover
from positioner_control.estimation import PoseEstimator
from positioner_control.estimation.coil_force_monitor import CoilForceMonitor
from positioner_control.trajectory import steady_sine
from positioner_description import COIL_NAMES, Stage, load_stage
from positioner_driver.coil_monitor import CoilMonitor
from positioner_sim import CoilFault, SimConfig, Simulator, equilibrium_currents

FloatArray = npt.NDArray[np.float64]
FAULT_S = 3.0
RUN_S = 9.0
SETTLED_S = 1.0
SWITCH_S = 0.5
SEED = 1
MODES = ('healthy', 'without', 'with', 'short')


def closed_loop(
    stage: Stage, estimator: PoseEstimator, coil: int, mode: str
) -> tuple[FloatArray, float]:
    """True errors (n, 6) of the Y sine with ``coil`` failing at ``FAULT_S`` (-1: none) as
    ``mode`` (:data:`MODES`) says and the detection time after the onset [s] (NaN: none)."""
    pose = np.array(stage.operating_pose)
    kind = 'short' if mode == 'short' else 'open'
    faults = (CoilFault(coil, FAULT_S, kind),) if coil >= 0 else ()
    reallocate = mode != 'without'
    sim = Simulator(
        stage,
        SimConfig(
            seed=SEED,
            initial_pose=tuple(pose),
            initial_currents=tuple(equilibrium_currents(stage, pose)),
            coil_faults=faults,
        ),
    )
    est = copy.deepcopy(estimator)
    controller = make_controller('asmc', stage)
    force = CoilForceMonitor(stage) if mode == 'short' else None
    failover = CoilFailover(controller, CoilMonitor(), force_monitor=force)
    steps = int(round(RUN_S * 1000))
    errors = np.empty((steps, 6))
    sample = sim.sample()
    wave = partial(steady_sine, stage.operating_pose, 1, 1e-3, 0.25)  # y sine
    for k in range(steps):
        state = est.update(sample.distance, sample.status, sample.time_s)
        if force is not None:
            failover.observe(state.pose, state.valid, sample.time_s)
        out = controller.step(
            state.pose,
            state.velocity,
            wave(sample.time_s),
            state.valid,
        )
        added = failover.added_currents()
        if added is not None:
            out = controller.with_added_currents(out, added)
        commanded = out.currents.copy()
        sample = sim.step(commanded)
        errors[k] = sim.true_pose - wave(sample.time_s).pose
        if reallocate:
            failover.update(commanded, sim.applied_currents, sample.time_s)
    detected = failover.detections[0][1] - FAULT_S if failover.detections else math.nan
    return errors, detected


def figures(errors: FloatArray, healthy: FloatArray) -> dict[str, Any]:
    """RMS and max of x, y, z [um], psi, phi, theta RMS [urad] (also after the switch's half
    second), the switch step [um]."""
    settled = errors[int(SETTLED_S * 1000) :]
    after = errors[int((FAULT_S + SWITCH_S) * 1000) :]
    switch = slice(int(FAULT_S * 1000), int((FAULT_S + SWITCH_S) * 1000))
    return {
        'rms_um': np.sqrt(np.mean(settled[:, :3] ** 2, axis=0)) * 1e6,
        'max_um': np.max(np.abs(settled[:, :3]), axis=0) * 1e6,
        'rms_urad': np.sqrt(np.mean(settled[:, 3:] ** 2, axis=0)) * 1e6,
        'after_urad': np.sqrt(np.mean(after[:, 3:] ** 2, axis=0)) * 1e6,
        'step_um': float(np.max(np.abs(errors[switch, :3] - healthy[switch, :3]))) * 1e6,
    }


def coil_table() -> list[dict[str, Any]]:
    """One record per (coil, mode): the figures and the detection time."""
    stage = load_stage()
    estimator = PoseEstimator(stage)
    healthy, _ = closed_loop(stage, estimator, -1, 'healthy')
    records = [{'coil': 'none', 'mode': 'healthy', 'detect_ms': math.nan}]
    records[0].update(figures(healthy, healthy))
    for coil in range(8):
        for mode in MODES[1:]:
            errors, detected = closed_loop(stage, estimator, coil, mode)
            record: dict[str, Any] = {
                'coil': COIL_NAMES[coil],
                'mode': mode,
                'detect_ms': detected * 1e3,
            }
            record.update(figures(errors, healthy))
            records.append(record)
    return records


def _cell(values: Any, digits: int = 2) -> str:
    return ' / '.join(f'{v:.{digits}g}' if abs(v) < 1e4 else f'{v:.3g}' for v in values)


def markdown(records: list[dict[str, Any]]) -> str:
    """The per-coil table."""
    lines = [
        '| coil | allocation | detected after | x / y / z RMS [um] | x / y / z max [um] '
        '| switch step [um] | psi / phi / theta RMS [urad] '
        f'| same from {FAULT_S + SWITCH_S:g} s [urad] |',
        '|---|---|---|---|---|---|---|---|',
    ]
    label = {
        'healthy': 'healthy, 8 coils',
        'without': 'open, eq. 9 (8 coils)',
        'with': 'open, seven coils',
        'short': 'shorted, force test, seven coils',
    }
    for r in records:
        detect = '-' if math.isnan(r['detect_ms']) else f'{r["detect_ms"]:.0f} ms'
        lines.append(
            f'| {r["coil"]} | {label[r["mode"]]} | {detect} | {_cell(r["rms_um"])} '
            f'| {_cell(r["max_um"])} | {r["step_um"]:.3g} | {_cell(r["rms_urad"])} '
            f'| {_cell(r["after_urad"])} |'
        )
    return '\n'.join(lines)


def step_times(steps: int = 5000) -> dict[str, float]:
    """Median thread-CPU time of the compiled ASMC step on eight and on seven coils [us]."""
    stage = load_stage()
    eight, seven = make_controller('asmc', stage), make_controller('asmc', stage)
    seven.exclude_coils([2])
    rng = np.random.default_rng(0)
    poses = stage.operating_pose + rng.normal(0.0, 2e-6, (steps, 6))
    rates = rng.normal(0.0, 1e-4, (steps, 6))
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    eight.step(poses[0], rates[0], setpoint)
    times = np.empty((2, steps))
    for k in range(steps):
        for row, controller in enumerate((eight, seven)):
            start = time.thread_time_ns()
            controller.step(poses[k], rates[k], setpoint)
            times[row, k] = (time.thread_time_ns() - start) / 1e3
    return {'eight': float(np.median(times[0])), 'seven': float(np.median(times[1]))}


def force_test_time(steps: int = 5000) -> float:
    """Median thread-CPU time of the coil-force monitor's update + apply per sample [us], while
    it judges (hovering, noisy poses, settled first)."""
    stage = load_stage()
    monitor = CoilForceMonitor(stage)
    rng = np.random.default_rng(0)
    pose = np.array(stage.operating_pose)
    currents = equilibrium_currents(stage, pose)
    settle = int(round(monitor.config.settle_s / monitor.config.dt_s)) + 10
    poses = pose + rng.normal(0.0, 1e-6, (settle + steps, 6))
    times = np.empty(steps)
    for k in range(settle + steps):
        start = time.thread_time_ns()
        monitor.update(poses[k], True)
        monitor.apply(currents)
        if k >= settle:
            times[k - settle] = (time.thread_time_ns() - start) / 1e3
    assert monitor.judging
    return float(np.median(times))


def run() -> list[dict[str, Any]]:
    """The benchmark rows."""
    t = step_times()
    force_us = force_test_time()
    rows: list[dict[str, Any]] = [
        {
            'name': 'controller step asmc on seven coils (y1 excluded) median',
            'value': round(t['seven'], 1),
            'unit': 'us CPU',
            'target': 'as eight coils',
            'note': f'eight coils in the same run {t["eight"]:.1f} us CPU (interleaved)',
        },
        {
            'name': 'coil-force monitor update + apply per sample, judging, median',
            'value': round(force_us, 1),
            'unit': 'us CPU',
            'target': '',
            'note': 'the controller runs it each state (coil_force_check)',
        },
    ]
    records = coil_table()
    healthy = records[0]
    worst: dict[str, float] = {'ratio': 0.0, 'tilt': 0.0, 'step': 0.0, 'detect': 0.0}
    shorted: dict[str, float] = {'ratio': 0.0, 'step': 0.0, 'z': 0.0, 'y': 0.0}
    for r in records[1:]:
        if r['mode'] == 'short':
            shorted['ratio'] = max(
                shorted['ratio'], float(np.max(r['rms_um'] / healthy['rms_um']))
            )
            shorted['step'] = max(shorted['step'], r['step_um'])
            group = r['coil'][0]
            if group in shorted and not math.isnan(r['detect_ms']):
                shorted[group] = max(shorted[group], r['detect_ms'])
        if r['mode'] != 'with':
            continue
        worst['ratio'] = max(worst['ratio'], float(np.max(r['rms_um'] / healthy['rms_um'])))
        tilt = r['after_urad'][:2] / healthy['after_urad'][:2]
        worst['tilt'] = max(worst['tilt'], float(np.max(tilt)))
        worst['step'] = max(worst['step'], r['step_um'])
        worst['detect'] = max(worst['detect'], r['detect_ms'])
    rows += [
        {
            'name': 'worst x/y/z RMS error over healthy, one coil open mid y sine (8 coils, lab)',
            'value': round(worst['ratio'], 2),
            'unit': 'x',
            'target': '<= 2',
            'note': 'read-back detection + seven-coil allocation; per coil in docs/control.md',
        },
        {
            'name': 'worst psi/phi RMS over healthy from 0.5 s after the onset (8 coils, lab)',
            'value': round(worst['tilt'], 2),
            'unit': 'x',
            'target': '',
            'note': 'seven coils; the tilt gains follow the moved bias (1.7 without)',
        },
        {
            'name': 'worst step at the switch (8 coils)',
            'value': round(worst['step'], 2),
            'unit': 'um',
            'target': '<= 10',
            'note': 'largest x, y, z error beyond the healthy run in the 0.5 s after the onset',
        },
        {
            'name': 'slowest read-back detection (8 coils)',
            'value': round(worst['detect'], 1),
            'unit': 'ms',
            'target': '',
            'note': 'vertical coils (55 mA bias) 1 ms; horizontal ones (a few mA) 8-24 ms',
        },
    ]
    rows += [
        {
            'name': 'worst x/y/z RMS error over healthy, one coil shorted mid y sine (lab)',
            'value': round(shorted['ratio'], 2),
            'unit': 'x',
            'target': '<= 2',
            'note': 'force-residual detection (coil-force monitor) + seven-coil allocation',
        },
        {
            'name': 'worst step at the switch, one coil shorted',
            'value': round(shorted['step'], 1),
            'unit': 'um',
            'target': '',
            'note': 'the platen falls for the detection time (a read-back cannot see a short); '
            'the lost impulse given back after the switch (22-25 um without)',
        },
        {
            'name': 'slowest force-residual detection, shorted z coil / y coil',
            'value': round(shorted['z'], 1),
            'unit': 'ms',
            'target': '',
            'note': f'y coils {shorted["y"]:.0f} ms; x coils carry no current in the y sine',
        },
    ]
    return rows


if __name__ == '__main__':
    print(markdown(coil_table()))
