"""Callbacks that hand their exception to the spin loop instead of the EventsExecutor (ROS
plumbing, hence named like a node module).

rclpy's EventsExecutor logs an exception raised in a callback itself, before re-raising it from
``spin_once``: a FATAL line (``Exception in 'timers' callback: ...``) and a WARN line with the
callback's frames. :func:`~positioner_runtime.executor_node.spin_until_shutdown` reports the
same error as its one line (type, message, where), so the executor's report is a second,
traceback-like one. A :class:`CallbackGuard` wraps the callback of every timer, subscription,
service and guard condition of the nodes: the wrapper keeps the first exception and returns
normally (a service returns its empty response), and the spin loop re-raises it right after
the ``spin_once`` that ran the callback (:meth:`CallbackGuard.raise_if_failed`), with its own
traceback, so the one error line still names the callback's file and line.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from rclpy.node import Node

GUARDED = '_positioner_guarded'
"""Attribute that marks a wrapped callback (never wrapped twice)."""
RESCAN_S = 0.5
"""Wall time between looks for entities created since the last one [s]."""


class CallbackGuard:
    """Wraps the nodes' entity callbacks; keeps the first exception one of them raised."""

    def __init__(self, nodes: Iterable[Node]) -> None:
        self._nodes = list(nodes)
        self._error: Exception | None = None
        self._next_scan = -1.0

    @property
    def error(self) -> Exception | None:
        """The first exception a guarded callback raised and nobody re-raised yet."""
        return self._error

    def wrap_new(self) -> None:
        """Wrap the callbacks not wrapped yet (looks at most every :data:`RESCAN_S`)."""
        now = time.monotonic()
        if now < self._next_scan:
            return
        self._next_scan = now + RESCAN_S
        for entity, is_service in _entities(self._nodes):
            callback = getattr(entity, 'callback', None)
            if callback is not None and not getattr(callback, GUARDED, False):
                entity.callback = self._guarded(callback, is_service)

    def raise_if_failed(self) -> None:
        """Raise the kept exception (once)."""
        error, self._error = self._error, None
        if error is not None:
            raise error

    def _guarded(self, callback: Callable[..., Any], is_service: bool) -> Callable[..., Any]:
        def guarded(*args: Any) -> Any:
            try:
                return callback(*args)
            except Exception as error:  # noqa: BLE001 - re-raised by the spin loop
                if self._error is None:
                    self._error = error
                return args[-1] if is_service and args else None  # the service's response

        setattr(guarded, GUARDED, True)
        return guarded


def _entities(nodes: Iterable[Node]) -> Iterator[tuple[Any, bool]]:
    for node in nodes:
        for timer in node.timers:
            yield timer, False
        for subscription in node.subscriptions:
            yield subscription, False
        for service in node.services:
            yield service, True
        for guard in node.guards:
            yield guard, False
