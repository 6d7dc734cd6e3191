"""Controller benchmark: step time, node overhead, compile time, mismatch robustness, long run.

Step times are the compiled kernel's and the numpy reference's, interleaved in one run, in
thread CPU time (and wall time). The node overhead is ``ControllerNode._on_state`` minus the
step. Compile times come from fresh processes with an empty, then the filled numba cache.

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

KINDS = ('asmc', 'pid', 'smc', 'pid_aw', 'lqg')
UNCOMPILED = ('pid_aw', 'lqg')
"""Laws that run as numpy (control/baselines.py): no compiled kernel, no numpy oracle."""
RAMP_S = 1.0
RUN_S = 3.0
ROTATIONS = ('psi', 'phi', 'theta')


def _step_times(kind: str, steps: int = 5000) -> dict[str, float]:
    """Compiled step and numpy reference step, interleaved sample by sample (same load).

    Thread CPU time (``time.thread_time_ns``, what the step costs this thread) and wall time
    per step [us]: ``{cpu,wall}_{median,p99}`` of the compiled step and ``ref_*`` of the
    reference, on the same states (two controllers, each its own state). The numpy laws of
    ``UNCOMPILED`` have no reference: ``ref_*`` time a second instance of the same law.
    """
    from positioner_control.control import ControllerConfig
    from positioner_control.reference import ControllerOracle

    stage = load_stage()
    fast = make_controller(kind, stage)
    reference: Any = (
        make_controller(kind, stage)
        if kind in UNCOMPILED
        else ControllerOracle(kind, stage, ControllerConfig(), 1e-3)
    )
    rng = np.random.default_rng(0)
    poses = stage.operating_pose + rng.normal(0.0, 2e-6, (steps, 6))
    rates = rng.normal(0.0, 1e-4, (steps, 6))
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    fast.step(poses[0], rates[0], setpoint)  # compiled (or loaded from the cache) first
    times = np.empty((4, steps))
    for k in range(steps):
        for row, controller in ((0, fast), (2, reference)):
            cpu, wall = time.thread_time_ns(), time.perf_counter_ns()
            controller.step(poses[k], rates[k], setpoint)
            times[row + 1, k] = time.perf_counter_ns() - wall
            times[row, k] = time.thread_time_ns() - cpu
    result = {}
    for row, name in enumerate(('cpu', 'wall', 'ref_cpu', 'ref_wall')):
        result[f'{name}_median'] = float(np.median(times[row]) / 1e3)
        result[f'{name}_p99'] = float(np.percentile(times[row], 99) / 1e3)
    return result


def node_overhead(steps: int = 3000) -> dict[str, float]:
    """ControllerNode._on_state per state minus its Controller.step, thread CPU [us] (medians).

    In-process, no subscribers (no status): message to arrays, setpoint lookup, step,
    CoilCurrents fill and publish. Lockstep stamping (``use_sim_time``) and wall stamping.
    Needs rclpy; uses the caller's ROS domain.
    """
    import rclpy
    from rclpy.parameter import Parameter

    from positioner_control.controller_node import ControllerNode
    from positioner_msgs.msg import PlatenState

    stage = load_stage()
    rng = np.random.default_rng(0)
    result = {}
    rclpy.init()
    try:
        for sim_time in (True, False):
            node = ControllerNode(
                parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, sim_time)]
            )
            controller = node._controller
            inner = controller.step
            step_ns: list[int] = []

            def timed(*args: Any, _inner: Any = inner, _out: list[int] = step_ns) -> Any:
                start = time.thread_time_ns()
                output = _inner(*args)
                _out.append(time.thread_time_ns() - start)
                return output

            controller.step = timed  # type: ignore[method-assign]
            total = np.empty(steps)
            for k in range(steps):
                msg = PlatenState()
                msg.pose = stage.operating_pose + rng.normal(0.0, 2e-6, 6)
                msg.velocity = rng.normal(0.0, 1e-4, 6)
                msg.valid = True
                msg.sample_index = k + 1
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
                start = time.thread_time_ns()
                node._on_state(msg)
                total[k] = time.thread_time_ns() - start
            node.destroy_node()
            label = 'lockstep' if sim_time else 'wall'
            result[f'{label}_on_state'] = float(np.median(total) / 1e3)
            result[f'{label}_overhead'] = float(np.median(total[1:] - step_ns[1:]) / 1e3)
    finally:
        rclpy.try_shutdown()
    return result


_WARM = """
import time
start = time.perf_counter()
import positioner_control.control
imported = time.perf_counter()
from positioner_control.control.warm import warm_up
warm_up()
print(imported - start, time.perf_counter() - imported)
"""


def compile_times() -> dict[str, float]:
    """Seconds to import the controller core and to run ``warm_up()`` in a fresh process,
    first with an empty numba cache (cold: compiles) then with the cache it left (warm)."""
    import subprocess
    import sys
    import tempfile

    result = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ('cold', 'warm'):
            done = subprocess.run(
                [sys.executable, '-c', _WARM],
                env=env,
                check=True,
                capture_output=True,
                text=True,
                timeout=600,
            )
            imported, warmed = (float(v) for v in done.stdout.split())
            result[f'{label}_import_s'], result[f'{label}_warm_up_s'] = imported, warmed
    return result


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
    rotations = np.sqrt(np.mean(errors[1000:, 3:] ** 2, axis=0)) * 1e6
    return {
        'y_rms_um': float(np.sqrt(np.mean(errors[1000:, 1] ** 2)) * 1e6),
        **{f'{a}_rms_urad': float(v) for a, v in zip(ROTATIONS, rotations, strict=True)},
    }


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
        '| Y sine RMS err [um] | Y sine psi, phi, theta RMS err [urad] |',
        '|---|---|---|---|---|---|---|',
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
            f'{_cell(m["y_rms_um"], None if nom is None else nom["y_rms_um"])} | '
            + ', '.join(f'{m[f"{a}_rms_urad"]:.1f}' for a in ROTATIONS)
            + ' |'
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
        t = _step_times(kind)
        note = (
            f'numpy law (control/baselines.py), thread CPU; wall {t["wall_median"]:.1f} us'
            if kind in UNCOMPILED
            else f'compiled kernel, thread CPU; wall {t["wall_median"]:.1f} us; numpy '
            f'reference in the same run {t["ref_cpu_median"]:.1f} us CPU '
            f'({t["ref_cpu_median"] / t["cpu_median"]:.1f}x)'
        )
        rows.append(
            {
                'name': f'controller step {kind} median',
                'value': round(t['cpu_median'], 1),
                'unit': 'us CPU',
                'target': '<= 12' if kind == 'asmc' else '< 50',
                'note': note,
            }
        )
        rows.append(
            {
                'name': f'controller step {kind} p99',
                'value': round(t['cpu_p99'], 1),
                'unit': 'us CPU',
                'target': '',
                'note': f'wall p99 {t["wall_p99"]:.1f} us; '
                + ('' if kind in UNCOMPILED else f'reference {t["ref_cpu_p99"]:.1f} us CPU; ')
                + 'shared 2-core machine',
            }
        )
    node = node_overhead()
    for label in ('lockstep', 'wall'):
        rows.append(
            {
                'name': f'controller node per-state overhead ({label} stamps)',
                'value': round(node[f'{label}_overhead'], 1),
                'unit': 'us CPU',
                'target': 'as low as possible',
                'note': f'_on_state minus step (median); whole _on_state '
                f'{node[f"{label}_on_state"]:.1f} us; no status subscriber',
            }
        )
    compiled = compile_times()
    for label in ('cold', 'warm'):
        rows.append(
            {
                'name': f'controller kernels: {label} import + warm_up()',
                'value': round(compiled[f'{label}_import_s'] + compiled[f'{label}_warm_up_s'], 2),
                'unit': 's',
                'target': '',
                'note': f'fresh process, {"empty" if label == "cold" else "filled"} numba '
                f'cache: import {compiled[f"{label}_import_s"]:.2f} s, warm_up '
                f'{compiled[f"{label}_warm_up_s"]:.2f} s',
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
                    'note': f'hover {m["power_mw"]:.0f} mW; sine psi, phi, theta RMS '
                    + ', '.join(f'{m[f"{a}_rms_urad"]:.1f}' for a in ROTATIONS)
                    + ' urad; 3 s runs',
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
