"""The loop host's timing core: the deadline schedule and the late-sample count (pure)."""

from __future__ import annotations

import math

import pytest

from positioner_bringup.errors import ConfigError
from positioner_bringup.loop import AnsweredWindow, DeadlineSchedule, LoopStats

PERIOD_S = 1e-3


@pytest.mark.parametrize(('k', 'due'), [(0, 5.0), (1, 5.001), (1000, 6.0)])
def test_sample_k_is_due_at_start_plus_k_periods(k: int, due: float) -> None:
    assert DeadlineSchedule(5.0, PERIOD_S).due(k) == pytest.approx(due, abs=1e-12)


@pytest.mark.parametrize(
    ('t_s', 'last'),
    [(5.0, -1), (5.0005, 0), (5.001, 0), (5.0010001, 1), (5.0347, 34), (6.0, 999)],
)
def test_the_last_sample_due_before_a_time_is_the_one_strictly_before_it(
    t_s: float, last: int
) -> None:
    schedule = DeadlineSchedule(5.0, PERIOD_S)
    assert schedule.last_due_before(t_s) == last
    assert schedule.due(last) < t_s <= schedule.due(last + 1)


def test_dropped_samples_count_as_not_answered() -> None:
    stats = LoopStats(PERIOD_S, capacity=8)
    for _ in range(3):
        stats.record(10.0, 10.0, 10.0002)  # three answered in time
    stats.dropped = 1  # one never read: due while the loop was busy
    assert stats.answered_fraction == pytest.approx(0.75)
    assert '1 dropped' in stats.summary()
    assert stats.values()['loop_dropped_samples'] == '1'


@pytest.mark.parametrize(
    ('written_after_due_s', 'in_time'), [(0.0002, True), (0.001, True), (0.0011, False)]
)
def test_a_sample_is_late_when_its_command_is_written_after_the_period(
    written_after_due_s: float, in_time: bool
) -> None:
    stats = LoopStats(PERIOD_S, capacity=8)
    assert stats.record(10.0, 10.0, 10.0 + written_after_due_s) is in_time
    assert stats.late == (0 if in_time else 1)
    assert stats.answered_fraction == (1.0 if in_time else 0.0)


def test_the_latency_runs_from_the_read_not_from_the_deadline() -> None:
    stats = LoopStats(PERIOD_S, capacity=8)
    stats.record(10.0, 10.0009, 10.0012)  # woken 0.9 ms late, answered 0.3 ms after the read
    assert stats.late == 1
    assert stats.latency_max_s == pytest.approx(0.0003)


def test_percentiles_cover_the_last_samples_once_the_buffer_wraps() -> None:
    stats = LoopStats(PERIOD_S, capacity=4)
    for latency in (9e-3, 9e-3, 1e-4, 1e-4, 1e-4, 1e-4):
        stats.record(0.0, 0.0, latency)
    assert stats.samples == 6
    assert stats.latency_percentile_s(99) == pytest.approx(1e-4)
    assert stats.latency_percentile_s(50, last=2) == pytest.approx(1e-4)
    assert stats.latency_max_s == pytest.approx(9e-3)


def test_no_samples_give_nan_percentiles_and_a_full_answered_fraction() -> None:
    stats = LoopStats(PERIOD_S)
    assert math.isnan(stats.latency_percentile_s(50))
    assert stats.answered_fraction == 1.0
    assert '0 samples, 0 late' in stats.summary()


@pytest.mark.parametrize(
    ('make', 'needle'),
    [
        (lambda: DeadlineSchedule(0.0, 0.0), 'period_s'),
        (lambda: DeadlineSchedule(math.nan, 1e-3), 'start_s'),
        (lambda: LoopStats(-1.0), 'period_s'),
        (lambda: LoopStats(1e-3, capacity=0), 'capacity'),
    ],
)
def test_bad_timing_settings_raise_one_config_error(make: object, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        make()  # type: ignore[operator]


def test_the_answered_window_counts_the_last_samples_and_missed_ones_as_not_answered() -> None:
    window = AnsweredWindow(4)
    window.record(True)
    window.record(True)
    assert not window.full
    assert window.fraction == 1.0
    window.record(True, missed=2)  # two samples the loop never saw, then one answered
    assert window.full
    assert window.fraction == pytest.approx(0.5)  # of the last 4 (T, F, F, T): 2
    window.record(False)
    assert window.fraction == pytest.approx(0.25)
    for _ in range(4):
        window.record(True)
    assert window.fraction == 1.0


def test_a_burst_of_missed_samples_longer_than_the_window_fills_it_with_misses() -> None:
    window = AnsweredWindow(3)
    window.record(False, missed=100)
    assert window.full
    assert window.fraction == 0.0
