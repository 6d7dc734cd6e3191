"""The number checks of a calibration file's entries; each error names the entry it checks."""

from __future__ import annotations

import math
from typing import Any

from positioner_driver.errors import CalibrationError


def finite(value: Any, where: str) -> float:
    """``value`` as a finite float, else CalibrationError naming ``where``."""
    if isinstance(value, bool):
        raise CalibrationError(f'{where}: expected a number, got {value!r}')
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise CalibrationError(f'{where}: expected a number, got {value!r}') from error
    if not math.isfinite(number):
        raise CalibrationError(f'{where}: must be finite, got {value!r}')
    return number


def nonzero(value: Any, where: str) -> float:
    """``value`` as a finite, nonzero float, else CalibrationError naming ``where``."""
    number = finite(value, where)
    if number == 0.0:
        raise CalibrationError(f'{where}: must be nonzero')
    return number


def voltage_range(value: Any, where: str) -> tuple[float, float]:
    """``[min_v, max_v]`` with ``min_v < max_v`` [V], else CalibrationError naming ``where``."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise CalibrationError(f'{where}: expected [min_v, max_v], got {value!r}')
    low, high = finite(value[0], f'{where}[0]'), finite(value[1], f'{where}[1]')
    if not low < high:
        raise CalibrationError(f'{where}: min must be below max, got {value!r}')
    return low, high
