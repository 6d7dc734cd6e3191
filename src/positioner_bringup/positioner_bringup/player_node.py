"""Player node: publish a bag's topics back, serialized (``player`` executable).

Parameters: :data:`positioner_bringup.parameters.PLAYER_PARAMETERS` (docs/parameters.md):
``bag``, ``topics`` (empty = all), ``mode``, ``rate`` (realtime speed factor), ``lockstep_topic``
and ``answer_topic``, ``wait_for_subscribers`` (publish only once every topic has that many
subscribers, up to ``wait_timeout_s``), ``start_file`` (when set, the first message waits, up to
``wait_timeout_s``, until this file exists: a supervisor creates it once every process reports
its connections matched).
Lockstep: after each message on ``lockstep_topic`` the player waits for a message on
``answer_topic`` whose ``sample_index`` is at least the sent one (or the timeout).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from positioner_bag.errors import BagError
from positioner_bag.reader import open_bag
from positioner_bag.ros_types import message_class
from positioner_bringup.parameters import PLAYER_MODES, PLAYER_PARAMETERS
from positioner_runtime.executor_node import (
    Spinner,
    make_executor,
    spin_for,
    spin_until,
    spin_until_deadline,
    spin_until_shutdown,
)
from positioner_runtime.parameter_node import declare_parameters

MODES = PLAYER_MODES


class PlayerNode(Node):
    """Publishes the raw CDR bytes of a bag's messages."""

    def __init__(self) -> None:
        super().__init__('player')
        try:
            declare_parameters(self, PLAYER_PARAMETERS)
        except ParameterException as error:  # a wrong type or a value out of range
            raise BagError(f'player: {error}') from error
        self.mode = str(self.get_parameter('mode').value)
        if self.mode not in MODES:
            raise BagError(f'player: unknown mode {self.mode!r}; use one of {MODES}')
        self.rate = float(self.get_parameter('rate').value)
        if self.rate <= 0:
            raise BagError(f'player: rate must be > 0, got {self.rate}')
        self.bag = open_bag(str(self.get_parameter('bag').value))
        listed = [t for t in self.get_parameter('topics').value or [] if t]
        chosen = listed or list(self.bag.topics)
        # transient local matches volatile AND latched subscribers (e.g. /positioner/setpoint)
        qos = QoSProfile(
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        answer_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs: dict[str, Any] = {}
        self.classes: dict[str, Any] = {}
        for topic in chosen:
            info = self.bag.topics.get(topic)
            if info is None or not info.message_count:
                continue
            self.classes[topic] = message_class(info.msgtype)
            self.pubs[topic] = self.create_publisher(self.classes[topic], topic, qos)
        self.lockstep_topic = str(self.get_parameter('lockstep_topic').value)
        self.answer_timeout_s = float(self.get_parameter('answer_timeout_s').value)
        self.last_answer = -1
        self.timeouts = 0
        self.answer_sub: Any = None
        if self.mode == 'lockstep':
            answer = str(self.get_parameter('answer_topic').value)
            graph = dict(self.get_topic_names_and_types())
            answer_type = (graph.get(answer) or ['positioner_msgs/msg/CoilCurrents'])[0]
            self.answer_sub = self.create_subscription(
                message_class(answer_type), answer, self.on_answer, answer_qos
            )
        self.get_logger().info(
            f'player ready: {self.bag.path} mode={self.mode} topics={list(self.pubs)}'
        )

    def on_answer(self, msg: Any) -> None:
        """Remember the newest answered ``sample_index``."""
        self.last_answer = max(self.last_answer, int(msg.sample_index))


POLL_S = 0.05
"""Longest one spin of the player's waits [s] (graph changes wake no executor)."""


def _wait_to_start(node: PlayerNode, executor: Spinner) -> None:
    """Wait for ``wait_for_subscribers`` matches, then for ``start_file`` (if set)."""
    need = int(node.get_parameter('wait_for_subscribers').value)
    end = time.monotonic() + float(node.get_parameter('wait_timeout_s').value)

    def matched() -> bool:
        answered = node.answer_sub is None or node.answer_sub.get_publisher_count() > 0
        return answered and all(p.get_subscription_count() >= need for p in node.pubs.values())

    if need > 0 and spin_until_deadline(executor, end, matched, POLL_S):
        # the matches we cannot see (e.g. estimator -> controller) complete meanwhile
        spin_for(executor, 0.5, POLL_S)
    start_file = str(node.get_parameter('start_file').value)
    if not start_file:
        return
    if not spin_until_deadline(executor, end, Path(start_file).exists, 0.01):
        raise BagError(
            f'start file {start_file} not created within wait_timeout_s '
            f'({node.get_parameter("wait_timeout_s").value} s)'
        )


def play(node: PlayerNode, executor: Spinner) -> int:
    """Publish every message of the chosen topics; return how many were sent."""
    _wait_to_start(node, executor)
    sent = 0
    first: int | None = None
    t0 = time.monotonic()
    for item in node.bag.messages(list(node.pubs), decode=False):
        if not rclpy.ok():
            break
        first = item.stamp_ns if first is None else first
        if node.mode == 'realtime':
            due = t0 + (item.stamp_ns - first) / 1e9 / node.rate
            spin_for(executor, due - time.monotonic(), POLL_S)
        node.pubs[item.topic].publish(bytes(item.data))
        sent += 1
        if node.mode == 'lockstep' and item.topic == node.lockstep_topic:
            index = int(
                deserialize_message(bytes(item.data), node.classes[item.topic]).sample_index
            )
            if not spin_until(
                executor, lambda i=index: node.last_answer >= i, node.answer_timeout_s, 0.01
            ):
                node.timeouts += 1
        elif sent % 100 == 0:
            executor.spin_once(timeout_sec=0.0)
    spin_for(executor, 0.5, POLL_S)  # let the middleware deliver the tail
    return sent


def main(args: list[str] | None = None) -> int:
    """Play the bag once, then exit (0; 1 on bad parameters or bag)."""
    rclpy.init(args=args)
    try:
        node = PlayerNode()
    except (BagError, ImportError, AttributeError) as exc:
        print(f'player: error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1

    def play_once(executor: Any) -> int:
        try:
            sent = play(node, executor)
        except BagError as exc:
            print(f'player: error: {exc}', file=sys.stderr)
            return 1
        print(
            f'player: done, {sent} messages sent, {node.timeouts} lockstep timeouts',
            file=sys.stderr,
        )
        return 0

    return spin_until_shutdown(node, executor=make_executor('single'), work=play_once)


if __name__ == '__main__':
    sys.exit(main())
