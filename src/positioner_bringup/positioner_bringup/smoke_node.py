"""Smoke graph nodes: a SensorReadings talker and a listener that checks what arrives.

``smoke_talker`` waits for a subscriber, then publishes ``count`` SensorReadings on ``topic``
at ``rate_hz`` with consecutive ``sample_index``. ``smoke_listener`` receives on ``topic`` and
exits 0 once ``min_count`` messages arrived (1 on ``timeout_s``), printing a summary line.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from positioner_msgs.msg import SensorReadings
from positioner_runtime.executor_node import (
    make_executor,
    spin_for,
    spin_until,
    spin_until_shutdown,
)

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
POLL_S = 0.05
"""Longest one spin of the waits [s] (a matched subscriber wakes no executor)."""


def talker_main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = Node('smoke_talker')
    topic = str(node.declare_parameter('topic', '/positioner/sensors').value)
    count = int(node.declare_parameter('count', 200).value)
    rate_hz = float(node.declare_parameter('rate_hz', 200.0).value)
    wait_s = float(node.declare_parameter('wait_for_subscriber_s', 15.0).value)
    pub = node.create_publisher(SensorReadings, topic, QOS)
    log = node.get_logger()

    def talk(executor: Any) -> int:
        if not spin_until(executor, lambda: pub.get_subscription_count() > 0, wait_s, POLL_S):
            log.error(f'no subscriber on {topic} within {wait_s} s')
            return 1
        time.sleep(0.5)  # let the rest of the graph finish matching
        log.info(f'publishing {count} samples at {rate_hz} Hz on {topic}')
        msg = SensorReadings()
        msg.header.frame_id = 'stator'
        t0 = time.monotonic()
        for i in range(count):
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.sample_index = i
            msg.distance = [0.005 + 1e-6 * i] * 6
            pub.publish(msg)
            delay = t0 + (i + 1) / rate_hz - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        # keep the writer alive so reliable retransmissions can finish
        spin_for(executor, 1.0, POLL_S)
        log.info('done')
        return 0

    return spin_until_shutdown(
        node, executor=make_executor('single'), work=talk, interrupted_status=130
    )


def listener_main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = Node('smoke_listener')
    topic = str(node.declare_parameter('topic', '/smoke/echo').value)
    min_count = int(node.declare_parameter('min_count', 180).value)
    timeout_s = float(node.declare_parameter('timeout_s', 30.0).value)
    indices: list[int] = []
    node.create_subscription(
        SensorReadings, topic, lambda m: indices.append(int(m.sample_index)), QOS
    )
    node.get_logger().info(f'ready: listening on {topic}')
    received: list[bool] = []  # [True] once min_count arrived in time

    def listen(executor: Any) -> int:
        if spin_until(executor, lambda: len(indices) >= min_count, timeout_s, POLL_S):
            received.append(True)
        return 0 if received else 1

    def summary() -> None:
        first = indices[0] if indices else None
        last = indices[-1] if indices else None
        print(
            f'SMOKE {"OK" if received else "FAIL"}: received {len(indices)} (need {min_count}) '
            f'on {topic}, first={first} last={last}',
            flush=True,
        )

    return spin_until_shutdown(
        node,
        executor=make_executor('single'),
        work=listen,
        on_shutdown=summary,
        interrupted_status=1,
    )
