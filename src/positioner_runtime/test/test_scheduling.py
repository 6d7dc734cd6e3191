"""The real-time priority helper: 0 is a no-op, ranges are checked, only the calling thread
changes, and a refusal is a reason to log (with how to allow it), not an exception."""

from __future__ import annotations

import errno
import os
import threading
from pathlib import Path

import pytest

from positioner_runtime import scheduling


def test_priority_zero_leaves_the_normal_scheduler_and_returns_no_reason() -> None:
    before = os.sched_getscheduler(0)
    assert scheduling.apply_realtime_priority(0) is None
    assert os.sched_getscheduler(0) == before


@pytest.mark.parametrize('priority', [-1, 100, 1000])
def test_a_priority_outside_0_to_99_is_a_value_error_naming_the_range(priority: int) -> None:
    with pytest.raises(ValueError, match=r'outside 0\.\.99'):
        scheduling.apply_realtime_priority(priority)


def test_priority_10_in_a_child_thread_changes_that_thread_only() -> None:
    main_policy = os.sched_getscheduler(0)
    seen: dict[str, object] = {}

    def child() -> None:
        seen['reason'] = scheduling.apply_realtime_priority(10)
        seen['policy'] = os.sched_getscheduler(0)
        seen['priority'] = os.sched_getparam(0).sched_priority

    thread = threading.Thread(target=child)
    thread.start()
    thread.join()
    if seen['reason'] is None:  # permitted (this container allows SCHED_FIFO)
        assert (seen['policy'], seen['priority']) == (os.SCHED_FIFO, 10)
    else:  # refused: the thread kept its policy and the reason says how to allow it
        assert seen['policy'] == main_policy
        assert 'ulimit -r' in str(seen['reason'])
    assert os.sched_getscheduler(0) == main_policy


def test_a_refusal_by_the_os_returns_one_line_saying_how_to_allow_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def refuse(pid: int, policy: int, param: os.sched_param) -> None:
        raise PermissionError(errno.EPERM, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)  # the OS says no, not our code
    reason = scheduling.apply_realtime_priority(50)
    assert reason is not None and '\n' not in reason
    assert 'Operation not permitted' in reason
    assert 'ulimit -r' in reason and 'rtprio' in reason and 'chrt -f' in reason


def test_apply_and_report_logs_one_warning_with_the_reason_when_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def refuse(pid: int, policy: int, param: os.sched_param) -> None:
        raise PermissionError(errno.EPERM, 'Operation not permitted')

    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    infos: list[str] = []
    warnings: list[str] = []
    reason = scheduling.apply_and_report(50, 'loop thread', infos.append, warnings.append)
    assert infos == [] and len(warnings) == 1
    assert reason is not None and reason in warnings[0] and warnings[0].startswith('loop thread')


def test_apply_and_report_logs_nothing_for_priority_zero() -> None:
    logged: list[str] = []
    assert scheduling.apply_and_report(0, 'loop thread', logged.append, logged.append) is None
    assert logged == []


def test_fifo_threads_lists_only_the_thread_that_took_the_priority() -> None:
    applied = threading.Event()
    release = threading.Event()
    seen: dict[str, object] = {}

    def child() -> None:
        seen['tid'] = threading.get_native_id()
        seen['reason'] = scheduling.apply_realtime_priority(7)
        applied.set()
        release.wait(5.0)

    thread = threading.Thread(target=child)
    thread.start()
    try:
        assert applied.wait(5.0)
        found = scheduling.fifo_threads(os.getpid())
    finally:
        release.set()
        thread.join()
    expected = {seen['tid']: 7} if seen['reason'] is None else {}
    assert found == expected


def test_dds_priority_zero_is_a_no_op_and_out_of_range_a_value_error() -> None:
    logged: list[str] = []
    assert scheduling.apply_dds_priority(0, logged.append, logged.append) is None
    assert logged == []
    with pytest.raises(ValueError, match=r'dds_priority 100 outside 0\.\.99'):
        scheduling.apply_dds_priority(100, logged.append, logged.append)


def test_a_refused_dds_priority_is_one_warning_saying_how_to_allow_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def refuse(pid: int, policy: int, param: os.sched_param) -> None:
        raise PermissionError(errno.EPERM, 'Operation not permitted')

    monkeypatch.setattr(scheduling, 'dds_threads', lambda pid=None: [threading.get_native_id()])
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)  # the OS says no, not our code
    infos: list[str] = []
    warnings: list[str] = []
    reason = scheduling.apply_dds_priority(40, infos.append, warnings.append)
    assert reason is not None and 'ulimit -r' in reason
    assert infos == [] and len(warnings) == 1 and 'dds_priority 40 not applied' in warnings[0]


def test_dds_threads_are_found_by_their_fast_dds_names() -> None:
    started = threading.Event()
    stop = threading.Event()

    def named() -> None:
        Path(f'/proc/self/task/{threading.get_native_id()}/comm').write_text('dds.test.0')
        started.set()
        stop.wait()

    thread = threading.Thread(target=named)
    thread.start()
    started.wait(5.0)
    try:
        found = scheduling.dds_threads()  # other tests' rclpy nodes may have real ones
        assert thread.native_id in found and threading.get_native_id() not in found
    finally:
        stop.set()
        thread.join()
