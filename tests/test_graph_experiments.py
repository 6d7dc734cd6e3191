"""Closed-loop paper experiments over real DDS, lockstep, every node its own process.

Each runs ``positioner run`` (the user's front door) on the simulated stage with the ASMC,
records the bag into ``test-artifacts/`` and asserts the paper's figures (sec. 5) on the
estimated pose (what the paper's sensors saw). y_sine and spiral are shortened to keep the
suite fast; the metric windows come from the setpoint, so they cover what was run:
y_sine 15 s = one full-amplitude period [7, 11] s (the paper's 0.25 Hz, 1 mm amplitude);
spiral 25 s = the first two turns [3, 23] s (radius 0 -> 0.33 mm of the 0.5 mm).
"""

from __future__ import annotations

import pytest

from positioner_bag.reader import open_bag
from tests.graph_helpers import (
    artifact_dir,
    assert_bag_holds_every_sample,
    metric,
    positioner,
    run_folder,
)

PAPER_HOVER_POWER_W = 0.0477

pytestmark = pytest.mark.ros


def _run(name: str, *extra: str) -> object:
    out = artifact_dir(f'graph-{name}')
    return run_folder(
        positioner('run', name, '--runs-dir', str(out), '--clock', 'lockstep', *extra)
    )


def _assert_run_folder(folder: object) -> None:
    from pathlib import Path

    folder = Path(str(folder))
    for item in (
        'bag/metadata.yaml',
        'report.md',
        'report.html',
        'metrics.json',
        'plots',
        'logs/parameters.yaml',
    ):
        assert (folder / item).exists(), f'{item} missing in {folder}'
    bag = open_bag(folder / 'bag')
    assert not bag.problems, bag.problems
    assert bag.description
    assert bag.custom_data['controller'] == 'asmc'
    for topic in (
        '/positioner/sensors',
        '/positioner/state',
        '/positioner/setpoint',
        '/positioner/coil_currents',
        '/positioner/controller/status',
        '/positioner/sim/true_state',
    ):
        assert bag.topics[topic].message_count > 0, topic
    # every sample from the first to the last is in the bag, on every loop topic
    assert_bag_holds_every_sample(folder)


def test_z_ramp_holds_x_and_y_within_8_um_at_the_paper_hover_power() -> None:
    folder = _run('z_ramp')
    _assert_run_folder(folder)
    assert metric(folder, 'xy_steady_state_error_max') <= 8e-6
    power = metric(folder, 'hover_coil_power')
    assert abs(power - PAPER_HOVER_POWER_W) <= 0.10 * PAPER_HOVER_POWER_W


def test_y_sine_tracks_with_at_most_the_paper_rms_error() -> None:
    folder = _run('y_sine', '--duration', '15')
    _assert_run_folder(folder)
    assert metric(folder, 'y_rms_tracking_error') <= 6.1e-6


def test_spiral_contour_rms_error_is_at_most_the_papers() -> None:
    folder = _run('spiral', '--duration', '25')
    _assert_run_folder(folder)
    assert metric(folder, 'contour_rms_error') <= 24e-6


@pytest.mark.parametrize('topology', ['composed'])
def test_the_loop_host_runs_the_lockstep_z_ramp_to_the_same_floors(topology: str) -> None:
    folder = _run('z_ramp', '--topology', topology)
    _assert_run_folder(folder)
    assert (folder / 'logs' / 'loop.log').is_file()  # the stage, estimator, controller: one loop
    assert metric(folder, 'xy_steady_state_error_max') <= 8e-6
    power = metric(folder, 'hover_coil_power')
    assert abs(power - PAPER_HOVER_POWER_W) <= 0.10 * PAPER_HOVER_POWER_W
