"""ROS plumbing shared by the positioner_control nodes (uses rclpy, so named like a node).

The QoS of a topic comes from its plain-data spec in ``positioner_description.topics``; the
executor is rclpy's EventsExecutor where available (spun with timeouts: its ``spin()`` without
one hangs in Jazzy, see docs/realtime.md).
"""

from __future__ import annotations

from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from positioner_description.topics import TopicSpec


def qos_from_spec(spec: TopicSpec) -> QoSProfile:
    """The rclpy QoS of a topic spec (positioner_description.topics)."""
    return QoSProfile(
        depth=spec.depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy[spec.reliability.upper()],
        durability=DurabilityPolicy[spec.durability.upper()],
    )


def make_executor() -> Any:
    """An EventsExecutor (a SingleThreadedExecutor on an rclpy without it)."""
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()


def spin_until_shutdown(node: Node) -> int:
    """Spin ``node`` on its own executor until shutdown or Ctrl-C, then clean up; returns 0."""
    executor = make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
