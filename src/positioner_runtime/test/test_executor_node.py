"""The one spin loop of every node's main(): real rclpy in this process, no DDS peer needed.

The default loop spins until rclpy shuts down, ``work`` runs the node's own loop and gives the
exit status, Ctrl-C ends it quietly, and the clean-up (``on_shutdown``, the node destroyed,
rclpy shut down) runs whatever ended it. The timed waits return when done or at the deadline.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from rclpy.node import Node

from positioner_runtime.executor_node import (
    ERROR_STATUS,
    make_executor,
    spin_for,
    spin_until,
    spin_until_deadline,
    spin_until_shutdown,
    spin_while_ok,
)

pytestmark = pytest.mark.ros


@pytest.fixture
def node() -> Iterator[Node]:
    """A node of a fresh rclpy context (spin_until_shutdown destroys it and shuts rclpy down)."""
    rclpy.init()
    try:
        yield Node('executor_probe')
    finally:
        rclpy.try_shutdown()


def _destroyed(node: Node) -> bool:
    try:
        node.get_name()
    except Exception:  # noqa: BLE001 - rclpy raises InvalidHandle on a destroyed node
        return True
    return False


def test_the_default_loop_spins_the_node_until_rclpy_shuts_down(node: Node) -> None:
    ticks: list[float] = []

    def tick() -> None:
        ticks.append(time.monotonic())
        if len(ticks) == 3:
            rclpy.shutdown()

    node.create_timer(0.01, tick)
    shut_down: list[bool] = []
    status = spin_until_shutdown(node, on_shutdown=lambda: shut_down.append(not _destroyed(node)))
    assert status == 0
    assert len(ticks) == 3
    assert shut_down == [True]  # on_shutdown ran first, with the node still alive
    assert _destroyed(node) and not rclpy.ok()


def test_a_step_hook_runs_before_every_spin_and_the_loop_returns_on_shutdown(
    node: Node,
) -> None:
    steps: list[int] = []

    def step() -> bool:
        steps.append(len(steps))
        if len(steps) == 3:
            rclpy.shutdown()  # from inside the loop, as a signal handler would
        return False

    def work(executor: Any) -> None:
        spin_while_ok(executor, step, timeout_s=0.01)

    assert spin_until_shutdown(node, work=work) == 0
    assert steps == [0, 1, 2]
    assert not rclpy.ok()


def test_the_work_gets_the_executor_and_its_status_is_the_exit_status(node: Node) -> None:
    executor = make_executor('single')
    seen: list[Any] = []

    def work(given: Any) -> int:
        seen.append(given)
        spin_while_ok(given, lambda: len(seen) > 0)  # ends at once: never blocks
        return 2

    assert spin_until_shutdown(node, executor=executor, work=work) == 2
    assert [given.executor for given in seen] == [executor]  # in a StoppingExecutor
    assert _destroyed(node) and not rclpy.ok()


def test_ctrl_c_in_the_work_ends_quietly_with_the_interrupted_status(node: Node) -> None:
    closed: list[bool] = []

    def work(executor: Any) -> None:
        raise KeyboardInterrupt

    status = spin_until_shutdown(
        node, work=work, on_shutdown=lambda: closed.append(True), interrupted_status=130
    )
    assert status == 130
    assert closed == [True]
    assert _destroyed(node) and not rclpy.ok()


def test_an_error_in_the_work_is_one_log_line_the_clean_up_and_the_error_status(
    node: Node, capfd: pytest.CaptureFixture[str]
) -> None:
    closed: list[bool] = []

    def work(executor: Any) -> None:
        raise RuntimeError('node failed')

    status = spin_until_shutdown(node, work=work, on_shutdown=lambda: closed.append(True))
    assert status == ERROR_STATUS
    assert closed == [True]
    assert _destroyed(node) and not rclpy.ok()
    err = capfd.readouterr().err
    assert 'stopping after an error: RuntimeError: node failed (at test_executor_node.py:' in err
    assert 'Traceback' not in err


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_an_error_in_a_callback_stops_the_loop_like_an_error_in_the_work(
    node: Node, kind: str, capfd: pytest.CaptureFixture[str]
) -> None:
    def fail() -> None:
        raise ValueError('bad sample')

    node.create_timer(0.01, fail)
    closed: list[bool] = []
    status = spin_until_shutdown(
        node, executor=make_executor(kind), on_shutdown=lambda: closed.append(True)
    )
    assert (status, closed) == (ERROR_STATUS, [True])
    err = capfd.readouterr().err
    assert 'stopping after an error: ValueError: bad sample (at test_executor_node.py:' in err
    assert 'Traceback' not in err


def test_an_error_in_the_clean_up_is_one_log_line_and_the_rest_of_it_still_runs(
    node: Node, capfd: pytest.CaptureFixture[str]
) -> None:
    def close() -> None:
        raise OSError('disk gone')

    assert spin_until_shutdown(node, work=lambda _: 0, on_shutdown=close) == ERROR_STATUS
    assert _destroyed(node) and not rclpy.ok()
    assert 'clean-up failed: OSError: disk gone' in capfd.readouterr().err


@pytest.mark.parametrize('first', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('extra', [1, 3])
def test_sigints_after_the_first_stop_signal_do_not_interrupt_the_clean_up(
    node: Node, extra: int, first: signal.Signals
) -> None:
    closed: list[str] = []

    def work(executor: Any) -> None:
        os.kill(os.getpid(), first)
        spin_for(executor, 5.0, poll_s=0.01)  # the first stop signal ends this
        closed.append('not interrupted')

    def close() -> None:
        for _ in range(extra):  # ros2 launch's SIGINT after the terminal's
            os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # signal handlers run here
        closed.append('closed')

    previous = [signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)]
    status = spin_until_shutdown(node, work=work, on_shutdown=close, interrupted_status=130)
    assert (status, closed) == (130, ['closed'])
    assert _destroyed(node) and not rclpy.ok()
    assert [signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)] == previous


def test_an_error_raised_once_rclpy_is_shut_down_ends_quietly(node: Node) -> None:
    def work(executor: Any) -> None:
        rclpy.shutdown()  # what rclpy's SIGTERM handler does under the node's loop
        raise RuntimeError("Failed to publish: publisher's context is invalid")

    assert spin_until_shutdown(node, work=work, interrupted_status=3) == 3
    assert _destroyed(node) and not rclpy.ok()


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_the_timed_waits_return_when_done_or_at_the_deadline(node: Node, kind: str) -> None:
    executor = make_executor(kind)
    executor.add_node(node)
    ticks: list[int] = []
    node.create_timer(0.01, lambda: ticks.append(1))
    try:
        assert spin_until(executor, lambda: len(ticks) >= 2, 5.0)
        start = time.monotonic()
        assert not spin_until(executor, lambda: False, 0.05, poll_s=0.01)
        assert time.monotonic() - start >= 0.05
        start = time.monotonic()
        spin_for(executor, 0.05)
        assert time.monotonic() - start >= 0.05
        before = len(ticks)
        spin_for(executor, -1.0)  # nothing to wait for: no spin at all
        assert len(ticks) == before
        # the predicate is checked before any spin: an answer already in costs no wait
        assert spin_until_deadline(executor, time.monotonic() - 1.0, lambda: True)
        assert not spin_until_deadline(executor, time.monotonic() - 1.0, lambda: False)
    finally:
        executor.shutdown()
        node.destroy_node()


def test_an_unknown_executor_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="'events' or 'single'"):
        make_executor('multi')
