"""Pose estimator costs outside ``update``: node callback per message, process start-up.

Run as children of ``bench/bench_estimator.py`` (each in a fresh interpreter, so import and
numba cache effects are real)::

    python -m bench.estimator_startup node      # _on_sensors per message, JSON on stdout
    python -m bench.estimator_startup startup   # import / first update / warm_up times

``node`` times ``PoseEstimatorNode._on_sensors`` (SensorReadings -> update -> PlatenState ->
publish) in thread CPU time, with the real publisher (no subscriber) and with publishing
replaced by a no-op, so the conversion overhead and rclpy's publish are separated. The node
lives in a private ROS domain with localhost-only discovery.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = 20000


def _callback_times(node: Any, msg: Any, count: int) -> np.ndarray:
    times = np.empty(count)
    for k in range(count):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        msg.sample_index = k
        start = time.thread_time_ns()
        node._on_sensors(msg)
        times[k] = time.thread_time_ns() - start
    return times / 1e3


def node_child() -> dict[str, float]:
    """Per-message cost of the pose estimator node's callback [us thread CPU]."""
    import rclpy
    from std_srvs.srv import Trigger

    from positioner_control.pose_estimator_node import PoseEstimatorNode
    from positioner_description import load_stage, sensor_readings
    from positioner_msgs.msg import SensorReadings

    rclpy.init()
    try:
        node = PoseEstimatorNode()
        stage = load_stage()
        msg = SensorReadings()
        msg.header.frame_id = 'stator'
        msg.distance = sensor_readings(stage, stage.operating_pose)
        with_publish = _callback_times(node, msg, SAMPLES)
        node._publish = lambda state: None
        node._on_reset(Trigger.Request(), Trigger.Response())  # same start for the second run
        without_publish = _callback_times(node, msg, SAMPLES)
        estimator = node._estimator
        update = np.empty(SAMPLES)
        for k in range(SAMPLES):
            start = time.thread_time_ns()
            estimator.update(msg.distance, msg.status, k * 1e-3)
            update[k] = time.thread_time_ns() - start
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return {
        'with_publish_p50': float(np.median(with_publish)),
        'with_publish_p99': float(np.percentile(with_publish, 99)),
        'without_publish_p50': float(np.median(without_publish)),
        'without_publish_p99': float(np.percentile(without_publish, 99)),
        'update_p50': float(np.median(update / 1e3)),
    }


def startup_child() -> dict[str, float]:
    """Wall times [s] of importing the node module, the first update and warm_up()."""
    start = time.perf_counter()
    import positioner_control.pose_estimator_node  # noqa: F401

    imported = time.perf_counter()
    from positioner_control.estimation import PoseEstimator, warm_up
    from positioner_description import load_stage, sensor_readings

    stage = load_stage()
    before = time.perf_counter()
    estimator = PoseEstimator(stage)
    estimator.update(sensor_readings(stage, stage.operating_pose), np.zeros(6, np.uint8), 0.0)
    first = time.perf_counter()
    warm_up(stage)
    done = time.perf_counter()
    return {'import_s': imported - start, 'first_s': first - before, 'warm_up_s': done - first}


def run_child(kind: str, extra_env: dict[str, str] | None = None) -> dict[str, float]:
    """Run one child measurement in a fresh interpreter; its JSON result."""
    domain = 1 + (os.getpid() * 11 + int(time.monotonic() * 1000)) % 101
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get('PYTHONPATH', '')])),
        **(extra_env or {}),
    )
    out = subprocess.run(
        [sys.executable, '-m', 'bench.estimator_startup', kind],
        env=env,
        check=True,
        capture_output=True,
        text=True,
        timeout=900,
    )
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


if __name__ == '__main__':
    child = {'node': node_child, 'startup': startup_child}[sys.argv[1]]
    print(json.dumps(child()))
