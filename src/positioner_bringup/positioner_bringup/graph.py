"""The node graph of one run: which nodes, their parameters, started as processes or composed.

Pure planning (no rclpy at import): :func:`plan_graph` turns a run request into a
:class:`GraphPlan` (nodes, params files from ``config/``, per-node parameter overrides).
:class:`positioner_bringup.graph_run.ProcessGraph` runs a plan.

The same YAML params files (``positioner_bringup/config/<node>.yaml``) are used by both
topologies and by the launch files.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from positioner_bringup.errors import BringupError
from positioner_bringup.processes import (
    ParamValue,
    find_package_prefix,
)
from positioner_description.topics import SAMPLE_INDEXED
from positioner_runtime.affinity import AFFINITY_PARAMETER, parse_cpu_list
from positioner_runtime.scheduling import DDS_PRIORITY_PARAMETER, PRIORITY_PARAMETER

TOPOLOGIES = ('processes', 'composed')
"""``processes``: one process per node over DDS (splits across processes or hosts; slower).
``composed``: the loop host (:data:`HOSTED` in one process, one loop), the trajectory and the
recorder as their own processes."""
HOSTED = ('sim', 'driver', 'pose_estimator', 'controller')
"""The nodes the loop host (node ``loop``) builds in its process when they are in the graph."""


def default_topology(clock: str, stage: str = 'sim') -> str:
    """The topology of a run that names none: the loop host (``composed``) in real time, on
    either stage (one loop thread reads, estimates, controls and writes each sample); one
    process per node in lockstep (each sample waits for its setpoint over DDS)."""
    return 'composed' if clock == 'realtime' else 'processes'


CLOCKS = ('lockstep', 'realtime')
STAGES = ('sim', 'driver')
CONTROLLERS = ('asmc', 'pid', 'smc', 'pid_aw', 'lqg')

LOOP_TOPICS: Mapping[str, tuple[str, ...]] = {
    'sim': (
        '/positioner/sensors',
        '/positioner/state',
        '/positioner/coil_currents',
        '/positioner/controller/status',
        '/positioner/sim/true_state',
    ),
    'driver': (
        '/positioner/sensors',
        '/positioner/state',
        '/positioner/coil_currents',
        '/positioner/controller/status',
        '/positioner/driver/status',
    ),
}
"""What the loop host publishes and the recorder records, by stage: the host waits for their
subscribers before its first sample."""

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
            'positioner_bringup.recorder_node',
            'RecorderNode',
            'recorder.yaml',
        ),
        NodeSpec(
            'player',
            'positioner_bringup',
            'player',
            'positioner_bringup.player_node',
            'PlayerNode',
            'player.yaml',
        ),
        NodeSpec(
            'loop',
            'positioner_bringup',
            'loop',
            'positioner_bringup.loop_node',
            'LoopHost',
            'loop.yaml',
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
        if isinstance(value, dict) or value is None or _is_text_row(node, name, value):
            value = text  # mappings (e.g. trajectory.params) and text rows stay text
        out.setdefault(node, {})[name] = value
    return out


def _is_text_row(node: str, name: str, value: object) -> bool:
    """A text parameter given something YAML reads as a number or flag (``description=3``)."""
    from positioner_bringup.param_check import node_tables

    spec = node_tables().get(node, {}).get(name)
    return spec is not None and isinstance(spec.default, str) and not isinstance(value, str)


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
            for key in (*self.nodes, *self.hosts)
            if self.parameters.get(key)
        }
        self.overrides_path.write_text(
            "# this run's parameter overrides (on top of config/<node>.yaml)\n"
            + yaml.safe_dump(doc, sort_keys=False),
            'utf8',
        )
        return self.overrides_path

    def params_files(self, key: str) -> tuple[Path, ...]:
        """The node's params file, its extras, then the run's overrides (last wins); for the
        loop host (``loop``) its own file, then those of every node it hosts."""
        own = (NODES[key].params_path, *self.extra_params_files.get(key, ()))
        if key == 'loop':
            for hosted in self.hosted:
                own += (NODES[hosted].params_path, *self.extra_params_files.get(hosted, ()))
        return (*own, self.overrides_path)

    @property
    def hosted(self) -> tuple[str, ...]:
        """The nodes the loop host builds (composed), the stage first; () with processes."""
        if self.topology != 'composed':
            return ()
        return tuple(k for k in HOSTED if k in self.nodes)

    @property
    def hosts(self) -> tuple[str, ...]:
        """``('loop',)`` when the plan has a loop host, else ()."""
        return ('loop',) if self.hosted else ()

    @property
    def processes(self) -> tuple[str, ...]:
        """The processes to start, in order: every node not hosted, then the loop host."""
        return (*(k for k in self.nodes if k not in self.hosted), *self.hosts)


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
    cpus: str = '',
    backend: str = 'sim',
    calibration_file: str = '',
) -> GraphPlan:
    """The closed-loop graph of a run: stage + pose_estimator + controller + trajectory + recorder.

    ``overrides`` (from ``--param``) win over everything the runner sets. ``record=False``
    leaves the recorder out (whole-graph tests that observe the topics themselves). ``cpus``
    (a CPU list, ``--cpus``) becomes the ``cpu_affinity`` of the loop: the stage,
    pose_estimator and controller (the trajectory and recorder stay unpinned).

    Driver stage: the loop runs at ``rate_hz`` (default :data:`DRIVER_RATE_HZ`; the driver's
    sample clock, the estimator's and controller's ``dt_s`` and the setpoint rate follow it),
    the watchdog is :data:`DRIVER_WATCHDOG_S`, the driver arms once the controller's commands
    have been steady for :data:`DRIVER_ARM_WHEN_STEADY_S`, and the trajectory waits for the
    closed loop
    (``wait_for_driver``): :meth:`ProcessGraph.start` returns once the driver applies the
    controller's commands. ``backend`` and ``calibration_file`` are the driver's; it
    configures and activates itself (``autostart``) on the ``sim`` backend only: a real stage
    is armed by the operator (docs/driver.md).
    """
    _check_choice('topology', topology, TOPOLOGIES)
    _check_choice('clock', clock, CLOCKS)
    _check_choice('stage', stage, STAGES)
    _check_choice('controller', controller, CONTROLLERS)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise GraphError(f'duration must be a positive number of seconds, got {duration_s}')
    if stage == 'driver' and clock == 'lockstep':
        raise GraphError('the driver stage runs on its own sample clock: use --clock realtime')
    if stage != 'driver' and (backend != 'sim' or calibration_file):
        raise GraphError('backend and calibration_file apply to the driver stage only')
    if stage == 'driver' and backend != 'sim' and not calibration_file:
        raise GraphError(f'backend {backend!r} needs a calibration_file')
    if stage != 'driver' and rate_hz is not None:
        raise GraphError('--rate sets the driver stage loop; the sim stage has sim.rate_hz')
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
        if record and topology == 'processes':
            # the first sample waits for the recorder's subscriptions: the bag holds them all
            params['sim']['wait_for_recorder'] = [spec.name for spec in SAMPLE_INDEXED]
    else:
        rate = DRIVER_RATE_HZ if rate_hz is None else rate_hz
        if not (math.isfinite(rate) and 1.0 <= rate <= 20000.0):
            raise GraphError(f'rate must lie in [1, 20000] Hz, got {rate}')
        params['driver'] = {
            'sim.seed': seed,
            'rate_hz': float(rate),
            'watchdog_periods': max(1, math.ceil(DRIVER_WATCHDOG_S * rate)),
            'arm_when_steady_s': DRIVER_ARM_WHEN_STEADY_S,
            'backend': backend,
            'calibration_file': calibration_file,
            # the sim backend arms itself; a real stage waits for the operator's activate
            'autostart': backend == 'sim',
        }
        params['pose_estimator']['dt_s'] = 1.0 / rate
        params['controller']['dt_s'] = 1.0 / rate
        params['controller']['wait_for_driver_armed'] = True  # bumpless take-off
        params['trajectory'].setdefault('rate_hz', float(rate))
        params['trajectory']['wait_for_driver'] = True
    for key in ('controller', 'pose_estimator', 'trajectory'):
        params[key]['use_sim_time'] = sim_time
    if clock == 'realtime':
        for key in (stage, 'pose_estimator', 'controller'):
            params[key][PRIORITY_PARAMETER] = LOOP_PRIORITY
            params[key][DDS_PRIORITY_PARAMETER] = LOOP_PRIORITY
    if cpus:
        _check_cpus(cpus)
        for key in (stage, 'pose_estimator', 'controller'):
            params[key][AFFINITY_PARAMETER] = cpus
    # wall-clock timers (topic discovery, flush) even in lockstep; the analysis uses the
    # messages' header stamps, which carry sim time
    params['recorder']['use_sim_time'] = False
    if topology == 'composed':
        params['loop'] = {
            'stage': stage,
            # every loop topic is recorded from its first sample
            'wait_for_topics': list(LOOP_TOPICS[stage]) if record else [''],
        }
    for key, values in (overrides or {}).items():
        if key not in params:
            raise GraphError(
                f'--param for {key!r}, which is not in this graph ({", ".join(params)})'
            )
        params[key].update(values)
    sim_params = params.get('sim', {})
    if sim_params.get('spin_wait') is True and PRIORITY_PARAMETER not in (overrides or {}).get(
        'sim', {}
    ):
        sim_params.pop(PRIORITY_PARAMETER, None)  # a spinning loop keeps normal scheduling
    # what the loop waits for: the recorder's readers matched each publisher of these topics
    # (one each: the stage's process or the loop host), announced on /positioner/recorder/ready
    waited = params.get('sim', {}).get('wait_for_recorder') or params.get('loop', {}).get(
        'wait_for_topics'
    )
    if 'recorder' in params and isinstance(waited, list) and any(waited):
        params['recorder'].setdefault(
            'expect_publishers', [f'{topic}=1' for topic in waited if topic]
        )
    _check_parameters(params)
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
"""Default loop rate of the driver stage [Hz]. With the driver, pose_estimator, controller and
trajectory as Python processes over DDS on a machine with few cores, the estimator ->
controller chain leaves many 1 kHz cycles unanswered (CPU contention), and during the gaps the
last currents hold the open-loop unstable platen; at 500 Hz it keeps up (docs/driver.md has
the measurements). ``--rate 1000`` asks for the paper's rate."""

DRIVER_WATCHDOG_S = 0.2
"""Command watchdog of the driver stage [s] (``watchdog_periods`` = this times the rate). The
chain of Python processes leaves gaps between commands longer than the driver's 20-period
default (docs/driver.md), which would land the platen mid-run. A dead controller still lands it
0.2 s after its last command."""

LOOP_PRIORITY = 50
"""Real time: SCHED_FIFO priority of the loop threads and Fast DDS threads of the stage,
pose_estimator and controller (``realtime_priority``, ``dds_priority``), as ros2_control's
controller manager runs its loop (priority 50). At normal priority on a busy machine the loop
stalled for longer than the driver's watchdog (every runnable process shares the CPUs); at 50
each sample preempts them. Refused by the OS (no rtprio limit) = a warning per node and normal
scheduling; ``--param driver.realtime_priority=0`` (etc.) turns it off. Lockstep runs keep
normal scheduling."""

DRIVER_ARM_WHEN_STEADY_S = 1.0
"""Driver stage: the driver arms only once the commands have been steady this long [s]
(``arm_when_steady_s``). While the processes discover each other, the loop can stall for longer
than the watchdog (a controller's publish held up until its setpoint subscription had matched,
docs/driver.md); armed at once, such a stall tripped the 0.2 s watchdog before take-off."""


def _check_choice(what: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise GraphError(f'{what} must be one of {", ".join(choices)}, got {value!r}')


def _check_cpus(cpus: str) -> None:
    """``--cpus``: a CPU list of CPUs this process may use (``os.sched_getaffinity``)."""
    try:
        wanted = parse_cpu_list(cpus)
    except ValueError as error:
        raise GraphError(f'--cpus: {error}') from error
    allowed = os.sched_getaffinity(0)
    refused = sorted(wanted - allowed)
    if refused:
        raise GraphError(
            f'--cpus {cpus}: CPU {", ".join(map(str, refused))} is not available to this '
            f'process; available: {", ".join(map(str, sorted(allowed)))}'
        )


def _check_parameters(params: dict[str, dict[str, ParamValue]]) -> None:
    """Every node's values as declared (ints as floats), and the files they name, or refuse.

    One :class:`GraphError` line naming ``--param``, the node, the parameter and the fix
    (:mod:`positioner_bringup.param_check`).
    """
    from positioner_bringup.param_check import (
        ParameterCheckError,
        check_files,
        check_node_parameters,
    )

    try:
        for key in params:
            params[key] = check_node_parameters(key, params[key])
        check_files(params)
    except ParameterCheckError as error:
        raise GraphError(f'--param {error}') from error
