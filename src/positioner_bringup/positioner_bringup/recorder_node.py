"""Recorder node: record chosen topics into a rosbag2 MCAP bag (``recorder`` executable).

Parameters: :data:`positioner_bringup.parameters.RECORDER_PARAMETERS` (``topics`` required;
``output`` a bag directory that must not exist; docs/parameters.md).
Subscriptions are generic and serialized (``raw=True``: bytes straight into the bag), each
with a deep reliable queue (``TopicSpec.qos_depth('recorder')``), served by an EventsExecutor
(cheaper per message than the single-threaded one; docs/bags.md has the measurement). Each
topic's type is discovered from the graph and re-checked every ``discovery_period_s`` for
topics that appear late; its offered QoS is filled in once its publishers appear. A message's
stamp is its receive time on the node clock (rosbag2's convention; sim time under
``use_sim_time``). Each subscription logs every change of its matched publishers
(``matched <topic>: N publisher(s)``); once a subscription has matched the publishers
``expect_publishers`` asks for (``topic=count``), the topic is listed on the latched
``/positioner/recorder/ready`` (positioner_description.topics.RECORDER_READY): a reader gets
only what a writer sends after the READER matched it, so a lockstep loop that starts once
its topics are listed there has its bag from sample 0. SIGINT/SIGTERM close the bag cleanly:
the messages already received by then are written first (drained for up to
``DRAIN_LIMIT_S``), so a recorder stopped right after its publishers loses nothing that
reached it.
"""

from __future__ import annotations

import signal
import sys
import time
from typing import Any

import rclpy
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from positioner_bag.errors import BagError
from positioner_bag.ros_types import message_class, qos_yaml
from positioner_bag.writer import BagWriter
from positioner_bringup.parameters import RECORDER_PARAMETERS
from positioner_description.errors import UnknownTopicError
from positioner_description.topics import RECORDER_DEPTH, RECORDER_READY, topic_by_name
from positioner_runtime.executor_node import (
    Spinner,
    StoppingExecutor,
    make_executor,
    spin_until_shutdown,
    spin_while_ok,
)
from positioner_runtime.parameter_node import declare_parameters
from positioner_runtime.qos_node import qos_from_spec, subscription_match_events

DRAIN_LIMIT_S = 2.0  # longest the recorder keeps writing queued messages after a stop signal
DRAIN_QUIET_S = 0.1  # ... and it stops sooner once no message has come for this long


def _duration(value: Any) -> dict[str, int]:
    ns = int(value.nanoseconds)
    return {'sec': ns // 10**9, 'nsec': ns % 10**9}


def recorder_depth(topic: str) -> int:
    """The reader queue [messages] of ``topic``: its spec's recorder depth, at least as deep as
    its publishers' history (positioner_description.topics), else :data:`RECORDER_DEPTH`."""
    try:
        return topic_by_name(topic).qos_depth('recorder')
    except UnknownTopicError:
        return RECORDER_DEPTH


def _qos_dict(qos: QoSProfile) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's (v8, integer enums) metadata form."""
    return {
        'history': int(qos.history),
        'depth': int(qos.depth),
        'reliability': int(qos.reliability),
        'durability': int(qos.durability),
        'deadline': _duration(qos.deadline),
        'lifespan': _duration(qos.lifespan),
        'liveliness': int(qos.liveliness),
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def expected_publishers(entries: list[str]) -> dict[str, int]:
    """``['/a=2', '']`` -> ``{'/a': 2}``: the ``expect_publishers`` parameter."""
    expected: dict[str, int] = {}
    for entry in (e for e in entries if e):
        topic, sep, count = entry.rpartition('=')
        if not sep or not topic or not count.strip().isdigit():
            raise ParameterException(
                f'expect_publishers: {entry!r} is not topic=count', ['expect_publishers']
            )
        expected[topic] = int(count)
    return expected


class RecorderNode(Node):
    """Generic serialized recorder writing through :class:`BagWriter`."""

    def __init__(self) -> None:
        super().__init__('recorder')
        declare_parameters(self, RECORDER_PARAMETERS)  # 'topics' has no default: required
        self.wanted: list[str] = list(self.get_parameter('topics').value or [])
        pairs = [p.split('=', 1) for p in self.get_parameter('custom_data').value or [] if p]
        custom = {k: v for k, v in (p if len(p) == 2 else (p[0], '') for p in pairs)}
        custom['topics'] = ','.join(self.wanted)
        self.bag = BagWriter(
            self.get_parameter('output').value,
            compression=self.get_parameter('compression').value,
            description=self.get_parameter('description').value,
            custom_data=custom,
        ).open()
        self.counts: dict[str, int] = {}
        self._system_clock = not self.get_parameter('use_sim_time').value
        self.dropped_before_clock = 0
        self.drained = 0
        self._subs: dict[str, Any] = {}
        self._offered_known: dict[str, bool] = {}  # publishers' QoS in the metadata yet
        self.expected = expected_publishers(list(self.get_parameter('expect_publishers').value))
        self.matched: dict[str, int] = {}
        self._ready: list[str] | None = None  # the topics announced last
        self._ready_pub = self.create_publisher(
            String, RECORDER_READY.name, qos_from_spec(RECORDER_READY, 'publisher')
        )
        self.announce_ready()
        self.create_timer(self.get_parameter('discovery_period_s').value, self.discover)
        self.create_timer(self.get_parameter('flush_period_s').value, self.bag.flush)
        self.discover()
        self.get_logger().info(f'recorder ready: {self.wanted} -> {self.bag.path}')

    def discover(self) -> None:
        """Subscribe to wanted topics that have appeared on the graph; fill in the offered QoS
        of topics subscribed before their publishers appeared."""
        self.fill_offered_qos()
        missing = [t for t in self.wanted if t not in self._subs]
        if not missing:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in missing:
            types = graph.get(topic)
            if types:
                self._subscribe(topic, types[0])

    def _subscribe(self, topic: str, msgtype: str) -> None:
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            self.get_logger().error(
                f'cannot record {topic}: type {msgtype} not importable '
                f'({exc}); source the workspace that builds it'
            )
            self._subs[topic] = None
            return
        infos = self.get_publishers_info_by_topic(topic)
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = bool(infos) and all(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
        )
        qos = QoSProfile(
            depth=recorder_depth(topic),
            reliability=(
                ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
            ),
            durability=(
                DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
            ),
        )
        offered = [_qos_dict(i.qos_profile) for i in infos]
        try:
            self.bag.add_topic(topic, msgtype, qos_yaml(offered))
        except BagError as exc:
            self.get_logger().error(f'cannot record {topic}: {exc}')
            self._subs[topic] = None
            return
        self.counts[topic] = 0
        self._offered_known[topic] = bool(offered)
        self._subs[topic] = self.create_subscription(
            cls,
            topic,
            lambda raw, t=topic: self.on_message(t, raw),
            qos,
            raw=True,
            event_callbacks=subscription_match_events(
                self, topic, lambda count, t=topic: self.on_matched(t, count)
            ),
        )
        self.get_logger().info(f'recording {topic} ({msgtype})')

    def on_matched(self, topic: str, count: int) -> None:
        """The subscription on ``topic`` (its reader) matches ``count`` publishers now."""
        self.matched[topic] = count
        self.announce_ready()

    def announce_ready(self) -> None:
        """Publish (latched) the expected topics whose subscription has matched its
        publishers, whenever that list changes."""
        ready = sorted(t for t, n in self.expected.items() if self.matched.get(t, 0) >= n)
        if ready == self._ready:
            return
        self._ready = ready
        self._ready_pub.publish(String(data=','.join(ready)))
        if self.expected and len(ready) == len(self.expected):
            self.get_logger().info(f'every expected publisher matched: {self.expected}')

    def fill_offered_qos(self) -> None:
        """Put the publishers' QoS of topics that had none when subscribed into the metadata.

        A topic can appear on the graph through a subscriber first (its publishers start
        later); its ``offered_qos_profiles`` are filled once a publisher is seen.
        """
        for topic in [t for t, known in self._offered_known.items() if not known]:
            infos = self.get_publishers_info_by_topic(topic)
            if infos:
                self.bag.set_offered_qos(
                    topic, qos_yaml([_qos_dict(i.qos_profile) for i in infos])
                )
                self._offered_known[topic] = True

    def on_message(self, topic: str, raw: bytes) -> None:
        """Write one serialized message stamped with its receive time [ns]."""
        # off sim time the ROS clock is the system clock: time_ns costs no Time object
        stamp = time.time_ns() if self._system_clock else self.get_clock().now().nanoseconds
        if stamp == 0:  # use_sim_time before the first /clock: no meaningful stamp yet
            self.dropped_before_clock += 1
            return
        self.bag.write_serialized(topic, raw, stamp)
        self.counts[topic] += 1

    def drain(self, executor: Spinner) -> None:
        """Write the messages that have arrived but not been handled yet.

        Spins until no message has come for ``DRAIN_QUIET_S`` or ``DRAIN_LIMIT_S`` has passed
        (a publisher that keeps publishing must not hold the stop up).
        """
        start = now = time.monotonic()
        total = sum(self.counts.values())
        first, last_change = total, now
        while now - last_change < DRAIN_QUIET_S and now - start < DRAIN_LIMIT_S:
            executor.spin_once(timeout_sec=0.01)
            now = time.monotonic()
            if sum(self.counts.values()) != total:
                total, last_change = sum(self.counts.values()), now
        self.drained = total - first

    def close(self) -> None:
        """Finish the bag and log what was recorded."""
        self.bag.close()
        extra = (
            f', {self.dropped_before_clock} dropped before the first /clock'
            if self.dropped_before_clock
            else ''
        )
        extra += f', {self.drained} written after the stop signal' if self.drained else ''
        # after SIGINT the context is gone: the ROS logger could no longer reach /rosout
        print(f'recorder: bag closed: {self.bag.path} {self.counts}{extra}', file=sys.stderr)


def main(args: list[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM, then close the bag."""
    # our own SIGINT handler: rclpy's would shut the context down before the queue is drained;
    # this one covers the start-up, spin_until_shutdown's StopOnce takes over for the loop
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[bool] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.append(True))
    try:
        node = RecorderNode()
    except (BagError, ParameterException, ParameterUninitializedException) as exc:
        print(f'recorder: error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1

    def record(executor: StoppingExecutor) -> None:
        # ends at the stop signal, before the spin that would shut rclpy down (the
        # StoppingExecutor's next spin_once once a stop is requested) ...
        spin_while_ok(executor, lambda: bool(stop) or executor.stop_requested)
        if rclpy.ok():
            # ... so the queue is drained on the executor it wraps, which spins on
            node.drain(executor.executor)
            node.fill_offered_qos()

    return spin_until_shutdown(
        node, executor=make_executor('events'), work=record, on_shutdown=node.close
    )


if __name__ == '__main__':
    sys.exit(main())
