"""Every positioner_msgs message crosses between two processes over real Fast DDS, unchanged.

The test process publishes a randomly filled message; an ``echo_node`` child process (its own
DDS participant) republishes it; the test receives the echo and compares field by field.
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

import positioner_msgs.msg as pmsg
from positioner_bringup.msg_fill import fill_random
from positioner_bringup.processes import NodeProcess

MESSAGE_TYPES = [
    pmsg.SensorReadings,
    pmsg.PlatenState,
    pmsg.Setpoint,
    pmsg.CoilCurrents,
    pmsg.ControllerStatus,
    pmsg.DriverStatus,
]
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def test_node() -> Iterator[Node]:
    rclpy.init()
    node = rclpy.create_node('cross_process_test')
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _echo_once(node: Node, cls: Any, sent: Any, in_topic: str, out_topic: str) -> Any:
    received: list[Any] = []
    pub = node.create_publisher(cls, in_topic, QOS)
    sub = node.create_subscription(cls, out_topic, received.append, QOS)
    try:
        deadline = time.monotonic() + 20.0
        next_send = 0.0
        while not received and time.monotonic() < deadline:
            # publish until the echo is matched both ways and answers
            if pub.get_subscription_count() > 0 and time.monotonic() >= next_send:
                pub.publish(sent)
                next_send = time.monotonic() + 0.5
            rclpy.spin_once(node, timeout_sec=0.05)
        return received[0] if received else None
    finally:
        node.destroy_publisher(pub)
        node.destroy_subscription(sub)


@pytest.mark.parametrize('cls', MESSAGE_TYPES, ids=[c.__name__ for c in MESSAGE_TYPES])
def test_message_crosses_to_another_process_and_back_unchanged(
    cls: Any, test_node: Node, start_node: Callable[..., NodeProcess]
) -> None:
    type_name = f'positioner_msgs/msg/{cls.__name__}'
    in_topic, out_topic = f'/xproc/{cls.__name__}/in', f'/xproc/{cls.__name__}/out'
    echo = start_node(
        'positioner_bringup',
        'echo_node',
        parameters={'type': type_name, 'in_topic': in_topic, 'out_topic': out_topic},
        label=f'echo_{cls.__name__}',
    )
    echo.wait_for_log('ready', timeout_s=20.0)
    sent = fill_random(cls(), random.Random(sum(map(ord, cls.__name__))))
    assert sent != cls()
    echoed = _echo_once(test_node, cls, sent, in_topic, out_topic)
    assert echoed is not None, f'no echo within 20 s; echo log:\n{echo.log_tail()}'
    assert echoed == sent
    assert echo.is_running()
