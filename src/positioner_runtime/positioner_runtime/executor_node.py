"""The executor every node spins and the one spin-until-shutdown loop of every ``main()``.

ROS plumbing (it imports rclpy), hence named like a node module. :func:`make_executor` is
rclpy's EventsExecutor (or a SingleThreadedExecutor on request). Every spin here has a finite
timeout: the EventsExecutor's ``spin()`` without one hangs in Jazzy (docs/realtime.md), and
graph changes (a peer matched) wake no executor, so a wait for one must poll (``poll_s``).

* :func:`spin_until_deadline` / :func:`spin_until` / :func:`spin_for`: spin until a predicate
  holds or the time is up (the sim's lockstep and realtime waits, the player, the tests).
* :func:`spin_while_ok`: spin until rclpy shuts down (or a predicate holds).
* :func:`spin_until_shutdown`: what every node's ``main()`` does after building its node(s):
  pin the process and raise the threads (:func:`apply_scheduling`), run the node's own loop
  (``work``, default :func:`spin_while_ok`), then clean up whatever happened (Ctrl-C, once or
  twice, SIGTERM and an external shutdown end it quietly with ``interrupted_status``; an error
  in a callback as one log line and :data:`ERROR_STATUS`, without the EventsExecutor's own
  report of it: :mod:`positioner_runtime.callback_guard_node`).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, Protocol

from rclpy import get_global_executor
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    ShutdownException,
    TimeoutException,
)
from rclpy.node import Node
from rclpy.utilities import ok, try_shutdown

from positioner_runtime.affinity import (
    AFFINITY_PARAMETER,
    apply_affinity_and_report,
    cpus_from_value,
)
from positioner_runtime.callback_guard_node import CallbackGuard
from positioner_runtime.interrupts import StopOnce
from positioner_runtime.scheduling import (
    DDS_PRIORITY_PARAMETER,
    PRIORITY_PARAMETER,
    apply_and_report,
    apply_dds_priority,
)

__all__ = [
    'ERROR_STATUS',
    'SPIN_THREAD',
    'Spinner',
    'StoppingExecutor',
    'affinity_of_nodes',
    'apply_highest_priority',
    'apply_scheduling',
    'highest',
    'log_error',
    'make_executor',
    'spin_for',
    'spin_until',
    'spin_until_deadline',
    'spin_until_shutdown',
    'spin_while_ok',
]

SPIN_THREAD = 'spin thread'
"""How the ``realtime_priority`` log line names the thread that spins the node(s)."""

SHUTDOWN_POLL_S = 0.1
"""Longest one spin of :func:`spin_while_ok` waits before re-checking rclpy.ok() [s]."""


class StoppingExecutor:
    """The executor as :func:`spin_until_shutdown` hands it to ``work``: once a stop was
    requested (a signal), its next :meth:`spin_once` shuts rclpy down and raises
    ExternalShutdownException instead of spinning (so no callback runs on a closed context);
    everything else is the wrapped executor's."""

    def __init__(self, executor: Any, guard: CallbackGuard | None = None) -> None:
        self.executor = executor
        self.guard = guard
        self.stop_requested = False

    def request_stop(self) -> None:
        """Stop at the next :meth:`spin_once` (safe from a signal handler)."""
        self.stop_requested = True

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """One bounded spin of the wrapped executor, or the stop."""
        if self.stop_requested:
            try_shutdown()
            raise ExternalShutdownException
        if self.guard is None:
            self.executor.spin_once(timeout_sec=timeout_sec)
            return
        self.guard.wrap_new()
        self.executor.spin_once(timeout_sec=timeout_sec)
        self.guard.raise_if_failed()  # an error of the callback it ran, with its traceback

    def __getattr__(self, name: str) -> Any:
        return getattr(self.executor, name)


class Spinner(Protocol):
    """What the spin loops need of an executor: one bounded spin."""

    def spin_once(self, timeout_sec: float | None = None) -> None: ...


def make_executor(kind: str = 'events') -> Any:
    """A new executor: ``'events'`` an EventsExecutor, ``'single'`` a SingleThreadedExecutor.

    ``'events'`` falls back to a SingleThreadedExecutor on an rclpy without the EventsExecutor.
    """
    from rclpy.executors import SingleThreadedExecutor

    if kind == 'single':
        return SingleThreadedExecutor()
    if kind != 'events':
        raise ValueError(f"executor kind must be 'events' or 'single', got {kind!r}")
    try:
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        return SingleThreadedExecutor()


def spin_until_deadline(
    executor: Spinner,
    deadline: float,
    done: Callable[[], bool] | None = None,
    poll_s: float = math.inf,
) -> bool:
    """Spin until the monotonic ``deadline`` [s] or until ``done()``; True if done.

    ``done`` is checked before every spin (an answer already in costs no wait); with no
    ``done`` it spins to the deadline and returns False. Each spin waits at most ``poll_s``
    [s]: set it when ``done`` depends on something that wakes no executor (graph changes).
    """
    while done is None or not done():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return done is not None and bool(done())
        executor.spin_once(timeout_sec=remaining if remaining < poll_s else poll_s)
    return True


def spin_until(
    executor: Spinner, done: Callable[[], bool], timeout_s: float, poll_s: float = math.inf
) -> bool:
    """Spin until ``done()`` or ``timeout_s`` [s] from now; True if done (see
    :func:`spin_until_deadline`)."""
    return spin_until_deadline(executor, time.monotonic() + timeout_s, done, poll_s)


def spin_once_locked(executor: Any, lock: threading.Lock, timeout_s: float) -> None:
    """One ``spin_once`` of a rclpy executor whose callback runs holding ``lock``.

    Waits for a ready callback (up to ``timeout_s``) WITHOUT the lock, then runs it with the
    lock: a thread outside the executor that takes the same lock (a loop thread calling the
    nodes' cores) never runs at the same time as a callback of those nodes.
    """
    try:
        handler, _, _ = executor.wait_for_ready_callbacks(timeout_s)
    except (
        ConditionReachedException,
        ExternalShutdownException,
        ShutdownException,
        TimeoutException,
    ):
        return
    with lock:
        handler()
    if handler.exception() is not None:
        raise handler.exception()


def spin_node_until(
    node: Node, done: Callable[[], bool], timeout_s: float, poll_s: float = math.inf
) -> bool:
    """Spin ``node`` on rclpy's global executor until ``done()`` or ``timeout_s`` [s]; done?"""
    executor = get_global_executor()
    executor.add_node(node)
    try:
        return spin_until(executor, done, timeout_s, poll_s)
    finally:
        executor.remove_node(node)


def spin_for(executor: Spinner, seconds: float, poll_s: float = math.inf) -> None:
    """Spin for ``seconds`` [s] (nothing when not positive), each spin at most ``poll_s``."""
    spin_until_deadline(executor, time.monotonic() + seconds, None, poll_s)


def spin_while_ok(
    executor: Spinner,
    until: Callable[[], bool] | None = None,
    timeout_s: float = SHUTDOWN_POLL_S,
) -> None:
    """Spin while rclpy is ok, ``timeout_s`` [s] at most per spin; ``until`` (checked before
    every spin) ends it early once it returns True."""
    while ok():
        if until is not None and until():
            return
        executor.spin_once(timeout_sec=timeout_s)


def affinity_of_nodes(nodes: Iterable[Node]) -> frozenset[int]:
    """Every CPU the nodes' ``cpu_affinity`` names (empty: no node asks to be pinned)."""
    cpus: frozenset[int] = frozenset()
    for node in nodes:
        if node.has_parameter(AFFINITY_PARAMETER):
            cpus |= cpus_from_value(node.get_parameter(AFFINITY_PARAMETER).value)
    return cpus


def highest(nodes: Iterable[Node], name: str) -> int:
    """The highest value of the integer parameter ``name`` among the nodes that declare it."""
    values = [int(n.get_parameter(name).value) for n in nodes if n.has_parameter(name)]
    return max(values, default=0)


def apply_highest_priority(nodes: Iterable[Node], thread_name: str = SPIN_THREAD) -> str | None:
    """Apply the highest ``realtime_priority`` of ``nodes`` to the calling thread, once.

    Logged (info when applied, warning with the reason when refused) by the node that asked for
    it, naming the thread ``thread_name``; returns the refusal reason, None when applied or when
    no node asked (all 0).
    """
    asking = [n for n in nodes if n.has_parameter(PRIORITY_PARAMETER)]
    if not asking:
        return None
    node = max(asking, key=lambda n: int(n.get_parameter(PRIORITY_PARAMETER).value))
    logger = node.get_logger()  # type: ignore[no-untyped-call]
    priority = int(node.get_parameter(PRIORITY_PARAMETER).value)
    return apply_and_report(priority, thread_name, logger.info, logger.warning)


def apply_scheduling(nodes: Sequence[Node], thread_name: str = SPIN_THREAD) -> None:
    """Pin, then raise: what the nodes' ``cpu_affinity``, ``dds_priority`` and
    ``realtime_priority`` ask for (the parameters a node does not declare ask for nothing).

    The process is pinned to every CPU any node names (:func:`affinity_of_nodes`), its Fast DDS
    threads get the highest ``dds_priority`` (both logged by the first node), and the calling
    thread the highest ``realtime_priority`` (:func:`apply_highest_priority`). One node: its own.
    """
    logger = nodes[0].get_logger()  # type: ignore[no-untyped-call]
    apply_affinity_and_report(affinity_of_nodes(nodes), logger.info, logger.warning)
    apply_dds_priority(highest(nodes, DDS_PRIORITY_PARAMETER), logger.info, logger.warning)
    apply_highest_priority(nodes, thread_name)


def spin_until_shutdown(
    nodes: Node | Sequence[Node],
    *,
    executor: Any = None,
    work: Callable[[Any], int | None] | None = None,
    on_shutdown: Callable[[], object] | None = None,
    thread_name: str | None = SPIN_THREAD,
    interrupted_status: int = 0,
) -> int:
    """Spin ``nodes`` until shutdown or Ctrl-C, then clean up; the exit status of ``main()``.

    Parameters
    ----------
    nodes
        The node, or every node of the process (spun on the one executor, in this order).
    executor
        The executor to spin (default :func:`make_executor`); the nodes are added to it.
    work
        The node's own loop, called with the executor once the scheduling is applied; its int
        result is the exit status (None: 0). Default :func:`spin_while_ok`.
    on_shutdown
        Called first in the clean-up, whatever ended the loop (close a bag, zero the coils).
    thread_name
        The spinning thread's name in the log; None applies no scheduling here (a node that
        applies its own, like the driver). Otherwise :func:`apply_scheduling` runs first.
    interrupted_status
        The exit status after Ctrl-C, SIGTERM or an external shutdown (all end quietly, as
        does any error raised once rclpy is shut down: a publish racing the shutdown).

    Returns
    -------
    int
        ``work``'s status, ``interrupted_status``, or :data:`ERROR_STATUS` after an error.

    Notes
    -----
    The first SIGINT or SIGTERM asks for the stop: the next ``spin_once`` of the executor ``work``
    gets (a :class:`StoppingExecutor`) shuts rclpy down (``try_shutdown``) instead of spinning,
    between two callbacks, and so ends the loop (never a KeyboardInterrupt or a closed context
    inside a callback; no thread or timer added); any stop signal after it (a terminal's
    Ctrl-C followed by ``ros2 launch``'s SIGINT) and any during the clean-up is ignored
    (:class:`~positioner_runtime.interrupts.StopOnce`). An
    exception raised in a callback or in ``work`` while rclpy is up ends the loop too: it is
    logged as one error line (type, message, where), the clean-up runs, and the status is
    :data:`ERROR_STATUS`; no traceback. The clean-up: ``on_shutdown`` (an error there is
    logged the same way), the executor's shutdown, every node's ``destroy_node``,
    ``rclpy.try_shutdown``.
    """
    spun = [nodes] if isinstance(nodes, Node) else list(nodes)
    executor = make_executor() if executor is None else executor
    for node in spun:
        executor.add_node(node)
    status = interrupted_status
    # a stop signal shuts rclpy down from the executor, between two callbacks (never under one);
    # the EventsExecutor's own report of a failed callback gives way to ours (callback_guard)
    guard = CallbackGuard(spun) if type(executor).__name__ == 'EventsExecutor' else None
    stopping = StoppingExecutor(executor, guard)
    with StopOnce(stopping.request_stop, on_force=try_shutdown) as stop_signals:
        try:
            if thread_name is not None:
                apply_scheduling(spun, thread_name)
            result = (work if work is not None else spin_while_ok)(stopping)
            if guard is not None:
                guard.raise_if_failed()  # a callback of a spin outside the stopping executor
            status = 0 if result is None else int(result)
        except (KeyboardInterrupt, ExternalShutdownException):
            status = interrupted_status
        except Exception as error:  # noqa: BLE001 - one line and a safe stop, never a traceback
            if ok():
                log_error(spun[0], 'stopping after an error', error)
                status = ERROR_STATUS
            # else: rclpy was shut down (SIGTERM) under a call in flight, e.g. a publish on the
            # closed context: the end of the loop, not an error of the node
        stop_signals.clean_up()
        if not _clean_up(spun, executor, on_shutdown):
            status = ERROR_STATUS
        if guard is not None and guard.error is not None and status != ERROR_STATUS:
            log_error(spun[0], 'clean-up failed', guard.error)  # a callback spun by on_shutdown
            status = ERROR_STATUS
    return status


ERROR_STATUS = 1
"""Exit status of a node stopped by an error in a callback, its loop or its clean-up."""


def log_error(node: Node, what: str, error: BaseException) -> None:
    """One error line: ``<what>: <Type>: <message> (at <file>:<line> in <function>)``."""
    frames = traceback.extract_tb(error.__traceback__)
    where = f' (at {Path(frames[-1].filename).name}:{frames[-1].lineno} in {frames[-1].name})'
    message = ' '.join(str(error).split())
    text = f'{what}: {type(error).__name__}' + (f': {message}' if message else '')
    with contextlib.suppress(Exception):  # a logger of a destroyed node: nothing left to say
        node.get_logger().error(text + (where if frames else ''))  # type: ignore[no-untyped-call]


def _clean_up(
    nodes: Sequence[Node], executor: Any, on_shutdown: Callable[[], object] | None
) -> bool:
    """``on_shutdown``, the executor's shutdown, ``destroy_node``, ``try_shutdown``; False if
    ``on_shutdown`` raised (logged as one line)."""
    clean = True
    try:
        if on_shutdown is not None:
            on_shutdown()
    except Exception as error:  # noqa: BLE001 - the rest of the clean-up must run
        log_error(nodes[0], 'clean-up failed', error)
        clean = False
    finally:
        with contextlib.suppress(Exception):  # shutting down anyway
            executor.shutdown()
        for node in nodes:
            with contextlib.suppress(Exception):
                node.destroy_node()  # type: ignore[no-untyped-call]
        try_shutdown()
    return clean
