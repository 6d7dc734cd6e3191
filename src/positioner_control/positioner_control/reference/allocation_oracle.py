"""The numpy allocation (paper eq. 9) and limiting (eq. 13): the oracle of the control law's.

The control part of the currents is scaled by one common factor around the bias currents
(eq. 13) so that every coil stays within its current limit and the total coil power within the
power limit: the commanded wrench keeps its direction and only loses magnitude. What runs every
control period is the compiled ``_limit`` of :mod:`positioner_control.control.control_law`
(the allocation ``u = P U`` inside
:func:`~positioner_control.control.control_law.control_law_step`); these functions are the
numpy formulation it is tested against, used by
:class:`~positioner_control.reference.controller_oracle.ControllerOracle` and by tests that
need the allocation in numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from positioner_control.control.allocation import BoolArray, allocation_error
from positioner_control.control.config import FloatArray
from positioner_description import Stage, allocation_matrix


@dataclass(frozen=True)
class AllocationResult:
    """Limited coil currents and what the limiting did.

    Attributes
    ----------
    currents
        Coil currents after limiting, (8,) [A].
    demanded
        Coil currents before limiting, (8,) [A].
    coil_saturated
        Per coil: its demand exceeded the current limit, (8,) bool.
    scale
        Common factor applied to the control part, in [0, 1]; 1 = demand met.
    power_limited
        The total power limit (not a coil's current limit) set the scale.
    """

    currents: FloatArray
    demanded: FloatArray
    coil_saturated: BoolArray
    scale: float
    power_limited: bool

    @property
    def saturated(self) -> bool:
        """True when the demand could not be met (scale < 1)."""
        return self.scale < 1.0


def allocate_currents(
    virtual_control: FloatArray, allocation: FloatArray | None = None
) -> FloatArray:
    """Coil currents ``u = P U`` of eq. 9 (the minimum-power split of eq. 6), (8,) [A].

    ``allocation`` is the ``P`` in use when coils are excluded (default: eq. 9's, all eight).
    """
    matrix = _ALLOCATION if allocation is None else allocation
    result: FloatArray = matrix @ virtual_control
    return result


_ALLOCATION = allocation_matrix()


def _current_limit_scale(bias: FloatArray, control: FloatArray, limit: float) -> float:
    """Largest s in [0, 1] with |bias + s control| <= limit for every coil."""
    scale = 1.0
    for b, c in zip(bias.tolist(), control.tolist(), strict=True):
        if abs(b + c) <= limit:
            continue
        bound = (math.copysign(limit, c) - b) / c
        scale = min(scale, max(0.0, bound))
    return scale


def _power_limit_scale(
    bias: FloatArray, control: FloatArray, scale: float, resistance: float, power_limit: float
) -> float:
    """Largest s' <= scale with sum((bias + s' control)^2) R <= power_limit."""
    budget = power_limit / resistance
    a = float(control @ control)
    b = 2.0 * float(bias @ control)
    c = float(bias @ bias) - budget
    if a * scale * scale + b * scale + c <= 0.0:
        return scale
    if c > 0.0:
        raise allocation_error(True, bias, 0.0, power_limit)
    root = (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    return max(0.0, min(scale, root))


def limit_currents(
    stage: Stage, bias_currents: FloatArray, control_currents: FloatArray
) -> AllocationResult:
    """Scale the control part uniformly so current and power limits hold (eq. 9, 13).

    Parameters
    ----------
    stage
        Supplies ``coils.current_limit_a``, ``coils.total_power_limit_w`` and the resistance.
    bias_currents
        ``P U_bias`` (eq. 12-13), (8,) [A]; must be within the limits itself.
    control_currents
        ``P U_ctrl``, (8,) [A].

    Raises
    ------
    AllocationError
        When the demand must be limited and the bias currents alone violate a limit (nothing
        can be commanded then). A demand within every limit is returned unscaled without
        further checks (the cheap common case).
    """
    coils = stage.coils
    limit = coils.current_limit_a
    demanded = bias_currents + control_currents
    if (
        float(demanded.max()) <= limit
        and float(demanded.min()) >= -limit
        and float(demanded @ demanded) * coils.resistance_ohm <= coils.total_power_limit_w
    ):
        # the demand is met: no scaling (the common case, kept cheap)
        return AllocationResult(
            currents=demanded,
            demanded=demanded.copy(),
            coil_saturated=np.zeros(demanded.shape, dtype=bool),
            scale=1.0,
            power_limited=False,
        )
    if float(np.max(np.abs(bias_currents))) > limit:
        raise allocation_error(False, bias_currents, limit, coils.total_power_limit_w)
    coil_saturated = np.abs(demanded) > limit
    scale = _current_limit_scale(bias_currents, control_currents, limit)
    power_scale = _power_limit_scale(
        bias_currents, control_currents, scale, coils.resistance_ohm, coils.total_power_limit_w
    )
    currents = bias_currents + power_scale * control_currents
    np.clip(currents, -limit, limit, out=currents)
    return AllocationResult(
        currents=currents,
        demanded=demanded,
        coil_saturated=coil_saturated,
        scale=power_scale,
        power_limited=power_scale < scale,
    )
