"""Optional CPU affinity of a loop node's whole process (pure: no rclpy).

The loop nodes (driver, sim, pose_estimator, controller) take a string ``cpu_affinity``
parameter (:data:`AFFINITY_PARAMETER`, described by :data:`AFFINITY_DESCRIPTION`): a Linux CPU
list in the syntax of ``taskset -c`` and ``isolcpus`` (``'1'``, ``'0,2'``, ``'2-3'``), or ``''``
for no pinning; as typed on a command line (``-p cpu_affinity:=1``) it may also arrive as an
integer or an integer array (:func:`cpus_from_value`). :func:`apply_process_affinity` pins
every thread of the calling process, the DDS threads included, and threads started later
inherit it.

Why: on a lab PC, to give the loop CPUs that ``isolcpus`` keeps free of everything else. On
one CPU the three loop processes also hand each message to a thread on the same CPU, with no
wake-up of another, idle CPU; but the three then share that CPU's time, which may be too
little for them (docs/realtime.md: what it costs, and the measurements). Off by default. This is a
scheduling choice, not part of the paper's control law (no equation number).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable

from positioner_runtime.errors import ConfigError
from positioner_runtime.parameter_spec import ParameterSpec

AFFINITY_PARAMETER = 'cpu_affinity'
"""Name of the node parameter."""

AFFINITY_DESCRIPTION = (
    "CPUs this node's process runs on, every thread of it (DDS's too), as a Linux CPU list "
    "like `taskset -c`: '1', '0,2', '2-3' (or an integer / integer array); '' = no pinning. "
    'E.g. the CPUs isolcpus keeps free, for the stage, pose_estimator and controller '
    '(docs/realtime.md). If a CPU is not available, a warning is logged and the process '
    'runs unpinned [1]'
)
"""Description of the node parameter."""

AFFINITY_SPEC = ParameterSpec(AFFINITY_PARAMETER, '', AFFINITY_DESCRIPTION, dynamic_typing=True)
"""The parameter's row: every loop node declares it from this (read-only)."""

_RANGE = re.compile(r'(\d+)(?:-(\d+))?')


def parse_cpu_list(text: str) -> frozenset[int]:
    """``'0,2-3'`` -> ``{0, 2, 3}``; ``''`` (or blanks) -> the empty set, meaning no pinning.

    Raises ConfigError (a ValueError) naming the parameter and the bad part for anything
    else: signs, empty parts (``'1,'``), reversed ranges (``'3-1'``), words.
    """
    cpus: set[int] = set()
    if not text.strip():
        return frozenset()
    for part in text.split(','):
        match = _RANGE.fullmatch(part.strip())
        if match is None:
            raise ConfigError(
                f'{AFFINITY_PARAMETER} {text!r}: {part.strip()!r} is not a CPU number or a '
                "range like '2-3'; expected a list like '1', '0,2' or '2-3' ('' = no pinning)"
            )
        low = int(match.group(1))
        high = int(match.group(2)) if match.group(2) is not None else low
        if high < low:
            raise ConfigError(f'{AFFINITY_PARAMETER} {text!r}: range {part.strip()!r} is reversed')
        cpus.update(range(low, high + 1))
    return frozenset(cpus)


def cpus_from_value(value: object) -> frozenset[int]:
    """The parameter's value as CPUs: a CPU-list string, one integer, or integers.

    Raises ConfigError (a ValueError) naming the parameter for anything else (floats,
    negative numbers, bools).
    """
    if isinstance(value, str):
        return parse_cpu_list(value)
    # rclpy gives an integer array as a list or an array.array('q')
    items = [value] if isinstance(value, int) else value
    if isinstance(items, Iterable) and not isinstance(items, bytes | dict):
        numbers = list(items)
        if all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in numbers):
            return frozenset(numbers)
    raise ConfigError(
        f"{AFFINITY_PARAMETER} {value!r}: expected a CPU list like '1', '0,2' or '2-3', "
        'a CPU number or a list of CPU numbers'
    )


def format_cpu_list(cpus: Iterable[int]) -> str:
    """``{0, 2, 3}`` -> ``'0,2-3'`` (the inverse of :func:`parse_cpu_list`)."""
    parts: list[str] = []
    run: list[int] = []
    for cpu in sorted(set(cpus)):
        if run and cpu != run[-1] + 1:
            parts.append(_run_text(run))
            run = []
        run.append(cpu)
    if run:
        parts.append(_run_text(run))
    return ','.join(parts)


def _run_text(run: list[int]) -> str:
    return str(run[0]) if len(run) == 1 else f'{run[0]}-{run[-1]}'


def process_threads(pid: int | None = None) -> list[int]:
    """Thread ids of process ``pid`` (default: the calling one), from ``/proc/<pid>/task``."""
    return [int(name) for name in os.listdir(f'/proc/{pid or "self"}/task')]


def thread_affinities(pid: int) -> dict[int, frozenset[int]]:
    """Thread id -> the CPUs it may run on, for every thread of process ``pid`` (Linux).

    Threads that end while being read are left out.
    """
    found: dict[int, frozenset[int]] = {}
    for tid in process_threads(pid):
        try:
            found[tid] = frozenset(os.sched_getaffinity(tid))
        except ProcessLookupError:
            continue
    return found


def apply_process_affinity(cpus: frozenset[int]) -> str | None:
    """Pin every thread of the calling process to ``cpus``; the empty set leaves it alone.

    Threads started afterwards inherit the affinity of the thread that starts them, so pinning
    all present threads pins the process for good. Returns None when applied (or for the empty
    set), else a one-line reason nothing was changed: a CPU this process may not use (offline,
    absent, or outside its cgroup's set; the reason lists the ones it may use) or no
    ``os.sched_setaffinity`` on this platform.
    """
    if not cpus:
        return None
    setter = getattr(os, 'sched_setaffinity', None)
    getter = getattr(os, 'sched_getaffinity', None)
    if setter is None or getter is None:
        return 'this platform has no os.sched_setaffinity (Linux only)'
    allowed = frozenset(getter(0))
    outside = cpus - allowed
    if outside:
        return (
            f'CPU {format_cpu_list(outside)} not available to this process '
            f'(it may use {format_cpu_list(allowed)})'
        )
    for tid in process_threads():
        try:
            setter(tid, cpus)
        except ProcessLookupError:  # the thread ended while we were at it
            continue
        except OSError as error:  # e.g. EINVAL: the CPU left this process's cpuset meanwhile
            return f'sched_setaffinity refused ({error.strerror or error})'
    return None


def apply_affinity_and_report(
    cpus: frozenset[int], info: Callable[[str], None], warning: Callable[[str], None]
) -> str | None:
    """:func:`apply_process_affinity`, then one info line (applied) or warning (refused).

    Nothing is logged for the empty set. Returns the refusal reason (None when applied or empty).
    """
    reason = apply_process_affinity(cpus)
    if reason is not None:
        warning(
            f'{AFFINITY_PARAMETER} {format_cpu_list(cpus)!r} not applied, the process runs '
            f'unpinned: {reason}'
        )
    elif cpus:
        info(f'process pinned to CPU {format_cpu_list(cpus)} ({AFFINITY_PARAMETER})')
    return reason
