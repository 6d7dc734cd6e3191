"""The rclpy side of the topic table: QoS profiles and the executor every node uses.

ROS plumbing (it imports rclpy), hence named like a node module. The topics and their QoS are
plain data in :mod:`positioner_description.topics`; this is the ONE conversion of a spec to an
rclpy ``QoSProfile``, shared by the sim, driver, control and bringup nodes. The executor is
rclpy's EventsExecutor where available (spun with timeouts only: its ``spin()`` without one
hangs in Jazzy, see docs/realtime.md).
"""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from positioner_description.topics import TopicSpec


def qos_from_spec(spec: TopicSpec) -> QoSProfile:
    """The rclpy QoS of a topic spec (positioner_description.topics)."""
    profile: QoSProfile = QoSProfile(
        depth=spec.depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy[spec.reliability.upper()],
        durability=DurabilityPolicy[spec.durability.upper()],
    )
    return profile


def make_executor() -> Any:
    """An EventsExecutor (a SingleThreadedExecutor on an rclpy without it)."""
    try:
        from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]

        return EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
