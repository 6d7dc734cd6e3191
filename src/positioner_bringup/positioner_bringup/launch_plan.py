"""What the launch files start: the runner's plan as a list of nodes (pure, no launch, no rclpy).

``ros2 launch positioner_bringup sim_graph.launch.py`` and ``driver_graph.launch.py`` declare
:func:`launch_arguments`, hand their values to :func:`launch_graph` and start each returned
:class:`LaunchEntry` as a launch_ros ``Node`` (:mod:`positioner_bringup.launch_description`).
:func:`launch_graph` turns the arguments into the :class:`ExperimentRequest` that ``positioner
run`` builds from its options and plans it with the runner's own
:func:`~positioner_bringup.experiment.plan_run`, so every node, parameter and start condition
is the runner's: the same params files (``config/<node>.yaml``, then the run's overrides in
``<bag>/../logs/parameters.yaml``), the driver arming once the commands are steady, the
trajectory starting once the driver applies commands (``wait_for_driver``), the rate.

Start order (:func:`launch_entries`), as :class:`~positioner_bringup.graph_run.ProcessGraph`
starts a plan's processes: every process but the last starts at once; the last starts once
each of the others has logged ``ready``. With one process per node the last is the
controller, whose commands complete the lockstep sim's peers: it also waits until the
recorder has matched the stage's sensors. The sim itself starts its first sample only once
the recorder announces (latched ``/positioner/recorder/ready``) that its readers matched every
publisher of every loop topic, so the bag holds the loop from its first sample. The loop host
(``composed``) is the last process and waits for that announcement itself. The
process holding the sim stage ends the launch when it has run the duration.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from positioner_bringup.experiment import ExperimentRequest, plan_run
from positioner_bringup.graph import (
    CONTROLLERS,
    DRIVER_RATE_HZ,
    NODES,
    STAGES,
    TOPOLOGIES,
    GraphError,
    GraphPlan,
    default_topology,
    parse_overrides,
)
from positioner_description.topics import matched_counts

READY_LOG = 'ready'
"""What every node logs once it is up (the runner waits for the same text)."""

SENSORS_TOPIC = '/positioner/sensors'
"""The stage's topic the recorder must have matched before the loop closes."""

PARAM_SEPARATOR = ';'
"""Separates the overrides of the ``param`` launch argument."""


class LaunchArgumentError(GraphError):
    """A launch argument's value cannot be used (one line naming the argument)."""


@dataclass(frozen=True)
class LaunchArgument:
    """One ``DeclareLaunchArgument``: name, default text and help."""

    name: str
    default: str
    description: str


_COMMON: tuple[LaunchArgument, ...] = (
    LaunchArgument(
        'preset',
        'z_ramp',
        'paper experiment (z_ramp | y_sine | spiral) or trajectory profile (hold, step, ramp, '
        'sine, spiral, ...), as positioner run EXPERIMENT_OR_PROFILE',
    ),
    LaunchArgument('controller', 'asmc', ' | '.join(CONTROLLERS)),
    LaunchArgument(
        'topology',
        '',
        f'{" | ".join(TOPOLOGIES)}: composed = the loop host (stage, pose_estimator, controller '
        "in one process) + trajectory + recorder; processes = one process per node; '' = "
        'composed in realtime, else processes (positioner run --topology)',
    ),
    LaunchArgument(
        'duration_s',
        '',
        "run length [s]; '' = the trajectory's duration (positioner run --duration)",
    ),
    LaunchArgument('seed', '0', 'simulator seed (the sim stage, the sim backend) [1]'),
    LaunchArgument(
        'cpus',
        '',
        "CPU list for the stage, pose_estimator and controller (cpu_affinity), e.g. '3'; "
        "'' = unpinned (positioner run --cpus)",
    ),
    LaunchArgument(
        'param',
        '',
        f"parameter overrides node.name=value (YAML value), separated by '{PARAM_SEPARATOR}' "
        "(positioner run --param), e.g. 'controller.k_gain=[20,20,20,20,20,20]'",
    ),
    LaunchArgument('record', 'true', 'run the recorder: true | false'),
    LaunchArgument(
        'bag', 'bag', 'bag directory (must not exist); the overrides go to <bag>/../logs/'
    ),
)

_STAGE_ARGUMENTS: Mapping[str, tuple[LaunchArgument, ...]] = {
    'sim': (
        LaunchArgument(
            'clock_mode',
            'lockstep',
            'lockstep (sim time, /clock) | realtime (positioner run --clock)',
        ),
    ),
    'driver': (
        LaunchArgument('backend', 'sim', 'DAQ backend: sim | nidaqmx'),
        LaunchArgument(
            'calibration_file',
            '',
            "calibration YAML [path]; '' = the sim backend's shipped one (nidaqmx needs one)",
        ),
        LaunchArgument(
            'rate_hz',
            '',
            f"loop rate [Hz]; '' = {DRIVER_RATE_HZ:g} (positioner run --rate)",
        ),
    ),
}


def launch_arguments(stage: str) -> tuple[LaunchArgument, ...]:
    """The arguments of the ``stage``'s launch file (``sim`` or ``driver``)."""
    _check_stage(stage)
    return (*_COMMON, *_STAGE_ARGUMENTS[stage])


@dataclass(frozen=True)
class LogCondition:
    """Met once ``node``'s output holds ``text``, or (with ``topic``) once its newest
    ``matched <topic>: N <kind>(s)`` line says N >= ``at_least``."""

    node: str
    text: str = ''
    topic: str = ''
    kind: str = 'publisher'
    at_least: int = 1

    def met(self, output: str) -> bool:
        """Whether ``output`` (everything the node wrote so far) meets the condition."""
        if not self.topic:
            return self.text in output
        counts = matched_counts(output, self.topic, self.kind)
        return bool(counts) and counts[-1] >= self.at_least


@dataclass(frozen=True)
class LaunchEntry:
    """One process a launch file starts (``ros2 run package executable``), labelled ``name``.

    ``nodes``: the nodes it holds (the loop host holds several; the others one, named
    ``node_name``, None for the loop host: a name remap would rename every node of the
    process). ``params_files`` in order (the last wins); ``start_after``: started once every
    condition is met (none: at once); ``ends_launch``: the launch ends when it exits.
    """

    name: str
    package: str
    executable: str
    node_name: str | None
    nodes: tuple[str, ...]
    params_files: tuple[Path, ...]
    remappings: tuple[tuple[str, str], ...] = ()
    start_after: tuple[LogCondition, ...] = ()
    ends_launch: bool = False


class StartGate:
    """Collects the output of the nodes an entry waits for; opens once, when all are met."""

    def __init__(self, conditions: tuple[LogCondition, ...]) -> None:
        self.conditions = conditions
        self.opened = False
        self._output: dict[str, str] = {c.node: '' for c in conditions}

    @property
    def nodes(self) -> tuple[str, ...]:
        """The nodes whose output is watched, each once."""
        return tuple(self._output)

    def feed(self, node: str, text: str) -> bool:
        """Add ``node``'s ``text``; True exactly once: when the last condition is met."""
        if self.opened or node not in self._output:
            return False
        self._output[node] += text
        if all(c.met(self._output[c.node]) for c in self.conditions):
            self.opened = True
            self._output.clear()
        return self.opened


def launch_entries(plan: GraphPlan) -> tuple[LaunchEntry, ...]:
    """The plan's processes in start order, as :class:`ProcessGraph` starts them."""
    *first, last = plan.processes
    waits = tuple(LogCondition(key, text=READY_LOG) for key in first)
    if 'recorder' in first and not plan.hosted:  # the loop host waits for the recorder itself
        waits += (LogCondition('recorder', topic=SENSORS_TOPIC, kind='publisher'),)
    # the sim stops itself after its duration_s; the driver runs until stopped
    ending = plan.hosts[0] if plan.stage_node in plan.hosted else plan.stage_node
    return tuple(
        LaunchEntry(
            name=key,
            package=NODES[key].package,
            executable=NODES[key].executable,
            node_name=None if key in plan.hosts else key,
            nodes=(key, *plan.hosted) if key in plan.hosts else (key,),
            params_files=plan.params_files(key),
            start_after=waits if key == last else (),
            ends_launch=key == ending and plan.stage_node == 'sim',
        )
        for key in plan.processes
    )


def request_from_arguments(stage: str, values: Mapping[str, str]) -> ExperimentRequest:
    """The :class:`ExperimentRequest` ``positioner run`` builds for the same choices."""
    _check_stage(stage)
    known = {a.name: a.default for a in launch_arguments(stage)}
    args = {name: str(values.get(name, default)).strip() for name, default in known.items()}
    items = [item for item in args['param'].split(PARAM_SEPARATOR) if item.strip()]
    clock = args['clock_mode'] if stage == 'sim' else 'realtime'
    return ExperimentRequest(
        name=args['preset'],
        controller=args['controller'],
        topology=args['topology'] or default_topology(clock, stage),
        clock=clock,
        stage=stage,
        duration_s=_optional_float('duration_s', args['duration_s']),
        rate_hz=_optional_float('rate_hz', args.get('rate_hz', '')),
        seed=_integer('seed', args['seed']),
        cpus=args['cpus'],
        backend=args.get('backend', 'sim'),
        calibration_file=args.get('calibration_file', ''),
        record=_flag('record', args['record']),
        overrides=parse_overrides(items),
    )


def launch_graph(stage: str, values: Mapping[str, str]) -> tuple[LaunchEntry, ...]:
    """Plan the launch file's graph from its argument values, write the overrides file.

    Returns the nodes to start (:func:`launch_entries`). Raises :class:`GraphError` (one
    line) for anything ``positioner run`` would refuse.
    """
    request = request_from_arguments(stage, values)
    bag = Path(str(values.get('bag', 'bag')))
    plan = plan_run(request, bag, bag.parent / 'logs')
    plan.write_overrides()
    return launch_entries(plan)


def _check_stage(stage: str) -> None:
    if stage not in STAGES:
        raise LaunchArgumentError(f'stage must be one of {", ".join(STAGES)}, got {stage!r}')


def _optional_float(name: str, text: str) -> float | None:
    if not text:
        return None
    try:
        return float(text)
    except ValueError as exc:
        raise LaunchArgumentError(f'{name}:={text}: not a number') from exc


def _integer(name: str, text: str) -> int:
    try:
        return int(text)
    except ValueError as exc:
        raise LaunchArgumentError(f'{name}:={text}: not an integer') from exc


def _flag(name: str, text: str) -> bool:
    lowered = text.lower()
    if lowered not in ('true', 'false'):
        raise LaunchArgumentError(f'{name}:={text}: expected true or false')
    return lowered == 'true'
