"""The loop-timing plot shows jitter, not float rounding: exact periods (lockstep) say so."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import numpy.typing as npt
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import ScalarFormatter

from positioner_analysis import RunData
from positioner_analysis import metrics as m
from positioner_analysis.plots import period_deviation, timing_figure
from positioner_analysis.rundata import StreamTiming

T0_NS = 1_766_000_000_123_456_789
"""A wall-clock epoch stamp: relative seconds from it carry float rounding."""


def stamps_s(periods_ns: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """Header stamps as the loader makes them: whole ns, relative to the first, in seconds."""
    ns = T0_NS + np.concatenate([[0], np.cumsum(periods_ns)])
    return np.asarray((ns - T0_NS) * 1e-9, dtype=np.float64)


def lockstep_periods(n: int = 5000, period_ns: int = 1_000_000) -> npt.NDArray[np.int64]:
    return np.full(n, period_ns, dtype=np.int64)


def jittery_periods(n: int = 5000, jitter_ns: int = 5_000) -> npt.NDArray[np.int64]:
    """1 ms +- ``jitter_ns``, alternating (a known realtime spread)."""
    signs = np.where(np.arange(n) % 2 == 0, 1, -1)
    return np.asarray(1_000_000 + signs * jitter_ns, dtype=np.int64)


def timed_run(stamps: npt.NDArray[np.float64], clock: str) -> RunData:
    n = stamps.size
    run = RunData.from_arrays(stamps, np.zeros((n, 6)), np.zeros((n, 6)), clock=clock)
    timing = StreamTiming(np.arange(n, dtype=np.int64), stamps, np.full(n, np.nan))
    return replace(run, sensors_timing=timing)


def bars(ax: Axes) -> list[Rectangle]:
    """The histogram's (or bar plot's) bars."""
    return [p for p in ax.patches if isinstance(p, Rectangle)]


def drawn_offset(fig: Figure) -> str:
    fig.draw_without_rendering()
    return str(fig.axes[0].xaxis.get_offset_text().get_text())


@pytest.mark.parametrize('period_ns', [1_000_000, 2_000_000, 333_333])
def test_float_rounding_of_exact_stamps_is_no_period_deviation(period_ns: int) -> None:
    stamps = stamps_s(lockstep_periods(period_ns=period_ns))
    assert np.ptp(np.diff(stamps)) > 0  # the float rounding the plot must not show
    dev = period_deviation(stamps)
    assert dev.exact
    assert dev.nominal_s == pytest.approx(period_ns * 1e-9, abs=1e-18)
    assert not np.any(dev.deviation_s)


@pytest.mark.parametrize('jitter_ns', [1, 5_000, 200_000])
def test_real_period_deviations_are_kept_to_the_nanosecond(jitter_ns: int) -> None:
    dev = period_deviation(stamps_s(jittery_periods(jitter_ns=jitter_ns)))
    assert not dev.exact
    assert sorted(set(np.round(dev.deviation_s * 1e9).astype(int))) == [-jitter_ns, jitter_ns]


@pytest.mark.parametrize('clock', ['lockstep', ''])
def test_exact_period_plot_has_no_offset_axis_and_says_exact(clock: str) -> None:
    stamps = stamps_s(lockstep_periods())
    fig = timing_figure(timed_run(stamps, clock))
    ax = fig.axes[0]
    formatter = ax.xaxis.get_major_formatter()
    assert isinstance(formatter, ScalarFormatter) and not formatter.get_useOffset()
    assert drawn_offset(fig) == ''
    heights = [p.get_height() for p in bars(ax)]
    assert heights == [stamps.size - 1]
    assert bars(ax)[0].get_x() + bars(ax)[0].get_width() / 2 == 0.0
    title = ax.get_title()
    assert 'exact period' in title and '1 ms' in title
    assert title.startswith('lockstep: ') == (clock == 'lockstep')


@pytest.mark.parametrize('jitter_ns', [5_000, 200_000])
def test_realtime_plot_draws_the_deviation_in_us_without_an_offset(jitter_ns: int) -> None:
    stamps = stamps_s(jittery_periods(jitter_ns=jitter_ns))
    fig = timing_figure(timed_run(stamps, 'realtime'))
    ax = fig.axes[0]
    assert drawn_offset(fig) == ''
    assert sum(p.get_height() for p in bars(ax)) == stamps.size - 1
    left = min(p.get_x() for p in bars(ax))
    right = max(p.get_x() + p.get_width() for p in bars(ax))
    assert (left, right) == pytest.approx((-jitter_ns * 1e-3, jitter_ns * 1e-3))
    assert 'exact' not in ax.get_title()


@pytest.mark.parametrize(
    ('periods', 'jitter_s'),
    [(lockstep_periods(), 0.0), (jittery_periods(jitter_ns=5_000), 5e-6)],
)
def test_period_jitter_metric_is_zero_for_exact_stamps(
    periods: npt.NDArray[np.int64], jitter_s: float
) -> None:
    stats = m.period_stats(stamps_s(periods))
    assert stats.jitter_rms == pytest.approx(jitter_s, abs=1e-18)
    assert stats.mean == pytest.approx(1e-3, abs=1e-18)
