"""The ``positioner`` CLI rejects bad input with one clear line and a non-zero exit."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest

from positioner_bringup.cli import BROKEN_PIPE_STATUS
from tests.graph_helpers import REPO, artifact_dir, positioner

GOLDEN = REPO / 'tests' / 'golden' / 'y_sine_1s'
READY_TIMEOUT_S = 60.0
"""The runner's longest wait for a node's 'ready' (ProcessGraph.start)."""

pytestmark = pytest.mark.ros


def _one_line_error(result: object, *needles: str) -> None:
    code, err = result.returncode, result.stderr  # type: ignore[attr-defined]
    assert code != 0
    lines = [line for line in err.strip().splitlines() if 'error' in line]
    assert len(lines) == 1, err
    assert 'Traceback' not in err, err
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.mark.parametrize(
    ('args', 'needles'),
    [
        (['run', 'no_such_experiment'], ['unknown experiment or profile', 'z_ramp']),
        (
            [
                'run',
                'step',
                '--param',
                'trajectory.param.axis=z',
                '--param',
                'trajectory.param.distance_m=0.01',
            ],
            ['travel'],
        ),
        (['run', 'z_ramp', '--controller', 'lqr'], ['invalid choice']),
        (['run', 'z_ramp', '--duration', '-3'], ['positive']),
        (['run', 'z_ramp', '--param', 'nonode.x=1'], ['unknown node']),
        (['run', 'z_ramp', '--stage', 'driver', '--clock', 'lockstep'], ['realtime']),
        (['run', 'hold'], ['--duration']),
        (['run', 'z_ramp', '--clock', 'realtime', '--param', 'loop.stage=moon'], ['loop.stage']),
        (['run', 'z_ramp', '--topology', 'processes', '--param', 'loop.stage=sim'], ['loop']),
        (['run', 'z_ramp', '--cpus', '1-x'], ['--cpus', "cpu_affinity '1-x'"]),
        (['run', 'z_ramp', '--cpus', '4095'], ['--cpus 4095', 'not available']),
        (
            ['run', 'y_sine', '--param', 'controller.nonexistent_param=3'],
            ['controller.nonexistent_param', 'no such parameter', 'closest'],
        ),
        (['run', 'y_sine', '--param', 'controller.k_gain=abc'], ['controller.k_gain', "'abc'"]),
        (['run', 'y_sine', '--param', 'sim.mass_scale=100'], ['sim.mass_scale', 'outside']),
        (['run', 'y_sine', '--param', 'sim.clock_mode=fast'], ['sim.clock_mode', 'one of']),
        (['demo', '--param', 'controller.k_gian=[1,1,1,1,1,1]'], ["closest is 'k_gain'"]),
        (['replay', str(GOLDEN), '--param', 'controller.k_gain=abc'], ['controller.k_gain']),
    ],
)
def test_run_rejects_bad_input_before_starting_anything(
    args: list[str], needles: list[str]
) -> None:
    runs = artifact_dir('cli-bad-input')
    result = positioner(*args, '--runs-dir', str(runs), timeout_s=60)
    _one_line_error(result, *needles)
    assert not any(runs.iterdir()), 'a run folder was created for a rejected run'


def _broken_stage(folder: Path) -> Path:
    import yaml

    from positioner_description.stage_loader import default_stage_path

    raw = yaml.safe_load(default_stage_path().read_text('utf8'))
    raw['platen']['mass_kg'] = 'heavy'
    path = folder / 'heavy.yaml'
    path.write_text(yaml.safe_dump(raw), 'utf8')
    return path


@pytest.mark.parametrize('node', ['sim', 'controller'])
def test_a_stage_file_that_does_not_load_is_refused_before_starting(
    tmp_path: Path, node: str
) -> None:
    runs = tmp_path / 'runs'
    stage = _broken_stage(tmp_path)
    result = positioner(
        'run', 'y_sine', '--param', f'{node}.stage_path={stage}', '--runs-dir', str(runs)
    )
    _one_line_error(result, f'{node}.stage_path', "platen.mass_kg: expected a number, got 'heavy'")
    assert result.returncode == 2
    assert not runs.exists()


@pytest.mark.parametrize(('topology', 'log'), [('processes', 'sim'), ('composed', 'loop')])
def test_a_node_failing_at_start_fails_the_run_at_once_with_its_reason(
    tmp_path: Path, topology: str, log: str
) -> None:
    runs = tmp_path / 'runs'
    t0 = time.monotonic()
    # three numbers where six are needed: only the sim's own configuration checks the length
    result = positioner(
        'run', 'hold', '--duration', '1', '--param', 'sim.initial_pose=[0,0,0]',
        '--topology', topology, '--runs-dir', str(runs),
    )  # fmt: skip
    took = time.monotonic() - t0
    _one_line_error(result, log, 'initial_pose: expected 6 numbers, got 3', 'logs in')
    assert took < READY_TIMEOUT_S, f'took {took:.1f} s: the runner waited for a dead node'
    (folder,) = runs.iterdir()
    assert not (folder / 'bag').exists(), 'an empty bag was left behind'
    assert (folder / 'logs' / f'{log}.log').is_file()


def test_a_driver_that_cannot_configure_fails_the_run_at_once_with_its_reason(
    tmp_path: Path,
) -> None:
    t0 = time.monotonic()
    result = positioner(
        'run', 'hold', '--stage', 'driver', '--clock', 'realtime', '--duration', '1',
        '--param', 'driver.backend=nosuch', '--runs-dir', str(tmp_path / 'runs'),
    )  # fmt: skip
    took = time.monotonic() - t0
    _one_line_error(result, 'driver: configure failed: ', 'calibration_file', 'logs in')
    assert took < READY_TIMEOUT_S, f'took {took:.1f} s: the runner waited for a failed node'


def test_analyze_of_a_missing_bag_fails_with_one_line() -> None:
    _one_line_error(positioner('analyze', '/nonexistent/bag', timeout_s=60), 'no such bag')


def test_analyze_of_a_corrupt_bag_fails_with_one_line(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [not, a, bag\n')
    (bag / 'bag.mcap').write_bytes(b'\x89MCAP0\r\n' + b'\x00garbage' * 10)
    _one_line_error(positioner('analyze', str(bag), '--out', str(tmp_path / 'out'), timeout_s=60))
    assert not (tmp_path / 'out').exists(), 'a failed analysis left its folder'


def test_analyze_refuses_an_unknown_experiment_and_lists_the_known_ones(tmp_path: Path) -> None:
    result = positioner(
        'analyze', str(GOLDEN), '--experiment', 'nosuch', '--out', str(tmp_path / 'out')
    )
    _one_line_error(result, "'nosuch'", 'z_ramp, y_sine, spiral, generic')
    assert not (tmp_path / 'out').exists()


def test_compare_refuses_an_unknown_metric_with_the_closest_name(tmp_path: Path) -> None:
    metrics = {'metrics': [{'name': 'rms_error', 'source': 'sensors', 'value': 1.0}]}
    (tmp_path / 'metrics.json').write_text(json.dumps(metrics), 'utf8')
    result = positioner('compare', str(tmp_path), '--metrics', 'rms_eror', timeout_s=60)
    _one_line_error(result, "'rms_eror'", "closest is 'rms_error'")


@pytest.mark.parametrize(
    'args', [['bag', 'info', str(GOLDEN)], ['run', 'y_sine', '--check'], ['--help']]
)
def test_a_closed_stdout_ends_the_command_quietly(args: list[str]) -> None:
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader (``| head``) is gone before the first line
    try:
        result = subprocess.run(
            ['positioner', *args], stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=60
        )
    finally:
        os.close(write_end)
    assert 'Traceback' not in result.stderr, result.stderr
    assert 'BrokenPipeError' not in result.stderr, result.stderr
    assert result.returncode in (0, BROKEN_PIPE_STATUS)


def test_compare_of_a_folder_without_metrics_fails_with_one_line(tmp_path: Path) -> None:
    _one_line_error(positioner('compare', str(tmp_path), timeout_s=60), 'metrics.json')


@pytest.mark.parametrize(
    ('package', 'executable', 'parameter', 'needle'),
    [
        ('positioner_sim', 'sim', 'stage_path:={stage}', 'platen.mass_kg: expected a number'),
        ('positioner_sim', 'sim', 'mass_scale:=abc', "'mass_scale' to 'abc'"),
        (
            'positioner_control',
            'pose_estimator',
            'stage_path:={stage}',
            'platen.mass_kg: expected a number',
        ),
        (
            'positioner_control',
            'controller',
            'stage_path:={stage}',
            'platen.mass_kg: expected a number',
        ),
        ('positioner_control', 'controller', 'k_gain:=abc', "'k_gain' to 'abc'"),
        ('positioner_driver', 'driver', 'rate_hz:=abc', "'rate_hz' to 'abc'"),
    ],
)
def test_a_node_refusing_its_configuration_logs_one_line_and_exits_1(
    tmp_path: Path, package: str, executable: str, parameter: str, needle: str
) -> None:
    from positioner_bringup.processes import find_executable

    stage = _broken_stage(tmp_path)
    result = subprocess.run(
        [
            str(find_executable(package, executable)),
            '--ros-args',
            '-p',
            parameter.format(stage=stage),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 1, output
    assert 'Traceback' not in output, output
    (line,) = [line for line in output.splitlines() if 'ERROR' in line]
    assert f'[{executable}]: configure failed: ' in line
    assert needle in line
