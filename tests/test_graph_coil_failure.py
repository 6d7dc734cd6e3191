"""A shorted coil in the whole graph: lockstep, every node its own process, over real DDS.

``positioner run hold`` on the simulated stage with z1 shorted at ``ONSET_S``
(``sim.coil_fault_kind=short``: its current flows and would be read back, so only the
controller's force test can find it). The controller must leave z1 out (its command 0 from
then on, ``ControllerStatus.coil_excluded`` and ``coil_reason`` in the bag) and keep the
platen flying.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from positioner_bag.reader import open_bag
from tests.graph_helpers import artifact_dir, assert_bag_holds_every_sample, positioner, run_folder

pytestmark = pytest.mark.ros

ONSET_S = 6.0
Z1 = 4


def _columns(folder: Path) -> dict[str, np.ndarray]:
    with (folder / 'timeseries.csv').open(encoding='utf-8') as handle:
        rows = list(csv.DictReader(handle))
    return {name: np.array([float(row[name]) for row in rows]) for name in rows[0]}


def test_a_shorted_coil_is_left_out_by_the_controller_and_the_platen_flies_on() -> None:
    folder = run_folder(
        positioner(
            'run', 'hold', '--duration', '8', '--clock', 'lockstep', '--topology', 'processes',
            '--runs-dir', str(artifact_dir('graph-coil-short')),
            '--param', f'sim.coil_fault_index={Z1}', '--param', 'sim.coil_fault_kind=short',
            '--param', f'sim.coil_fault_start_s={ONSET_S}',
        )
    )  # fmt: skip
    assert_bag_holds_every_sample(folder)
    data = _columns(folder)
    t_s = data['t_s']
    z1_off = t_s[(t_s >= ONSET_S) & (np.abs(data['i_z1_a']) == 0.0)]
    assert z1_off.size and z1_off[0] <= ONSET_S + 0.02
    assert np.all(data['i_z1_a'][t_s >= z1_off[0]] == 0.0)
    z_error = data['truth_z'] - data['sp_z']
    before = z_error[(t_s >= ONSET_S - 2.0) & (t_s < ONSET_S)]
    after = z_error[t_s >= ONSET_S + 0.5]
    assert np.max(np.abs(z_error[t_s >= ONSET_S])) < 20e-6  # 25 um without the give-back
    assert np.sqrt(np.mean(after**2)) <= 2.0 * np.sqrt(np.mean(before**2))
    statuses = [
        m.data
        for m in open_bag(folder / 'bag').messages(['/positioner/controller/status'])
        if m.data.header.stamp.sec + 1e-9 * m.data.header.stamp.nanosec >= ONSET_S + 0.05
    ]
    assert statuses and all(s.coil_excluded[Z1] and sum(s.coil_excluded) == 1 for s in statuses)
    assert 'z1 make no force' in statuses[-1].coil_reason
