"""ROS plumbing shared by the positioner_control nodes (uses rclpy, so named like a node).

The QoS of a topic comes from its plain-data spec in ``positioner_description.topics``; the
executor is rclpy's EventsExecutor where available (spun with timeouts: its ``spin()`` without
one hangs in Jazzy, see docs/realtime.md). Each loop node declares ``realtime_priority``
(:func:`declare_realtime_priority`) and ``cpu_affinity`` (:func:`declare_cpu_affinity`);
:func:`spin_until_shutdown` pins the process and applies the priority in the spinning thread.
"""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from positioner_runtime.affinity import (
    AFFINITY_PARAMETER,
    AFFINITY_SPEC,
    apply_affinity_and_report,
    cpus_from_value,
)
from positioner_runtime.parameter_node import descriptor_of
from positioner_runtime.qos_node import (
    make_executor,
    publisher_match_events,
    qos_from_spec,
    subscription_match_events,
)
from positioner_runtime.scheduling import (
    DDS_PRIORITY_PARAMETER,
    DDS_PRIORITY_SPEC,
    PRIORITY_PARAMETER,
    PRIORITY_SPEC,
    apply_and_report,
    apply_dds_priority,
)

__all__ = [
    'apply_node_affinity',
    'apply_node_dds_priority',
    'apply_node_priority',
    'declare_cpu_affinity',
    'declare_dds_priority',
    'declare_realtime_priority',
    'make_executor',
    'publisher_match_events',
    'qos_from_spec',
    'subscription_match_events',
    'spin_until_shutdown',
]


def declare_realtime_priority(node: Node) -> int:
    """Declare the read-only ``realtime_priority`` parameter (0..99, default 0); its value."""
    spec = PRIORITY_SPEC
    return int(node.declare_parameter(spec.name, spec.default, descriptor_of(spec)).value)


def declare_cpu_affinity(node: Node) -> frozenset[int]:
    """Declare the read-only ``cpu_affinity`` parameter (CPU list, default '' = unpinned).

    Returns the CPUs; raises ValueError (from ``cpus_from_value``) for a malformed value.
    """
    spec = AFFINITY_SPEC
    value = node.declare_parameter(spec.name, spec.declared_default, descriptor_of(spec)).value
    return cpus_from_value(value)


def declare_dds_priority(node: Node) -> int:
    """Declare the read-only ``dds_priority`` parameter (0..99, default 0); its value."""
    spec = DDS_PRIORITY_SPEC
    return int(node.declare_parameter(spec.name, spec.default, descriptor_of(spec)).value)


def apply_node_affinity(node: Node) -> None:
    """Pin the whole process to ``node``'s ``cpu_affinity`` (if declared), and log it."""
    if node.has_parameter(AFFINITY_PARAMETER):
        logger = node.get_logger()
        cpus = cpus_from_value(node.get_parameter(AFFINITY_PARAMETER).value)
        apply_affinity_and_report(cpus, logger.info, logger.warning)


def apply_node_dds_priority(node: Node) -> None:
    """Raise the process's Fast DDS threads to ``node``'s ``dds_priority`` (if declared)."""
    if node.has_parameter(DDS_PRIORITY_PARAMETER):
        logger = node.get_logger()
        priority = int(node.get_parameter(DDS_PRIORITY_PARAMETER).value)
        apply_dds_priority(priority, logger.info, logger.warning)


def apply_node_priority(node: Node) -> None:
    """Apply ``node``'s ``realtime_priority`` (if declared) to the calling thread, and log it."""
    if node.has_parameter(PRIORITY_PARAMETER):
        logger = node.get_logger()
        priority = int(node.get_parameter(PRIORITY_PARAMETER).value)
        apply_and_report(priority, 'spin thread', logger.info, logger.warning)


def spin_until_shutdown(node: Node) -> int:
    """Spin ``node`` on its own executor until shutdown or Ctrl-C, then clean up; returns 0.

    The node's ``cpu_affinity`` (if declared) pins the process first and its ``dds_priority``
    raises the Fast DDS threads; its ``realtime_priority``
    (if declared) is then applied to this (the spinning) thread.
    """
    executor = make_executor()
    executor.add_node(node)
    apply_node_affinity(node)
    apply_node_dds_priority(node)
    apply_node_priority(node)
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
