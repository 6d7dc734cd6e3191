"""Pose estimator node over real DDS: readings in from this process, states out of the node's."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rclpy.node import Node
from std_srvs.srv import Trigger

from positioner_bringup.pytest_plugin import spin_until as _spin_until
from positioner_control.pose_estimator_node import qos_from_spec
from positioner_description import SensorStatus, load_stage, sensor_readings
from positioner_description.topics import SENSORS, STATE
from positioner_msgs.msg import PlatenState, SensorReadings

pytestmark = pytest.mark.ros

STAGE = load_stage()
DT_NS = 1_000_000  # 1 kHz


def _reading(index: int, pose: np.ndarray, status: np.ndarray | None = None) -> SensorReadings:
    msg = SensorReadings()
    stamp_ns = 1_700_000_000 * 1_000_000_000 + index * DT_NS  # epoch-sized stamps
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = 'stator'
    distance = sensor_readings(STAGE, pose)
    codes = np.zeros(6, dtype=np.uint8) if status is None else status
    distance[codes != SensorStatus.OK] = np.nan
    msg.distance = distance.tolist()
    msg.status = codes.tolist()
    msg.sample_index = index
    return msg


def _connect(
    start_node: Any, probe: Node, parameters: dict[str, Any] | None = None
) -> tuple[Any, list[PlatenState]]:
    node = start_node('positioner_control', 'pose_estimator', parameters=parameters or {})
    node.wait_for_log('ready', timeout_s=20.0)
    states: list[PlatenState] = []
    publisher = probe.create_publisher(SensorReadings, SENSORS.name, qos_from_spec(SENSORS))
    subscription = probe.create_subscription(
        PlatenState, STATE.name, states.append, qos_from_spec(STATE)
    )
    assert _spin_until(probe, lambda: publisher.get_subscription_count() > 0, 15.0)
    assert _spin_until(probe, lambda: probe.count_publishers(STATE.name) > 0, 15.0)
    # both ends of each connection: the node's side from its match log, the probe's count
    node.wait_for_matches(SENSORS.name, 'publisher', 1, timeout_s=15.0)
    node.wait_for_matches(STATE.name, 'subscriber', 1, timeout_s=15.0)
    assert _spin_until(probe, lambda: subscription.get_publisher_count() > 0, 15.0)
    return publisher, states


@pytest.fixture
def connected(start_node: Any, probe: Node) -> tuple[Any, list[PlatenState]]:
    return _connect(start_node, probe)


def _publish_and_wait(
    probe: Node, publisher: Any, states: list[PlatenState], msg: SensorReadings
) -> PlatenState:
    publisher.publish(msg)
    index = msg.sample_index
    assert _spin_until(probe, lambda: any(s.sample_index == index for s in states), 5.0)
    return next(s for s in states if s.sample_index == index)


@pytest.mark.parametrize(
    'offset', [np.zeros(6), np.array([1e-3, -1.2e-3, 1.5e-3, 3e-3, -2e-3, 4e-3])]
)
def test_every_sample_gives_a_state_with_its_index_stamp_and_the_right_pose(
    connected: tuple[Any, list[PlatenState]], probe: Node, offset: np.ndarray
) -> None:
    publisher, states = connected
    pose = np.array(STAGE.operating_pose) + offset
    sent = []
    for index in range(1000, 1030):
        msg = _reading(index, pose)
        sent.append(msg)
        state = _publish_and_wait(probe, publisher, states, msg)
        assert state.header.stamp == msg.header.stamp
        assert state.header.frame_id == 'stator'
    assert [s.sample_index for s in states] == list(range(1000, 1030))
    assert not states[0].valid  # the initialising sample
    final = states[-1]
    assert all(s.valid for s in states[1:])
    assert np.max(np.abs(np.array(final.pose) - pose)) < 1e-9
    assert np.max(np.abs(np.array(final.velocity))) < 1e-6
    assert final.fit_residual < 1e-8
    assert list(final.sensor_status) == [0] * 6


@pytest.mark.parametrize('invalid_after_s', [None, 0.005])
def test_flagged_sensor_keeps_the_pose_and_goes_invalid_after_the_timeout(
    start_node: Any, probe: Node, invalid_after_s: float | None
) -> None:
    parameters = {} if invalid_after_s is None else {'invalid_after_s': invalid_after_s}
    publisher, states = _connect(start_node, probe, parameters)
    valid_samples = round((invalid_after_s or 0.02) / 1e-3)
    pose = np.array(STAGE.operating_pose)
    for index in range(10):
        _publish_and_wait(probe, publisher, states, _reading(index, pose))
    dropout = np.array([0, 0, SensorStatus.DROPOUT, 0, 0, 0], dtype=np.uint8)
    flagged = [
        _publish_and_wait(probe, publisher, states, _reading(index, pose, dropout))
        for index in range(10, 40)
    ]
    for state in flagged:
        assert np.all(np.isfinite(state.pose))
        assert np.max(np.abs(np.array(state.pose) - pose)) < 1e-9
        assert state.sensor_status[2] == SensorStatus.DROPOUT
    # last accepted at index 9: valid while at most invalid_after_s has passed since
    assert [s.valid for s in flagged] == [True] * valid_samples + [False] * (30 - valid_samples)


def test_reset_service_forgets_the_state(
    connected: tuple[Any, list[PlatenState]], probe: Node
) -> None:
    publisher, states = connected
    pose = np.array(STAGE.operating_pose)
    for index in range(5):
        _publish_and_wait(probe, publisher, states, _reading(index, pose))
    client = probe.create_client(Trigger, '/pose_estimator/reset')
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    assert _spin_until(probe, future.done, 10.0) and future.result().success
    flagged = np.full(6, SensorStatus.STALE, dtype=np.uint8)
    state = _publish_and_wait(probe, publisher, states, _reading(5, pose, flagged))
    assert not state.valid


@pytest.mark.parametrize('push_n', [0.0, 0.05])
def test_model_filter_node_predicts_with_the_currents_it_hears(
    start_node: Any, probe: Node, push_n: float
) -> None:
    from positioner_control.control.model import nominal_model
    from positioner_description import current_gains, force_kinematics_matrix
    from positioner_description.topics import COIL_CURRENTS
    from positioner_msgs.msg import CoilCurrents

    parameters = {'filter': 'model', 'model_delay_periods': 0}
    publisher, states = _connect(start_node, probe, parameters)
    commands = probe.create_publisher(
        CoilCurrents, COIL_CURRENTS.name, qos_from_spec(COIL_CURRENTS, 'publisher')
    )
    assert _spin_until(probe, lambda: commands.get_subscription_count() > 0, 15.0)
    model = nominal_model(STAGE)
    wrench = force_kinematics_matrix(STAGE, model.operating_pose) * current_gains(
        STAGE, np.full(8, STAGE.air_gap_m)
    )
    # currents of the bias plus a +y force of push_n (least-norm through the coils' wrench)
    currents = model.bias_currents + np.linalg.pinv(wrench) @ np.array([0, push_n, 0, 0, 0, 0])
    pose = np.array(STAGE.operating_pose)
    for index in range(3):
        _publish_and_wait(probe, publisher, states, _reading(index, pose))
    command = CoilCurrents()
    command.current = currents.tolist()
    command.sample_index = 2
    commands.publish(command)
    for _ in range(20):  # the command goes the other way round than the readings: wait a bit
        _spin_until(probe, lambda: False, 0.01)
    state = _publish_and_wait(probe, publisher, states, _reading(3, pose))
    # one period of +y acceleration push / m predicted, then the (unmoved) reading corrects it
    if push_n == 0.0:
        assert abs(state.velocity[1]) < 1e-9
    else:
        assert state.velocity[1] > 0.5 * push_n / STAGE.mass_matrix[1][1] * 1e-3
