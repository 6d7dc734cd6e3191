"""The ``positioner`` CLI rejects bad input with one clear line and a non-zero exit."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.graph_helpers import artifact_dir, positioner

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
    ],
)
def test_run_rejects_bad_input_before_starting_anything(
    args: list[str], needles: list[str]
) -> None:
    runs = artifact_dir('cli-bad-input')
    result = positioner(*args, '--runs-dir', str(runs), timeout_s=60)
    _one_line_error(result, *needles)
    assert not any(runs.iterdir()), 'a run folder was created for a rejected run'


def test_analyze_of_a_missing_bag_fails_with_one_line() -> None:
    _one_line_error(positioner('analyze', '/nonexistent/bag', timeout_s=60), 'no such bag')


def test_analyze_of_a_corrupt_bag_fails_with_one_line(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [not, a, bag\n')
    (bag / 'bag.mcap').write_bytes(b'\x89MCAP0\r\n' + b'\x00garbage' * 10)
    _one_line_error(positioner('analyze', str(bag), '--out', str(tmp_path / 'out'), timeout_s=60))


def test_compare_of_a_folder_without_metrics_fails_with_one_line(tmp_path: Path) -> None:
    _one_line_error(positioner('compare', str(tmp_path), timeout_s=60), 'metrics.json')
