"""One node parameter as plain data (no rclpy): every node's parameter table is made of these.

The sim, driver, pose_estimator and controller nodes each keep their table (name, default,
description with unit, range or choices) in a pure module next to the config it builds, and
declare it through :func:`positioner_runtime.parameter_node.declare_parameters`; the
default fixes the ROS type.
"""

from __future__ import annotations

from dataclasses import dataclass

ParamValue = bool | int | float | str | tuple[float, ...]
"""A parameter value; a tuple is declared as a ROS double array."""


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: ``low`` / ``high`` bound a number or every element of an array.

    ``read_only`` (the default) parameters are fixed at start-up; a node that accepts live
    changes of the others validates each one and rejects it with a reason.
    ``constraints`` is free text for the descriptor when a range alone does not say it.
    ``dynamic_typing`` parameters take a value of another ROS type than the default's (e.g.
    ``cpu_affinity``: ``'0-1'``, ``1`` or ``[0, 1]``); the node converts and checks it.
    """

    name: str
    default: ParamValue
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = True
    constraints: str = ''
    dynamic_typing: bool = False

    def __post_init__(self) -> None:
        if (self.low is None) != (self.high is None):
            raise ValueError(f'{self.name}: give both low and high, or neither')
        if self.low is not None and self.high is not None and self.low > self.high:
            raise ValueError(f'{self.name}: low {self.low} > high {self.high}')
        if self.choices and self.default not in self.choices:
            raise ValueError(f'{self.name}: default {self.default!r} not in {self.choices}')

    @property
    def declared_default(self) -> bool | int | float | str | list[float]:
        """The default as rclpy declares it (a tuple becomes a list)."""
        return list(self.default) if isinstance(self.default, tuple) else self.default
