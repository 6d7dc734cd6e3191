"""Stop signals in a node process: the first SIGINT or SIGTERM stops the loop, later ones are
ignored.

A terminal's Ctrl-C reaches every process of its group, and ``ros2 launch`` then sends each
node a SIGINT of its own: two in quick succession. Python's default handler raises
KeyboardInterrupt on each, wherever the main thread is: inside a callback (which the executor
reports as a fatal callback error with its stack), and, for the second one, in the middle of
the clean-up (closing a bag, zeroing the coils, destroying the node), cutting it short with a
traceback. rclpy's own SIGTERM handler shuts the context down at once, under a callback in
flight (whose next publish fails: ``publisher's context is invalid``), and leaves its logging
attached to ``/rosout``, so every line the clean-up logs fails the same way. :class:`StopOnce`
instead calls ``on_stop`` for the first SIGINT or SIGTERM while the loop runs (the executor
node: the loop's next spin shuts rclpy down, between two callbacks) and ignores the ones
after it, and every one once the clean-up has begun (:meth:`clean_up`). A stop signal that
comes :data:`FORCE_AFTER_S` or more after the first, with the loop still running (it has not
spun its executor since), calls ``on_force`` (shut down at once).

Pure Python (no rclpy); installed only from the main thread (the only one signals reach).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable
from types import FrameType, TracebackType
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals :class:`StopOnce` handles."""
FORCE_AFTER_S = 2.0
"""A stop signal this long after the first one, the loop still running, forces the stop [s]."""


class StopOnce:
    """Context manager: the first stop signal while the loop runs calls ``on_stop``.

    ``received`` counts every stop signal received while installed; ``stopped_by`` is the
    signal that called ``on_stop`` (None: none did). The previous handlers are restored on exit.
    """

    def __init__(
        self, on_stop: Callable[[], object], on_force: Callable[[], object] | None = None
    ) -> None:
        self.received = 0
        self.stopped_by: int | None = None
        self._on_stop = on_stop
        self._on_force = on_force
        self._stopped_at = math.inf
        self._armed = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopOnce:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._on_signal)
        self._armed = True
        return self

    def clean_up(self) -> None:
        """The clean-up begins: from now on every stop signal is ignored."""
        self._armed, self._on_force = False, None

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._armed = False
        for sig, previous in self._previous.items():
            # None: a handler installed outside Python (rclpy's); the default one instead
            default = signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL
            signal.signal(sig, previous if previous is not None else default)
        self._previous = {}

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.received += 1
        if self._armed:
            self._armed = False
            self.stopped_by, self._stopped_at = signum, time.monotonic()
            self._on_stop()
        elif self._on_force is not None and time.monotonic() - self._stopped_at >= FORCE_AFTER_S:
            self._stopped_at = math.inf
            self._on_force()
