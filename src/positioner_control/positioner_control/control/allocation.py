"""What the allocation (paper eq. 9, 13) raises when the bias currents alone break a limit.

The allocation and limiting that run every control period are compiled into
:func:`~positioner_control.control.control_law.control_law_step`; their numpy oracle is
:mod:`positioner_control.reference.allocation_oracle`. Both raise the error built here.
"""

from __future__ import annotations

import numpy as np

from positioner_control.control.config import FloatArray
from positioner_control.errors import AllocationError

BoolArray = np.ndarray


def allocation_error(
    power: bool, bias_currents: FloatArray, current_limit_a: float, power_limit_w: float
) -> AllocationError:
    """The error of bias currents that break the power limit (``power``) or a current limit."""
    if power:
        return AllocationError(f'the bias currents alone exceed the power limit {power_limit_w} W')
    return AllocationError(f'bias currents {bias_currents} exceed the limit {current_limit_a} A')
