"""ROS plumbing shared by the positioner nodes (uses rclpy, so named like a node).

The QoS of a topic comes from its plain-data spec in ``positioner_description.topics``
(:mod:`positioner_runtime.qos_node`); the executor and the spin loops are
:mod:`positioner_runtime.executor_node`'s (re-exported here). Each loop node declares
``realtime_priority`` (:func:`declare_realtime_priority`), ``cpu_affinity``
(:func:`declare_cpu_affinity`) and ``dds_priority`` (:func:`declare_dds_priority`);
:func:`spin_until_shutdown` pins the process, raises the Fast DDS threads and applies the
priority in the spinning thread.
"""

from __future__ import annotations

from rclpy.node import Node

from positioner_runtime.affinity import AFFINITY_SPEC, cpus_from_value
from positioner_runtime.executor_node import (
    apply_scheduling,
    make_executor,
    spin_for,
    spin_until,
    spin_until_shutdown,
    spin_while_ok,
)
from positioner_runtime.parameter_node import descriptor_of
from positioner_runtime.qos_node import (
    publisher_match_events,
    qos_from_spec,
    subscription_match_events,
)
from positioner_runtime.scheduling import DDS_PRIORITY_SPEC, PRIORITY_SPEC

__all__ = [
    'apply_scheduling',
    'declare_cpu_affinity',
    'declare_dds_priority',
    'declare_realtime_priority',
    'make_executor',
    'publisher_match_events',
    'qos_from_spec',
    'spin_for',
    'spin_until',
    'spin_until_shutdown',
    'spin_while_ok',
    'subscription_match_events',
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
