"""Smoke graph nodes: a SensorReadings talker and a listener that checks what arrives.

``smoke_talker`` waits for a subscriber, then publishes ``count`` SensorReadings on ``topic``
at ``rate_hz`` with consecutive ``sample_index``. ``smoke_listener`` receives on ``topic`` and
exits 0 once ``min_count`` messages arrived (1 on ``timeout_s``), printing a summary line.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from positioner_msgs.msg import SensorReadings

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def talker_main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = Node('smoke_talker')
    topic = str(node.declare_parameter('topic', '/positioner/sensors').value)
    count = int(node.declare_parameter('count', 200).value)
    rate_hz = float(node.declare_parameter('rate_hz', 200.0).value)
    wait_s = float(node.declare_parameter('wait_for_subscriber_s', 15.0).value)
    pub = node.create_publisher(SensorReadings, topic, QOS)
    log = node.get_logger()
    try:
        deadline = time.monotonic() + wait_s
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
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
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        log.info('done')
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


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
    ok = False
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and len(indices) < min_count:
            rclpy.spin_once(node, timeout_sec=0.05)
        ok = len(indices) >= min_count
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        first = indices[0] if indices else None
        last = indices[-1] if indices else None
        print(
            f'SMOKE {"OK" if ok else "FAIL"}: received {len(indices)} (need {min_count}) '
            f'on {topic}, first={first} last={last}',
            flush=True,
        )
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if ok else 1
