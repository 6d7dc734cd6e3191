"""Optional real-time (SCHED_FIFO) scheduling of the calling thread (pure: no rclpy).

The loop nodes (driver, sim, pose_estimator, controller) take an integer ``realtime_priority``
parameter (:data:`PRIORITY_PARAMETER`, described by :data:`PRIORITY_DESCRIPTION`) and apply it
with :func:`apply_realtime_priority` in the thread that runs their loop. On a shared or loaded
machine the loop's misses are mostly off-CPU stalls (the thread ready but not scheduled,
docs/realtime.md); a SCHED_FIFO thread preempts every normal one. ``dds_priority``
(:data:`DDS_PRIORITY_SPEC`, :func:`apply_dds_priority`) does the same for the process's Fast DDS
threads, which receive and send the loop's messages. This is a scheduling choice, not part of
the paper's control law (no equation number).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from positioner_runtime.affinity import process_threads
from positioner_runtime.errors import ConfigError
from positioner_runtime.parameter_spec import ParameterSpec

PRIORITY_PARAMETER = 'realtime_priority'
"""Name of the node parameter."""

PRIORITY_MAX = 99
"""Highest SCHED_FIFO priority on Linux (``os.sched_get_priority_max(os.SCHED_FIFO)``)."""

PRIORITY_DESCRIPTION = (
    f'SCHED_FIFO real-time priority 1..{PRIORITY_MAX} of the loop thread; 0 = normal '
    'scheduling. If the OS refuses (no rtprio limit), a warning is logged and the loop runs '
    'with normal scheduling [1]'
)
"""Description of the node parameter (every node declares it with this text)."""

PRIORITY_SPEC = ParameterSpec(PRIORITY_PARAMETER, 0, PRIORITY_DESCRIPTION, 0, PRIORITY_MAX)
"""The parameter's row: every loop node declares it from this (read-only)."""

HOW_TO_ALLOW = (
    'allow it with `ulimit -r 99` (or an `@group - rtprio 99` line in '
    '/etc/security/limits.conf), or run the process under `chrt -f N`'
)


def apply_realtime_priority(priority: int, tid: int = 0) -> str | None:
    """Put the CALLING thread under SCHED_FIFO at ``priority``; 0 leaves it alone.

    On Linux ``sched_setscheduler(0, ...)`` acts on the calling thread only (pid 0 = this
    thread's id), so other threads of the process keep their policy.

    ``tid`` names another thread of this process instead (0 = the calling one).
    Returns None when applied (or for 0, a no-op), else a one-line reason the OS refused it,
    saying how to allow it; the caller logs it and goes on with the normal scheduler.
    Raises ConfigError (a ValueError) when ``priority`` is outside 0..99 or above the OS's
    SCHED_FIFO maximum.
    """
    if not 0 <= priority <= PRIORITY_MAX:
        raise ConfigError(
            f'{PRIORITY_PARAMETER} {priority} outside 0..{PRIORITY_MAX} (0 = normal scheduling)'
        )
    if priority == 0:
        return None
    setter = getattr(os, 'sched_setscheduler', None)
    fifo = getattr(os, 'SCHED_FIFO', None)
    if setter is None or fifo is None:
        return 'this platform has no os.sched_setscheduler / SCHED_FIFO (Linux only)'
    high = os.sched_get_priority_max(fifo)
    if priority > high:
        raise ConfigError(
            f'{PRIORITY_PARAMETER} {priority} outside 0..{high} (this OS: SCHED_FIFO 1..{high})'
        )
    try:
        setter(tid, fifo, os.sched_param(priority))
    except ProcessLookupError:  # another thread (tid), ended meanwhile: nothing to schedule
        return None
    except OSError as error:  # PermissionError: no rtprio limit / CAP_SYS_NICE
        return f'SCHED_FIFO {priority} refused ({error.strerror or error}): {HOW_TO_ALLOW}'
    return None


def apply_and_report(
    priority: int, where: str, info: Callable[[str], None], warning: Callable[[str], None]
) -> str | None:
    """:func:`apply_realtime_priority`, then one info line (applied) or warning (refused).

    ``where`` names the thread (e.g. ``driver loop thread``); nothing is logged for 0.
    Returns the refusal reason (None when applied or 0).
    """
    reason = apply_realtime_priority(priority)
    if reason is not None:
        warning(
            f'{where}: {PRIORITY_PARAMETER} {priority} not applied, normal scheduling: {reason}'
        )
    elif priority > 0:
        info(f'{where}: SCHED_FIFO real-time priority {priority}')
    return reason


DDS_PRIORITY_PARAMETER = 'dds_priority'
"""Name of the node parameter for the middleware's threads."""

DDS_THREAD_PREFIX = 'dds.'
"""Fast DDS names its threads ``dds.<role>.<id>`` (receive, event, async writer, watchdog)."""

DDS_PRIORITY_SPEC = ParameterSpec(
    DDS_PRIORITY_PARAMETER,
    0,
    f'SCHED_FIFO real-time priority 1..{PRIORITY_MAX} of every Fast DDS thread of the process '
    '(named dds.*: the ones that receive, acknowledge and send the messages); 0 = normal '
    'scheduling. With the loop processes on one CPU this lets a message preempt whatever '
    'runs there, e.g. the sim spin_wait loop; but threads that need more than their CPU then '
    'starve everything else on it (docs/realtime.md). Refused by the OS = a warning, normal '
    'scheduling [1]',
    0,
    PRIORITY_MAX,
)
"""The parameter's row: every loop node declares it from this (read-only)."""


def dds_threads(pid: int | None = None) -> list[int]:
    """Thread ids of the Fast DDS threads of process ``pid`` (default: the calling one)."""
    found = []
    for tid in process_threads(pid):
        try:
            comm = Path(f'/proc/{pid or "self"}/task/{tid}/comm').read_text('utf8').strip()
        except OSError:  # the thread ended while being read
            continue
        if comm.startswith(DDS_THREAD_PREFIX):
            found.append(tid)
    return found


def apply_dds_priority(
    priority: int, info: Callable[[str], None], warning: Callable[[str], None]
) -> str | None:
    """Put every Fast DDS thread of this process under SCHED_FIFO ``priority``; 0: no-op.

    Call it once the node (and so its DDS participant) exists; DDS threads started later by a
    raised thread inherit its policy. One info line when applied (how many threads), one warning
    with the reason when the OS refuses (the threads keep normal scheduling); returns that
    reason, None when applied or for 0. ConfigError (a ValueError) for a priority outside
    0..99.
    """
    if not 0 <= priority <= PRIORITY_MAX:
        raise ConfigError(f'{DDS_PRIORITY_PARAMETER} {priority} outside 0..{PRIORITY_MAX}')
    if priority == 0:
        return None
    threads = dds_threads()
    for tid in threads:
        reason = apply_realtime_priority(priority, tid)
        if reason is not None:
            warning(
                f'{DDS_PRIORITY_PARAMETER} {priority} not applied, normal scheduling: {reason}'
            )
            return reason
    info(f'{DDS_PRIORITY_PARAMETER} {priority}: {len(threads)} Fast DDS threads under SCHED_FIFO')
    return None


def fifo_threads(pid: int) -> dict[int, int]:
    """Thread id -> SCHED_FIFO priority of every thread of process ``pid`` under SCHED_FIFO.

    Reads ``/proc/<pid>/task`` (Linux); threads that end while being read are left out.
    """
    found: dict[int, int] = {}
    fifo = getattr(os, 'SCHED_FIFO', None)
    for tid in process_threads(pid):
        try:
            if fifo is not None and os.sched_getscheduler(tid) == fifo:
                found[tid] = os.sched_getparam(tid).sched_priority
        except (ProcessLookupError, FileNotFoundError):
            continue
    return found
