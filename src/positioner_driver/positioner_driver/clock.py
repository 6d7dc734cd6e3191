"""A drift-free software sample clock for backends without a hardware clock.

Deadlines lie on a fixed grid ``t0 + k * period`` (never ``last_wake + period``), so timing
errors do not accumulate. If the caller falls more than one period behind, the missed ticks are
skipped (not replayed in a burst), counted, and the tick is flagged late.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from positioner_driver.daq import SampleTick
from positioner_driver.errors import ConfigError


class SoftwareSampleClock:
    """Drift-free periodic schedule on a monotonic clock.

    Parameters
    ----------
    period_s
        Sample period [s].
    now, sleep
        Time source [s] and sleep function (injectable for tests); default
        ``time.perf_counter`` and ``time.sleep``.
    """

    def __init__(
        self,
        period_s: float,
        now: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ConfigError(f'period_s must be positive, got {period_s}')
        self.period_s = period_s
        self._now = now
        self._sleep = sleep
        self._t0: float | None = None
        self._index = -1

    def start(self) -> None:
        """Anchor the grid at the current time (tick 0 is due one period from now)."""
        self._t0 = self._now()
        self._index = 0

    @property
    def started(self) -> bool:
        """True once :meth:`start` was called."""
        return self._t0 is not None

    def deadline(self, index: int) -> float:
        """Deadline of tick ``index`` on the clock's time base [s]."""
        if self._t0 is None:
            raise ConfigError('the sample clock is not started')
        return self._t0 + (index + 1) * self.period_s

    def wait(self) -> SampleTick:
        """Sleep until the next tick's deadline and return it (skipping ticks already missed)."""
        if self._t0 is None:
            self.start()
        index = self._index
        now = self._now()
        missed = 0
        behind = now - self.deadline(index)
        if behind > self.period_s:
            missed = int(behind // self.period_s)
            index += missed
        remaining = self.deadline(index) - self._now()
        if remaining > 0.0:
            self._sleep(remaining)
        wake = self._now()
        self._index = index + 1
        lateness = max(0.0, wake - self.deadline(index))
        return SampleTick(
            index=index, time_s=wake, lateness_s=lateness, late=missed > 0, missed=missed
        )
