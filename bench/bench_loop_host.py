"""The real-time path at 1 kHz: the loop host beside the 3-process topology, in one run.

``run()`` returns rows ``{'name', 'value', 'unit', 'target', 'note'}`` (``python -m bench
loop_host``). Each measurement is a real graph on Fast DDS with a private ``ROS_DOMAIN_ID``
(the runner's plan without the trajectory, :class:`positioner_bringup.graph_run.ProcessGraph`):
the stage (sim, or the driver with its sim backend), pose_estimator and controller, either in
the loop host (``composed``) or as three processes, the recorder, and an outside setpoint node
publishing the operating pose at 500 Hz (default QoS, unstamped); optionally a CPU hog (one
busy Python process per CPU, normal priority). The runner's real-time default puts the loop
under SCHED_FIFO 50 (an rtprio limit or root); the cases marked normal scheduling need nothing.

All figures come from the recorded bag, the same way for both topologies: a sample is
*answered* when a command with its ``sample_index`` is stamped less than one period after the
sample's own stamp (both wall clock); the latency is that stamp difference (p50 / p99); the
hold error is the largest true x / y deviation (``sim/true_state``) from the setpoint over the
second half of the run, and the run says whether the platen was kept (driver ARMED to the end,
or the sim's truth within 0.1 mm of the setpoint) or landed by the driver.

Environment: ``BENCH_LOOP_S`` (wall seconds per measurement, default 10).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

LOOP_S = float(os.environ.get('BENCH_LOOP_S', '10'))
RATE_HZ = 1000.0
SETPOINT_HZ = 500.0
STOP_LANDING_S = 1.5
"""The end of a driver-stage run in which a landing is the stop's, not a loss [s]."""
LOST_M = 1e-4
"""A true x / y deviation beyond this [m] counts as the platen lost."""

_SETPOINT_NODE = """
import sys, rclpy
from positioner_description import load_stage
from positioner_msgs.msg import Setpoint
rclpy.init()
node = rclpy.create_node('bench_setpoints')
pub = node.create_publisher(Setpoint, '/positioner/setpoint', 10)
msg = Setpoint()
msg.pose = [float(v) for v in load_stage().operating_pose]
node.create_timer(1.0 / float(sys.argv[1]), lambda: pub.publish(msg))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, Exception):
    pass
"""


def _stamp_ns(arrays: dict[str, Any]) -> Any:
    return arrays['header.stamp.sec'].astype(np.int64) * 1_000_000_000 + arrays[
        'header.stamp.nanosec'
    ].astype(np.int64)


def _figures(bag_dir: Path, stage: str, period_s: float) -> dict[str, Any]:
    """Answered fraction, latency p50 / p99 [ms], hold xy [um] and kept / landed, from the bag."""
    from positioner_bag.arrays import topic_to_arrays
    from positioner_bag.reader import open_bag
    from positioner_description import load_stage

    bag = open_bag(bag_dir)
    fields = ('header.stamp.sec', 'header.stamp.nanosec', 'sample_index')
    sensors = topic_to_arrays(bag, '/positioner/sensors', fields)
    currents = topic_to_arrays(bag, '/positioner/coil_currents', fields)
    sample_ns = dict(
        zip(sensors['sample_index'].tolist(), _stamp_ns(sensors).tolist(), strict=True)
    )
    latency = np.array(
        [
            (stamp - sample_ns[index]) * 1e-9
            for index, stamp in zip(
                currents['sample_index'].tolist(), _stamp_ns(currents).tolist(), strict=True
            )
            if index in sample_ns
        ]
    )
    first = int(currents['sample_index'].min()) if len(latency) else 0
    wanted = [i for i in sample_ns if i >= first]
    answered = int(np.sum(latency <= period_s))
    out: dict[str, Any] = {
        'samples': len(wanted),
        'answered': answered / len(wanted) if wanted else 0.0,
        'p50_ms': float(np.percentile(latency, 50) * 1e3) if len(latency) else float('nan'),
        'p99_ms': float(np.percentile(latency, 99) * 1e3) if len(latency) else float('nan'),
    }
    if '/positioner/sim/true_state' in bag.topics:
        truth = topic_to_arrays(bag, '/positioner/sim/true_state', ('pose',))['pose']
        target = np.array(load_stage().operating_pose)[:2]
        half = truth[len(truth) // 2 :, :2]
        error = float(np.abs(half - target).max()) if len(half) else float('nan')
        out['hold_xy_um'] = error * 1e6
        out['kept'] = bool(np.abs(truth[:, :2] - target).max() < LOST_M)
    if stage == 'driver' and '/positioner/driver/status' in bag.topics:
        status = topic_to_arrays(bag, '/positioner/driver/status', (*fields[:2], 'state'))
        # DriverStatus.LANDING before the run was stopped: the stop itself lands the platen
        # (the loop host's stop, or the watchdog of 3 processes) in its last STOP_LANDING_S
        end_ns = int(_stamp_ns(sensors).max()) if len(sensors['sample_index']) else 0
        early = _stamp_ns(status) < end_ns - int(STOP_LANDING_S * 1e9)
        out['landed'] = bool(np.any((status['state'] == 3) & early))
    return out


def _normal_scheduling(stage: str) -> dict[str, dict[str, Any]]:
    """Overrides that turn the real-time runs' SCHED_FIFO default off (normal scheduling)."""
    from positioner_runtime.scheduling import DDS_PRIORITY_PARAMETER, PRIORITY_PARAMETER

    off = {PRIORITY_PARAMETER: 0, DDS_PRIORITY_PARAMETER: 0}
    return {key: dict(off) for key in (stage, 'pose_estimator', 'controller')}


def measure(topology: str, stage: str, hog: bool, fifo: bool = True) -> dict[str, Any]:
    """One graph for :data:`LOOP_S` wall seconds; the figures of :func:`_figures`.

    ``fifo``: the runner's real-time default (SCHED_FIFO 50 on the loop and Fast DDS threads,
    ``graph.LOOP_PRIORITY``); False = normal scheduling, nothing that needs root.
    """
    from positioner_bringup.graph import plan_graph
    from positioner_bringup.graph_run import ProcessGraph

    hogs: list[subprocess.Popen[bytes]] = []
    with tempfile.TemporaryDirectory(prefix='bench-loop-') as tmp:
        root = Path(tmp)
        env = dict(os.environ, ROS_DOMAIN_ID=str(170 + os.getpid() % 40))
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ.update(env)
        plan = plan_graph(
            trajectory={},
            duration_s=LOOP_S,
            bag_dir=root / 'bag',
            log_dir=root / 'logs',
            topology=topology,
            clock='realtime',
            stage=stage,
            rate_hz=RATE_HZ if stage == 'driver' else None,
            overrides=None if fifo else _normal_scheduling(stage),
        )
        plan = dataclasses.replace(plan, nodes=tuple(k for k in plan.nodes if k != 'trajectory'))
        setpoints = subprocess.Popen(
            [sys.executable, '-c', _SETPOINT_NODE, str(SETPOINT_HZ)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            with ProcessGraph(plan) as graph:
                if hog:
                    hogs = [
                        subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                        for _ in range(len(os.sched_getaffinity(0)))
                    ]
                if stage == 'driver':
                    time.sleep(LOOP_S)
                else:
                    graph.run()
        finally:
            for proc in [*hogs, setpoints]:
                proc.terminate()
                proc.wait(timeout=10.0)
        return _figures(root / 'bag', stage, 1.0 / RATE_HZ)


def _rows(label: str, r: dict[str, Any]) -> list[dict[str, Any]]:
    kept = 'kept' if r.get('kept', True) and not r.get('landed') else 'landed or lost'
    if r.get('landed'):
        kept = 'landed by the driver'
    elif not r.get('kept', True):
        kept = 'LOST'
    note = f'{r["samples"]} samples; platen {kept}; machine shared and busy: noisy'
    rows = [
        {
            'name': f'{label}: samples answered in the period',
            'value': r['answered'] * 100.0,
            'unit': '%',
            'target': '>= 99.9',
            'note': note,
        },
        {
            'name': f'{label}: sample -> command latency p50',
            'value': r['p50_ms'],
            'unit': 'ms',
            'target': '',
            'note': 'command stamp - sample stamp (bag)',
        },
        {
            'name': f'{label}: sample -> command latency p99',
            'value': r['p99_ms'],
            'unit': 'ms',
            'target': '<= 0.5',
            'note': 'command stamp - sample stamp (bag)',
        },
    ]
    if 'hold_xy_um' in r:
        rows.append(
            {
                'name': f'{label}: hold xy error (true)',
                'value': r['hold_xy_um'],
                'unit': 'um',
                'target': '<= 2',
                'note': 'max abs(xy - setpoint) of sim/true_state, second half of the run',
            }
        )
    return rows


CASES = (
    ('loop host, sim, 1 kHz real time', 'composed', 'sim', False, True),
    ('loop host, sim, 1 kHz real time, normal scheduling', 'composed', 'sim', False, False),
    ('3 processes, sim, 1 kHz real time', 'processes', 'sim', False, True),
    ('loop host, driver (sim backend), 1 kHz', 'composed', 'driver', False, True),
    (
        'loop host, driver (sim backend), 1 kHz, normal scheduling',
        'composed',
        'driver',
        False,
        False,
    ),
    ('3 processes, driver (sim backend), 1 kHz', 'processes', 'driver', False, True),
    ('loop host, sim, 1 kHz, CPU hog', 'composed', 'sim', True, True),
    ('loop host, sim, 1 kHz, CPU hog, normal scheduling', 'composed', 'sim', True, False),
    ('loop host, driver (sim backend), 1 kHz, CPU hog', 'composed', 'driver', True, True),
    (
        'loop host, driver (sim backend), 1 kHz, CPU hog, normal scheduling',
        'composed',
        'driver',
        True,
        False,
    ),
)
"""(row label, topology, stage, hog, SCHED_FIFO) of every measurement, in table order: the
runner's real-time default (SCHED_FIFO 50, ``graph.LOOP_PRIORITY``; the machine must allow it)
unless the label says normal scheduling."""


def run() -> list[dict[str, Any]]:
    """Every case of :data:`CASES` with the recorder and a 500 Hz outside setpoint node."""
    rows: list[dict[str, Any]] = []
    for label, topology, stage, hog, fifo in CASES:
        try:
            rows += _rows(label, measure(topology, stage, hog, fifo))
        except Exception as error:  # noqa: BLE001 - one case failing leaves the others
            note = f'{type(error).__name__}: {error}'[:200]
            rows.append({'name': label, 'value': 'FAILED', 'unit': '', 'target': '', 'note': note})
    return rows


if __name__ == '__main__':
    only = sys.argv[1:]
    for label, topology, stage, hog, fifo in CASES:
        if not only or topology in only:
            print(label, measure(topology, stage, hog, fifo), flush=True)
