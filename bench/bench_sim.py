"""Simulator throughput: batch API (no ROS) and lockstep over DDS with one answering process.

``run()`` returns rows ``{'name', 'value', 'unit', 'target', 'note'}``.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path
from typing import Any

import numpy as np

from positioner_description import load_stage
from positioner_sim import SimConfig, Simulator, equilibrium_currents

BATCH_SECONDS = 60.0
LOCKSTEP_SECONDS = 5.0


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
    single = Simulator(stage, config)
    single.step(hover)
    start = time.perf_counter()
    for _ in range(2000):
        single.step(hover)
    step_us = (time.perf_counter() - start) / 2000 * 1e6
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
            'name': 'single step()',
            'value': step_us,
            'unit': 'us',
            'target': '< 500',
            'note': 'Python per-call overhead incl. sensor model',
        },
        {
            'name': 'hover drift at z = 2 mm over 60 s',
            'value': drift * 1e6,
            'unit': 'um',
            'target': '< 0.1',
            'note': 'equilibrium currents, no controller',
        },
    ]


def _lockstep_rows() -> list[dict[str, Any]]:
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
    log_dir = Path(os.environ.get('TMPDIR', '/tmp')) / f'bench_sim_{os.getpid()}'
    rclpy.init()
    node = Node('bench_sim_answerer')
    pub = node.create_publisher(CoilCurrents, COIL_CURRENTS.name, qos_from_spec(COIL_CURRENTS))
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
        'clock_mode': 'lockstep',
        'duration_s': LOCKSTEP_SECONDS,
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
    head = re.search(
        r'sim done: (\d+) samples, ([\d.]+) s simulated in [\d.]+ s wall, loop ([\d.]+) s', log
    )
    stats = re.search(r"'timeouts': (\d+)", log)
    if not head or not stats:
        raise RuntimeError(f'no summary in the sim log:\n{log[-2000:]}')
    samples, wall = int(head.group(1)), float(head.group(3))
    return [
        {
            'name': 'lockstep over DDS: samples per wall s',
            'value': samples / wall,
            'unit': 'Hz',
            'target': '> 1000',
            'note': f'{samples} samples, one answering '
            f'process, timeouts {stats.group(1)}; loop time, after peer matching',
        },
        {
            'name': 'lockstep: simulated s per wall s',
            'value': LOCKSTEP_SECONDS / wall,
            'unit': 'x realtime',
            'target': '> 1',
            'note': f'answered {received[0]} samples',
        },
    ]


def run() -> list[dict[str, Any]]:
    """Benchmark rows of the simulator."""
    return _batch_rows() + _lockstep_rows()


if __name__ == '__main__':
    for row in run():
        print(row)
