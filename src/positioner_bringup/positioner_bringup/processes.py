"""Start installed ROS executables as child processes and stop them reliably (no rclpy).

Typical use (a test or the CLI)::

    from positioner_bringup.processes import NodeProcess

    with NodeProcess('positioner_bringup', 'echo_node',
                     parameters={'type': 'positioner_msgs/msg/Setpoint'},
                     log_dir=tmp_path) as node:
        node.wait_for_log('ready', timeout_s=10.0)
        ...
    # leaving the block stops the node: SIGINT, then SIGTERM, then SIGKILL

Every child runs in its own process group (so its own children are stopped too), writes
stdout+stderr to ``<log_dir>/<label>.log`` and is stopped at interpreter exit if still alive.
"""

from __future__ import annotations

import atexit
import json
import os
import signal
import subprocess
import tempfile
import time
import weakref
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import IO

from positioner_bringup.errors import BringupError
from positioner_description.topics import matched_counts

ParamValue = (
    bool | int | float | str | Sequence[bool] | Sequence[int] | Sequence[float] | Sequence[str]
)

_LIVE: weakref.WeakSet[NodeProcess] = weakref.WeakSet()


class ProcessError(BringupError):
    """An executable could not be found, started, or did not behave as expected."""


def find_package_prefix(package: str, ament_prefix_path: str | None = None) -> Path:
    """Install prefix of ``package`` from the ament index on AMENT_PREFIX_PATH."""
    search = (
        ament_prefix_path
        if ament_prefix_path is not None
        else os.environ.get('AMENT_PREFIX_PATH', '')
    )
    prefixes = [p for p in search.split(os.pathsep) if p]
    for prefix in prefixes:
        marker = Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
        if marker.is_file():
            return Path(prefix)
    raise ProcessError(
        f'package {package!r} not found on AMENT_PREFIX_PATH ({prefixes}); '
        'build the workspace and `source ros2_ws/activate`'
    )


def find_executable(package: str, executable: str, ament_prefix_path: str | None = None) -> Path:
    """Path of ``<prefix of package>/lib/<package>/<executable>`` (what ``ros2 run`` runs)."""
    prefix = find_package_prefix(package, ament_prefix_path)
    path = prefix / 'lib' / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        found = sorted(p.name for p in (prefix / 'lib' / package).glob('*'))
        raise ProcessError(
            f'no executable {executable!r} in {path.parent} (has: {found}); '
            'is it listed in the console_scripts of the package setup.py, and rebuilt?'
        )
    return path


def format_param_value(value: ParamValue) -> str:
    """Render a parameter value for ``-p name:=value`` (YAML as rcl parses it)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a YAML string, never re-typed
    items = list(value)
    if any(isinstance(v, bool) for v in items):
        return '[' + ', '.join('true' if v else 'false' for v in items) + ']'
    return json.dumps(items)


def ros_args(
    parameters: Mapping[str, ParamValue] | None = None,
    params_files: Sequence[Path | str] = (),
    remappings: Mapping[str, str] | None = None,
    node_name: str | None = None,
    log_level: str | None = None,
) -> list[str]:
    """Build the ``--ros-args ...`` argument list (empty if nothing is given)."""
    args: list[str] = []
    if node_name is not None:
        args += ['-r', f'__node:={node_name}']
    for src, dst in (remappings or {}).items():
        args += ['-r', f'{src}:={dst}']
    for path in params_files:
        args += ['--params-file', str(path)]
    for name, value in (parameters or {}).items():
        args += ['-p', f'{name}:={format_param_value(value)}']
    if log_level is not None:
        args += ['--log-level', log_level]
    return ['--ros-args', *args] if args else []


class NodeProcess:
    """One child process running an installed executable, stopped reliably.

    Parameters
    ----------
    package, executable
        What ``ros2 run package executable`` would run.
    args
        Plain arguments placed before ``--ros-args``.
    parameters, params_files, remappings, node_name, log_level
        Passed as ROS arguments (see :func:`ros_args`).
    log_dir
        Directory of the log file ``<label>.log`` (default: a fresh temporary directory).
    env
        Extra environment variables on top of ``os.environ``.
    label
        Name of the log file and in messages (default: executable name).
    command
        Run this command instead of looking up ``package``/``executable`` (for tools).
    """

    def __init__(
        self,
        package: str,
        executable: str,
        *,
        args: Sequence[str] = (),
        parameters: Mapping[str, ParamValue] | None = None,
        params_files: Sequence[Path | str] = (),
        remappings: Mapping[str, str] | None = None,
        node_name: str | None = None,
        log_level: str | None = None,
        log_dir: Path | str | None = None,
        env: Mapping[str, str] | None = None,
        label: str | None = None,
        command: Sequence[str] | None = None,
    ) -> None:
        self.package = package
        self.executable = executable
        self.label = label or node_name or executable
        if command is None:
            command = [str(find_executable(package, executable))]
        self.command = [
            *command,
            *args,
            *ros_args(parameters, params_files, remappings, node_name, log_level),
        ]
        self.log_dir = (
            Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix='positioner-'))
        )
        self.log_path = self.log_dir / f'{self.label}.log'
        self._env = dict(env or {})
        self._proc: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None

    # ----------------------------------------------------------------- lifecycle
    def start(self) -> NodeProcess:
        """Spawn the child in its own process group; return self."""
        if self._proc is not None:
            raise ProcessError(f'{self.label}: already started')
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ)
        env.update({'PYTHONUNBUFFERED': '1', 'RCUTILS_COLORIZED_OUTPUT': '0'})
        env.update(self._env)
        self._log = self.log_path.open('wb')
        try:
            self._proc = subprocess.Popen(
                self.command,
                stdin=subprocess.DEVNULL,
                stdout=self._log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
            )
        except OSError as exc:
            self._log.close()
            raise ProcessError(f'{self.label}: cannot start {self.command}: {exc}') from exc
        _LIVE.add(self)
        return self

    @property
    def pid(self) -> int:
        if self._proc is None:
            raise ProcessError(f'{self.label}: not started')
        return self._proc.pid

    @property
    def returncode(self) -> int | None:
        return None if self._proc is None else self._proc.poll()

    def is_running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def wait(self, timeout_s: float) -> int:
        """Wait for the child to exit by itself; return its exit code."""
        if self._proc is None:
            raise ProcessError(f'{self.label}: not started')
        try:
            return self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired as exc:
            raise ProcessError(
                f'{self.label}: still running after {timeout_s} s; log:\n{self.log_tail()}'
            ) from exc

    def stop(self, sigint_timeout_s: float = 5.0, sigterm_timeout_s: float = 3.0) -> int:
        """Stop the child's process group: SIGINT, then SIGTERM, then SIGKILL. Idempotent.

        Returns the child's exit code (negative: killed by that signal).
        """
        proc = self._proc
        if proc is None:
            raise ProcessError(f'{self.label}: not started')
        try:
            for sig, timeout_s in (
                (signal.SIGINT, sigint_timeout_s),
                (signal.SIGTERM, sigterm_timeout_s),
                (signal.SIGKILL, 5.0),
            ):
                if proc.poll() is not None:
                    break
                _signal_group(proc.pid, sig)
                try:
                    proc.wait(timeout=timeout_s)
                except subprocess.TimeoutExpired:
                    continue
            # the leader may be gone while grandchildren linger in the group
            _signal_group(proc.pid, signal.SIGKILL)
            return proc.wait(timeout=5.0)
        finally:
            if self._log is not None and not self._log.closed:
                self._log.close()
            _LIVE.discard(self)

    # ----------------------------------------------------------------- logs
    def log_text(self) -> str:
        try:
            return self.log_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def log_tail(self, lines: int = 40) -> str:
        return '\n'.join(self.log_text().splitlines()[-lines:])

    def wait_for_log(self, text: str, timeout_s: float, poll_s: float = 0.05) -> None:
        """Wait until ``text`` appears in the log; raise if the child exits or time runs out."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.log_text():
                return
            if not self.is_running():
                raise ProcessError(
                    f'{self.label}: exited ({self.returncode}) before logging {text!r}; '
                    f'log:\n{self.log_tail()}'
                )
            time.sleep(poll_s)
        raise ProcessError(
            f'{self.label}: {text!r} not logged within {timeout_s} s; log:\n{self.log_tail()}'
        )

    def wait_for_matches(self, topic: str, kind: str, at_least: int, timeout_s: float) -> None:
        """Wait until the node's newest ``matched <topic>: N <kind>(s)`` log line says N >=
        ``at_least`` (``kind``: 'publisher' for its subscription, 'subscriber' for its
        publisher; see ``positioner_runtime.qos_node``)."""
        deadline = time.monotonic() + timeout_s
        while True:
            counts = matched_counts(self.log_text(), topic, kind)
            if counts and counts[-1] >= at_least:
                return
            if not self.is_running():
                raise ProcessError(
                    f'{self.label}: exited ({self.returncode}) before {topic} had {at_least} '
                    f'{kind}(s); log:\n{self.log_tail()}'
                )
            if time.monotonic() > deadline:
                raise ProcessError(
                    f'{self.label}: {topic} has {counts[-1] if counts else 0} matched {kind}(s) '
                    f'after {timeout_s:g} s, wanted {at_least}; log:\n{self.log_tail()}'
                )
            time.sleep(0.05)

    # ----------------------------------------------------------------- context manager
    def __enter__(self) -> NodeProcess:
        return self if self._proc is not None else self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._proc is not None:
            self.stop()

    def __repr__(self) -> str:
        return f'NodeProcess({self.label!r}, pid={self._proc.pid if self._proc else None})'


def _signal_group(pid: int, sig: signal.Signals) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


@contextmanager
def running(*nodes: NodeProcess) -> Iterator[tuple[NodeProcess, ...]]:
    """Start ``nodes`` in order and stop them in reverse order, whatever happens."""
    started: list[NodeProcess] = []
    try:
        for node in nodes:
            started.append(node.start())
        yield nodes
    finally:
        for node in reversed(started):
            node.stop()


def stop_all() -> None:
    """Stop every child started by this interpreter that is still alive (atexit hook)."""
    for node in list(_LIVE):
        try:
            node.stop(sigint_timeout_s=2.0, sigterm_timeout_s=1.0)
        except ProcessError:
            pass


atexit.register(stop_all)
