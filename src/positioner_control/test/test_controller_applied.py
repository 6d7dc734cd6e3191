"""Controller node with ``wait_for_driver_armed``: bias currents until the driver is ARMED.

Over real DDS: this process publishes states 100 um off the setpoint and the driver's status;
the node must answer with the bias currents (eq. 12), adaptation frozen, while the status says
anything but ARMED, and control once it says ARMED.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rclpy.node import Node

from positioner_bringup.pytest_plugin import spin_until
from positioner_control.control.model import nominal_model
from positioner_control.controller_node import qos_from_spec
from positioner_description import load_stage
from positioner_description.topics import topic_by_name
from positioner_msgs.msg import CoilCurrents, ControllerStatus, DriverStatus, PlatenState, Setpoint

pytestmark = pytest.mark.ros


def _publisher(probe: Node, kind: Any, topic: str) -> Any:
    return probe.create_publisher(kind, topic, qos_from_spec(topic_by_name(topic)))


def test_the_controller_outputs_the_bias_until_the_driver_reports_armed(
    start_node: Any, probe: Node
) -> None:
    stage = load_stage()
    bias = nominal_model(stage).bias_currents
    node = start_node(
        'positioner_control', 'controller', parameters={'wait_for_driver_armed': True}
    )
    node.wait_for_log('ready', timeout_s=20.0)
    currents: list[CoilCurrents] = []
    statuses: list[ControllerStatus] = []
    state_pub = _publisher(probe, PlatenState, '/positioner/state')
    setpoint_pub = _publisher(probe, Setpoint, '/positioner/setpoint')
    driver_pub = _publisher(probe, DriverStatus, '/positioner/driver/status')
    for kind, topic, sink in (
        (CoilCurrents, '/positioner/coil_currents', currents),
        (ControllerStatus, '/positioner/controller/status', statuses),
    ):
        probe.create_subscription(kind, topic, sink.append, qos_from_spec(topic_by_name(topic)))
    for topic in ('/positioner/state', '/positioner/setpoint', '/positioner/driver/status'):
        node.wait_for_matches(topic, 'publisher', 1, timeout_s=15.0)
    node.wait_for_matches('/positioner/coil_currents', 'subscriber', 1, timeout_s=15.0)
    setpoint = Setpoint()  # unstamped: applies from its arrival
    setpoint.pose = [float(v) for v in stage.operating_pose]
    setpoint_pub.publish(setpoint)
    index = 0

    def answered(driver_state: int, samples: int) -> list[CoilCurrents]:
        nonlocal index
        status = DriverStatus()
        status.state = driver_state
        driver_pub.publish(status)
        spin_until(probe, lambda: False, 0.2)  # the status and the setpoint are in
        first = index
        for _ in range(samples):
            state = PlatenState()
            state.pose = [float(v) for v in stage.operating_pose]
            state.pose[0] += 100e-6  # 100 um off in x
            state.valid = True
            state.sample_index = index
            state_pub.publish(state)
            index += 1
            assert spin_until(
                probe, lambda i=index - 1: currents[-1:] and currents[-1].sample_index == i, 5.0
            )
        return [m for m in currents if m.sample_index >= first]

    for waiting in (DriverStatus.DISARMED, DriverStatus.LANDING):
        for msg in answered(waiting, 20):
            assert np.array_equal(msg.current, bias), (waiting, msg.current)
    armed = answered(DriverStatus.ARMED, 60)
    assert np.abs(np.array(armed[-1].current) - bias).max() > 1e-3, armed[-1].current
    assert 'commands applied (driver ARMED)' in node.log_text()
