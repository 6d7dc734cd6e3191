"""The CPU-affinity helper: the CPU-list syntax of taskset, every thread of the process pinned
(those started later too), and a CPU the process may not use is a reason to log, not a crash.

Pinning changes the process that calls it, so those tests run in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from positioner_runtime import affinity


@pytest.mark.parametrize(
    ('text', 'cpus'),
    [
        ('', set()),
        ('  ', set()),
        ('1', {1}),
        ('0,2', {0, 2}),
        ('2-3', {2, 3}),
        ('0-1,3, 5-6', {0, 1, 3, 5, 6}),
        ('1,1', {1}),
    ],
)
def test_a_cpu_list_parses_like_taskset(text: str, cpus: set[int]) -> None:
    assert affinity.parse_cpu_list(text) == frozenset(cpus)


@pytest.mark.parametrize('text', ['1,', '-1', 'one', '3-1', '1-', '0;1', '1.5'])
def test_a_malformed_cpu_list_is_a_value_error_naming_the_parameter(text: str) -> None:
    with pytest.raises(ValueError, match='cpu_affinity'):
        affinity.parse_cpu_list(text)


@pytest.mark.parametrize(
    ('value', 'cpus'), [('0-1', {0, 1}), (1, {1}), ([0, 2], {0, 2}), ((3,), {3}), ([], set())]
)
def test_a_value_typed_on_the_command_line_may_be_an_integer_or_integers(
    value: object, cpus: set[int]
) -> None:
    assert affinity.cpus_from_value(value) == frozenset(cpus)


@pytest.mark.parametrize('value', [1.0, -1, True, [0, -2], [1.5], None, {'a': 1}])
def test_any_other_value_is_a_value_error_naming_the_parameter(value: object) -> None:
    with pytest.raises(ValueError, match='cpu_affinity'):
        affinity.cpus_from_value(value)


@pytest.mark.parametrize(
    ('cpus', 'text'), [({0}, '0'), ({0, 1, 2}, '0-2'), ({0, 2, 3, 7}, '0,2-3,7'), (set(), '')]
)
def test_format_cpu_list_is_the_inverse_of_parsing(cpus: set[int], text: str) -> None:
    assert affinity.format_cpu_list(cpus) == text
    assert affinity.parse_cpu_list(text) == frozenset(cpus)


def test_the_empty_set_changes_nothing_and_returns_no_reason() -> None:
    before = os.sched_getaffinity(0)
    assert affinity.apply_process_affinity(frozenset()) is None
    assert os.sched_getaffinity(0) == before


CHILD = textwrap.dedent(
    """
    import json, os, sys, threading
    from positioner_runtime import affinity

    def allowed():
        return {t: sorted(os.sched_getaffinity(t)) for t in affinity.process_threads()}

    stop = threading.Event()
    early = threading.Thread(target=stop.wait)
    early.start()
    reason = affinity.apply_process_affinity(frozenset(json.loads(sys.argv[1])))
    late = threading.Thread(target=stop.wait)
    late.start()
    ids = {'early': early.native_id, 'late': late.native_id}
    print(json.dumps({'reason': reason, 'threads': allowed(), **ids}))
    stop.set()
    """
)


def _in_child(cpus: list[int]) -> dict[str, object]:
    done = subprocess.run(
        [sys.executable, '-c', CHILD, json.dumps(cpus)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    result: dict[str, object] = json.loads(done.stdout)
    return result


def test_every_thread_of_the_process_is_pinned_and_a_later_thread_inherits_it() -> None:
    cpu = max(os.sched_getaffinity(0))
    result = _in_child([cpu])
    assert result['reason'] is None
    threads = result['threads']
    assert isinstance(threads, dict)
    # main, the thread started before, the one started after (and numpy's BLAS threads)
    assert len(threads) >= 3
    assert {str(result['early']), str(result['late'])} <= set(threads)
    assert all(cpus == [cpu] for cpus in threads.values()), threads


def test_a_cpu_the_process_may_not_use_is_a_reason_listing_the_usable_ones() -> None:
    result = _in_child([4095])
    reason = str(result['reason'])
    usable = affinity.format_cpu_list(os.sched_getaffinity(0))
    assert 'CPU 4095 not available' in reason and usable in reason
    threads = result['threads']
    assert isinstance(threads, dict)
    assert all(set(cpus) == os.sched_getaffinity(0) for cpus in threads.values())


def test_apply_and_report_logs_one_info_line_when_applied_and_a_warning_when_refused() -> None:
    infos: list[str] = []
    warnings: list[str] = []
    assert affinity.apply_affinity_and_report(frozenset({4095}), infos.append, warnings.append)
    assert infos == [] and len(warnings) == 1
    assert "cpu_affinity '4095' not applied" in warnings[0]
    assert affinity.apply_affinity_and_report(frozenset(), infos.append, warnings.append) is None
    assert infos == [] and len(warnings) == 1
