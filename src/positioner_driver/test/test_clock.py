"""The software sample clock keeps a drift-free grid and skips (counts) missed ticks."""

from __future__ import annotations

import pytest

from positioner_driver.clock import SoftwareSampleClock


class FakeTime:
    """A time source that sleeps exactly as asked, plus an injected delay per wait."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


@pytest.mark.parametrize('work_s', [0.0, 0.0003, 0.0009])
def test_deadlines_stay_on_the_grid_whatever_the_work_per_period(work_s: float) -> None:
    clock_time = FakeTime()
    clock = SoftwareSampleClock(1e-3, now=clock_time, sleep=clock_time.sleep)
    clock.start()
    for k in range(1000):
        tick = clock.wait()
        assert tick.index == k and not tick.late
        clock_time.now += work_s
    assert clock_time.now == pytest.approx(100.0 + 1.0 + work_s, abs=1e-9)


@pytest.mark.parametrize('stall_periods', [2, 7])
def test_a_stall_skips_the_missed_ticks_and_flags_the_next_late(stall_periods: int) -> None:
    clock_time = FakeTime()
    clock = SoftwareSampleClock(1e-3, now=clock_time, sleep=clock_time.sleep)
    clock.start()
    clock.wait()
    clock_time.now += stall_periods * 1e-3 + 1e-4
    tick = clock.wait()
    # ticks 1..stall have passed: the newest (stall) is returned at once, the others skipped
    assert tick.late and tick.missed == stall_periods - 1
    assert tick.index == stall_periods
    assert tick.lateness_s == pytest.approx(1e-4, abs=1e-9)
    assert clock.wait().index == stall_periods + 1
