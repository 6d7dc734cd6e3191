"""Bag completeness: missing sample_index counts on analytic cases and on written bags."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from positioner_analysis.completeness import (
    bag_completeness,
    completeness_dicts,
    completeness_summary,
    completeness_text,
    rows_from_dicts,
    sample_completeness,
    topic_completeness,
    total_missing,
)
from positioner_analysis.errors import AnalysisError
from positioner_bag import open_bag
from positioner_bag.writer import BagWriter

SENSORS = '/positioner/sensors'
STATE = '/positioner/state'


@pytest.mark.parametrize(
    ('indices', 'gaps', 'head', 'tail'),
    [
        (range(0, 100), 0, 0, 0),  # complete
        (range(10, 100), 0, 10, 0),  # gap at the start
        (list(range(0, 40)) + list(range(47, 100)), 7, 0, 0),  # gap in the middle
        (range(0, 95), 0, 0, 5),  # gap at the end
        (list(range(3, 40)) + list(range(41, 98)), 1, 3, 2),  # all three
    ],
)
def test_missing_indices_are_counted_at_the_start_middle_and_end(
    indices: range | list[int], gaps: int, head: int, tail: int
) -> None:
    rows = sample_completeness({SENSORS: np.arange(100), STATE: np.array(list(indices))})
    sensors, state = rows
    assert (sensors.gaps, sensors.head, sensors.tail) == (0, 0, 0)
    assert (state.gaps, state.head, state.tail) == (gaps, head, tail)
    assert state.missing == gaps + head + tail == total_missing(rows)
    assert state.messages == len(list(indices))


def test_repeated_and_unordered_indices_count_as_duplicates_not_as_gaps() -> None:
    row = topic_completeness(STATE, np.array([5, 3, 4, 4, 6, 3]), reference=(3, 6))
    assert (row.gaps, row.head, row.tail, row.duplicates, row.messages) == (0, 0, 0, 2, 6)


@pytest.mark.parametrize(
    ('indices', 'head'),
    [([], 100), ([500, 501], 100)],  # no messages; only outside the reference span
)
def test_a_topic_with_nothing_in_the_sensors_span_misses_all_of_it(
    indices: list[int], head: int
) -> None:
    row = topic_completeness(STATE, np.array(indices, dtype=np.int64), reference=(0, 99))
    assert row.missing == head


def test_without_a_sensors_stream_only_the_gaps_are_counted() -> None:
    (row,) = sample_completeness({STATE: np.array([2, 3, 7])})
    assert (row.gaps, row.head, row.tail) == (3, 0, 0)


@pytest.mark.parametrize(
    'indices', [np.array([[1, 2]]), np.array([-1, 2]), np.array([1.5, 2.0])], ids=str
)
def test_bad_indices_give_a_clear_error(indices: np.ndarray) -> None:
    with pytest.raises(AnalysisError, match='sample_index'):
        topic_completeness(STATE, indices)


def _write_bag(path: Path, sensors: list[int], states: list[int]) -> Path:
    with BagWriter(path) as bag:
        types = bag.typestore.types

        def header(k: int) -> object:
            stamp = types['builtin_interfaces/msg/Time'](sec=0, nanosec=k * 1000)
            return types['std_msgs/msg/Header'](stamp=stamp, frame_id='stator')

        bag.add_topic(SENSORS, 'positioner_msgs/msg/SensorReadings')
        bag.add_topic(STATE, 'positioner_msgs/msg/PlatenState')
        bag.add_topic('/positioner/coil_currents', 'positioner_msgs/msg/CoilCurrents')
        status = np.zeros(6, dtype=np.uint8)
        for k in sensors:
            msg = types['positioner_msgs/msg/SensorReadings'](
                header=header(k), distance=np.zeros(6), status=status, sample_index=k
            )
            bag.write(SENSORS, msg, 1000 + k)
        for k in states:
            msg = types['positioner_msgs/msg/PlatenState'](
                header=header(k),
                pose=np.zeros(6),
                velocity=np.zeros(6),
                fit_residual=0.0,
                valid=True,
                sample_index=k,
                sensor_status=status,
            )
            bag.write(STATE, msg, 1000 + k)
    return path


def test_a_written_bag_reports_its_missing_samples_per_loop_topic(tmp_path: Path) -> None:
    bag = open_bag(_write_bag(tmp_path / 'bag', list(range(50)), [2, 3, 5, 6, 7]))
    rows = {r.topic: r for r in bag_completeness(bag)}
    assert set(rows) == {SENSORS, STATE, '/positioner/coil_currents'}
    assert rows[SENSORS].missing == 0
    assert (rows[STATE].gaps, rows[STATE].head, rows[STATE].tail) == (1, 2, 42)
    assert rows['/positioner/coil_currents'].missing == 50  # listed, no messages
    text = completeness_text(tuple(rows.values()))
    assert text.splitlines()[0].split() == [
        'topic',
        'messages',
        'first',
        'last',
        'gaps',
        'head',
        'tail',
        'missing',
        'lost',
    ]
    json.dumps([r.__dict__ for r in rows.values()])  # plain data


def test_rows_come_back_from_their_metrics_json_form_and_summarise_in_one_line() -> None:
    rows = sample_completeness({SENSORS: np.arange(10), STATE: np.array([0, 1, 2, 5, 6, 7])})
    again = rows_from_dicts(completeness_dicts(rows))
    assert again == rows
    assert completeness_summary(rows) == (
        'bag completeness: 4 sample_index missing: /positioner/state 4 (gaps 2, head 0, tail 2); '
        '0 lost in recording'
    )
    assert 'every sample recorded' in completeness_summary(rows[:1])
    with pytest.raises(AnalysisError, match='not a bag completeness row'):
        rows_from_dicts([{'topic': STATE}])


@pytest.mark.parametrize(
    ('state', 'currents', 'lost_state', 'lost_currents'),
    [
        ([0, 1, 2, 3, 4, 5], [0, 1, 2, 3, 4, 5], 0, 0),  # complete
        ([0, 1, 4, 5], [0, 1, 4, 5], 0, 0),  # the loop skipped 2, 3: gaps, nothing lost
        ([0, 1, 4, 5], [0, 1, 2, 4, 5], 1, 0),  # command 2 answers a state the bag lacks
        ([0, 1, 2, 3, 4, 5], [0, 3, 5], 0, 0),  # commands skipped: gaps only
    ],
)
def test_samples_lost_in_recording_are_those_a_downstream_topic_answered(
    state: list[int], currents: list[int], lost_state: int, lost_currents: int
) -> None:
    rows = sample_completeness(
        {
            SENSORS: np.arange(6),
            STATE: np.array(state),
            '/positioner/coil_currents': np.array(currents),
            '/positioner/controller/status': np.array(currents),
        }
    )
    by_topic = {r.topic: r for r in rows}
    assert by_topic[SENSORS].lost == 0
    assert by_topic[STATE].lost == lost_state
    assert by_topic['/positioner/coil_currents'].lost == lost_currents
    assert by_topic[STATE].gaps == 6 - len(state) - by_topic[STATE].head - by_topic[STATE].tail
