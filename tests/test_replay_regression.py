"""Replay regression: golden sensor streams drive a fresh pose_estimator + controller.

Each golden bag (``tests/golden/<name>/``, re-recorded with ``python tests/golden/record.py``)
holds the sensors, setpoints, states, currents and controller status of a short lockstep run
of the simulated stage. ``positioner_bringup.replay.replay`` plays its sensors and setpoints
through the player (lockstep, each sample waits for the controller's answer) into
``pose_estimator`` and ``controller`` processes over DDS and records their outputs.

Tolerance: relative 1e-9 of each column's largest magnitude (plus 1e-15 absolute). The chain
is deterministic: the estimator's clock is the sample stamp, the controller's period is the
fixed ``dt_s``, nothing depends on wall time, so the replay reproduces the recording bit for
bit (measured: max difference 0.0); 1e-9 only leaves room for a different BLAS / numpy build.
A 10 % change of the controller's sliding-surface slope ``lambda_gain`` (eq. 17) must be
detected in the currents while the state (estimator only) still matches.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from positioner_bag import open_bag
from positioner_bag.arrays import topic_to_arrays
from positioner_bringup.replay import replay

GOLDEN = Path(__file__).resolve().parent / 'golden'
GOLDEN_BAGS = sorted(p.name for p in GOLDEN.iterdir() if (p / 'metadata.yaml').is_file())
RTOL = 1e-9
ATOL = 1e-15
COMPARED = {'/positioner/state': ('pose', 'velocity'), '/positioner/coil_currents': ('current',)}


def _by_index(
    bag: Path, topic: str, fields: tuple[str, ...]
) -> tuple[npt.NDArray[np.int64], dict[str, npt.NDArray[np.float64]]]:
    arrays = topic_to_arrays(bag, topic, (*fields, 'sample_index'))
    index, first = np.unique(arrays['sample_index'], return_index=True)
    return index, {f: np.asarray(arrays[f], dtype=np.float64)[first] for f in fields}


def mismatches(recorded: Path, replayed: Path) -> dict[str, float]:
    """Largest relative difference per ``topic:field`` over the samples both have, and
    ``topic:missing``: how many sample indices only one of them has."""
    worst: dict[str, float] = {}
    for topic, fields in COMPARED.items():
        ia, a = _by_index(recorded, topic, fields)
        ib, b = _by_index(replayed, topic, fields)
        common = np.intersect1d(ia, ib)
        worst[f'{topic}:missing'] = float(ia.size + ib.size - 2 * common.size)
        ka, kb = np.searchsorted(ia, common), np.searchsorted(ib, common)
        for field in fields:
            scale = np.max(np.abs(a[field]), axis=0)
            diff = np.abs(a[field][ka] - b[field][kb])
            worst[f'{topic}:{field}'] = float(
                np.max((diff - ATOL) / np.where(scale > 0, scale, 1.0))
            )
    return worst


@pytest.fixture(scope='module')
def replays(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Each golden bag replayed once with its recorded parameters: name -> replayed bag."""
    runs = tmp_path_factory.mktemp('replays')
    return {name: replay(GOLDEN / name, None, {}, runs) / 'bag' for name in GOLDEN_BAGS}


def test_there_are_golden_bags_with_their_recording_parameters() -> None:
    assert len(GOLDEN_BAGS) >= 2
    for name in GOLDEN_BAGS:
        bag = open_bag(GOLDEN / name)
        for key in (
            'golden_name',
            'record_command',
            'experiment',
            'controller',
            'seed',
            'duration_s',
            'params_controller',
            'params_sim',
        ):
            assert bag.custom_data.get(key), f'{name}: no {key} in the metadata'
        assert bag.custom_data['golden_name'] == name
        assert not bag.problems, f'{name}: {bag.problems}'
        assert bag.topics['/positioner/sensors'].message_count > 900


@pytest.mark.parametrize('name', GOLDEN_BAGS)
def test_replayed_state_and_currents_match_the_golden_bag(
    replays: dict[str, Path], name: str
) -> None:
    worst = mismatches(GOLDEN / name, replays[name])
    assert worst, 'nothing compared'
    assert all(v <= RTOL for k, v in worst.items() if not k.endswith(':missing')), worst
    assert all(v == 0 for k, v in worst.items() if k.endswith(':missing')), worst


def test_a_ten_percent_lambda_change_is_detected_in_the_currents(tmp_path: Path) -> None:
    name = min(GOLDEN_BAGS, key=lambda n: open_bag(GOLDEN / n).message_count)
    changed = {'controller': {'lambda_gain': [22.0] * 6}}  # default 20 1/s on every axis
    replayed = replay(GOLDEN / name, None, changed, tmp_path) / 'bag'
    worst = mismatches(GOLDEN / name, replayed)
    assert worst['/positioner/coil_currents:current'] > 1e3 * RTOL, worst
    # the estimator does not see the controller in a replay: its output still matches
    assert worst['/positioner/state:pose'] <= RTOL, worst
    assert worst['/positioner/state:velocity'] <= RTOL, worst
