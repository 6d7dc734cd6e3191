"""Simulator throughput: batch API (no ROS), single steps old vs new, compile, lockstep over DDS.

``run()`` returns rows ``{'name', 'value', 'unit', 'target', 'note'}``. The single-step rows
time ``Simulator.step()`` in fresh processes, alternating the current code with the
simulator of ``BASELINE`` (extracted with ``git archive``; skipped when git cannot), so both
see the same machine load; thread CPU time is the robust figure on a shared machine.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from positioner_description import load_stage
from positioner_sim import SensorFault, SimConfig, Simulator, equilibrium_currents

BATCH_SECONDS = 60.0
LOCKSTEP_SECONDS = 5.0
REALTIME_SECONDS = 3.0
STEPS = 5000
ROUNDS = 3
BASELINE = 'ffcd50c0056e5bc97007b6f8a7d5d6ea1e7181bb'
"""The simulator before its step became one compiled kernel (numpy sensor chain)."""
ROOT = Path(__file__).resolve().parent.parent


def _configs(stage: Any, hover: np.ndarray) -> dict[str, SimConfig]:
    pose, currents = tuple(stage.operating_pose), tuple(hover)
    faults = (
        SensorFault('dropout', 1, probability=0.2),
        SensorFault('spikes', 2, probability=0.1, amplitude_m=30e-6),
        SensorFault('stuck', 3, start_s=0.05),
    )
    return {
        'hover': SimConfig(initial_pose=pose, initial_currents=currents),
        'faults': SimConfig(
            initial_pose=pose, initial_currents=currents, latency_samples=2, sensor_faults=faults
        ),
    }


def step_times() -> dict[str, dict[str, float]]:
    """Per config: median and p99 of one ``step()`` [us], thread CPU and wall (this process)."""
    stage = load_stage()
    hover = equilibrium_currents(stage)
    result = {}
    for name, config in _configs(stage, hover).items():
        sim = Simulator(stage, config)
        for _ in range(300):  # compiled / loaded, caches warm
            sim.step(hover)
        cpu, wall = np.empty(STEPS), np.empty(STEPS)
        for k in range(STEPS):
            w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
            sim.step(hover)
            c1, w1 = time.thread_time_ns(), time.perf_counter_ns()
            cpu[k], wall[k] = c1 - c0, w1 - w0
        result[name] = {
            'cpu_median': float(np.median(cpu)) / 1e3,
            'cpu_p99': float(np.percentile(cpu, 99)) / 1e3,
            'wall_median': float(np.median(wall)) / 1e3,
            'wall_p99': float(np.percentile(wall, 99)) / 1e3,
        }
    return result


def _python(code: str, path: list[str], cache: Path | None = None) -> str:
    python_path = [*path, str(ROOT), os.environ.get('PYTHONPATH', '')]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(python_path))
    if cache is not None:
        env['NUMBA_CACHE_DIR'] = str(cache)
    done = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=600
    )
    if done.returncode:
        raise RuntimeError(f'benchmark subprocess failed:\n{done.stderr[-2000:]}')
    return done.stdout


BASELINE_PACKAGES = ('positioner_sim', 'positioner_description')
"""Packages of BASELINE put on the baseline run's path: the simulator and the stage description
it imported then (its modules have moved since)."""


def _baseline(work: Path) -> list[str] | None:
    """The BASELINE packages unpacked under ``work`` (the simulator first), or None without
    git."""
    try:
        archive = subprocess.run(
            [
                'git',
                '-C',
                str(ROOT),
                'archive',
                BASELINE,
                *(f'src/{name}/{name}' for name in BASELINE_PACKAGES),
            ],
            capture_output=True,
            check=True,
            timeout=60,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(work, filter='data')
    return [str(work / 'src' / name) for name in BASELINE_PACKAGES]


_STEP_TIMES = (
    'import json, positioner_sim; from bench.bench_sim import step_times; '
    "print(json.dumps({'source': positioner_sim.__file__, 'times': step_times()}))"
)


def _times(path: list[str], cache: Path | None = None) -> dict[str, dict[str, float]]:
    out = json.loads(_python(_STEP_TIMES, path, cache))
    if path and not out['source'].startswith(path[0]):
        raise RuntimeError(f'the baseline run imported {out["source"]}')
    times: dict[str, dict[str, float]] = out['times']
    return times


def _step_rows() -> list[dict[str, Any]]:
    cache = Path(tempfile.gettempdir()) / f'bench_sim_numba_{BASELINE[:12]}'
    with tempfile.TemporaryDirectory() as work:
        old_path = _baseline(Path(work))
        runs: dict[str, list[dict[str, dict[str, float]]]] = {'new': [], 'old': []}
        for _ in range(ROUNDS):
            runs['new'].append(_times([]))
            if old_path is not None:
                runs['old'].append(_times(old_path, cache))
    rows = []
    for config in ('hover', 'faults'):
        for metric, label in (
            ('cpu_median', 'thread CPU median'),
            ('cpu_p99', 'thread CPU p99'),
            ('wall_median', 'wall median'),
            ('wall_p99', 'wall p99'),
        ):
            new = float(np.median([r[config][metric] for r in runs['new']]))
            note = f'median of {ROUNDS} processes'
            if runs['old']:
                old = float(np.median([r[config][metric] for r in runs['old']]))
                note += f'; before ({BASELINE[:7]}): {old:.1f} us, {old / new:.1f}x'
            rows.append(
                {
                    'name': f'step() {config}: {label}',
                    'value': round(new, 2),
                    'unit': 'us',
                    'target': '<= 12' if metric == 'cpu_median' else '',
                    'note': note,
                }
            )
    return rows


_WARM_UP = (
    'import time; t0 = time.perf_counter(); import positioner_sim.simulator as s; '
    't1 = time.perf_counter(); s.warm_up(); t2 = time.perf_counter(); print(t1 - t0, t2 - t1)'
)


def _compile_rows() -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory() as cache:
        cold_import, cold = map(float, _python(_WARM_UP, [], Path(cache)).split())
        warm_import, warm = map(float, _python(_WARM_UP, [], Path(cache)).split())
    return [
        {
            'name': 'warm_up(): cold compile, empty numba cache',
            'value': round(cold, 2),
            'unit': 's',
            'target': '',
            'note': f'every sim kernel; import {cold_import:.2f} s',
        },
        {
            'name': 'import + warm_up(): cached',
            'value': round(warm_import + warm, 2),
            'unit': 's',
            'target': '< 2',
            'note': f'import {warm_import:.2f} s, cache load {warm:.2f} s',
        },
    ]


def _batch_rows() -> list[dict[str, Any]]:
    stage = load_stage()
    hover = equilibrium_currents(stage)
    config = SimConfig(initial_pose=stage.operating_pose, initial_currents=hover)
    sim = Simulator(stage, config)
    start = time.perf_counter()
    sim.run(np.tile(hover, (10, 1)))  # compile, or load the cached machine code
    warmup = time.perf_counter() - start
    steps = int(BATCH_SECONDS * config.rate_hz)
    cmds = np.tile(hover, (steps, 1))
    walls = []
    for _ in range(3):
        sim.reset()
        start = time.perf_counter()
        result = sim.run(cmds)
        walls.append(time.perf_counter() - start)
    wall = min(walls)
    drift = float(np.max(np.abs(result.true_pose[:, 2] - stage.operating_pose[2])))
    return [
        {
            'name': 'batch 60 s at 1 kHz: wall time',
            'value': wall,
            'unit': 's',
            'target': '< 2 s',
            'note': f'best of 3 (runs {", ".join(f"{w:.3f}" for w in walls)});'
            f' first-call compile/cache load {warmup:.2f} s',
        },
        {
            'name': 'batch: simulated s per wall s',
            'value': BATCH_SECONDS / wall,
            'unit': 'x realtime',
            'target': '> 30',
            'note': 'numba RK4, 4 sub-steps, sensors',
        },
        {
            'name': 'hover drift at z = 2 mm over 60 s',
            'value': drift * 1e6,
            'unit': 'um',
            'target': '< 0.1',
            'note': 'equilibrium currents, no controller',
        },
    ]


def _answered_sim_log(clock_mode: str, duration_s: float) -> tuple[str, int]:
    """Run the sim node (``clock_mode``) with one process answering every sample at hover.

    Returns the sim's log and the number of samples answered.
    """
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from positioner_bringup.processes import NodeProcess
    from positioner_description.topics import COIL_CURRENTS, SENSORS
    from positioner_msgs.msg import CoilCurrents, SensorReadings
    from positioner_sim.sim_node import qos_from_spec

    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + (os.getpid() + 50) % 101))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    hover = [round(float(c), 12) for c in equilibrium_currents(load_stage())]
    log_dir = Path(os.environ.get('TMPDIR', '/tmp')) / f'bench_sim_{os.getpid()}_{clock_mode}'
    rclpy.init()
    node = Node('bench_sim_answerer')
    pub = node.create_publisher(
        CoilCurrents, COIL_CURRENTS.name, qos_from_spec(COIL_CURRENTS, 'publisher')
    )
    answer = CoilCurrents()
    answer.current = hover
    received = [0]

    def on_sensors(msg: SensorReadings) -> None:
        answer.sample_index = msg.sample_index
        pub.publish(answer)
        received[0] += 1

    node.create_subscription(SensorReadings, SENSORS.name, on_sensors, qos_from_spec(SENSORS))
    executor = EventsExecutor()
    executor.add_node(node)
    params = {
        'clock_mode': clock_mode,
        'duration_s': duration_s,
        'rate_hz': 1000.0,
        'initial_pose': [0.0, 0.0, 2e-3, 0.0, 0.0, 0.0],
        'initial_currents': hover,
    }
    try:
        with NodeProcess('positioner_sim', 'sim', parameters=params, log_dir=log_dir) as sim:
            deadline = time.monotonic() + 120.0
            while sim.is_running() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            log = sim.log_text()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return log, received[0]


def _summary(log: str) -> tuple[int, float, str, float]:
    """Samples, loop wall time [s], timeouts and loop thread CPU [s] of a sim log."""
    head = re.search(
        r'sim done: (\d+) samples, ([\d.]+) s simulated in [\d.]+ s wall, loop ([\d.]+) s', log
    )
    stats = re.search(r"'timeouts': (\d+)", log)
    cpu = re.search(r'loop thread CPU ([\d.]+) s', log)
    if not head or not stats or not cpu:
        raise RuntimeError(f'no summary in the sim log:\n{log[-2000:]}')
    return int(head.group(1)), float(head.group(3)), stats.group(1), float(cpu.group(1))


def _lockstep_rows() -> list[dict[str, Any]]:
    log, received = _answered_sim_log('lockstep', LOCKSTEP_SECONDS)
    samples, wall, timeouts, _ = _summary(log)
    return [
        {
            'name': 'lockstep over DDS: samples per wall s',
            'value': samples / wall,
            'unit': 'Hz',
            'target': '> 1000',
            'note': f'{samples} samples, one answering '
            f'process, timeouts {timeouts}; loop time, after peer matching',
        },
        {
            'name': 'lockstep: simulated s per wall s',
            'value': LOCKSTEP_SECONDS / wall,
            'unit': 'x realtime',
            'target': '> 1',
            'note': f'answered {received} samples',
        },
    ]


def _realtime_rows() -> list[dict[str, Any]]:
    log, received = _answered_sim_log('realtime', REALTIME_SECONDS)
    samples, wall, _, cpu = _summary(log)
    return [
        {
            'name': 'realtime 1 kHz: loop thread CPU per wall s',
            'value': cpu / wall,
            'unit': 'fraction of a core',
            'target': '< 0.5 (sleeps between samples)',
            'note': f'{samples} samples in {wall:.3f} s, {received} answered by one process',
        },
    ]


def run() -> list[dict[str, Any]]:
    """Benchmark rows of the simulator."""
    return _batch_rows() + _step_rows() + _compile_rows() + _lockstep_rows() + _realtime_rows()


if __name__ == '__main__':
    for row in run():
        print(row)
