"""Pose estimator node: the sensor-calibration monitor's status on /diagnostics (filter model)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node

from positioner_bringup.pytest_plugin import spin_until as _spin_until
from positioner_control.control.model import nominal_model
from positioner_control.pose_estimator_node import CALIBRATION_STATUS, qos_from_spec
from positioner_description import load_stage, sensor_readings
from positioner_description.topics import COIL_CURRENTS, DIAGNOSTICS, SENSORS, STATE
from positioner_msgs.msg import CoilCurrents, PlatenState, SensorReadings

pytestmark = pytest.mark.ros

STAGE = load_stage()
DT_NS = 1_000_000  # 1 kHz
WINDOW_S = 1.0
SAMPLES = 1800  # six blocks of 0.25 s (a 1 s window and the two before it), then more


def _reading(index: int, pose: np.ndarray) -> SensorReadings:
    msg = SensorReadings()
    stamp_ns = 1_700_000_000 * 1_000_000_000 + index * DT_NS
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = 'stator'
    msg.distance = sensor_readings(STAGE, pose).tolist()
    msg.status = [0] * 6
    msg.sample_index = index
    return msg


@pytest.mark.parametrize('filter_kind', ['model', 'kinematic'])
def test_the_model_filter_node_reports_its_calibration_status_and_the_kinematic_one_does_not(
    start_node: Any, probe: Node, filter_kind: str
) -> None:
    parameters = {'filter': filter_kind, 'calibration_window_s': WINDOW_S}
    node = start_node('positioner_control', 'pose_estimator', parameters=parameters)
    node.wait_for_log('ready', timeout_s=20.0)
    states: list[PlatenState] = []
    statuses: list[DiagnosticStatus] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        statuses.extend(s for s in msg.status if s.name == CALIBRATION_STATUS)

    publisher = probe.create_publisher(SensorReadings, SENSORS.name, qos_from_spec(SENSORS))
    probe.create_subscription(PlatenState, STATE.name, states.append, qos_from_spec(STATE))
    probe.create_subscription(
        DiagnosticArray, DIAGNOSTICS.name, on_diagnostics, qos_from_spec(DIAGNOSTICS)
    )
    assert _spin_until(probe, lambda: publisher.get_subscription_count() > 0, 15.0)
    assert _spin_until(probe, lambda: probe.count_publishers(STATE.name) > 0, 15.0)
    node.wait_for_matches(SENSORS.name, 'publisher', 1, timeout_s=15.0)
    node.wait_for_matches(STATE.name, 'subscriber', 1, timeout_s=15.0)
    if filter_kind == 'model':
        assert _spin_until(probe, lambda: probe.count_publishers(DIAGNOSTICS.name) > 0, 15.0)
        # the bias currents, held: the model then predicts the platen at rest (without them it
        # predicts a fall, which the monitor rightly reports as offsets of s1..s3)
        commands = probe.create_publisher(
            CoilCurrents, COIL_CURRENTS.name, qos_from_spec(COIL_CURRENTS, 'publisher')
        )
        assert _spin_until(probe, lambda: commands.get_subscription_count() > 0, 15.0)
        command = CoilCurrents()
        command.current = nominal_model(STAGE).bias_currents.tolist()
        commands.publish(command)
        for _ in range(20):
            _spin_until(probe, lambda: False, 0.01)
    pose = np.array(STAGE.operating_pose)
    for index in range(SAMPLES):
        publisher.publish(_reading(index, pose))
        assert _spin_until(
            probe, lambda i=index: bool(states) and states[-1].sample_index == i, 5.0
        )
    _spin_until(probe, lambda: bool(statuses), 2.0)
    if filter_kind == 'kinematic':
        assert statuses == []
        return
    assert statuses, 'no calibration status on /diagnostics'
    final = statuses[-1]
    assert final.level == DiagnosticStatus.OK, final.message
    assert final.message == 'no calibration error seen'
    assert [v.key for v in final.values] == ['suspect', 's1', 's2', 's3', 's4', 's5', 's6']
    # at rest no sensor's gain is excited: each says so
    assert all(v.value.startswith('gain not judged (not excited), ') for v in final.values[1:])
