"""Echo node: republish every message of one type from ``in_topic`` on ``out_topic``.

Used by the smoke graph and by the cross-process message tests. Parameters:
``type`` (e.g. 'positioner_msgs/msg/SensorReadings'), ``in_topic``, ``out_topic``, ``depth``.
Logs 'ready' once its publisher and subscription exist.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from positioner_bringup.errors import BringupError
from positioner_runtime.executor_node import make_executor, spin_until_shutdown


def import_type(type_name: str) -> Any:
    """Message class of ``pkg/msg/Type``."""
    parts = type_name.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise BringupError(f'type must look like pkg/msg/Type, got {type_name!r}')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError) as exc:
        raise BringupError(f'cannot import ROS type {type_name!r}: {exc}') from exc


class EchoNode(Node):
    def __init__(self) -> None:
        super().__init__('echo')
        type_name = str(self.declare_parameter('type', 'std_msgs/msg/String').value)
        in_topic = str(self.declare_parameter('in_topic', 'echo_in').value)
        out_topic = str(self.declare_parameter('out_topic', 'echo_out').value)
        depth = int(self.declare_parameter('depth', 100).value)
        msg_type = import_type(type_name)
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.count = 0
        self._pub = self.create_publisher(msg_type, out_topic, qos)
        self._sub = self.create_subscription(msg_type, in_topic, self._on_msg, qos)
        self.get_logger().info(f'ready: {type_name} {in_topic} -> {out_topic}')

    def _on_msg(self, msg: Any) -> None:
        self.count += 1
        self._pub.publish(msg)


def main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = EchoNode()
    return spin_until_shutdown(
        node,
        executor=make_executor('single'),
        on_shutdown=lambda: print(f'echoed {node.count} messages', flush=True),
    )


if __name__ == '__main__':
    sys.exit(main())
