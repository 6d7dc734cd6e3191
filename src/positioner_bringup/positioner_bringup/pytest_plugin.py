"""Pytest fixtures for tests that start ROS processes (loaded by the repo's root conftest.py).

* ``ros_domain`` (session, autouse): a ROS_DOMAIN_ID unique to this run (1..101, derived from
  the pid) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, set before any test runs, so parallel
  runs and other graphs on the machine never see each other.
* ``start_node``: start an installed executable as a child process (see
  :class:`positioner_bringup.processes.NodeProcess`); every node it started is stopped after
  the test, whatever happened; its log is printed if the test failed.
* :func:`spin_until` (import it): spin a test process's node until a condition holds, on
  :func:`positioner_runtime.executor_node.spin_node_until` (imported only when called).
* At session end: remove /dev/shm/fastrtps_* files created during this run that no live process
  holds any more (kill -9 leaves them behind).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from positioner_bringup.processes import NodeProcess

SHM_DIR = Path('/dev/shm')
SHM_PATTERNS = ('fastrtps_*', 'sem.fastrtps_*')

_shm_before: set[str] = set()


SPIN_POLL_S = 0.01
"""Longest one spin of :func:`spin_until` [s]: a matched peer wakes no executor."""


def spin_until(
    node: Any, done: Callable[[], bool], timeout_s: float, poll_s: float = SPIN_POLL_S
) -> bool:
    """Spin ``node`` (on rclpy's global executor) until ``done()`` or ``timeout_s`` [s]; done?

    What a node test does in its own process: wait for a match, a message, a service answer.
    """
    # imported when called: ROS_DOMAIN_ID is set (pytest_configure) before rclpy is loaded
    from positioner_runtime.executor_node import spin_node_until

    return spin_node_until(node, done, timeout_s, poll_s)


def domain_id_for(pid: int) -> int:
    """ROS domain id 1..101 for a process id (valid for Fast DDS' default port mapping)."""
    return 1 + pid % 101


def _shm_files() -> set[str]:
    found: set[str] = set()
    for pattern in SHM_PATTERNS:
        found.update(p.name for p in SHM_DIR.glob(pattern))
    return found


def _shm_in_use() -> set[str]:
    """Names of /dev/shm files some live process maps or holds open."""
    used: set[str] = set()
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for line in (proc / 'maps').read_text().splitlines():
                if '/dev/shm/' in line:
                    used.add(line.rsplit('/dev/shm/', 1)[1].split(' ')[0])
            for fd in (proc / 'fd').iterdir():
                target = os.readlink(fd)
                if target.startswith('/dev/shm/'):
                    used.add(target[len('/dev/shm/') :].split(' ')[0])
        except OSError:
            continue
    return used


def shm_group(name: str) -> str:
    """Segment a Fast DDS shm file belongs to (``sem.X_mutex``, ``X_el`` and ``X`` -> ``X``)."""
    name = name.removeprefix('sem.')
    for suffix in ('_mutex', '_el'):
        name = name.removesuffix(suffix)
    return name


def cleanup_leaked_shm(before: set[str]) -> list[str]:
    """Remove Fast DDS shm files not in ``before`` whose segment no live process holds.

    A segment (data file, ``_el`` lock file, ``sem.*_mutex``) is removed only as a whole, and
    only if no live process maps or holds open any of its files.
    """
    removed: list[str] = []
    new = _shm_files() - before
    if not new:
        return removed
    busy_groups = {shm_group(name) for name in _shm_in_use()}
    for name in sorted(new):
        if shm_group(name) in busy_groups:
            continue
        try:
            (SHM_DIR / name).unlink()
            removed.append(name)
        except OSError:
            pass
    return removed


def pytest_configure(config: pytest.Config) -> None:
    # set before any test module imports rclpy
    os.environ['ROS_DOMAIN_ID'] = str(domain_id_for(os.getpid()))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    _shm_before.clear()
    _shm_before.update(_shm_files())


def pytest_unconfigure(config: pytest.Config) -> None:
    cleanup_leaked_shm(_shm_before)


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID")} '
        f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")}'
    )


@pytest.fixture(scope='session', autouse=True)
def ros_domain() -> int:
    """The ROS_DOMAIN_ID of this test run."""
    return int(os.environ['ROS_DOMAIN_ID'])


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Any:
    report = yield
    if report.when == 'call':
        item.stash[_FAILED_KEY] = report.failed
    return report


_FAILED_KEY = pytest.StashKey[bool]()


@pytest.fixture
def start_node(
    request: pytest.FixtureRequest, tmp_path: Path
) -> Iterator[Callable[..., NodeProcess]]:
    """Factory: ``start_node(package, executable, **NodeProcess kwargs) -> NodeProcess``.

    The node is started immediately with its log under the test's tmp_path; all nodes are
    stopped (SIGINT, SIGTERM, SIGKILL) at the end of the test.
    """
    nodes: list[NodeProcess] = []

    def start(package: str, executable: str, **kwargs: Any) -> NodeProcess:
        kwargs.setdefault('log_dir', tmp_path / 'logs')
        node = NodeProcess(package, executable, **kwargs)
        nodes.append(node)
        return node.start()

    try:
        yield start
    finally:
        failed = request.node.stash.get(_FAILED_KEY, False)
        for node in reversed(nodes):
            node.stop()
            if failed:
                print(f'\n----- log of {node.label} ({node.log_path}) -----\n{node.log_tail(80)}')
