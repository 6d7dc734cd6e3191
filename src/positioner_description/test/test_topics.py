"""The topic table is complete, consistent and rejects malformed specs."""

from __future__ import annotations

import pytest

from positioner_description import topics


def test_every_topic_of_the_graph_is_listed_once() -> None:
    names = [spec.name for spec in topics.ALL_TOPICS]
    assert len(names) == len(set(names))
    assert set(names) == {
        '/positioner/sensors', '/positioner/state', '/positioner/setpoint',
        '/positioner/coil_currents', '/positioner/controller/status',
        '/positioner/sim/true_state', '/positioner/driver/status', '/diagnostics', '/clock',
        '/positioner/recorder/ready',
    }  # fmt: skip


def test_the_recorder_readiness_is_latched_and_lists_topics() -> None:
    assert topics.RECORDER_READY.durability == 'transient_local'
    assert topics.RECORDER_READY.reliability == 'reliable'
    assert topics.ready_topics('/a,/b') == {'/a', '/b'}
    assert topics.ready_topics('') == set()


def test_control_loop_topics_keep_only_the_newest_sample_reliably() -> None:
    for spec in (topics.SENSORS, topics.STATE, topics.COIL_CURRENTS):
        assert (spec.depth, spec.reliability, spec.durability) == (1, 'reliable', 'volatile')
    assert topics.SETPOINT.durability == 'transient_local'


@pytest.mark.parametrize('spec', topics.SAMPLE_INDEXED, ids=lambda s: s.name)
def test_loop_publishers_keep_two_seconds_at_1_khz_for_a_recorder_to_catch_up(
    spec: topics.TopicSpec,
) -> None:
    assert spec.rate_hz == 1000.0
    depth = spec.qos_depth('publisher')
    assert depth >= topics.RECORDING_CATCH_UP_S * spec.rate_hz
    assert spec.qos_depth('recorder') >= depth > spec.qos_depth('subscriber') == spec.depth


def test_a_topic_without_a_publisher_depth_publishes_with_its_depth() -> None:
    spec = topics.DRIVER_STATUS
    assert spec.publisher_depth is None
    assert spec.qos_depth('publisher') == spec.qos_depth('subscriber') == spec.depth
    assert spec.qos_depth('recorder') == topics.RECORDER_DEPTH
    with pytest.raises(ValueError, match='role'):
        spec.qos_depth('listener')


def test_lookup_by_name_returns_the_spec_and_rejects_unknown_topics() -> None:
    assert topics.topic_by_name('/positioner/state') is topics.STATE
    with pytest.raises(KeyError, match='unknown topic'):
        topics.topic_by_name('/nope')


@pytest.mark.parametrize(
    'kwargs',
    [
        {'name': 'relative'},
        {'msg_type': 'NoSlashes'},
        {'depth': 0},
        {'reliability': 'sometimes'},
        {'durability': 'forever'},
        {'rate_hz': -1.0},
        {'depth': 5, 'publisher_depth': 4},
    ],
)
def test_a_malformed_topic_spec_is_rejected(kwargs: dict[str, object]) -> None:
    base: dict[str, object] = {'name': '/t', 'msg_type': 'a/msg/B', 'depth': 1}
    base.update(kwargs)
    with pytest.raises(ValueError):
        topics.TopicSpec(**base)  # type: ignore[arg-type]


def test_matched_counts_reads_back_every_logged_count_of_one_topic_and_kind() -> None:
    log = '\n'.join(
        [
            f'[INFO] [1.0] [n]: {topics.matched_log_line("/a0", "subscriber", 1)}',
            f'[INFO] [1.1] [n]: {topics.matched_log_line("/a0", "publisher", 7)}',
            f'[INFO] [1.2] [n]: {topics.matched_log_line("/a0/b", "subscriber", 9)}',
            f'[INFO] [1.3] [n]: {topics.matched_log_line("/a0", "subscriber", 12)}',
        ]
    )
    assert topics.matched_counts(log, '/a0', 'subscriber') == [1, 12]
    assert topics.matched_counts(log, '/a0', 'publisher') == [7]
    assert topics.matched_counts(log, '/a', 'subscriber') == []
