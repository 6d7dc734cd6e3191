"""``positioner calibrate --stage sim`` through the whole graph (real processes, lockstep).

The runner's graph hovers the simulated stage, the controller adds the excitation on its
``~/start_excitation``, the recorder's bag is fitted: a 5 % gain error injected on one sensor
(the sim's ``sensor_gain_error``) is named, and the healthy stage names none.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.graph_helpers import artifact_dir, positioner

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(
    ('gain_error', 'suspects'),
    [('s6=0.05', 's6'), ('', 'none')],
)
def test_calibrate_through_the_graph_names_the_miscalibrated_sensor_and_none_when_healthy(
    gain_error: str, suspects: str
) -> None:
    runs: Path = artifact_dir('graph_calibrate')
    args = ['calibrate', '--stage', 'sim', '--topology', 'composed', '--duration', '6']
    args += ['--seed', '11', '--runs-dir', str(runs)]
    if gain_error:
        args += ['--gain-error', gain_error]
    result = positioner(*args, timeout_s=120.0)
    assert result.returncode == 0, result.stderr[-3000:]
    out = result.stdout
    assert 'excitation started: 6000 samples' in out, out
    assert 'sim stage through the graph (lockstep, composed)' in out, out
    assert f'suspect sensors: {suspects}\n' in out, out
    rows = [line for line in out.splitlines() if re.match(r'\| s\d \|', line)]
    assert len(rows) == 6, out
    flagged = [row.split('|')[1].strip() for row in rows if 'SUSPECT' in row]
    assert flagged == ([] if suspects == 'none' else [suspects]), out
    if suspects != 'none':  # the gain is recovered (about the hover pose) to 1 %
        gain = float(next(r for r in rows if r.startswith(f'| {suspects} ')).split('|')[2])
        assert abs(gain - 1.05) < 0.01, out
