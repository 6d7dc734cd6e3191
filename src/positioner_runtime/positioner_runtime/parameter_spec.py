"""One node parameter as plain data (no rclpy): every node's parameter table is made of these.

Each of the seven nodes (sim, driver, pose_estimator, controller, trajectory, recorder,
player) keeps its table (name, default, description with unit, range or choices) in its
package's ``parameters.py`` and declares it through
:func:`positioner_runtime.parameter_node.declare_parameters`; the default fixes the ROS type.
``docs/parameters.md`` is generated from the tables
(:mod:`positioner_runtime.parameter_docs`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

from positioner_runtime.errors import ConfigError

ParamValue = bool | int | float | str | tuple[float, ...] | tuple[str, ...]
"""A parameter value; a tuple is declared as a ROS double array, or string array if of text."""


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: ``low`` / ``high`` bound a number or every element of an array.

    ``read_only`` (the default) parameters are fixed at start-up; a node that accepts live
    changes of the others validates each one and rejects it with a reason.
    ``constraints`` is free text for the descriptor when a range alone does not say it.
    ``dynamic_typing`` parameters take a value of another ROS type than the default's (e.g.
    ``cpu_affinity``: ``'0-1'``, ``1`` or ``[0, 1]``); the node converts and checks it.
    ``required`` parameters have no default: the node declares the type of ``default`` only
    and refuses to start without a value.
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
    required: bool = False

    def __post_init__(self) -> None:
        if (self.low is None) != (self.high is None):
            raise ConfigError(f'{self.name}: give both low and high, or neither')
        if self.low is not None and self.high is not None and self.low > self.high:
            raise ConfigError(f'{self.name}: low {self.low} > high {self.high}')
        if self.choices and self.default not in self.choices:
            raise ConfigError(f'{self.name}: default {self.default!r} not in {self.choices}')

    @property
    def declared_default(self) -> bool | int | float | str | list[float] | list[str]:
        """The default as rclpy declares it (a tuple becomes a list)."""
        if isinstance(self.default, tuple):
            return cast('list[float] | list[str]', list(self.default))
        return self.default

    def coerced(self, value: object) -> object:
        """``value`` as this row's type where that loses nothing (``500`` -> ``500.0``).

        An integer for a float row, an integral float for an integer row (``-p rate_hz:=500``
        arrives as an integer); any other value as it is.
        """
        if isinstance(value, bool) or isinstance(self.default, bool):
            return value
        if isinstance(self.default, float) and isinstance(value, int):
            return float(value)
        if isinstance(self.default, int) and isinstance(value, float) and value.is_integer():
            return int(value)
        return value
