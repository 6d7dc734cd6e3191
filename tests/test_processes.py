"""The process harness finds installed executables, passes ROS args, and always stops children."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from positioner_bringup.processes import (
    NodeProcess,
    ProcessError,
    find_executable,
    format_param_value,
    ros_args,
)
from positioner_bringup.pytest_plugin import (
    SHM_DIR,
    SHM_PATTERNS,
    cleanup_leaked_shm,
    domain_id_for,
    shm_group,
)

IGNORES_SIGINT_AND_SIGTERM = (
    'import signal, time, sys\n'
    'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
    'signal.signal(signal.SIGTERM, signal.SIG_IGN)\n'
    'print("ready", flush=True)\n'
    'time.sleep(600)\n'
)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purposes
    stat = Path(f'/proc/{pid}/stat')
    return stat.exists() and stat.read_text().split(')')[-1].split()[0] != 'Z'


def test_finds_the_installed_echo_node_executable() -> None:
    path = find_executable('positioner_bringup', 'echo_node')
    assert path.name == 'echo_node'
    assert path.parent.name == 'positioner_bringup'
    assert path.parent.parent.name == 'lib'


@pytest.mark.parametrize(
    ('package', 'executable', 'message'),
    [
        ('no_such_package', 'x', 'not found on AMENT_PREFIX_PATH'),
        ('positioner_bringup', 'no_such_exe', 'no executable'),
    ],
)
def test_a_missing_package_or_executable_is_reported_clearly(
    package: str, executable: str, message: str
) -> None:
    with pytest.raises(ProcessError, match=message):
        find_executable(package, executable)


@pytest.mark.parametrize(
    ('value', 'text'),
    [
        (True, 'true'),
        (False, 'false'),
        (3, '3'),
        (0.5, '0.5'),
        ('asmc', '"asmc"'),
        ('1.0', '"1.0"'),
        ([1.0, 2.5], '[1.0, 2.5]'),
        ([True, False], '[true, false]'),
        (['a', 'b'], '["a", "b"]'),
    ],
)
def test_parameter_values_are_rendered_as_typed_yaml(value: object, text: str) -> None:
    assert format_param_value(value) == text  # type: ignore[arg-type]


def test_ros_args_carry_name_remaps_params_files_and_parameters(tmp_path: Path) -> None:
    params = tmp_path / 'p.yaml'
    args = ros_args({'rate_hz': 10.0}, [params], {'a': 'b'}, node_name='n', log_level='debug')
    assert args == [
        '--ros-args', '-r', '__node:=n', '-r', 'a:=b', '--params-file', str(params),
        '-p', 'rate_hz:=10.0', '--log-level', 'debug',
    ]  # fmt: skip
    assert ros_args() == []


@pytest.mark.parametrize('pid', [1, 100, 101, 4_194_303])
def test_domain_ids_stay_in_the_range_valid_for_fast_dds(pid: int) -> None:
    assert 1 <= domain_id_for(pid) <= 101


def test_the_test_session_runs_on_its_own_localhost_domain(ros_domain: int) -> None:
    assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain) == str(domain_id_for(os.getpid()))
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_a_node_receives_its_parameters_and_stops_on_sigint(
    start_node: Callable[..., NodeProcess],
) -> None:
    node = start_node(
        'positioner_bringup',
        'echo_node',
        parameters={'type': 'positioner_msgs/msg/CoilCurrents', 'in_topic': '/p/in'},
        node_name='echo_params',
    )
    node.wait_for_log('ready: positioner_msgs/msg/CoilCurrents /p/in -> echo_out', 20.0)
    assert node.stop() == 0  # clean exit on SIGINT
    assert 'echoed 0 messages' in node.log_text()
    assert node.stop() == 0  # idempotent


def test_a_child_ignoring_sigint_and_sigterm_is_killed(tmp_path: Path) -> None:
    node = NodeProcess(
        'any', 'stubborn', command=[sys.executable, '-c', IGNORES_SIGINT_AND_SIGTERM],
        log_dir=tmp_path,
    )  # fmt: skip
    with node:
        node.wait_for_log('ready', 10.0)
        t0 = time.monotonic()
    assert node.returncode == -9
    assert time.monotonic() - t0 < 3.0 + 2 * 0.5 + 5.0
    assert not _alive(node.pid)


def test_grandchildren_in_the_process_group_are_stopped_too(tmp_path: Path) -> None:
    spawner = (
        'import subprocess, sys, time\n'
        'p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])\n'
        'print("grandchild", p.pid, flush=True)\n'
        'time.sleep(600)\n'
    )
    node = NodeProcess('any', 'spawner', command=[sys.executable, '-c', spawner], log_dir=tmp_path)
    with node:
        node.wait_for_log('grandchild', 10.0)
        grandchild = int(node.log_text().split('grandchild')[1].split()[0])
        assert _alive(grandchild)
    deadline = time.monotonic() + 5.0
    while _alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(grandchild)


def test_children_still_alive_at_interpreter_exit_are_stopped(tmp_path: Path) -> None:
    script = (
        'import sys\n'
        'from positioner_bringup.processes import NodeProcess\n'
        f'n = NodeProcess("any", "sleeper", command=[sys.executable, "-c", '
        f'"import time; time.sleep(600)"], log_dir={str(tmp_path)!r}).start()\n'
        'print(n.pid, flush=True)\n'
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([*sys.path]))
    out = subprocess.run(
        [sys.executable, '-c', script], capture_output=True, text=True, env=env, timeout=60,
        check=True,
    )  # fmt: skip
    pid = int(out.stdout.split()[-1])
    deadline = time.monotonic() + 5.0
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pid)


def test_waiting_for_a_log_line_fails_fast_when_the_child_dies(tmp_path: Path) -> None:
    node = NodeProcess(
        'any', 'dies', command=[sys.executable, '-c', 'raise SystemExit(3)'], log_dir=tmp_path
    )
    with node, pytest.raises(ProcessError, match=r'exited \(3\)'):
        node.wait_for_log('never', 20.0)


MATCHES_LATER = (
    'import time\n'
    'from positioner_description.topics import matched_log_line as line\n'
    'print(line("/t", "subscriber", 1), flush=True)\n'
    'time.sleep(0.5)\n'
    'print(line("/t", "subscriber", 2), flush=True)\n'
    'time.sleep(600)\n'
)


def test_waiting_for_matches_returns_once_the_newest_count_is_high_enough(
    tmp_path: Path,
) -> None:
    node = NodeProcess(
        'any', 'matcher', command=[sys.executable, '-c', MATCHES_LATER], log_dir=tmp_path
    )
    with node:
        node.wait_for_matches('/t', 'subscriber', 1, 20.0)
        t0 = time.monotonic()
        node.wait_for_matches('/t', 'subscriber', 2, 20.0)
        assert time.monotonic() - t0 > 0.2
        with pytest.raises(ProcessError, match=r'/t has 2 matched subscriber\(s\) after 0.3 s'):
            node.wait_for_matches('/t', 'subscriber', 3, 0.3)
        with pytest.raises(ProcessError, match=r'/t has 0 matched publisher'):
            node.wait_for_matches('/t', 'publisher', 1, 0.1)


def test_the_smoke_graph_passes_samples_through_three_processes(tmp_path: Path) -> None:
    exe = find_executable('positioner_bringup', 'positioner')
    result = subprocess.run(
        [str(exe), 'smoke', '--count', '100', '--rate-hz', '200', '--log-dir', str(tmp_path)],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'SMOKE OK: received 100' in result.stdout


@pytest.mark.parametrize(
    ('name', 'group'),
    [
        ('fastrtps_port7411', 'fastrtps_port7411'),
        ('fastrtps_port7411_el', 'fastrtps_port7411'),
        ('sem.fastrtps_port7411_mutex', 'fastrtps_port7411'),
        ('fastrtps_0c8ff6e9d4040220_el', 'fastrtps_0c8ff6e9d4040220'),
    ],
)
def test_shm_files_are_grouped_by_segment(name: str, group: str) -> None:
    assert shm_group(name) == group


def _mapped_shm(pid: int) -> set[str]:
    return {
        line.rsplit('/dev/shm/', 1)[1].strip()
        for line in Path(f'/proc/{pid}/maps').read_text().splitlines()
        if '/dev/shm/fastrtps_' in line
    }


def test_leaked_shm_is_removed_but_segments_of_live_nodes_stay(
    start_node: Callable[..., NodeProcess],
) -> None:
    before = {p.name for pattern in SHM_PATTERNS for p in SHM_DIR.glob(pattern)}
    live = start_node('positioner_bringup', 'echo_node', node_name='shm_live')
    live.wait_for_log('ready', 20.0)
    live_files = _mapped_shm(live.pid)
    assert live_files
    # what a SIGKILLed participant leaves: a segment, its lock file and its mutex
    leaked = [f'fastrtps_leaktest{os.getpid()}', f'fastrtps_leaktest{os.getpid()}_el']
    leaked.append(f'sem.{leaked[0]}_mutex')
    for name in leaked:
        (SHM_DIR / name).write_bytes(b'')
    removed = cleanup_leaked_shm(before)
    assert set(leaked) <= set(removed)
    assert not any((SHM_DIR / name).exists() for name in leaked)
    assert all((SHM_DIR / name).exists() for name in live_files)
