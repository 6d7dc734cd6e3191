"""The node graph of one run: which nodes, their parameters, started as processes or composed.

Pure planning (no rclpy at import): :func:`plan_graph` turns a run request into a
:class:`GraphPlan` (nodes, params files from ``config/``, per-node parameter overrides);
:class:`ProcessGraph` starts the plan as one process per node (:mod:`processes`) or as one
composed process (:mod:`composed_node`), watches sim time, and stops everything, the recorder
last so the bag is always closed.

The same YAML params files (``positioner_bringup/config/<node>.yaml``) are used by both
topologies and by the launch files.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from positioner_bringup.errors import BringupError
from positioner_bringup.processes import (
    NodeProcess,
    ParamValue,
    ProcessError,
    find_package_prefix,
)

TOPOLOGIES = ('processes', 'composed')
CLOCKS = ('lockstep', 'realtime')
STAGES = ('sim', 'driver')
CONTROLLERS = ('asmc', 'pid', 'smc')

RECORDED_TOPICS: tuple[str, ...] = (
    '/positioner/sensors',
    '/positioner/state',
    '/positioner/setpoint',
    '/positioner/coil_currents',
    '/positioner/controller/status',
    '/positioner/sim/true_state',
    '/positioner/driver/status',
    '/diagnostics',
)
"""What every run records (the recorder subscribes to those that appear)."""


class GraphError(BringupError):
    """A run's graph cannot be planned, started or did not finish."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: ``ros2 run package executable``, or ``module.class_name``."""

    key: str
    package: str
    executable: str
    module: str
    class_name: str
    params_file: str

    @property
    def params_path(self) -> Path:
        return config_dir() / self.params_file


NODES: Mapping[str, NodeSpec] = {
    spec.key: spec
    for spec in (
        NodeSpec('sim', 'positioner_sim', 'sim', 'positioner_sim.sim_node', 'SimNode', 'sim.yaml'),
        NodeSpec(
            'driver',
            'positioner_driver',
            'driver',
            'positioner_driver.driver_node',
            'DriverNode',
            'driver.yaml',
        ),
        NodeSpec(
            'pose_estimator',
            'positioner_control',
            'pose_estimator',
            'positioner_control.pose_estimator_node',
            'PoseEstimatorNode',
            'pose_estimator.yaml',
        ),
        NodeSpec(
            'controller',
            'positioner_control',
            'controller',
            'positioner_control.controller_node',
            'ControllerNode',
            'controller.yaml',
        ),
        NodeSpec(
            'trajectory',
            'positioner_control',
            'trajectory',
            'positioner_control.trajectory_node',
            'TrajectoryNode',
            'trajectory.yaml',
        ),
        NodeSpec(
            'recorder',
            'positioner_bringup',
            'recorder',
            'positioner_bringup.bag.recorder_node',
            'RecorderNode',
            'recorder.yaml',
        ),
        NodeSpec(
            'player',
            'positioner_bringup',
            'player',
            'positioner_bringup.bag.player_node',
            'PlayerNode',
            'player.yaml',
        ),
    )
}
"""Every node the runner knows, by key (= node name = params file stem)."""


def config_dir() -> Path:
    """``share/positioner_bringup/config`` of the install, else the source tree's ``config/``."""
    source = Path(__file__).resolve().parents[1] / 'config'
    if source.is_dir():
        return source
    try:
        return (
            find_package_prefix('positioner_bringup') / 'share' / 'positioner_bringup' / 'config'
        )
    except BringupError as exc:
        raise GraphError(f'no config directory found ({source}): {exc}') from exc


def parse_overrides(items: Sequence[str]) -> dict[str, dict[str, ParamValue]]:
    """``['controller.k_gain=[1,1,1,1,1,1]', 'sim.seed=3']`` -> ``{node: {name: value}}``.

    Values are YAML (``3`` int, ``3.0`` float, ``true``, ``[1, 2]``, text). The node is the
    text before the first dot and must be one of :data:`NODES`.
    """
    out: dict[str, dict[str, ParamValue]] = {}
    for item in items:
        target, sep, text = item.partition('=')
        node, dot, name = target.partition('.')
        if not sep or not dot or not name:
            raise GraphError(
                f'--param {item!r}: expected node.name=value, e.g. controller.controller=pid'
            )
        if node not in NODES:
            raise GraphError(f'--param {item!r}: unknown node {node!r}; known: {", ".join(NODES)}')
        try:
            value = yaml.safe_load(text) if text.strip() else ''
        except yaml.YAMLError as exc:
            raise GraphError(f'--param {item!r}: value is not YAML: {exc}') from exc
        if isinstance(value, dict) or value is None:
            value = text  # mappings (e.g. trajectory.params) stay text
        out.setdefault(node, {})[name] = value
    return out


@dataclass(frozen=True)
class GraphPlan:
    """Everything needed to start one run's graph.

    Attributes
    ----------
    nodes
        Node keys in start order (the stage, which starts the loop, last).
    parameters
        Per-node overrides on top of the node's params file.
    duration_s
        Sim (or wall, realtime) time the run lasts [s].
    clock, topology
        See :data:`CLOCKS`, :data:`TOPOLOGIES`.
    log_dir
        One ``<node>.log`` per process.
    """

    nodes: tuple[str, ...]
    parameters: Mapping[str, Mapping[str, ParamValue]]
    duration_s: float
    clock: str
    topology: str
    log_dir: Path
    stage_node: str = 'sim'
    extra_params_files: Mapping[str, tuple[Path, ...]] = field(default_factory=dict)

    @property
    def overrides_path(self) -> Path:
        """``<log_dir>/parameters.yaml``: this run's overrides of every node, one file."""
        return self.log_dir / 'parameters.yaml'

    def write_overrides(self) -> Path:
        """Write :attr:`overrides_path` (ROS params-file layout, keyed by node name)."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        doc = {
            key: {'ros__parameters': dict(self.parameters.get(key, {}))}
            for key in self.nodes
            if self.parameters.get(key)
        }
        self.overrides_path.write_text(
            "# this run's parameter overrides (on top of config/<node>.yaml)\n"
            + yaml.safe_dump(doc, sort_keys=False),
            'utf8',
        )
        return self.overrides_path

    def params_files(self, key: str) -> tuple[Path, ...]:
        """The node's params file, its extras, then the run's overrides (last wins)."""
        return (NODES[key].params_path, *self.extra_params_files.get(key, ()), self.overrides_path)

    def to_json(self) -> str:
        """The plan as JSON (read by :mod:`positioner_bringup.composed_node`)."""
        return json.dumps(
            {
                'nodes': list(self.nodes),
                'parameters': {k: dict(v) for k, v in self.parameters.items()},
                'params_files': {k: [str(p) for p in self.params_files(k)] for k in self.nodes},
                'duration_s': self.duration_s,
                'clock': self.clock,
                'stage_node': self.stage_node,
            },
            indent=1,
        )


def plan_graph(
    *,
    trajectory: Mapping[str, ParamValue],
    duration_s: float,
    bag_dir: Path,
    log_dir: Path,
    controller: str = 'asmc',
    topology: str = 'processes',
    clock: str = 'lockstep',
    stage: str = 'sim',
    seed: int = 0,
    description: str = '',
    custom_data: Mapping[str, str] | None = None,
    overrides: Mapping[str, Mapping[str, ParamValue]] | None = None,
    record: bool = True,
    rate_hz: float | None = None,
) -> GraphPlan:
    """The closed-loop graph of a run: stage + pose_estimator + controller + trajectory + recorder.

    ``overrides`` (from ``--param``) win over everything the runner sets. ``record=False``
    leaves the recorder out (whole-graph tests that observe the topics themselves).

    Driver stage: the loop runs at ``rate_hz`` (default :data:`DRIVER_RATE_HZ`; the driver's
    sample clock, the estimator's and controller's ``dt_s`` and the setpoint rate follow it),
    the watchdog is :data:`DRIVER_WATCHDOG_S`, the driver arms once the controller's commands
    have been steady for :data:`DRIVER_ARM_WHEN_STEADY_S`, and the trajectory waits for the
    closed loop
    (``wait_for_driver``): :meth:`ProcessGraph.start` returns once the driver applies the
    controller's commands.
    """
    _check_choice('topology', topology, TOPOLOGIES)
    _check_choice('clock', clock, CLOCKS)
    _check_choice('stage', stage, STAGES)
    _check_choice('controller', controller, CONTROLLERS)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise GraphError(f'duration must be a positive number of seconds, got {duration_s}')
    if stage == 'driver' and clock == 'lockstep':
        raise GraphError('the driver stage runs on its own sample clock: use --clock realtime')
    if stage != 'driver' and rate_hz is not None:
        raise GraphError('--rate sets the driver stage loop; the sim stage has sim.rate_hz')
    if topology == 'composed' and clock == 'realtime':
        # the trajectory node streams wall-clock setpoints from its own loop, which cannot
        # share the one thread with the stage's loop
        raise GraphError(
            'the composed topology runs lockstep only; use --topology processes '
            'for --clock realtime'
        )
    sim_time = clock == 'lockstep'
    params: dict[str, dict[str, ParamValue]] = {
        'recorder': {
            'output': str(bag_dir),
            'topics': list(RECORDED_TOPICS),
            'description': description,
            'custom_data': [f'{k}={v}' for k, v in (custom_data or {}).items()] or [''],
        },
        'controller': {'controller': controller},
        'pose_estimator': {},
        'trajectory': dict(trajectory),
    }
    if stage == 'sim':
        params['sim'] = {
            'clock_mode': clock,
            'seed': seed,
            'duration_s': duration_s + TAIL_S,
            'wait_for_peers_s': 120.0,
        }
    else:
        rate = DRIVER_RATE_HZ if rate_hz is None else rate_hz
        if not (math.isfinite(rate) and 1.0 <= rate <= 20000.0):
            raise GraphError(f'rate must lie in [1, 20000] Hz, got {rate}')
        params['driver'] = {
            'sim.seed': seed,
            'rate_hz': float(rate),
            'watchdog_periods': max(1, math.ceil(DRIVER_WATCHDOG_S * rate)),
            'arm_when_steady_s': DRIVER_ARM_WHEN_STEADY_S,
        }
        params['pose_estimator']['dt_s'] = 1.0 / rate
        params['controller']['dt_s'] = 1.0 / rate
        params['trajectory'].setdefault('rate_hz', float(rate))
        params['trajectory']['wait_for_driver'] = True
    for key in ('controller', 'pose_estimator', 'trajectory'):
        params[key]['use_sim_time'] = sim_time
    # wall-clock timers (topic discovery, flush) even in lockstep; the analysis uses the
    # messages' header stamps, which carry sim time
    params['recorder']['use_sim_time'] = False
    for key, values in (overrides or {}).items():
        if key not in params:
            raise GraphError(
                f'--param for {key!r}, which is not in this graph ({", ".join(params)})'
            )
        params[key].update(values)
    # the recorder first and the stage second, so the stage's topics are recorded from their
    # first sample; the lockstep sim waits for its peers, the controller (last, the commands
    # publisher) completes them
    order: tuple[str, ...] = ('recorder', stage, 'trajectory', 'pose_estimator', 'controller')
    if not record:
        del params['recorder']
        order = order[1:]
    return GraphPlan(order, params, duration_s, clock, topology, log_dir, stage_node=stage)


TAIL_S = 0.3
"""Sim time [s] run past the trajectory's end so its last samples are recorded."""

DRIVER_RATE_HZ = 500.0
"""Default loop rate of the driver stage [Hz]. Measured on this 2-core machine (driver,
pose_estimator, controller, trajectory as Python processes over DDS, docs/driver.md): at 1 kHz
the estimator -> controller chain answers 30-72 % of the driver's cycles with gaps of 25-125 ms
(CPU contention), during which the last currents hold the open-loop unstable platen: xy
steady-state max 13-73 um; at 500 Hz 82-94 % are answered, gaps 10-40 ms, ~3-6 um on a quiet
machine. ``--rate 1000`` asks for the paper's rate."""

DRIVER_WATCHDOG_S = 0.2
"""Command watchdog of the driver stage [s] (``watchdog_periods`` = this times the rate). The
chain of Python processes on 2 shared cores has command gaps up to ~0.1 s (measured); the
driver's 20-period default would land the platen mid-run. A dead controller still lands it
0.2 s after its last command."""

DRIVER_ARM_WHEN_STEADY_S = 1.0
"""Driver stage: the driver arms only once the commands have been steady this long [s]
(``arm_when_steady_s``). While the processes discover each other, the loop stalls for up to
0.34 s (measured: a controller's publish delayed 335 ms until its setpoint subscription had
matched); armed at once, such a stall tripped the 0.2 s watchdog before take-off."""


def _check_choice(what: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise GraphError(f'{what} must be one of {", ".join(choices)}, got {value!r}')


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
        if self.plan.topology == 'composed':
            self._start_composed(ready_timeout_s)
        else:
            # all but the last node start together (Python + rclpy start-up dominates); the
            # last one (controller) completes the lockstep sim's peers once the recorder
            # records the stage's sensors, so the bag has the loop from its first sample
            *first, last = self.plan.nodes
            for key in first:
                self._start_node(key)
            for key in first:
                self.processes[key].wait_for_log('ready', timeout_s=ready_timeout_s)
            if 'recorder' in self.processes:
                self.processes['recorder'].wait_for_log(
                    'recording /positioner/sensors', timeout_s=ready_timeout_s
                )
            self._start_node(last)
            self.processes[last].wait_for_log('ready', timeout_s=ready_timeout_s)
            if self.plan.stage_node == 'driver' and 'trajectory' in self.processes:
                self._wait_for_closed_loop(LOOP_CLOSED_TIMEOUT_S)
        return self

    def _wait_for_closed_loop(self, timeout_s: float) -> None:
        """Wait for the trajectory's 'loop closed' (the driver applies commands), or fail."""
        from positioner_control.trajectory_node import LOOP_CLOSED

        try:
            self.processes['trajectory'].wait_for_log(LOOP_CLOSED, timeout_s=timeout_s)
        except ProcessError as exc:
            tails = '\n'.join(
                f'--- {k}:\n{p.log_tail(5)}' for k, p in self.processes.items() if k != 'recorder'
            )
            raise GraphError(
                f'the driver applied no controller command within {timeout_s:g} s of the '
                f'controller start (DDS discovery or a node not keeping up); logs in '
                f'{self.plan.log_dir}\n{tails}'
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

    def _start_composed(self, timeout_s: float) -> None:
        self.plan.log_dir.mkdir(parents=True, exist_ok=True)
        plan_file = self.plan.log_dir / 'composed_plan.json'
        plan_file.write_text(self.plan.to_json(), 'utf8')
        proc = NodeProcess(
            'positioner_bringup',
            'composed',
            label='composed',
            command=[sys.executable, '-m', 'positioner_bringup.composed_node', str(plan_file)],
            log_dir=self.plan.log_dir,
        )
        self.processes['composed'] = proc.start()
        proc.wait_for_log('composed ready', timeout_s=timeout_s)

    # ------------------------------------------------------------------ run
    def run(self, progress: Progress | None = None) -> float:
        """Run until the stage has simulated the duration (+ tail) and exited by itself.

        Returns the wall time [s] of the running phase. Raises :class:`GraphError` if a node
        dies, or if sim time stands still for :data:`STALL_S`.
        """
        target = self.plan.duration_s + TAIL_S
        stage = self.processes.get('composed') or self.processes[self.plan.stage_node]
        t0 = time.monotonic()
        last_change, last_seen, next_report = t0, -1.0, t0
        while True:
            wall = time.monotonic()
            now_sim = self._sim_time()
            if now_sim != last_seen:
                last_seen, last_change = now_sim, wall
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
        proc = self.processes.get('composed') or self.processes.get(self.plan.stage_node)
        if proc is None:
            return None
        match = re.search(r'\(([0-9.]+) samples/s\)', proc.log_text())
        return float(match.group(1)) if match else None

    def _sim_time(self) -> float:
        if self.plan.topology == 'composed':
            return _last_progress(self.processes['composed'].log_path)
        if self._monitor is None:
            self._monitor = ClockMonitor(self.plan.clock == 'lockstep')
        return self._monitor.poll()

    def driver_transitions(self) -> list[str]:
        """Driver stage: the driver's logged state changes so far (``ARMED -> LANDING: ...``)."""
        from positioner_driver.safety import STATE_LOG

        proc = self.processes.get('driver')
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
        driver = self.processes.get('driver')
        if driver is None or not driver.is_running():
            return
        for key in ('trajectory', 'pose_estimator', 'controller'):
            if key in self.processes:
                self.processes[key].stop()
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
                    f'{key} exited ({proc.returncode}) during the run; log:\n{proc.log_tail(15)}'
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
                'composed',
                'recorder',
            )
            if k in self.processes
        ]
        for key in order:
            codes[key] = self.processes[key].stop(
                sigint_timeout_s=10.0 if key in ('recorder', 'composed') else 5.0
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
commands (measured 0.1-3 s on a loaded 2-core machine: DDS discovery, first-call start-up)."""
PROGRESS_PREFIX = 'PROGRESS t='


def _last_progress(log_path: Path) -> float:
    """The newest ``PROGRESS t=<s>`` the composed process logged (0 before the first)."""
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
