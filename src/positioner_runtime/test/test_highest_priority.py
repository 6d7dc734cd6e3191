"""Several nodes in one process (the loop host): the one shared thread runs at the highest
realtime_priority asked for, and the process is pinned to every CPU a node asks for."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from positioner_runtime.executor_node import affinity_of_nodes, apply_highest_priority
from positioner_runtime.ros_node import declare_cpu_affinity, declare_realtime_priority

pytestmark = pytest.mark.ros


@pytest.fixture
def nodes() -> Iterator[list[Node]]:
    rclpy.init()
    made = []
    try:
        for name, priority in (('low', 5), ('high', 12), ('normal', 0)):
            node = Node(name, parameter_overrides=[Parameter('realtime_priority', value=priority)])
            declare_realtime_priority(node)
            made.append(node)
        made.append(Node('undeclared'))  # a node without the parameter asks for nothing
        yield made
    finally:
        for node in made:
            node.destroy_node()
        rclpy.try_shutdown()


def test_the_calling_thread_gets_the_highest_priority_of_the_process_nodes(
    nodes: list[Node],
) -> None:
    main_policy = os.sched_getscheduler(0)
    seen: dict[str, object] = {}

    def shared_thread() -> None:
        seen['reason'] = apply_highest_priority(nodes)
        seen['policy'] = os.sched_getscheduler(0)
        seen['priority'] = os.sched_getparam(0).sched_priority

    thread = threading.Thread(target=shared_thread)
    thread.start()
    thread.join()
    if seen['reason'] is None:  # permitted (this container allows SCHED_FIFO)
        assert (seen['policy'], seen['priority']) == (os.SCHED_FIFO, 12)
    else:  # refused: the reason says how to allow it; the thread kept its policy
        assert 'ulimit -r' in str(seen['reason']) and seen['policy'] == main_policy
    assert os.sched_getscheduler(0) == main_policy


def test_no_priority_is_applied_when_every_node_asks_for_0(nodes: list[Node]) -> None:
    seen: dict[str, object] = {}

    def shared_thread() -> None:
        seen['reason'] = apply_highest_priority(nodes[2:])
        seen['policy'] = os.sched_getscheduler(0)

    thread = threading.Thread(target=shared_thread)
    thread.start()
    thread.join()
    assert seen == {'reason': None, 'policy': os.SCHED_OTHER}


def test_the_process_is_pinned_to_every_cpu_any_of_its_nodes_names() -> None:
    rclpy.init()
    made: list[Node] = []
    try:
        for name, cpus in (('stage', '1'), ('estimator', '0,1'), ('free', ''), ('other', '3')):
            node = Node(name, parameter_overrides=[Parameter('cpu_affinity', value=cpus)])
            declare_cpu_affinity(node)
            made.append(node)
        made.append(Node('undeclared'))
        assert affinity_of_nodes(made) == {0, 1, 3}
        assert affinity_of_nodes(made[2:3] + made[4:]) == frozenset()
    finally:
        for node in made:
            node.destroy_node()
        rclpy.try_shutdown()
