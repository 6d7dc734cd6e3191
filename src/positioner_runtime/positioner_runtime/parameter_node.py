"""The rclpy side of :mod:`positioner_runtime.parameter_spec`: descriptors, declaration.

ROS plumbing (it imports rclpy), hence named like a node module. The ONE conversion of a
parameter row into a ``ParameterDescriptor`` (range, read-only flag, constraints), shared by
every node.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rcl_interfaces.msg import (  # type: ignore[import-untyped]
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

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
    """Declare every row on ``node`` with its default and descriptor.

    A ``required`` row is declared with its type only: reading it without a value raises
    ``ParameterUninitializedException``.
    """
    for spec in specs:
        default: Any = spec.declared_default
        if spec.required:
            default = Parameter.Type.from_parameter_value(default)  # type: ignore[no-untyped-call]
        node.declare_parameter(spec.name, default, descriptor_of(spec))


def declare_over_overrides(node: Node, specs: Iterable[ParameterSpec]) -> list[str]:
    """Declare every row on a node that declares its overrides automatically; the rejections.

    A row already declared from an override (without a descriptor) is declared again with its
    descriptor and the override's value, an integer taken for a float row
    (:meth:`ParameterSpec.coerced`). A value of the wrong type or out of range leaves the
    row at its default and is returned as one reason per row (the node reports them).
    """
    rejected: list[str] = []
    for spec in specs:
        value: Any = spec.declared_default
        if node.has_parameter(spec.name):
            value = spec.coerced(node.get_parameter(spec.name).value)
            node.undeclare_parameter(spec.name)
        descriptor = descriptor_of(spec)
        try:
            node.declare_parameter(spec.name, value, descriptor, ignore_override=True)
        except ParameterException as error:
            rejected.append(f'parameter {spec.name}: {error}')
            node.declare_parameter(
                spec.name, spec.declared_default, descriptor_of(spec), ignore_override=True
            )
    return rejected
