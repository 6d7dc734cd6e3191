"""Which setpoint a state gets: the newest one stamped not later than the state (pure)."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.control import (
    SetpointBuffer,
    SetpointSample,
    extrapolate_setpoint,
    select_setpoint,
)
from positioner_control.control.setpoint_buffer import UNSTAMPED_NS
from positioner_control.errors import ControlError

MS = 1_000_000


@pytest.mark.parametrize(
    ('stamps', 't_ns', 'expected'),
    [
        ([1 * MS, 2 * MS, 3 * MS], 2 * MS, 1),  # exact match
        ([1 * MS, 2 * MS, 3 * MS], 2 * MS + 999_999, 1),  # between ticks: the earlier one
        ([1 * MS, 2 * MS, 3 * MS], 9 * MS, 2),  # all due: the newest
        ([1 * MS, 2 * MS, 3 * MS], 1 * MS - 1, None),  # all in the future
        ([1 * MS, 2 * MS, 2 * MS], 2 * MS, 2),  # equal stamps: the later entry (newer)
        ([], 5 * MS, None),
    ],
)
def test_the_selection_is_the_last_stamp_not_later_than_the_state(
    stamps: list[int], t_ns: int, expected: int | None
) -> None:
    assert select_setpoint(stamps, t_ns) == expected


def test_a_setpoint_stamped_exactly_at_the_state_applies_to_that_state() -> None:
    buffer: SetpointBuffer[str] = SetpointBuffer()
    for k in range(5):  # published one tick ahead: the one for t_{k+1} arrives before state k
        buffer.add((k + 1) * MS, f'sp{k + 1}')
        if k == 0:
            buffer.add(0, 'start')
        assert buffer.select(k * MS) == ('start' if k == 0 else f'sp{k}')


def test_future_setpoints_wait_until_they_are_due_and_the_last_one_is_kept_meanwhile() -> None:
    buffer: SetpointBuffer[str] = SetpointBuffer()
    assert buffer.select(1 * MS) is None  # nothing yet: the node holds its activation pose
    buffer.add(10 * MS, 'later')
    assert buffer.select(2 * MS) is None
    buffer.add(2 * MS, 'now')
    assert buffer.select(2 * MS) == 'now'
    assert buffer.select(9 * MS) == 'now'  # 'later' is still in the future: keep 'now'
    assert buffer.select(10 * MS) == 'later'
    assert buffer.current == 'later'
    assert buffer.select(50 * MS) == 'later'  # a gap: the last one is held


def test_arrival_order_does_not_matter_for_stamped_setpoints() -> None:
    early, late = SetpointBuffer[str](), SetpointBuffer[str]()
    early.add(3 * MS, 'sp3')
    early.add(4 * MS, 'sp4')
    late.add(4 * MS, 'sp4')
    late.add(3 * MS, 'sp3')
    assert [early.select(t * MS) for t in (3, 4)] == ['sp3', 'sp4']
    assert [late.select(t * MS) for t in (3, 4)] == ['sp3', 'sp4']


def test_an_unstamped_setpoint_applies_at_once_and_supersedes_the_due_ones() -> None:
    buffer: SetpointBuffer[str] = SetpointBuffer()
    buffer.add(0, 'first')  # before any state: applies to the first state whatever its time
    assert buffer.select(0) == 'first'
    buffer.add(5 * MS, 'stamped')
    assert buffer.select(7 * MS) == 'stamped'
    buffer.add(0, 'manual')  # newest wins over the stamped one already due
    assert buffer.select(7 * MS) == 'manual'
    assert buffer.select(8 * MS) == 'manual'
    buffer.add(9 * MS, 'next')  # a later-stamped setpoint takes over when due
    assert buffer.select(8 * MS) == 'manual'
    assert buffer.select(9 * MS) == 'next'


def test_the_buffer_stays_small_in_a_stream_and_bounded_when_flooded() -> None:
    buffer: SetpointBuffer[int] = SetpointBuffer(capacity=8)
    for k in range(1000):
        buffer.add((k + 1) * MS, k + 1)
        assert buffer.select(k * MS) == (k if k else None)
        assert len(buffer) <= 2
    for k in range(2000, 2100):  # far ahead of the state: only the 8 latest are kept
        buffer.add(k * MS, k)
    assert len(buffer) == 8
    assert buffer.select(2092 * MS) == 2092
    with pytest.raises(ControlError, match='capacity'):
        SetpointBuffer(capacity=0)


def test_the_applied_setpoint_keeps_its_stamp_as_added_and_an_unstamped_one_stays_unstamped() -> (
    None
):
    buffer: SetpointBuffer[str] = SetpointBuffer()
    assert buffer.current_stamp_ns == UNSTAMPED_NS
    buffer.add(3 * MS, 'stamped')
    buffer.select(5 * MS)
    assert (buffer.current, buffer.current_stamp_ns) == ('stamped', 3 * MS)
    buffer.add(UNSTAMPED_NS, 'now')
    buffer.select(6 * MS)
    assert (buffer.current, buffer.current_stamp_ns) == ('now', UNSTAMPED_NS)


MOVING = SetpointSample(
    np.array([1e-3, 0.0, 2e-3, 0.0, 0.0, 0.0]),
    np.array([2e-3, 0.0, 0.0, 0.0, 0.0, 1e-3]),
    np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]),
)


@pytest.mark.parametrize('dt_s', [1e-4, 1e-3, 7e-3])
def test_a_setpoint_is_carried_forward_at_its_constant_acceleration(dt_s: float) -> None:
    out = extrapolate_setpoint(MOVING, dt_s, max_s=0.02)
    expected = MOVING.pose + MOVING.velocity * dt_s + 0.5 * MOVING.acceleration * dt_s**2
    np.testing.assert_allclose(out.pose, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.velocity, MOVING.velocity + MOVING.acceleration * dt_s)
    np.testing.assert_array_equal(out.acceleration, MOVING.acceleration)


@pytest.mark.parametrize(('dt_s', 'max_s'), [(0.0, 0.02), (-1e-3, 0.02), (1e-3, 0.0)])
def test_no_time_elapsed_or_extrapolation_off_returns_the_setpoint_itself(
    dt_s: float, max_s: float
) -> None:
    assert extrapolate_setpoint(MOVING, dt_s, max_s) is MOVING


def test_a_setpoint_at_rest_is_returned_as_it_is_whatever_its_age() -> None:
    rest = SetpointSample.at_rest(MOVING.pose)
    assert extrapolate_setpoint(rest, 5e-3, 0.02) is rest


def test_a_stream_older_than_the_limit_comes_to_rest_where_the_limit_left_it() -> None:
    out = extrapolate_setpoint(MOVING, dt_s=10.0, max_s=0.02)
    reached = MOVING.pose + MOVING.velocity * 0.02 + 0.5 * MOVING.acceleration * 0.02**2
    np.testing.assert_allclose(out.pose, reached, rtol=0, atol=1e-15)
    assert not np.any(out.velocity) and not np.any(out.acceleration)
