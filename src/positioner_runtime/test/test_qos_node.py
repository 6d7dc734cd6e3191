"""qos_from_spec: one spec, a depth per endpoint role, the rest of the QoS as specified."""

from __future__ import annotations

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from positioner_description import topics
from positioner_runtime.qos_node import qos_from_spec


@pytest.mark.parametrize(
    ('spec', 'role', 'depth'),
    [
        (topics.SENSORS, 'subscriber', 1),
        (topics.SENSORS, 'publisher', topics.LOOP_PUBLISHER_DEPTH),
        (topics.SENSORS, 'recorder', topics.RECORDER_DEPTH),
        (topics.COIL_CURRENTS, 'subscriber', 1),
        (topics.COIL_CURRENTS, 'publisher', topics.LOOP_PUBLISHER_DEPTH),
        (topics.DIAGNOSTICS, 'publisher', topics.DIAGNOSTICS.depth),
        (topics.SETPOINT, 'subscriber', topics.SETPOINT.depth),
    ],
)
def test_each_role_gets_its_depth_and_the_specified_policies(
    spec: topics.TopicSpec, role: str, depth: int
) -> None:
    qos = qos_from_spec(spec, role)
    assert qos.depth == depth
    assert qos.history == HistoryPolicy.KEEP_LAST
    assert qos.reliability == ReliabilityPolicy[spec.reliability.upper()]
    assert qos.durability == DurabilityPolicy[spec.durability.upper()]


def test_the_default_role_is_a_loop_subscriber() -> None:
    assert qos_from_spec(topics.STATE).depth == qos_from_spec(topics.STATE, 'subscriber').depth


@pytest.mark.parametrize('spec', topics.SAMPLE_INDEXED, ids=lambda s: s.name)
def test_a_real_time_loop_reader_takes_the_newest_sample_best_effort(
    spec: topics.TopicSpec,
) -> None:
    qos = qos_from_spec(spec, 'newest')
    assert (qos.depth, qos.reliability) == (spec.depth, ReliabilityPolicy.BEST_EFFORT)
    assert qos_from_spec(spec, 'publisher').reliability == ReliabilityPolicy.RELIABLE
