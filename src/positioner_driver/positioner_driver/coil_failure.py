"""Failed coils in the driver: which, why, and the commands carried over to the others.

A coil is flagged failed by the current read-back (:mod:`positioner_driver.coil_monitor`) or
by its amplifier's fault line. From the next cycle on every command is carried over to the
working coils before it is written: ``i' = pinv(W_r) W i``, the least-norm currents of the
same wrench (paper eq. 6, ``W`` the coil wrench matrix, ``W_r`` its working columns), clipped
to the current limit and scaled into the power limit; a command that already leaves the failed
coils out passes unchanged. Failed coils that leave an axis without actuation cannot be
carried over: the driver lands.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from positioner_description import COIL_NAMES, Stage, coil_wrench_matrix, unactuated_axes

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class CoilFailures:
    """The failed coils of one driver (flags stay until it is rebuilt); see the module doc."""

    def __init__(self, stage: Stage) -> None:
        self.failed = np.zeros(len(COIL_NAMES), dtype=np.bool_)
        """Per coil: flagged failed."""
        self.reason = ''
        """Which coils failed, when and by what, and the landing reason if an axis was lost."""
        self._wrench = coil_wrench_matrix(stage)
        self._limit_a = stage.coils.current_limit_a
        self._budget_w = stage.coils.total_power_limit_w
        self._resistance_ohm = stage.coils.resistance_ohm
        self._carry: FloatArray | None = None

    def flag(self, flagged: BoolArray, what: str, cause: str, time_s: float) -> tuple[str, ...]:
        """Flag the coils of ``flagged`` not failed yet (``what`` they are, found by ``cause``,
        at ``time_s`` [s]); the axes the failed coils leave without actuation (then the stage
        must land), else ().
        """
        new = flagged & ~self.failed
        if not new.any():
            return ()
        self.failed |= new
        names = ', '.join(COIL_NAMES[k] for k in np.flatnonzero(new))
        self.reason = (
            f'coil {names} {what} at t = {time_s:.4f} s ({cause}); failed: {self.failed_names}'
        )
        axes = tuple(unactuated_axes(self._wrench, self.failed))
        if axes:
            self.reason += f'; {", ".join(axes)} without actuation: landing'
        else:
            live = ~self.failed
            carry = np.zeros((live.size, live.size))
            carry[live] = np.linalg.pinv(self._wrench[:, live]) @ self._wrench
            self._carry = carry
        return axes

    @property
    def failed_names(self) -> str:
        """The failed coils' names, comma-separated."""
        return ', '.join(COIL_NAMES[k] for k in np.flatnonzero(self.failed))

    def carried_over(self, currents: FloatArray) -> FloatArray:
        """``currents`` [A] on the coils that work: the same wrench (eq. 6), within the per-coil
        and total power limits (scaled down as a whole past the power limit); unchanged while
        no coil failed."""
        if self._carry is None:
            return currents
        result: FloatArray = np.clip(self._carry @ currents, -self._limit_a, self._limit_a)
        power = self._resistance_ohm * float(np.dot(result, result))
        if power > self._budget_w:
            result *= math.sqrt(self._budget_w / power)
        return result
