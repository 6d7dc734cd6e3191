"""Which setpoint applies to a state: the stamp contract of ``docs/setpoints.md`` (pure).

A setpoint is *for* its header stamp. For a state stamped ``t`` the controller applies the
newest setpoint whose stamp is not later than ``t``; a setpoint stamped later waits in the
buffer until a state reaches its time. An unstamped setpoint (stamp 0) applies from its
arrival: it counts as stamped with the last state's time, so it supersedes every
setpoint already due and applies to the next state whatever that state's stamp. If every
buffered setpoint is later than the state, the previously applied setpoint is kept.

Publishers therefore publish *ahead* (the trajectory node under sim time publishes the
setpoint for ``t_{k+1}`` when /clock reaches ``t_k``), and the pairing of setpoint and state
does not depend on which message arrives first.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from typing import Generic, TypeVar

from positioner_control.errors import ControlError

T = TypeVar('T')

UNSTAMPED_NS = 0
"""A header stamp of 0 (unset): the setpoint applies from its arrival."""
DEFAULT_CAPACITY = 64
"""Setpoints kept by default (64 ticks = 64 ms ahead at 1 kHz)."""


def select_setpoint(stamps_ns: Sequence[int], t_ns: int) -> int | None:
    """Index of the newest setpoint not later than ``t_ns``, or None if all are later.

    Parameters
    ----------
    stamps_ns
        Setpoint stamps [ns], ascending; at equal stamps the later entry is the newer one.
    t_ns
        The state's stamp [ns].

    Returns
    -------
    int or None
        The last index ``i`` with ``stamps_ns[i] <= t_ns``; None if there is none.
    """
    index = bisect_right(stamps_ns, t_ns)
    return index - 1 if index else None


class SetpointBuffer(Generic[T]):
    """The last ``capacity`` setpoints ordered by stamp, and the one applied last.

    ``add`` costs one ``bisect`` + list insert, ``select`` one ``bisect`` and drops the
    setpoints older than the chosen one (they can no longer win while the state time does not
    go back), so in a stream published one tick ahead the buffer holds two or three entries.
    """

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        if capacity < 1:
            raise ControlError(f'setpoint buffer capacity must be >= 1, got {capacity}')
        self._capacity = capacity
        self._stamps: list[int] = []
        self._items: list[T] = []
        self._given: list[int] = []  # each entry's stamp as added (UNSTAMPED_NS kept as such)
        self._now_ns = -1  # the last state's time [ns]: the stamp an unstamped setpoint gets
        self._current: T | None = None
        self._current_stamp_ns = UNSTAMPED_NS

    def __len__(self) -> int:
        return len(self._stamps)

    @property
    def current(self) -> T | None:
        """The setpoint applied at the last :meth:`select` (None before the first one)."""
        return self._current

    @property
    def current_stamp_ns(self) -> int:
        """The stamp [ns] the setpoint applied at the last :meth:`select` was added with
        (``UNSTAMPED_NS`` for an unstamped one, or before the first)."""
        return self._current_stamp_ns

    def add(self, stamp_ns: int, item: T) -> None:
        """Buffer a setpoint for ``stamp_ns`` (``UNSTAMPED_NS``: from now on).

        Beyond the capacity the earliest-stamped entry is dropped.
        """
        stamp = self._now_ns if stamp_ns == UNSTAMPED_NS else stamp_ns
        index = bisect_right(self._stamps, stamp)  # after equal stamps: newest wins ties
        self._stamps.insert(index, stamp)
        self._items.insert(index, item)
        self._given.insert(index, stamp_ns)
        if len(self._stamps) > self._capacity:
            del self._stamps[0], self._items[0], self._given[0]

    def select(self, t_ns: int) -> T | None:
        """The setpoint for a state stamped ``t_ns`` [ns]: the newest one not later than it.

        If every buffered setpoint is later (or none was received) the previously applied
        one is kept; None if there never was one.
        """
        self._now_ns = t_ns
        index = select_setpoint(self._stamps, t_ns)
        if index is not None:
            self._current = self._items[index]
            self._current_stamp_ns = self._given[index]
            if index:
                del self._stamps[:index], self._items[:index], self._given[:index]
        return self._current
