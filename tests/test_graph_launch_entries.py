"""The launch files' graph, started as ``ros2 launch`` starts it, records the whole run.

Real processes over real DDS. ``launch`` is not on PyPI, so the entries of
``positioner_bringup.launch_plan`` are started here the way the launch files have launch_ros
start them: ``ros2 run`` with ``-r __node:=<name>`` (when named) and the params files in
order, the last entry once its :class:`StartGate` opens on the others' output, the launch
ending when the entry that ends it exits. The bag must hold the loop from sample 0 and the run
must be analysable as ``positioner analyze`` does.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from positioner_bringup.experiment import analyse
from positioner_bringup.launch_plan import (
    LaunchEntry,
    StartGate,
    launch_arguments,
    launch_graph,
)
from positioner_bringup.processes import NodeProcess

pytestmark = pytest.mark.ros

LAUNCH_TIMEOUT_S = 180.0
"""Longest wall time of one launched run on a loaded machine [s]."""


def launch(entries: tuple[LaunchEntry, ...], log_dir: Path) -> dict[str, NodeProcess]:
    """Start the entries, gate the last, wait until the ending one exits; return the processes
    (still running, but for the ending one)."""
    processes: dict[str, NodeProcess] = {}

    def start(entry: LaunchEntry) -> None:
        processes[entry.name] = NodeProcess(
            entry.package,
            entry.executable,
            params_files=entry.params_files,
            node_name=entry.node_name,
            log_dir=log_dir,
            label=entry.name,
        ).start()

    gated = [(e, StartGate(e.start_after)) for e in entries if e.start_after]
    for entry in entries:
        if not entry.start_after:
            start(entry)
    (ending,) = [e.name for e in entries if e.ends_launch]
    read = {name: 0 for name in processes}
    deadline = time.monotonic() + LAUNCH_TIMEOUT_S
    while time.monotonic() < deadline:
        for entry, gate in list(gated):
            for name in gate.nodes:
                text = processes[name].log_text()
                opened = gate.feed(name, text[read[name] :])
                read[name] = len(text)
                if opened:
                    start(entry)
                    gated.remove((entry, gate))
                    break
        stage = processes.get(ending)
        if stage is not None and not stage.is_running():
            return processes
        time.sleep(0.05)
    raise AssertionError(f'{ending} did not end the launch within {LAUNCH_TIMEOUT_S:g} s')


@pytest.fixture
def stop_at_end() -> Iterator[Callable[[dict[str, NodeProcess]], dict[str, int]]]:
    started: list[dict[str, NodeProcess]] = []

    def stop(processes: dict[str, NodeProcess]) -> dict[str, int]:
        started.append(processes)
        # what launch does at its end: every process stopped, the recorder's bag closed
        return {name: proc.stop(sigint_timeout_s=10.0) for name, proc in processes.items()}

    yield stop
    for processes in started:
        for proc in processes.values():
            proc.stop()


@pytest.mark.parametrize(
    'values',
    [
        {'preset': 'z_ramp', 'clock_mode': 'lockstep', 'duration_s': '1.5'},
        {'preset': 'z_ramp', 'clock_mode': 'realtime', 'duration_s': '1.5'},
    ],
    ids=['lockstep, a process per node', 'realtime, loop host'],
)
def test_the_sim_graph_launched_records_the_loop_from_its_first_sample(
    tmp_path: Path,
    stop_at_end: Callable[[dict[str, NodeProcess]], dict[str, int]],
    values: dict[str, str],
) -> None:
    arguments = {a.name: a.default for a in launch_arguments('sim')}
    arguments.update(values, bag=str(tmp_path / 'run' / 'bag'))
    entries = launch_graph('sim', arguments)
    processes = launch(entries, tmp_path / 'run' / 'launch_logs')
    codes = stop_at_end(processes)
    assert set(codes.values()) == {0}, codes
    report, metrics = analyse(tmp_path / 'run' / 'bag', tmp_path / 'run', 'z_ramp', 'asmc')
    assert report.is_file()
    completeness = {row['topic']: row for row in metrics['bag_completeness']}
    sensors = completeness['/positioner/sensors']
    # from sample 0, none lost; at least the first second of the run
    assert (sensors['first'], sensors['gaps']) == (0, 0), sensors
    assert sensors['messages'] == sensors['last'] + 1 >= 1000, sensors
