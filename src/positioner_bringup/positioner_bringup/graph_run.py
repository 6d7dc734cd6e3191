"""Running a :class:`~positioner_bringup.graph.GraphPlan`: :class:`ProcessGraph` starts it as one
process per node (:mod:`processes`), or (composed) as the loop host (:mod:`loop_node`: the stage,
pose_estimator and controller in one process) plus the trajectory and recorder processes, watches
sim time (:class:`ClockMonitor`), and stops everything, the recorder last so the bag is always
closed. The plan itself (:func:`~positioner_bringup.graph.plan_graph`) is pure data in
:mod:`positioner_bringup.graph`.
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from positioner_bringup.graph import (
    DRIVER_WATCHDOG_S,
    NODES,
    TAIL_S,
    GraphError,
    GraphPlan,
)
from positioner_bringup.processes import (
    NodeProcess,
)
from positioner_description.topics import matched_counts
from positioner_runtime.errors import CONFIGURE_FAILED


class StartTimeoutError(GraphError):
    """A node did not get ready in time (none failed: that is a plain :class:`GraphError`)."""


Progress = Callable[[float, float], None]
"""``progress(sim_time_s, duration_s)``, called about twice a second."""


class ProcessGraph:
    """Start a :class:`GraphPlan`, run it to its duration, stop it (the recorder last).

    Use as a context manager; leaving the block (normally, on an exception or Ctrl-C) stops
    every child: SIGINT, then SIGTERM, then SIGKILL.
    """

    def __init__(self, plan: GraphPlan) -> None:
        self.plan = plan
        self.processes: dict[str, NodeProcess] = {}
        self.wall_running_s = 0.0
        self.sim_time_s = 0.0
        self._monitor: ClockMonitor | None = None

    # ------------------------------------------------------------------ start
    def start(self, ready_timeout_s: float = 60.0) -> ProcessGraph:
        self.plan.write_overrides()
        # all but the last process start together (Python + rclpy start-up dominates); the
        # last one (controller, or the loop host) completes the loop once the recorder
        # records the stage's sensors (the loop host waits for the recorder itself), so the
        # bag has the loop from its first sample
        *first, last = self.plan.processes
        for key in first:
            self._start_node(key)
        for key in first:
            self._wait_for(key, 'ready', ready_timeout_s)
        if 'recorder' in self.processes and not self.plan.hosted:
            # its subscription's side of the match (the subscription alone is not enough)
            self._wait_for('recorder', SENSORS_MATCHED, ready_timeout_s)
        self._start_node(last)
        self._wait_for(last, 'loop ready' if last == 'loop' else 'ready', ready_timeout_s)
        if self.plan.stage_node == 'driver' and 'trajectory' in self.processes:
            self._wait_for_closed_loop(LOOP_CLOSED_TIMEOUT_S)
        return self

    def _wait_for(self, key: str, what: str, timeout_s: float) -> None:
        """Wait until node ``key`` logs ``what`` (or, for :data:`SENSORS_MATCHED`, has matched
        the sensors publisher); fail at once, with its reason, when any started node exits or
        logs that it cannot configure."""
        proc = self.processes[key]
        deadline = time.monotonic() + timeout_s
        while True:
            text = proc.log_text()
            if what == SENSORS_MATCHED:
                counts = matched_counts(text, '/positioner/sensors', 'publisher')
                if counts and counts[-1] >= 1:
                    return
            elif what in text:
                return
            self._check_started()
            if time.monotonic() > deadline:
                raise StartTimeoutError(
                    f'{key}: {what} not seen within {timeout_s:g} s of the start '
                    f'(last log line: {last_line(text)!r}); logs in {self.plan.log_dir}'
                )
            time.sleep(0.05)

    def _check_started(self) -> None:
        """Raise :class:`GraphError` with the node's reason if a started node exited or logged
        :data:`CONFIGURE_FAILED`."""
        for key, proc in self.processes.items():
            text = proc.log_text()
            if not proc.is_running():
                raise GraphError(
                    f'{key} exited ({proc.returncode}) at start-up: {failure_reason(text)} '
                    f'(logs in {self.plan.log_dir})'
                )
            if CONFIGURE_FAILED in text:
                reason = failure_reason(text)
                named = reason if reason.startswith(f'{key}: ') else f'{key}: {reason}'
                raise GraphError(f'{named} (logs in {self.plan.log_dir})')

    def _wait_for_closed_loop(self, timeout_s: float) -> None:
        """Wait for the trajectory's 'loop closed' (the driver applies commands), or fail."""
        from positioner_control.trajectory_node import LOOP_CLOSED

        try:
            self._wait_for('trajectory', LOOP_CLOSED, timeout_s)
        except StartTimeoutError as exc:
            raise GraphError(
                f'the driver applied no controller command within {timeout_s:g} s of the '
                f'controller start (DDS discovery or a node not keeping up); logs in '
                f'{self.plan.log_dir}'
            ) from exc

    def _start_node(self, key: str) -> None:
        spec = NODES[key]
        proc = NodeProcess(
            spec.package,
            spec.executable,
            params_files=self.plan.params_files(key),
            log_dir=self.plan.log_dir,
            label=key,
        )
        self.processes[key] = proc.start()

    @property
    def stage_process(self) -> NodeProcess:
        """The process that runs the loop: the loop host, else the stage's own process."""
        return self.processes.get('loop') or self.processes[self.plan.stage_node]

    # ------------------------------------------------------------------ run
    def run(self, progress: Progress | None = None) -> float:
        """Run until the stage has simulated the duration (+ tail) and exited by itself.

        Returns the wall time [s] of the running phase. Raises :class:`GraphError` if a node
        dies, or if sim time stands still for :data:`STALL_S`.
        """
        target = self.plan.duration_s + TAIL_S
        stage = self.stage_process
        t0 = time.monotonic()
        last_change, last_seen, next_report = t0, -1.0, t0
        while True:
            wall = time.monotonic()
            now_sim = self._sim_time()
            if now_sim != last_seen:
                last_seen, last_change = now_sim, wall
            if self.plan.stage_node == 'driver':
                # real time from the closed loop on (the trajectory's start), whatever the
                # topology: the loop host's PROGRESS counts from its loop start, before arming,
                # and only tells that the loop still runs
                now_sim = wall - t0
            self.sim_time_s = max(self.sim_time_s, now_sim)
            if progress is not None and wall >= next_report:
                progress(self.sim_time_s, self.plan.duration_s)
                next_report = wall + 0.5
            if not stage.is_running() and stage.returncode == 0:
                break  # the stage stops itself after duration_s (sim), or realtime end
            if self.plan.stage_node == 'driver' and self.sim_time_s >= target:
                break
            self._check_alive()
            if self.plan.stage_node == 'driver':
                self._check_driver_armed()
            if wall - last_change > STALL_S:
                raise GraphError(
                    f'no progress for {STALL_S:g} s at t = {self.sim_time_s:.3f} '
                    f's; logs in {self.plan.log_dir}'
                )
            time.sleep(0.1)
        self.wall_running_s = time.monotonic() - t0
        self.sim_time_s = (
            max(self.sim_time_s, target) if stage.returncode == 0 else self.sim_time_s
        )
        if progress is not None:
            progress(self.sim_time_s, self.plan.duration_s)
        return self.wall_running_s

    def loop_rate_hz(self) -> float | None:
        """Samples per wall second the stage reported at its end ('sim done: ... samples/s')."""
        proc = self.processes.get('loop') or self.processes.get(self.plan.stage_node)
        if proc is None:
            return None
        match = re.search(r'\(([0-9.]+) samples/s\)', proc.log_text())
        return float(match.group(1)) if match else None

    def _sim_time(self) -> float:
        if self.plan.hosted:
            return _last_progress(self.processes['loop'].log_path)
        if self._monitor is None:
            self._monitor = ClockMonitor(self.plan.clock == 'lockstep')
        return self._monitor.poll()

    def driver_transitions(self) -> list[str]:
        """Driver stage: the driver's logged state changes so far (``ARMED -> LANDING: ...``)."""
        from positioner_driver.safety import STATE_LOG

        proc = self.processes.get('loop') or self.processes.get('driver')
        text = proc.log_text() if proc is not None else ''
        return [
            line.split(STATE_LOG, 1)[1].strip()
            for line in text.splitlines()
            if STATE_LOG + ' ' in line
        ]

    def _check_driver_armed(self) -> None:
        left = [t for t in self.driver_transitions() if t.startswith('ARMED -> ')]
        if left:
            rate = self.plan.parameters.get('driver', {}).get('rate_hz', '?')
            raise GraphError(
                f'the driver left ARMED during the run ({left[0]}): the loop driver -> '
                f'pose_estimator -> controller did not keep up at {rate} Hz on this machine '
                f'(a watchdog landing means missing commands, a sensor fault a lost platen); '
                f'try a lower --rate, see docs/driver.md; logs in {self.plan.log_dir}'
            )

    def _land_driver(self) -> None:
        """Driver stage: stop the loop's other nodes first, so the driver's watchdog lands the
        platen (controlled ramp) before the driver stops; the bag records the landing (sensors,
        truth, driver status) but no states, so the analysis windows end before it."""
        driver = self.processes.get('loop') or self.processes.get('driver')
        if driver is None or not driver.is_running():
            return
        for key in ('trajectory', 'pose_estimator', 'controller'):
            if key in self.processes:
                self.processes[key].stop()
        if 'loop' in self.processes:
            return  # the loop host lands the platen itself when it is stopped
        deadline = time.monotonic() + DRIVER_WATCHDOG_S + LANDING_WAIT_S
        while time.monotonic() < deadline and driver.is_running():
            changes = self.driver_transitions()
            state = changes[-1].split(' -> ')[-1].split(':')[0] if changes else ''
            if state not in ('ARMED', 'LANDING'):
                return  # landed (DISARMED), faulted, or never armed
            time.sleep(0.05)

    def _check_alive(self) -> None:
        for key, proc in self.processes.items():
            if not proc.is_running() and key != 'trajectory':
                raise GraphError(
                    f'{key} exited ({proc.returncode}) during the run: '
                    f'{failure_reason(proc.log_text())} (logs in {self.plan.log_dir})'
                )

    # ------------------------------------------------------------------ stop
    def stop(self) -> dict[str, int]:
        """Stop the stage first (freezes the loop), the recorder last (closes the bag)."""
        codes: dict[str, int] = {}
        if self._monitor is not None:
            self._monitor.close()
            self._monitor = None
        if self.plan.stage_node == 'driver':
            self._land_driver()
        order = [
            k
            for k in (
                self.plan.stage_node,
                'trajectory',
                'controller',
                'pose_estimator',
                'loop',
                'recorder',
            )
            if k in self.processes
        ]
        for key in order:
            codes[key] = self.processes[key].stop(
                sigint_timeout_s=10.0 if key in ('recorder', 'loop') else 5.0
            )
        return codes

    def __enter__(self) -> ProcessGraph:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


STALL_S = 30.0
LANDING_WAIT_S = 3.0
"""Driver stage, at stop: most wall time [s] to wait for the landing past the watchdog."""
LOOP_CLOSED_TIMEOUT_S = 30.0
"""Driver stage: most wall time [s] from the controller's start until the driver applies its
commands (DDS discovery and first-call start-up take seconds on a loaded machine,
docs/driver.md)."""
PROGRESS_PREFIX = 'PROGRESS t='
SENSORS_MATCHED = 'a matched /positioner/sensors publisher'
"""What :meth:`ProcessGraph._wait_for` waits for in the recorder's match log lines."""

_LOG_PREFIX = re.compile(r'^\[(?:ERROR|WARN|INFO|FATAL|DEBUG)\] \[[0-9.]+\] \[([^\]]*)\]: ')
_FAILURE_MARKS = (
    CONFIGURE_FAILED,
    '[ERROR]',
    '[FATAL]',
    'error:',
    'Error:',
    'Exception:',
    'rejected',
)


def _plain(line: str) -> str:
    """A log line as ``<node>: <message>`` (rclpy's ``[LEVEL] [time] [node]:`` prefix)."""
    return _LOG_PREFIX.sub(lambda m: f'{m.group(1)}: ', line).strip()


def last_line(text: str) -> str:
    """The log's last non-blank line, as ``<node>: <message>``."""
    lines = [line for line in text.splitlines() if line.strip()]
    return _plain(lines[-1]) if lines else ''


def failure_reason(text: str) -> str:
    """Why a node failed, from its log: its first ``configure failed: <reason>`` line, else its
    last error line (a traceback's last line counts), else its last line."""
    lines = [line for line in text.splitlines() if line.strip()]
    for line in lines:
        if f'{CONFIGURE_FAILED}: ' in line:
            return _plain(line)
    for line in reversed(lines):
        if any(mark in line for mark in _FAILURE_MARKS):
            return _plain(line)
    return last_line(text) or 'nothing logged'


def _last_progress(log_path: Path) -> float:
    """The newest ``PROGRESS t=<s>`` the loop host logged (0 before the first)."""
    try:
        with log_path.open('rb') as fh:
            fh.seek(max(0, os.path.getsize(log_path) - 4096))
            tail = fh.read().decode(errors='replace')
    except OSError:
        return 0.0
    for line in reversed(tail.splitlines()):
        if line.startswith(PROGRESS_PREFIX):
            try:
                return float(line[len(PROGRESS_PREFIX) :].split()[0])
            except (ValueError, IndexError):
                continue
    return 0.0


class ClockMonitor:
    """Reads the graph's time cheaply: a depth-1 /clock subscription spun only on poll().

    Realtime runs have no /clock: the wall time since the first poll is used.
    """

    def __init__(self, sim_time: bool) -> None:
        self._sim_time = sim_time
        self._t0 = time.monotonic()
        self._now = 0.0
        self._node: Any = None
        if not sim_time:
            return
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rclpy.utilities import ok
        from rosgraph_msgs.msg import Clock

        if not ok():
            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node('positioner_run_monitor')
        self._node.create_subscription(
            Clock,
            '/clock',
            self._on_clock,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        from rclpy.executors import SingleThreadedExecutor

        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self._node)

    def _on_clock(self, msg: Any) -> None:
        self._now = msg.clock.sec + msg.clock.nanosec * 1e-9

    def poll(self) -> float:
        if not self._sim_time:
            return time.monotonic() - self._t0
        for _ in range(3):
            self._executor.spin_once(timeout_sec=0.02)
        return self._now

    def close(self) -> None:
        if self._node is not None:
            from rclpy.utilities import try_shutdown

            self._executor.shutdown()
            self._node.destroy_node()
            try_shutdown()
            self._node = None
