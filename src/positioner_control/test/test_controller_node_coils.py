"""The controller node's coil exclusions over real DDS: the excluded_coils parameter (taken live
or refused with the reason) and the failed coils of the driver's status, in ControllerStatus
and on /diagnostics."""

from __future__ import annotations

from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter

from positioner_bringup.pytest_plugin import spin_until
from positioner_control.controller_node import qos_from_spec
from positioner_control.graph_watch_node import COILS_STATUS
from positioner_description import load_stage
from positioner_description.topics import CONTROLLER_STATUS, DIAGNOSTICS, DRIVER_STATUS, STATE
from positioner_msgs.msg import ControllerStatus, DriverStatus, PlatenState

pytestmark = pytest.mark.ros


class Loop:
    """States in, statuses out, one at a time; the /diagnostics the controller published."""

    def __init__(self, probe: Node, node: Any) -> None:
        self.probe = probe
        self.statuses: list[ControllerStatus] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.state_pub = probe.create_publisher(
            PlatenState, STATE.name, qos_from_spec(STATE, 'publisher')
        )
        self.driver_pub = probe.create_publisher(
            DriverStatus, DRIVER_STATUS.name, qos_from_spec(DRIVER_STATUS, 'publisher')
        )
        probe.create_subscription(
            ControllerStatus, CONTROLLER_STATUS.name, self.statuses.append,
            qos_from_spec(CONTROLLER_STATUS),
        )  # fmt: skip
        probe.create_subscription(
            DiagnosticArray, DIAGNOSTICS.name, self.diagnostics.append, qos_from_spec(DIAGNOSTICS)
        )
        node.wait_for_matches(STATE.name, 'publisher', 1, timeout_s=15.0)
        node.wait_for_matches(CONTROLLER_STATUS.name, 'subscriber', 1, timeout_s=15.0)
        node.wait_for_matches(DRIVER_STATUS.name, 'publisher', 1, timeout_s=15.0)
        self.index = 0

    def step(self) -> ControllerStatus:
        self.index += 1
        state = PlatenState()
        state.pose = [float(v) for v in load_stage().operating_pose]
        state.valid = True
        state.sample_index = self.index
        self.state_pub.publish(state)
        assert spin_until(
            self.probe, lambda: any(s.sample_index == self.index for s in self.statuses), 5.0
        )
        return next(s for s in self.statuses if s.sample_index == self.index)

    def coils_reported(self, level: int, words: str) -> bool:
        return any(
            s.name == COILS_STATUS and s.level == level and words in s.message
            for array in self.diagnostics
            for s in array.status
        )


def _set(probe: Node, name: str, value: str) -> Any:
    client = probe.create_client(SetParameters, '/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=15.0)
    request = SetParameters.Request()
    request.parameters = [Parameter(name, value=value).to_parameter_msg()]
    future = client.call_async(request)
    assert spin_until(probe, future.done, 10.0)
    return future.result().results[0]


def test_excluded_coils_is_taken_live_refused_with_a_reason_and_reported(
    start_node: Any, probe: Node
) -> None:
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    loop = Loop(probe, node)
    assert not any(loop.step().coil_excluded)
    assert _set(probe, 'excluded_coils', 'y1').successful
    status = loop.step()
    assert list(status.coil_excluded) == [False, False, True] + [False] * 5
    assert 'y1' in status.coil_reason and 'excluded_coils' in status.coil_reason
    assert spin_until(probe, lambda: loop.coils_reported(DiagnosticStatus.WARN, 'y1'), 5.0)
    refused = _set(probe, 'excluded_coils', 'y1, y2')
    assert not refused.successful
    assert 'uncontrollable' in refused.reason and 'actuate y' in refused.reason
    unknown = _set(probe, 'excluded_coils', 'q9')
    assert not unknown.successful and 'unknown coil' in unknown.reason
    assert list(loop.step().coil_excluded) == [False, False, True] + [False] * 5
    assert _set(probe, 'excluded_coils', '').successful
    assert not any(loop.step().coil_excluded)


def test_failed_coils_of_the_driver_are_left_out_and_a_lost_dof_is_reported(
    start_node: Any, probe: Node
) -> None:
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    loop = Loop(probe, node)
    report = DriverStatus(state=DriverStatus.ARMED)
    report.coil_failed = [False] * 4 + [True] + [False] * 3
    report.coil_reason = 'coil z1 open at t = 1.0000 s (current read-back); failed: z1'
    loop.driver_pub.publish(report)
    node.wait_for_log('coils re-allocated', timeout_s=10.0)
    status = loop.step()
    assert list(status.coil_excluded) == report.coil_failed
    assert 'z1 open' in status.coil_reason
    report.coil_failed = [False] * 4 + [True, True] + [False] * 2
    loop.driver_pub.publish(report)
    node.wait_for_log('the stage must land', timeout_s=10.0)
    status = loop.step()
    assert list(status.coil_excluded) == [False] * 4 + [True] + [False] * 3  # kept
    assert 'phi' in status.coil_reason and 'must land' in status.coil_reason
    assert spin_until(probe, lambda: loop.coils_reported(DiagnosticStatus.ERROR, 'land'), 5.0)
