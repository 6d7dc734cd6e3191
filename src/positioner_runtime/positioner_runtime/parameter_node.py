"""The rclpy side of :mod:`positioner_runtime.parameter_spec`: descriptors, declaration.

ROS plumbing (it imports rclpy), hence named like a node module. The ONE conversion of a
parameter row into a ``ParameterDescriptor`` (range, read-only flag, constraints), shared by
the sim, driver, pose_estimator and controller nodes.
"""

from __future__ import annotations

from collections.abc import Iterable

from rcl_interfaces.msg import (  # type: ignore[import-untyped]
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.node import Node

from positioner_runtime.parameter_spec import ParameterSpec


def descriptor_of(spec: ParameterSpec) -> ParameterDescriptor:
    """The descriptor of one row: a float / int range, or the bounds of every element."""
    descriptor = ParameterDescriptor(
        name=spec.name,
        description=spec.description,
        read_only=spec.read_only,
        dynamic_typing=spec.dynamic_typing,
    )
    constraints = [spec.constraints] if spec.constraints else []
    default = spec.default
    if spec.low is not None and spec.high is not None:
        if isinstance(default, bool) or isinstance(default, str):
            pass
        elif isinstance(default, int):
            descriptor.integer_range = [
                IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
            ]
        elif isinstance(default, float):
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
            ]
        else:
            constraints.append(f'every element in [{spec.low}, {spec.high}]')
    if spec.choices:
        constraints.append(f'one of {", ".join(spec.choices)}')
    descriptor.additional_constraints = '; '.join(constraints)
    return descriptor


def declare_parameters(node: Node, specs: Iterable[ParameterSpec]) -> None:
    """Declare every row on ``node`` with its default and descriptor."""
    for spec in specs:
        node.declare_parameter(spec.name, spec.declared_default, descriptor_of(spec))
