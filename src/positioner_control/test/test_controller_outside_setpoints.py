"""Setpoints from outside nodes over real DDS: any reliable QoS is heard, every setpoint is shaped,
bad ones are rejected with a reason, and a second graph on the domain is reported."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import QoSProfile

from positioner_bringup.pytest_plugin import spin_until
from positioner_control.controller_node import qos_from_spec
from positioner_control.graph_watch_node import GRAPH_STATUS, SETPOINT_STATUS
from positioner_description import load_stage
from positioner_description.topics import (
    CONTROLLER_STATUS,
    DIAGNOSTICS,
    SENSORS,
    SETPOINT,
    STATE,
)
from positioner_msgs.msg import ControllerStatus, PlatenState, SensorReadings, Setpoint

pytestmark = pytest.mark.ros

DT_S = 1e-3
EXACT = 1.0 + 1e-9


def _setpoint_qos(kind: str) -> QoSProfile | int:
    """What an outside node passes to ``create_publisher``."""
    if kind == 'rclpy default':
        return 10  # reliable, volatile, depth 10: create_publisher(Setpoint, topic, 10)
    return qos_from_spec(SETPOINT, 'publisher')  # the trajectory node's: transient local


class Loop:
    """A probe acting as estimator (states in lockstep with the statuses) and setpoint source."""

    def __init__(self, probe: Node, setpoint_qos: QoSProfile | int) -> None:
        self.probe = probe
        self.pose = np.array(load_stage().operating_pose)
        self.statuses: list[ControllerStatus] = []
        self.state_pub = probe.create_publisher(PlatenState, STATE.name, qos_from_spec(STATE))
        self.setpoint_pub = probe.create_publisher(Setpoint, SETPOINT.name, setpoint_qos)
        self.status_sub = probe.create_subscription(
            ControllerStatus,
            CONTROLLER_STATUS.name,
            self.statuses.append,
            qos_from_spec(CONTROLLER_STATUS),
        )
        self.index = 0

    def connect(self, node: Any) -> None:
        node.wait_for_matches(STATE.name, 'publisher', 1, timeout_s=15.0)
        node.wait_for_matches(SETPOINT.name, 'publisher', 1, timeout_s=15.0)
        node.wait_for_matches(CONTROLLER_STATUS.name, 'subscriber', 1, timeout_s=15.0)
        assert spin_until(self.probe, lambda: self.status_sub.get_publisher_count() > 0, 15.0)
        assert spin_until(self.probe, lambda: self.setpoint_pub.get_subscription_count() > 0, 15)

    def step(self) -> ControllerStatus:
        """One state at the operating pose; its status."""
        state = PlatenState()
        state.pose = [float(v) for v in self.pose]
        state.valid = True
        state.sample_index = self.index
        self.state_pub.publish(state)
        index = self.index
        assert spin_until(self.probe, lambda: bool(self.statuses) and self._seen(index), 5.0)
        self.index += 1
        return next(s for s in reversed(self.statuses) if s.sample_index == index)

    def _seen(self, index: int) -> bool:
        return any(s.sample_index == index for s in self.statuses[-5:])

    def applied_setpoint(self, status: ControllerStatus) -> np.ndarray:
        return self.pose - np.array(status.tracking_error)  # E = X - X_d

    def publish_setpoint(self, pose: np.ndarray) -> None:
        msg = Setpoint()  # unstamped: from now on
        msg.pose = [float(v) for v in pose]
        self.setpoint_pub.publish(msg)


@pytest.mark.parametrize('qos', ['rclpy default', 'transient local'])
def test_an_outside_setpoint_with_either_qos_is_heard_and_approached_within_the_limits(
    start_node: Any, probe: Node, qos: str
) -> None:
    stage = load_stage()
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    loop = Loop(probe, _setpoint_qos(qos))
    loop.connect(node)
    held = loop.step()
    assert np.allclose(loop.applied_setpoint(held), loop.pose, atol=1e-12)  # holds the pose
    target = loop.pose.copy()
    target[0] += 0.2e-3
    loop.publish_setpoint(target)
    spin_until(probe, lambda: False, 0.3)  # the setpoint arrives before the next state
    applied, limited = [loop.pose], []
    for _ in range(150):
        status = loop.step()
        applied.append(loop.applied_setpoint(status))
        limited.append(status.setpoint_clamped)
    x = np.array(applied)[:, 0]
    velocity = np.diff(x) / DT_S
    v_max = stage.motion_limits.max_velocity[0]
    a_max = stage.motion_limits.max_acceleration[0]
    assert x[-1] == pytest.approx(target[0], abs=1e-12)  # heard and reached
    assert np.all(np.abs(velocity) <= v_max * EXACT)
    assert np.all(np.abs(np.diff(velocity)) <= a_max * DT_S * EXACT + 1e-12)
    assert limited[0] and not limited[-1]  # shaped while approaching, then passed unchanged
    assert np.all(np.diff(x) >= -1e-15)  # a monotonic approach, no overshoot


def test_a_controller_that_joins_after_a_latched_setpoint_holds_its_pose_until_one_arrives(
    start_node: Any, probe: Node
) -> None:
    loop = Loop(probe, _setpoint_qos('transient local'))
    target = loop.pose.copy()
    target[1] -= 0.1e-3
    loop.publish_setpoint(target)  # latched before the controller exists
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    loop.connect(node)
    for _ in range(20):
        assert np.allclose(loop.applied_setpoint(loop.step()), loop.pose, atol=1e-12)
    loop.publish_setpoint(target)
    spin_until(probe, lambda: False, 0.3)
    status = loop.step()
    assert loop.applied_setpoint(status)[1] < loop.pose[1]  # now it moves towards it


@pytest.mark.parametrize(('field', 'axis'), [('pose', 0), ('velocity', 2), ('acceleration', 5)])
def test_a_non_finite_setpoint_is_rejected_with_a_reason_and_the_previous_one_kept(
    start_node: Any, probe: Node, field: str, axis: int
) -> None:
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    loop = Loop(probe, _setpoint_qos('rclpy default'))
    diagnostics: list[DiagnosticArray] = []
    probe.create_subscription(
        DiagnosticArray, DIAGNOSTICS.name, diagnostics.append, qos_from_spec(DIAGNOSTICS)
    )
    loop.connect(node)
    assert not loop.step().setpoint_clamped
    bad = Setpoint()
    bad.pose = [float(v) for v in loop.pose]
    values = list(getattr(bad, field))
    values[axis] = float('nan')
    setattr(bad, field, values)
    loop.setpoint_pub.publish(bad)
    name = ('x', 'y', 'z', 'psi', 'phi', 'theta')[axis]
    reason = f'rejected: {field} {name} is nan (not finite)'
    node.wait_for_log(f'setpoint {reason}; the previous one stays', timeout_s=10.0)
    status = loop.step()
    assert status.setpoint_clamped  # the applied setpoint is not the requested one
    assert np.allclose(loop.applied_setpoint(status), loop.pose, atol=1e-12)

    def reported() -> bool:
        loop.step()
        return any(
            s.name == SETPOINT_STATUS and s.message == reason
            for array in diagnostics
            for s in array.status
        )

    assert spin_until(probe, reported, 10.0)


def test_a_second_sensors_publisher_on_the_domain_is_reported_as_an_error(
    start_node: Any, probe: Node
) -> None:
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    loop = Loop(probe, _setpoint_qos('rclpy default'))
    diagnostics: list[DiagnosticArray] = []
    probe.create_subscription(
        DiagnosticArray, DIAGNOSTICS.name, diagnostics.append, qos_from_spec(DIAGNOSTICS)
    )
    loop.connect(node)
    stages = [  # two graphs' stages
        probe.create_publisher(SensorReadings, SENSORS.name, qos_from_spec(SENSORS, 'publisher'))
        for _ in range(2)
    ]
    assert stages

    def errored() -> bool:
        loop.step()
        return any(
            s.name == GRAPH_STATUS
            and s.level == DiagnosticStatus.ERROR
            and '2 publishers on /positioner/sensors' in s.message
            for array in diagnostics
            for s in array.status
        )

    assert spin_until(probe, errored, 15.0)
    assert '2 publishers on /positioner/sensors: another graph on this ROS domain?' in (
        node.log_text()
    )


@pytest.mark.parametrize('max_s', [0.02, 0.0])
def test_a_stamped_moving_setpoint_is_carried_to_the_state_time_unless_turned_off(
    start_node: Any, probe: Node, max_s: float
) -> None:
    node = start_node(
        'positioner_control', 'controller', parameters={'setpoint_extrapolation_max_s': max_s}
    )
    node.wait_for_log('ready', timeout_s=20.0)
    loop = Loop(probe, _setpoint_qos('rclpy default'))
    loop.connect(node)
    velocity = np.array([1e-3, 0.0, 0.0, 0.0, 0.0, 0.0])  # 1 mm/s in x
    late_s = 5e-3  # every state is stamped 5 ms after the setpoint published with it
    errors = []
    for k in range(1, 120):
        setpoint = Setpoint()
        setpoint.header.stamp.sec, setpoint.header.stamp.nanosec = 100, k * 1_000_000
        setpoint.pose = [float(v) for v in loop.pose + velocity * k * DT_S]
        setpoint.velocity = [float(v) for v in velocity]
        loop.setpoint_pub.publish(setpoint)
        spin_until(probe, lambda: False, 0.01)
        state = PlatenState()
        state.header.stamp.sec = 100
        state.header.stamp.nanosec = k * 1_000_000 + int(late_s * 1e9)
        state.pose = [float(v) for v in loop.pose]
        state.valid = True
        state.sample_index = k
        loop.state_pub.publish(state)
        assert spin_until(probe, lambda k=k: loop._seen(k), 5.0)
        status = next(s for s in reversed(loop.statuses) if s.sample_index == k)
        wanted = loop.pose + velocity * (k * DT_S + (late_s if max_s else 0.0))
        errors.append(loop.applied_setpoint(status)[0] - wanted[0])
    # once the shaper has caught the moving stream up (the first few samples), the applied
    # setpoint is the motion at the state's own time, or the setpoint as stamped when off
    assert np.max(np.abs(errors[-40:])) < 1e-12
