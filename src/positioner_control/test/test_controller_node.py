"""Controller node over real DDS: states in from this process, currents out from the node's."""

from __future__ import annotations

import os
from dataclasses import replace
from typing import Any

import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from positioner_bringup.pytest_plugin import spin_until as _spin_until
from positioner_control.controller_node import qos_from_spec
from positioner_description import load_stage
from positioner_description.topics import topic_by_name
from positioner_msgs.msg import CoilCurrents, ControllerStatus, PlatenState, Setpoint
from positioner_runtime.affinity import thread_affinities
from positioner_runtime.scheduling import dds_threads, fifo_threads

pytestmark = pytest.mark.ros


def _call(node: Node, client: Any, request: Any) -> Any:
    assert client.wait_for_service(timeout_sec=15.0)
    future = client.call_async(request)
    assert _spin_until(node, future.done, 10.0)
    return future.result()


def test_each_state_gets_one_current_command_with_its_sample_index(
    start_node: Any, probe: Node
) -> None:
    stage = load_stage()
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    received: list[CoilCurrents] = []
    statuses: list[ControllerStatus] = []
    state_pub = probe.create_publisher(
        PlatenState, '/positioner/state', qos_from_spec(topic_by_name('/positioner/state'))
    )
    currents_sub = probe.create_subscription(
        CoilCurrents,
        '/positioner/coil_currents',
        received.append,
        qos_from_spec(topic_by_name('/positioner/coil_currents')),
    )
    status_sub = probe.create_subscription(
        ControllerStatus,
        '/positioner/controller/status',
        statuses.append,
        qos_from_spec(topic_by_name('/positioner/controller/status')),
    )
    assert _spin_until(probe, lambda: state_pub.get_subscription_count() > 0, 15.0)
    assert _spin_until(
        probe, lambda: probe.count_publishers('/positioner/coil_currents') > 0, 15.0
    )
    # both ends of each connection: the node's side from its match log, the probe's counts
    node.wait_for_matches('/positioner/state', 'publisher', 1, timeout_s=15.0)
    node.wait_for_matches('/positioner/coil_currents', 'subscriber', 1, timeout_s=15.0)
    node.wait_for_matches('/positioner/controller/status', 'subscriber', 1, timeout_s=15.0)
    assert _spin_until(probe, lambda: currents_sub.get_publisher_count() > 0, 15.0)
    assert _spin_until(probe, lambda: status_sub.get_publisher_count() > 0, 15.0)
    for index in range(100, 120):
        state = PlatenState()
        state.pose = [float(v) for v in stage.operating_pose]
        state.valid = True
        state.sample_index = index
        state_pub.publish(state)
        assert _spin_until(probe, lambda i=index: any(m.sample_index == i for m in received), 5.0)
    indices = [m.sample_index for m in received]
    assert indices == list(range(100, 120))
    hover = received[-1].current
    assert [round(c, 6) for c in hover[4:]] == [0.055] * 4
    assert _spin_until(probe, lambda: len(statuses) >= 20, 5.0)
    assert statuses[-1].controller == 'asmc'
    assert abs(statuses[-1].coil_power - 0.0477) < 1e-3
    assert not statuses[-1].setpoint_clamped


def test_a_bad_gain_is_rejected_with_a_reason_and_reset_answers(
    start_node: Any, probe: Node
) -> None:
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    params = probe.create_client(SetParameters, '/controller/set_parameters')
    bad = SetParameters.Request()
    bad.parameters = [Parameter('lambda_gain', value=[-1.0] * 6).to_parameter_msg()]
    result = _call(probe, params, bad).results[0]
    assert not result.successful
    assert 'lambda_gain' in result.reason
    good = SetParameters.Request()
    good.parameters = [
        Parameter('k_gain', value=[30.0] * 6).to_parameter_msg(),
        Parameter('controller', value='pid').to_parameter_msg(),
    ]
    assert all(r.successful for r in _call(probe, params, good).results)
    wrong = SetParameters.Request()
    wrong.parameters = [Parameter('controller', value='lqr').to_parameter_msg()]
    assert not _call(probe, params, wrong).results[0].successful
    reset = probe.create_client(Trigger, '/controller/reset_adaptation')
    response = _call(probe, reset, Trigger.Request())
    assert response.success


def _setpoint_at(y_m: float, stamp_ns: int) -> Setpoint:
    msg = Setpoint()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    pose = [float(v) for v in load_stage().operating_pose]
    pose[1] = y_m
    msg.pose = pose
    return msg


def test_each_state_gets_the_newest_setpoint_stamped_not_later_than_it(
    start_node: Any, probe: Node
) -> None:
    """Exact stamp match; future setpoints wait until due; unstamped ones apply at once."""
    stage = load_stage()
    node = start_node('positioner_control', 'controller')
    node.wait_for_log('ready', timeout_s=20.0)
    statuses: list[ControllerStatus] = []
    state_pub = probe.create_publisher(
        PlatenState, '/positioner/state', qos_from_spec(topic_by_name('/positioner/state'))
    )
    setpoint_pub = probe.create_publisher(
        Setpoint,
        '/positioner/setpoint',
        qos_from_spec(replace(topic_by_name('/positioner/setpoint'), depth=10)),
    )
    status_sub = probe.create_subscription(
        ControllerStatus,
        '/positioner/controller/status',
        statuses.append,
        qos_from_spec(topic_by_name('/positioner/controller/status')),
    )
    assert _spin_until(
        probe,
        lambda: (
            state_pub.get_subscription_count() > 0
            and setpoint_pub.get_subscription_count() > 0
            and probe.count_publishers('/positioner/controller/status') > 0
        ),
        15.0,
    )
    ms = 1_000_000
    base = 50 * 1_000_000_000
    # (setpoints published before the state: (y, stamp)), state stamp, the y it must track;
    # micrometre steps, which the setpoint shaper passes unchanged (below v_max dt)
    plan = [
        ([(1e-6, 0), (2e-6, base + 3 * ms), (3e-6, base + 5 * ms)], base + 1 * ms, 1e-6),
        ([], base + 2 * ms, 1e-6),  # the stamped ones are still in the future
        ([], base + 3 * ms, 2e-6),  # exact stamp match
        ([], base + 4 * ms, 2e-6),  # held between stamps
        ([], base + 5 * ms, 3e-6),
        ([(-1e-6, 0)], base + 6 * ms, -1e-6),  # unstamped: applies at once
        ([(-2e-6, base + 6 * ms)], base + 6 * ms, -2e-6),  # same stamp, newer: it wins
        ([(5e-6, base + 9 * ms)], base + 8 * ms, -2e-6),
    ]
    node.wait_for_matches('/positioner/state', 'publisher', 1, timeout_s=15.0)
    node.wait_for_matches('/positioner/setpoint', 'publisher', 1, timeout_s=15.0)
    node.wait_for_matches('/positioner/controller/status', 'subscriber', 1, timeout_s=15.0)
    assert _spin_until(probe, lambda: status_sub.get_publisher_count() > 0, 15.0)
    for index, (setpoints, stamp_ns, y_m) in enumerate(plan):
        for y, stamp in setpoints:
            setpoint_pub.publish(_setpoint_at(y, stamp))
        _spin_until(probe, lambda: False, 0.2)  # the setpoints arrive first
        state = PlatenState()
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        state.pose = [float(v) for v in stage.operating_pose]
        state.valid = True
        state.sample_index = index
        state_pub.publish(state)
        assert _spin_until(probe, lambda i=index: any(m.sample_index == i for m in statuses), 5.0)
        status = next(m for m in statuses if m.sample_index == index)
        tracked = stage.operating_pose[1] - status.tracking_error[1]  # E = X - X_d
        assert tracked == pytest.approx(y_m, abs=1e-12), f'state {index}'


@pytest.mark.parametrize(
    ('executable', 'as_text'), [('controller', False), ('pose_estimator', True)]
)
def test_cpu_affinity_pins_every_thread_of_the_process_dds_threads_included(
    start_node: Any, executable: str, as_text: bool
) -> None:
    cpu = max(os.sched_getaffinity(0))
    value: int | str = str(cpu) if as_text else cpu  # '-p cpu_affinity:=1' arrives as an int
    node = start_node('positioner_control', executable, parameters={'cpu_affinity': value})
    node.wait_for_log(f'process pinned to CPU {cpu} (cpu_affinity)', timeout_s=30.0)
    threads = thread_affinities(node.pid)
    assert len(threads) >= 8, threads  # the Python threads and Fast DDS's
    assert set(threads.values()) == {frozenset({cpu})}, threads


@pytest.mark.parametrize('executable', ['controller', 'pose_estimator'])
def test_dds_priority_puts_every_fast_dds_thread_and_only_those_under_sched_fifo(
    start_node: Any, executable: str
) -> None:
    node = start_node('positioner_control', executable, parameters={'dds_priority': 25})
    node.wait_for_log('dds_priority 25', timeout_s=30.0)  # applied or refused, before spinning
    threads = fifo_threads(node.pid)
    dds = dds_threads(node.pid)
    assert len(dds) >= 5, dds  # receive, event, async writer, watchdog threads
    if 'Fast DDS threads under SCHED_FIFO' in node.log_text():
        assert threads == dict.fromkeys(dds, 25), (threads, dds)
        assert node.pid not in threads  # the spinning thread keeps its realtime_priority (0)
    else:  # refused by the OS: a warning saying how to allow it, normal scheduling
        assert 'ulimit -r' in node.log_text() and threads == {}


def test_a_malformed_cpu_affinity_stops_the_node_with_the_reason(start_node: Any) -> None:
    node = start_node('positioner_control', 'controller', parameters={'cpu_affinity': '1-'})
    assert node.wait(timeout_s=30.0) != 0
    assert "cpu_affinity '1-'" in node.log_text(), node.log_tail()


@pytest.mark.parametrize('executable', ['controller', 'pose_estimator'])
def test_realtime_priority_puts_the_spinning_thread_under_sched_fifo_and_is_read_only(
    start_node: Any, probe: Node, executable: str
) -> None:
    node = start_node('positioner_control', executable, parameters={'realtime_priority': 15})
    node.wait_for_log('spin thread: ', timeout_s=30.0)  # applied or refused, once spinning
    threads = fifo_threads(node.pid)
    log = node.log_text()
    if 'spin thread: SCHED_FIFO real-time priority 15' in log:
        assert threads == {node.pid: 15}, log  # the main thread spins; no other thread
    else:  # refused by the OS: a warning saying how to allow it, normal scheduling
        assert 'realtime_priority 15 not applied' in log and 'ulimit -r' in log, log
        assert threads == {}
    params = probe.create_client(SetParameters, f'/{executable}/set_parameters')
    change = SetParameters.Request()
    change.parameters = [Parameter('realtime_priority', value=0).to_parameter_msg()]
    assert not _call(probe, params, change).results[0].successful
