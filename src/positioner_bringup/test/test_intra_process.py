"""In-process delivery between composed nodes, with real Fast DDS for everything outside.

Nodes of this test process are attached to one ``IntraProcess``; the subscribers outside the
process are ``python -c`` children (their own DDS participants, the test session's domain).
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Int64

from positioner_bringup.intra_process_node import IntraProcess
from positioner_msgs.msg import CoilCurrents

pytestmark = pytest.mark.ros

N = 200
RELIABLE = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=3, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

EXTERNAL_SUBSCRIBER = """
import json, sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int64
rclpy.init()
node = rclpy.create_node('external_subscriber')
got = []
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
sub = node.create_subscription(Int64, sys.argv[1], lambda m: got.append(m.data), qos)
end = time.monotonic() + 30
while sub.get_publisher_count() < 1 and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print('matched' if sub.get_publisher_count() else 'never matched', flush=True)
while len(got) < int(sys.argv[2]) and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps(got), flush=True)
node.destroy_node()
rclpy.shutdown()
"""

EXTERNAL_PUBLISHER = """
import sys, time, rclpy
from std_msgs.msg import Int64
rclpy.init()
node = rclpy.create_node('external_publisher')
pub = node.create_publisher(Int64, sys.argv[1], 10)
end = time.monotonic() + 30
while time.monotonic() < end:
    pub.publish(Int64(data=-1))
    time.sleep(0.05)
"""


@pytest.fixture(scope='module')
def context() -> Iterator[None]:
    rclpy.init()
    try:
        yield
    finally:
        rclpy.try_shutdown()


@pytest.fixture
def nodes(context: None, request: pytest.FixtureRequest) -> Iterator[Callable[[str], Node]]:
    made: list[Node] = []
    prefix = request.node.name.replace('[', '_').replace(']', '_')[:40]

    def make(name: str) -> Node:
        node = rclpy.create_node(f'{prefix}_{name}')
        made.append(node)
        return node

    yield make
    for node in made:
        node.destroy_node()


def _topic(name: str) -> str:
    return f'/intra_test/{name}'


def _wait(predicate: Callable[[], bool], timeout_s: float = 20.0, spin: Any = None) -> bool:
    end = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < end:
        if spin is not None:
            spin.spin_once(timeout_sec=0.05)
        else:
            time.sleep(0.05)
    return predicate()


def _attached(*attach: Node) -> IntraProcess:
    """In-process delivery among ``attach``, attached in that order."""
    intra = IntraProcess()
    for node in attach:
        intra.add_node(node)
    return intra


def _events_executor(*spun: Node) -> EventsExecutor:
    executor = EventsExecutor()
    for node in spun:
        executor.add_node(node)
    return executor


def _child(script: str, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, '-c', script, *args], stdout=subprocess.PIPE, text=True
    )


def test_a_local_subscriber_gets_the_published_object_before_publish_returns(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('direct')
    got: list[Any] = []
    sub_node, pub_node = nodes('sub'), nodes('pub')
    sub_node.create_subscription(Int64, topic, got.append, RELIABLE)
    pub = pub_node.create_publisher(Int64, topic, RELIABLE)
    intra = _attached(sub_node, pub_node)
    msg = Int64(data=7)
    pub.publish(msg)
    assert got == [msg] and got[0] is msg  # no copy, no executor, no DDS
    assert intra.bypassed() == [topic]
    # the process' DDS subscription on the topic is gone; the counts keep their meaning
    assert pub_node.count_subscribers(topic) == 0
    assert pub.get_subscription_count() == 1


def test_an_external_subscriber_gets_every_message_over_dds_and_locals_get_each_once(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('external')
    got: list[int] = []
    sub_node, pub_node = nodes('sub'), nodes('pub')
    sub_node.create_subscription(Int64, topic, lambda m: got.append(m.data), RELIABLE)
    pub = pub_node.create_publisher(Int64, topic, QoSProfile(depth=1000))
    _delivery = _attached(sub_node, pub_node)
    executor = _events_executor(sub_node, pub_node)
    child = _child(EXTERNAL_SUBSCRIBER, topic, str(N))
    try:
        assert _wait(lambda: pub.get_subscription_count() == 2), 'external never matched'
        assert child.stdout is not None
        assert child.stdout.readline().strip() == 'matched'  # the reverse match: its reader
        for i in range(N):
            pub.publish(Int64(data=i))
            executor.spin_once(timeout_sec=0.0)  # nothing may arrive twice through here
        out, _ = child.communicate(timeout=40)
    finally:
        child.kill()
        executor.shutdown()
    assert json.loads(out) == list(range(N))
    _wait(lambda: False, 0.3, executor)
    assert got == list(range(N))


def test_a_raw_subscriber_gets_the_serialized_message_once_per_publish(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('raw')
    raw: list[bytes] = []
    typed: list[Any] = []
    sub_node, pub_node = nodes('sub'), nodes('pub')
    sub_node.create_subscription(CoilCurrents, topic, raw.append, RELIABLE, raw=True)
    sub_node.create_subscription(CoilCurrents, topic, typed.append, RELIABLE)
    pub = pub_node.create_publisher(CoilCurrents, topic, RELIABLE)
    _delivery = _attached(sub_node, pub_node)
    msg = CoilCurrents()
    for k in range(3):  # one reused message object, as the controller does
        msg.sample_index = k
        msg.current = [0.1 * k] * 8
        pub.publish(msg)
        assert raw[-1] == serialize_message(msg)
    assert len(raw) == 3 and len(typed) == 3
    decoded = [deserialize_message(b, CoilCurrents).sample_index for b in raw]
    assert decoded == [0, 1, 2]


def test_raw_subscribers_can_stay_on_dds_and_then_get_every_message_through_the_executor(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('raw_dds')
    raw: list[bytes] = []
    typed: list[Any] = []
    sub_node, pub_node = nodes('sub'), nodes('pub')
    raw_sub = sub_node.create_subscription(
        Int64, topic, raw.append, QoSProfile(depth=100), raw=True
    )
    sub_node.create_subscription(Int64, topic, typed.append, RELIABLE)
    pub = pub_node.create_publisher(Int64, topic, QoSProfile(depth=100))
    intra = IntraProcess(raw='dds')
    intra.add_node(sub_node)
    intra.add_node(pub_node)
    executor = EventsExecutor()
    executor.add_node(sub_node)
    try:
        assert _wait(lambda: pub_node.count_subscribers(topic) == 1)
        # both ends of the one DDS connection (the raw reader; the writer: 1 DDS + 1 local)
        assert _wait(lambda: raw_sub.get_publisher_count() == 1)
        assert _wait(lambda: pub.get_subscription_count() == 2)
        for i in range(10):
            pub.publish(Int64(data=i))
        assert len(typed) == 10 and not raw  # local at once; the raw one needs the executor
        assert _wait(lambda: len(raw) == 10, spin=executor)
    finally:
        executor.shutdown()
    assert [deserialize_message(b, Int64).data for b in raw] == list(range(10))
    assert [m.data for m in typed] == list(range(10))


def test_a_late_local_subscriber_gets_the_latched_history_of_a_transient_local_publisher(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('latched')
    pub_node, sub_node = nodes('pub'), nodes('sub')
    pub = pub_node.create_publisher(Int64, topic, LATCHED)
    _delivery = _attached(pub_node, sub_node)
    msg = Int64()
    for i in range(5):  # a reused object: the history must hold copies
        msg.data = i
        pub.publish(msg)
    late: list[int] = []
    volatile: list[int] = []
    sub_node.create_subscription(Int64, topic, lambda m: late.append(m.data), LATCHED)
    sub_node.create_subscription(Int64, topic, lambda m: volatile.append(m.data), RELIABLE)
    assert late == [2, 3, 4]  # the publisher's depth 3
    assert volatile == []
    msg.data = 5
    pub.publish(msg)
    assert late == [2, 3, 4, 5] and volatile == [5]


def test_qos_matching_follows_dds_a_reliable_subscriber_hears_no_best_effort_publisher(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('qos')
    reliable: list[Any] = []
    best_effort: list[Any] = []
    node = nodes('both')
    node.create_subscription(Int64, topic, reliable.append, RELIABLE)
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Int64, topic, best_effort.append, qos)
    pub = node.create_publisher(Int64, topic, qos)
    IntraProcess().add_node(node)
    pub.publish(Int64(data=1))
    assert len(best_effort) == 1 and reliable == []


def test_nested_publishes_are_delivered_depth_first_and_same_topic_ones_after_the_delivery(
    nodes: Callable[[str], Node],
) -> None:
    first, second = _topic('first'), _topic('second')
    order: list[str] = []
    a, b = nodes('a'), nodes('b')
    pub_first = a.create_publisher(Int64, first, RELIABLE)
    pub_second = b.create_publisher(Int64, second, RELIABLE)

    def relay(msg: Int64) -> None:
        order.append(f'relay {msg.data}')
        pub_second.publish(Int64(data=msg.data))
        if msg.data == 0:  # a callback publishing on the topic it receives
            pub_first.publish(Int64(data=1))
        order.append(f'relay {msg.data} done')

    b.create_subscription(Int64, first, relay, RELIABLE)
    a.create_subscription(Int64, first, lambda m: order.append(f'a {m.data}'), RELIABLE)
    a.create_subscription(Int64, second, lambda m: order.append(f'second {m.data}'), RELIABLE)
    intra = IntraProcess()
    intra.add_node(b)  # b's relay is the first subscription of the topic
    intra.add_node(a)
    pub_first.publish(Int64(data=0))
    assert order == [
        'relay 0',
        'second 0',  # depth-first: inside relay's publish
        'relay 0 done',
        'a 0',  # every subscriber sees 0 before 1
        'relay 1',
        'second 1',
        'relay 1 done',
        'a 1',
    ]


def test_a_publish_from_another_thread_is_delivered_in_the_executor_thread(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('thread')
    got: list[tuple[int, int]] = []
    sub_node, pub_node = nodes('sub'), nodes('pub')
    sub_node.create_subscription(
        Int64, topic, lambda m: got.append((m.data, threading.get_ident())), QoSProfile(depth=10)
    )
    pub = pub_node.create_publisher(Int64, topic, QoSProfile(depth=10))
    _delivery = _attached(sub_node, pub_node)
    executor = _events_executor(sub_node, pub_node)
    msg = Int64()

    def publish_all() -> None:
        for i in range(5):
            msg.data = i  # reused: the hand-over must copy
            pub.publish(msg)

    try:
        worker = threading.Thread(target=publish_all)
        worker.start()
        worker.join()
        assert got == []
        assert _wait(lambda: len(got) == 5, spin=executor)
    finally:
        executor.shutdown()
    assert [d for d, _ in got] == list(range(5))
    assert {t for _, t in got} == {threading.get_ident()}


def test_external_publishers_on_a_bypassed_topic_are_reported(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('external_pub')
    got: list[Any] = []
    node = nodes('both')
    node.create_subscription(Int64, topic, got.append, QoSProfile(depth=10))
    node.create_publisher(Int64, topic, QoSProfile(depth=10))
    intra = _attached(node)
    heard: list[Any] = []
    listener = nodes('listener')  # not attached: a plain DDS subscriber of this process
    listener.create_subscription(Int64, topic, heard.append, QoSProfile(depth=10))
    executor = _events_executor(listener)
    child = _child(EXTERNAL_PUBLISHER, topic)
    try:
        assert _wait(lambda: intra.external_publishers() == {topic: 1})
        assert _wait(lambda: bool(heard), spin=executor), 'the external publisher never arrived'
        rclpy.spin_once(node, timeout_sec=0.1)
        assert got == []  # documented: not heard by the composed subscribers
    finally:
        child.kill()
        child.wait()
        executor.shutdown()


def test_the_switch_off_variable_disables_it(monkeypatch: pytest.MonkeyPatch) -> None:
    from positioner_bringup.intra_process_node import ENV_SWITCH, enabled

    monkeypatch.setenv(ENV_SWITCH, '0')
    assert not enabled()
    monkeypatch.setenv(ENV_SWITCH, '1')
    assert enabled()
    monkeypatch.delenv(ENV_SWITCH)
    assert enabled()


def test_a_subscription_created_after_attaching_is_converted_at_creation(
    nodes: Callable[[str], Node], tmp_path: Path
) -> None:
    topic = _topic('late')
    node = nodes('both')
    pub = node.create_publisher(Int64, topic, RELIABLE)
    _delivery = _attached(node)
    got: list[Any] = []
    sub = node.create_subscription(Int64, topic, got.append, RELIABLE)
    pub.publish(Int64(data=3))
    assert [m.data for m in got] == [3]
    assert sub.get_publisher_count() == 1
    node.destroy_subscription(sub)  # unregistered: no further deliveries
    pub.publish(Int64(data=4))
    assert [m.data for m in got] == [3]


def test_a_publish_method_the_node_cached_before_attaching_still_delivers_locally(
    nodes: Callable[[str], Node],
) -> None:
    topic = _topic('cached')
    intra = IntraProcess()  # before the nodes, as the composed runner does
    got: list[Any] = []
    node = nodes('both')
    node.create_subscription(Int64, topic, got.append, RELIABLE)
    publish = node.create_publisher(Int64, topic, RELIABLE).publish  # cached, as nodes do
    intra.add_node(node)
    publish(Int64(data=9))
    assert [m.data for m in got] == [9]
