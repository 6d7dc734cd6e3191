"""Plant changes during a run: a payload placed, the coils' gain drifting, the fluid thickening.

A :class:`PlantChange` scales one plant parameter, relative to the plant the run started with
(the description with :class:`positioner_sim.config.Mismatch` applied), by a factor that is 1
before ``start_s`` and reaches ``factor`` linearly over ``ramp_s`` (0: a step at ``start_s``).
The changes of one parameter multiply. The kernel takes each period's factors at the middle of
the period (as the thermal drift of the lab plant, :mod:`positioner_sim.lab`), so a step acts
from the first period whose middle is at or after ``start_s``. The parameters:

* ``'mass'``: the platen's mass and its three principal inertias (a payload of the platen's
  own proportions placed at its centre of mass; it joins at the platen's velocity, so the
  velocity is continuous; the buoyancy stays, so the coils carry the added weight, eq. 10-12);
* ``'k_u'``: every coil's current gain k_u (eq. 5), on top of the profile's thermal drift;
* ``'viscous_damping'``: the fluid's viscous damping, linear and rotational (eq. 3; the
  viscosity of the fluid changes with its temperature), on top of the profile's thermal
  drift; the quadratic drag (inertial, eq. 1-2) stays.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_sim import dynamics as dyn
from positioner_sim.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

CODES = {
    'mass': dyn.SCHEDULE_MASS,
    'k_u': dyn.SCHEDULE_K_U,
    'viscous_damping': dyn.SCHEDULE_VISCOUS_DAMPING,
}
"""The kernels' code of each parameter a change may scale."""
SCHEDULE_PARAMETERS = tuple(CODES)
"""What a :class:`PlantChange` may scale (module docstring)."""
FACTOR_RANGE = (0.05, 20.0)
"""Lowest and highest ``factor`` (the range of the mismatch scales)."""


@dataclass(frozen=True)
class PlantChange:
    """One plant parameter scaled from ``start_s`` on (module docstring).

    Parameters
    ----------
    parameter
        One of :data:`SCHEDULE_PARAMETERS`.
    factor
        The parameter's final value over its value at the start of the run [1].
    start_s
        Time the change begins [s], >= 0.
    ramp_s
        Duration of the linear ramp from 1 to ``factor`` [s]; 0 is a step.
    """

    parameter: str
    factor: float
    start_s: float = 0.0
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        if self.parameter not in SCHEDULE_PARAMETERS:
            raise ConfigError(
                f'plant change.parameter: must be one of {SCHEDULE_PARAMETERS}, '
                f'got {self.parameter!r}'
            )
        low, high = FACTOR_RANGE
        for name, value, lowest, highest in (
            ('factor', self.factor, low, high),
            ('start_s', self.start_s, 0.0, 1e7),
            ('ramp_s', self.ramp_s, 0.0, 1e7),
        ):
            if not (
                isinstance(value, int | float)
                and math.isfinite(value)
                and lowest <= value <= highest
            ):
                raise ConfigError(
                    f'plant change.{name}: must be finite and within [{lowest}, {highest}], '
                    f'got {value!r}'
                )

    def factor_at(self, time_s: float) -> float:
        """The parameter's scale at ``time_s`` [1] (the kernel's arithmetic)."""
        return _factor(self.factor, self.start_s, self.ramp_s, time_s)

    @property
    def end_s(self) -> float:
        """Time the change is complete [s]."""
        return self.start_s + self.ramp_s


def _factor(factor: float, start_s: float, ramp_s: float, time_s: float) -> float:
    if time_s < start_s:
        return 1.0
    if ramp_s > 0.0 and time_s < start_s + ramp_s:
        return 1.0 + (factor - 1.0) * ((time_s - start_s) / ramp_s)
    return factor


def schedule_table(changes: Iterable[PlantChange]) -> FloatArray:
    """The changes packed for the kernels: rows (parameter code, factor, start_s, ramp_s)."""
    rows = [(float(CODES[c.parameter]), c.factor, c.start_s, c.ramp_s) for c in changes]
    return np.array(rows, dtype=np.float64).reshape(len(rows), dyn.SCHEDULE_COLS)


def scale_at(changes: Iterable[PlantChange], parameter: str, time_s: float) -> float:
    """The product of the scales of ``parameter``'s changes at ``time_s`` [1]."""
    if parameter not in SCHEDULE_PARAMETERS:
        raise ConfigError(f'parameter: must be one of {SCHEDULE_PARAMETERS}, got {parameter!r}')
    result = 1.0
    for change in changes:
        if change.parameter == parameter:
            result *= change.factor_at(time_s)
    return result
