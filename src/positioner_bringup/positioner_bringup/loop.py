"""The loop host's timing core (pure, no rclpy): the sample schedule and the late-sample count.

One sample of the loop host is read -> estimate -> control -> write, on ONE sample clock
(:mod:`positioner_bringup.loop_node` calls the cores; this module only keeps time):

* :class:`DeadlineSchedule`: sample ``k`` is due at ``start + k * period`` on the monotonic
  clock (absolute, drift-free; never shifted after a stall, as the sim node's realtime loop).
* :class:`LoopStats`: per sample, the read -> write latency; a sample is *late* when its
  command was written more than one period after the sample was due (it missed the next
  sample). Percentiles come from every recorded latency (a preallocated buffer; beyond its
  capacity the oldest are overwritten).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from positioner_bringup.errors import ConfigError

LATENCY_CAPACITY = 1 << 21
"""Latencies kept for the percentiles (about 35 min at 1 kHz)."""


@dataclass(frozen=True)
class DeadlineSchedule:
    """Sample ``k`` is due at ``start_s + k * period_s`` (monotonic clock) [s]."""

    start_s: float
    period_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise ConfigError(f'period_s: must be a positive number, got {self.period_s}')
        if not math.isfinite(self.start_s):
            raise ConfigError(f'start_s: must be finite, got {self.start_s}')

    def due(self, k: int) -> float:
        """When sample ``k`` is due [s]."""
        return self.start_s + k * self.period_s

    def last_due_before(self, t_s: float) -> int:
        """The last sample due before ``t_s`` [s]: the largest ``k`` with ``due(k) < t_s``."""
        k = math.ceil((t_s - self.start_s) / self.period_s) - 1
        while self.due(k + 1) < t_s:  # float rounding of the division
            k += 1
        while k > -1 and self.due(k) >= t_s:
            k -= 1
        return k


@dataclass
class LoopStats:
    """Samples, late samples, dropped samples and read -> write latencies of the loop.

    ``dropped`` counts the samples a real-time loop never answered: they fell due while it
    was still answering an earlier one (the plant ran on through them, on the held command).

    Parameters
    ----------
    period_s
        The sample period [s]: a command written later than this after its sample was due
        answers the sample late.
    capacity
        Latencies kept for the percentiles.
    """

    period_s: float
    capacity: int = LATENCY_CAPACITY
    samples: int = 0
    late: int = 0
    dropped: int = 0
    latency_max_s: float = 0.0
    _latencies: npt.NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise ConfigError(f'period_s: must be a positive number, got {self.period_s}')
        if self.capacity < 1:
            raise ConfigError(f'capacity: must be >= 1, got {self.capacity}')
        self._latencies = np.empty(self.capacity, dtype=np.float64)

    def record(self, due_s: float, read_s: float, written_s: float) -> bool:
        """One sample: due at ``due_s``, read at ``read_s``, its command written at
        ``written_s`` (monotonic seconds). Returns True when it was answered in time."""
        latency = written_s - read_s
        self._latencies[self.samples % self.capacity] = latency
        self.samples += 1
        if latency > self.latency_max_s:
            self.latency_max_s = latency
        in_time = written_s - due_s <= self.period_s
        if not in_time:
            self.late += 1
        return in_time

    @property
    def answered_fraction(self) -> float:
        """Samples answered within their period, over all samples, dropped ones included (1
        before any)."""
        total = self.samples + self.dropped
        return (self.samples - self.late) / total if total else 1.0

    def latency_percentile_s(self, q: float, last: int | None = None) -> float:
        """The ``q``-th percentile (0..100) of the read -> write latency [s] over every kept
        sample, or over the ``last`` ones (nan before any)."""
        kept = min(self.samples, self.capacity)
        if last is not None and last < kept:
            end = self.samples % self.capacity
            window = np.take(self._latencies, np.arange(end - last, end), mode='wrap')
            return float(np.percentile(window, q))
        if kept == 0:
            return math.nan
        return float(np.percentile(self._latencies[:kept], q))

    def summary(self) -> str:
        """One line: samples, late ones, answered %, latency p50 / p99 / max [ms]."""
        return (
            f'{self.samples} samples, {self.late} late (command after the period), '
            f'{self.dropped} dropped (due while the loop was busy), '
            f'{self.answered_fraction * 100.0:.3f} % answered, read -> write latency '
            f'p50 {self.latency_percentile_s(50) * 1e3:.3f} ms, '
            f'p99 {self.latency_percentile_s(99) * 1e3:.3f} ms, '
            f'max {self.latency_max_s * 1e3:.3f} ms'
        )

    def values(self, last: int = 1000) -> dict[str, str]:
        """The figures as diagnostics key/value text (seconds, counts); the percentiles over
        the ``last`` samples (cheap enough to compute inside the loop)."""
        return {
            'loop_samples': str(self.samples),
            'loop_late_samples': str(self.late),
            'loop_dropped_samples': str(self.dropped),
            'loop_answered_fraction': f'{self.answered_fraction:.6f}',
            'loop_latency_p50_s': f'{self.latency_percentile_s(50, last):.6g}',
            'loop_latency_p99_s': f'{self.latency_percentile_s(99, last):.6g}',
            'loop_latency_max_s': f'{self.latency_max_s:.6g}',
        }


@dataclass
class AnsweredWindow:
    """Which of the last ``size`` samples were answered in time: the loop's overrun guard.

    Each sample the loop answered (in time or not) is recorded, and so are the samples it
    never saw (``missed``: sample indices the stage produced while the loop was busy, which
    count as not answered).
    """

    size: int
    _ring: npt.NDArray[np.bool_] = field(init=False, repr=False)
    _count: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        if self.size < 1:
            raise ConfigError(f'size: must be >= 1 sample, got {self.size}')
        self._ring = np.zeros(self.size, dtype=np.bool_)

    def record(self, answered: bool, missed: int = 0) -> None:
        """One sample, ``answered`` in time or not, after ``missed`` samples never seen."""
        for _ in range(min(max(missed, 0), self.size)):
            self._ring[self._count % self.size] = False
            self._count += 1
        self._ring[self._count % self.size] = answered
        self._count += 1

    @property
    def full(self) -> bool:
        """At least ``size`` samples recorded."""
        return self._count >= self.size

    @property
    def fraction(self) -> float:
        """Answered in time over the last ``size`` samples (or over those recorded so far)."""
        kept = min(self._count, self.size)
        return float(np.count_nonzero(self._ring[:kept]) / kept) if kept else 1.0
