"""The trajectory node starts from the measured pose over real DDS (node process, probe here)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rclpy.node import Node

from positioner_bringup.pytest_plugin import spin_until
from positioner_control.trajectory_node import qos_from_spec
from positioner_description import load_stage
from positioner_description.topics import SETPOINT_SUBSCRIPTION, STATE
from positioner_msgs.msg import PlatenState, Setpoint

pytestmark = pytest.mark.ros

RATE_HZ = 500.0


@pytest.mark.parametrize('profile', ['lissajous', 'takeoff'])
def test_the_profile_begins_at_the_pose_the_estimator_reports_and_never_jumps(
    start_node: Any, probe: Node, profile: str
) -> None:
    stage = load_stage()
    measured = np.array(stage.operating_pose)
    measured[:3] = (2e-4, -1e-4, stage.travel_lower[2] + 5e-6)  # resting, a little off
    received: list[Setpoint] = []
    sub = probe.create_subscription(
        Setpoint, SETPOINT_SUBSCRIPTION.name, received.append, qos_from_spec(SETPOINT_SUBSCRIPTION)
    )
    state_pub = probe.create_publisher(PlatenState, STATE.name, qos_from_spec(STATE))
    node = start_node(
        'positioner_control', 'trajectory', parameters={'profile': profile, 'rate_hz': RATE_HZ}
    )
    node.wait_for_log('ready', timeout_s=20.0)
    assert spin_until(probe, lambda: sub.get_publisher_count() > 0, 15.0)
    assert spin_until(probe, lambda: state_pub.get_subscription_count() > 0, 15.0)
    assert not received  # nothing before the pose is known
    state = PlatenState()
    state.pose = [float(v) for v in measured]
    state.valid = True
    state_pub.publish(state)
    node.wait_for_log('starting from the measured pose', timeout_s=10.0)
    assert spin_until(probe, lambda: len(received) > 200, 10.0)
    poses = np.array([m.pose for m in received])
    assert np.allclose(poses[0], measured, rtol=0.0, atol=1e-15)
    assert np.array_equal(np.array(received[0].velocity), np.zeros(6))
    # consecutive published setpoints (ticks may be skipped under load: at most a few)
    steps = np.abs(np.diff(poses, axis=0))
    assert np.all(steps <= stage.motion_limits.max_velocity * 10 / RATE_HZ)
