"""The launch files start the runner's plan: the same nodes, parameters and order.

``launch`` and ``launch_ros`` are not on PyPI: the launch files are executed here against a
minimal stand-in of that third-party API (it records the actions it is given).
"""

from __future__ import annotations

import importlib.util
import sys
import types
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest
import yaml

from positioner_bringup.errors import BringupError
from positioner_bringup.experiment import ExperimentRequest, prepare
from positioner_bringup.graph import (
    DRIVER_ARM_WHEN_STEADY_S,
    DRIVER_RATE_HZ,
    NODES,
    parse_overrides,
)
from positioner_bringup.launch_plan import (
    LaunchEntry,
    LogCondition,
    StartGate,
    launch_arguments,
    launch_graph,
)
from positioner_description.topics import matched_log_line
from positioner_driver.calibration import default_calibration_path

LAUNCH_DIR = Path(__file__).resolve().parents[1] / 'launch'
LAB_CALIBRATION = str(default_calibration_path('calibration_lab_example.yaml'))
OVERRIDES = 'controller.k_gain=[20,20,20,20,20,20];trajectory.start_delay_s=0.5'

CASES = {
    'sim lockstep': ('sim', {'preset': 'y_sine', 'clock_mode': 'lockstep'}, 'y_sine', {}),
    'sim realtime (loop host)': (
        'sim',
        {'clock_mode': 'realtime', 'controller': 'pid', 'seed': '3', 'duration_s': '2.5'},
        'z_ramp',
        {
            'controller': 'pid',
            'clock': 'realtime',
            'topology': 'composed',
            'seed': 3,
            'duration_s': 2.5,
        },
    ),
    'sim realtime, processes': (
        'sim',
        {'clock_mode': 'realtime', 'topology': 'processes'},
        'z_ramp',
        {'clock': 'realtime'},
    ),
    'sim profile, overrides, no recorder': (
        'sim',
        {'preset': 'hold', 'duration_s': '1', 'param': 'sim.seed=4', 'record': 'false'},
        'hold',
        {'duration_s': 1.0, 'param': ['sim.seed=4'], 'record': False},
    ),
    'driver sim backend (default: the loop host)': (
        'driver',
        {},
        'z_ramp',
        {'stage': 'driver', 'clock': 'realtime', 'topology': 'composed'},
    ),
    'driver processes, 1 kHz, pinned, overrides': (
        'driver',
        {'topology': 'processes', 'rate_hz': '1000', 'cpus': '0', 'param': OVERRIDES},
        'z_ramp',
        {
            'stage': 'driver',
            'clock': 'realtime',
            'rate_hz': 1000.0,
            'cpus': '0',
            'param': OVERRIDES.split(';'),
        },
    ),
    'driver nidaqmx (default: the loop host)': (
        'driver',
        {'preset': 'spiral', 'backend': 'nidaqmx', 'calibration_file': LAB_CALIBRATION},
        'spiral',
        {
            'stage': 'driver',
            'clock': 'realtime',
            'topology': 'composed',
            'backend': 'nidaqmx',
            'calibration_file': LAB_CALIBRATION,
        },
    ),
    'driver nidaqmx, processes': (
        'driver',
        {'topology': 'processes', 'backend': 'nidaqmx', 'calibration_file': LAB_CALIBRATION},
        'z_ramp',
        {
            'stage': 'driver',
            'clock': 'realtime',
            'backend': 'nidaqmx',
            'calibration_file': LAB_CALIBRATION,
        },
    ),
}
"""Per case: the launch file's stage and arguments; ``positioner run NAME`` and its options."""


def merged_parameters(node: str, files: tuple[Path, ...]) -> dict[str, Any]:
    """The node's parameters after its params files in order (the last wins), as rcl merges."""
    merged: dict[str, Any] = {}
    for path in files:
        doc = yaml.safe_load(path.read_text('utf8')) or {}
        merged.update(doc.get(node, {}).get('ros__parameters', {}))
    return merged


def process_rows(
    name: str, package: str, executable: str, nodes: tuple[str, ...], files: tuple[Path, ...]
) -> tuple[str, str, str, dict[str, dict[str, Any]]]:
    """One process: what runs, and the merged parameters of every node it holds."""
    return name, package, executable, {node: merged_parameters(node, files) for node in nodes}


def launch_values(stage: str, values: Mapping[str, str], bag: Path) -> dict[str, str]:
    """Every declared argument's value, as ``ros2 launch`` hands them over."""
    defaults = {a.name: a.default for a in launch_arguments(stage)}
    return {**defaults, **values, 'bag': str(bag)}


@pytest.mark.parametrize(('stage', 'values', 'name', 'options'), CASES.values(), ids=CASES.keys())
def test_the_launch_entries_are_the_runners_plan_for_the_same_choices(
    tmp_path: Path, stage: str, values: dict[str, str], name: str, options: dict[str, Any]
) -> None:
    run_dir = tmp_path / 'run'
    options = dict(options)
    overrides = parse_overrides(options.pop('param', []))
    request = ExperimentRequest(name, overrides=overrides, run_dir=run_dir, **options)
    plan, _, _ = prepare(request)
    plan.write_overrides()
    runner = [
        process_rows(
            key,
            NODES[key].package,
            NODES[key].executable,
            (key, *plan.hosted) if key in plan.hosts else (key,),
            plan.params_files(key),
        )
        for key in plan.processes
    ]
    entries = launch_graph(stage, launch_values(stage, values, run_dir / 'bag'))
    launched = [
        process_rows(e.name, e.package, e.executable, e.nodes, e.params_files) for e in entries
    ]
    assert launched == runner


@pytest.mark.parametrize('topology', ['composed', 'processes'])
@pytest.mark.parametrize(
    ('backend', 'calibration', 'autostart'),
    [('sim', '', True), ('nidaqmx', LAB_CALIBRATION, False)],
)
def test_the_driver_arms_by_itself_on_the_sim_backend_only_and_once_commands_are_steady(
    tmp_path: Path, topology: str, backend: str, calibration: str, autostart: bool
) -> None:
    values = {'topology': topology, 'backend': backend, 'calibration_file': calibration}
    entries = launch_graph('driver', launch_values('driver', values, tmp_path / 'bag'))
    (holder,) = [e for e in entries if 'driver' in e.nodes]
    # set in the run's overrides (the last params file), whatever driver.yaml's defaults are
    overrides = yaml.safe_load(holder.params_files[-1].read_text('utf8'))
    driver = overrides['driver']['ros__parameters']
    assert driver['autostart'] is autostart
    assert driver['arm_when_steady_s'] == DRIVER_ARM_WHEN_STEADY_S
    assert driver['rate_hz'] == DRIVER_RATE_HZ
    assert driver['backend'] == backend
    assert overrides['trajectory']['ros__parameters']['wait_for_driver'] is True


@pytest.mark.parametrize('stage', ['sim', 'driver'])
def test_with_a_process_per_node_the_controller_starts_last_once_the_sensors_are_recorded(
    tmp_path: Path, stage: str
) -> None:
    values = {'topology': 'processes'}
    entries = launch_graph(stage, launch_values(stage, values, tmp_path / 'bag'))
    assert [e.name for e in entries] == [
        'recorder',
        stage,
        'trajectory',
        'pose_estimator',
        'controller',
    ]
    assert all(e.nodes == (e.name,) and e.node_name == e.name for e in entries)
    assert all(not e.start_after for e in entries[:-1])
    assert set(entries[-1].start_after) == {
        *(LogCondition(e.name, text='ready') for e in entries[:-1]),
        LogCondition('recorder', topic='/positioner/sensors', kind='publisher'),
    }
    assert [e.name for e in entries if e.ends_launch] == (['sim'] if stage == 'sim' else [])


@pytest.mark.parametrize('stage', ['sim', 'driver'])
def test_the_loop_host_starts_last_once_the_recorder_and_trajectory_are_ready(
    tmp_path: Path, stage: str
) -> None:
    values = {'topology': 'composed', 'clock_mode': 'realtime'}
    entries = launch_graph(stage, launch_values(stage, values, tmp_path / 'bag'))
    assert [e.name for e in entries] == ['recorder', 'trajectory', 'loop']
    host = entries[-1]
    assert host.nodes == ('loop', stage, 'pose_estimator', 'controller')
    assert host.node_name is None  # a name remap would rename every node it holds
    assert set(host.start_after) == {
        LogCondition('recorder', text='ready'),
        LogCondition('trajectory', text='ready'),
    }
    assert [e.name for e in entries if e.ends_launch] == (['loop'] if stage == 'sim' else [])


def test_the_start_gate_opens_once_when_the_last_condition_is_met() -> None:
    gate = StartGate(
        (
            LogCondition('sim', text='ready'),
            LogCondition('recorder', topic='/positioner/sensors', kind='publisher'),
        )
    )
    match = matched_log_line('/positioner/sensors', 'publisher', 1)
    assert not gate.feed('sim', '[INFO] [sim]: rea')
    assert not gate.feed('sim', 'dy: sim lockstep\n')
    assert not gate.feed('recorder', matched_log_line('/positioner/sensors', 'publisher', 0))
    assert not gate.feed('controller', match)  # not watched
    assert not gate.feed('recorder', '\n' + match[:12])
    assert gate.feed('recorder', match[12:] + '\n')
    assert not gate.feed('recorder', match)


@pytest.mark.parametrize(
    ('stage', 'values', 'message'),
    [
        ('sim', {'record': 'maybe'}, 'record:=maybe: expected true or false'),
        ('sim', {'duration_s': 'long'}, 'duration_s:=long: not a number'),
        ('sim', {'seed': '1.5'}, 'seed:=1.5: not an integer'),
        ('sim', {'clock_mode': 'fast'}, 'clock must be one of'),
        ('sim', {'preset': 'nowhere'}, 'unknown experiment or profile'),
        ('driver', {'backend': 'nidaqmx'}, "backend 'nidaqmx' needs a calibration_file"),
        ('driver', {'rate_hz': '0.5'}, 'rate must lie in'),
        ('driver', {'param': 'stage.mass=1'}, "unknown node 'stage'"),
    ],
)
def test_a_bad_launch_argument_is_refused_in_one_line(
    tmp_path: Path, stage: str, values: dict[str, str], message: str
) -> None:
    with pytest.raises(BringupError, match=message) as error:
        launch_graph(stage, launch_values(stage, values, tmp_path / 'bag'))
    assert '\n' not in str(error.value)


# ---------------------------------------------------------------- the launch files themselves
class _Action:
    """A stand-in launch action: keeps what it was constructed with."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs


def fake_launch_api() -> dict[str, types.ModuleType]:
    """``launch`` / ``launch_ros`` modules with just the names the launch files use."""
    modules = {
        name: types.ModuleType(name)
        for name in ('launch', 'launch.actions', 'launch.event_handlers', 'launch_ros')
    }
    modules['launch_ros.actions'] = types.ModuleType('launch_ros.actions')
    for module, names in (
        ('launch', ('LaunchDescription',)),
        ('launch.actions', ('DeclareLaunchArgument', 'OpaqueFunction', 'RegisterEventHandler')),
        ('launch.actions', ('Shutdown',)),
        ('launch.event_handlers', ('OnProcessIO',)),
        ('launch_ros.actions', ('Node',)),
    ):
        for name in names:
            setattr(modules[module], name, type(name, (_Action,), {}))
    return modules


def load_launch_file(path: Path) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def by_type(actions: list[Any], name: str) -> list[Any]:
    return [a for a in actions if type(a).__name__ == name]


class IoEvent:
    def __init__(self, text: str) -> None:
        self.text = text.encode()


@pytest.mark.parametrize(
    ('launch_file', 'stage', 'values'),
    [
        ('sim_graph.launch.py', 'sim', {'preset': 'y_sine'}),
        ('sim_graph.launch.py', 'sim', {'clock_mode': 'realtime', 'cpus': '0'}),
        ('sim_graph.launch.py', 'sim', {'clock_mode': 'realtime', 'topology': 'processes'}),
        ('driver_graph.launch.py', 'driver', {'rate_hz': '1000'}),
        ('driver_graph.launch.py', 'driver', {'topology': 'processes'}),
        (
            'driver_graph.launch.py',
            'driver',
            {'backend': 'nidaqmx', 'calibration_file': LAB_CALIBRATION},
        ),
    ],
)
def test_each_launch_file_starts_the_plans_entries_as_nodes_in_its_order(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    launch_file: str,
    stage: str,
    values: dict[str, str],
) -> None:
    for name, module in fake_launch_api().items():
        monkeypatch.setitem(sys.modules, name, module)
    description = load_launch_file(LAUNCH_DIR / launch_file).generate_launch_description()
    (entities,) = description.args
    declared = {
        a.args[0]: a.kwargs['default_value'] for a in by_type(entities, 'DeclareLaunchArgument')
    }
    assert declared == {a.name: a.default for a in launch_arguments(stage)}
    (opaque,) = by_type(entities, 'OpaqueFunction')
    context = types.SimpleNamespace(
        launch_configurations=launch_values(stage, values, tmp_path / 'bag')
    )
    actions = opaque.kwargs['function'](context, *opaque.kwargs['args'])
    entries = launch_graph(stage, context.launch_configurations)

    def node_kwargs(entry: LaunchEntry) -> dict[str, Any]:
        named = {} if entry.node_name is None else {'name': entry.node_name}
        return {
            'package': entry.package,
            'executable': entry.executable,
            **named,
            'output': 'screen',
            'parameters': [str(p) for p in entry.params_files],
            'remappings': list(entry.remappings),
        }

    def without_exit(node: Any) -> dict[str, Any]:
        return {k: v for k, v in node.kwargs.items() if k != 'on_exit'}

    started = by_type(actions, 'Node')
    handlers = by_type(actions, 'RegisterEventHandler')
    assert actions == [*handlers, *started]  # handlers registered before any node runs
    at_once = [e for e in entries if not e.start_after]
    assert [without_exit(n) for n in started] == [node_kwargs(e) for e in at_once]
    ending = [e.name for e, n in zip(at_once, started, strict=True) if 'on_exit' in n.kwargs]
    assert ending == [e.name for e in at_once if e.ends_launch]
    assert all(
        [type(a).__name__ for a in n.kwargs['on_exit']] == ['Shutdown']
        for n in started
        if 'on_exit' in n.kwargs
    )
    # the last entry is started by the handlers, once the output meets every condition
    (last,) = [e for e in entries if e.start_after]
    names = {id(n): e.name for e, n in zip(at_once, started, strict=True)}
    watchers: dict[str, Callable[[IoEvent], Any]] = {}
    for handler in handlers:
        (on_io,) = handler.args
        assert on_io.kwargs['on_stdout'] is not None
        watchers[names[id(on_io.kwargs['target_action'])]] = on_io.kwargs['on_stderr']
    assert set(watchers) == {c.node for c in last.start_after}
    events = [(name, f'[INFO] [{name}]: {name} ready\n') for name in watchers]
    if any(c.topic for c in last.start_after):
        events.append(('recorder', matched_log_line('/positioner/sensors', 'publisher', 1)))
    answers = [watchers[name](IoEvent(text)) for name, text in events]
    assert answers[:-1] == [None] * (len(events) - 1)
    (action,) = answers[-1]
    assert without_exit(action) == node_kwargs(last)
    assert ('on_exit' in action.kwargs) is last.ends_launch
    assert all(watchers[name](IoEvent(text)) is None for name, text in events)  # once


# ---------------------------------------------------------------- the docs' launch commands
REPO = Path(__file__).resolve().parents[3]
LAUNCH_FILES = {'sim_graph.launch.py': 'sim', 'driver_graph.launch.py': 'driver'}


def documented_launches() -> list[tuple[str, str, str]]:
    """``(document, launch file, command)`` of every ``ros2 launch positioner_bringup`` line
    in README.md, docs/driver.md and the launch files' own docs (continuations joined)."""
    found = []
    launch_docs = [f'src/positioner_bringup/launch/{name}' for name in LAUNCH_FILES]
    for doc in ('README.md', 'docs/driver.md', *launch_docs):
        text = (REPO / doc).read_text('utf8').replace('\\\n', ' ')
        for line in text.splitlines():
            words = line.split()
            if words[:3] == ['ros2', 'launch', 'positioner_bringup']:
                found.append((doc, words[3], line))
    return found


def test_the_docs_show_both_launch_files() -> None:
    assert {name for _, name, _ in documented_launches()} == set(LAUNCH_FILES)


@pytest.mark.parametrize(('doc', 'launch_file', 'line'), documented_launches())
def test_a_documented_launch_command_names_only_the_arguments_its_file_declares(
    doc: str, launch_file: str, line: str
) -> None:
    declared = {a.name for a in launch_arguments(LAUNCH_FILES[launch_file])}
    named = {word.strip('[]').split(':=')[0] for word in line.split() if ':=' in word}
    assert named, line
    assert named <= declared, f'{doc}: {sorted(named - declared)} not declared'
