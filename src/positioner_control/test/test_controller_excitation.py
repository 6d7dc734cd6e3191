"""The controller node's calibration excitation (``~/start_excitation``, docs/calibration.md).

Over real DDS: this process publishes the driver's status and states at the operating pose and
calls the service. The excitation is refused while the driver is not ARMED, is added to the
law's currents sample by sample once started, and ends by itself after its duration; the core
keeps the sum within the limits (eq. 13).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from rclpy.node import Node
from std_srvs.srv import Trigger

from positioner_bringup.pytest_plugin import spin_until
from positioner_control.control import SetpointSample, make_controller
from positioner_control.control.excitation import ExcitationConfig, excitation_currents
from positioner_control.controller_node import qos_from_spec
from positioner_description import load_stage
from positioner_description.topics import topic_by_name
from positioner_msgs.msg import CoilCurrents, DriverStatus, PlatenState

DURATION_S = 0.5
RATE_HZ = 1000.0


@pytest.mark.parametrize('kind', ['asmc', 'pid_aw', 'lqg'])
@pytest.mark.parametrize('scale', [1.0, 30.0, -80.0])
def test_the_excitation_added_before_the_limits_keeps_every_coil_within_them(
    kind: str, scale: float
) -> None:
    stage = load_stage()
    limit = stage.coils.current_limit_a
    controller = make_controller(kind, stage, dt_s=1.0 / RATE_HZ)
    hold = SetpointSample.at_rest(stage.operating_pose)
    pose = np.array(stage.operating_pose)
    rows = excitation_currents(ExcitationConfig(duration_s=DURATION_S, seed=3), RATE_HZ)
    for row in rows[:50]:
        plain = controller.step(pose, np.zeros(6), hold).currents.copy()
        out = controller.with_added_currents(controller.step(pose, np.zeros(6), hold), scale * row)
        currents = np.asarray(out.currents)
        power_w = float(currents @ currents) * stage.coils.resistance_ohm
        assert np.abs(currents).max() <= limit + 1e-12
        assert power_w <= stage.coils.total_power_limit_w * (1 + 1e-9)
        if scale == 1.0:  # within the limits: added as it is
            assert np.allclose(currents - plain, row, atol=2e-3), (currents - plain, row)
            assert not out.saturated
        else:
            assert out.saturated


def _call(probe: Node, client: Any) -> Trigger.Response:
    future = client.call_async(Trigger.Request())
    assert spin_until(probe, future.done, 10.0), 'no answer from ~/start_excitation'
    response: Trigger.Response = future.result()
    return response


@pytest.mark.ros
def test_the_excitation_is_refused_unarmed_added_once_armed_and_ends_by_itself(
    start_node: Any, probe: Node
) -> None:
    stage = load_stage()
    node = start_node(
        'positioner_control',
        'controller',
        parameters={
            'wait_for_driver_armed': True,
            'excitation_duration_s': DURATION_S,
            'excitation_seed': 5,
        },
    )
    node.wait_for_log('ready', timeout_s=20.0)
    currents: list[CoilCurrents] = []
    state_pub = probe.create_publisher(
        PlatenState, '/positioner/state', qos_from_spec(topic_by_name('/positioner/state'))
    )
    driver_pub = probe.create_publisher(
        DriverStatus,
        '/positioner/driver/status',
        qos_from_spec(topic_by_name('/positioner/driver/status')),
    )
    topic = '/positioner/coil_currents'
    probe.create_subscription(
        CoilCurrents, topic, currents.append, qos_from_spec(topic_by_name(topic))
    )
    client = probe.create_client(Trigger, '/controller/start_excitation')
    assert client.wait_for_service(timeout_sec=15.0)
    for name in ('/positioner/state', '/positioner/driver/status'):
        node.wait_for_matches(name, 'publisher', 1, timeout_s=15.0)
    node.wait_for_matches(topic, 'subscriber', 1, timeout_s=15.0)
    index = 0

    def states(driver_state: int, samples: int) -> dict[int, np.ndarray]:
        nonlocal index
        status = DriverStatus()
        status.state = driver_state
        driver_pub.publish(status)
        spin_until(probe, lambda: False, 0.2)
        first = index
        for _ in range(samples):
            state = PlatenState()
            state.pose = [float(v) for v in stage.operating_pose]
            state.valid = True
            state.sample_index = index
            state_pub.publish(state)
            index += 1
            assert spin_until(
                probe, lambda i=index - 1: currents[-1:] and currents[-1].sample_index == i, 5.0
            )
        return {m.sample_index: np.array(m.current) for m in currents if m.sample_index >= first}

    states(DriverStatus.DISARMED, 5)
    refused = _call(probe, client)
    assert not refused.success
    assert 'not applied' in refused.message, refused.message
    before = states(DriverStatus.ARMED, 30)
    started = _call(probe, client)
    assert started.success, started.message
    found = re.search(r'(\d+) samples from sample_index (\d+)', started.message)
    assert found, started.message
    samples, start = int(found.group(1)), int(found.group(2))
    assert samples == round(DURATION_S * RATE_HZ)
    assert start == index
    during = states(DriverStatus.ARMED, samples + 30)
    rows = excitation_currents(ExcitationConfig(duration_s=DURATION_S, seed=5), RATE_HZ)
    plain = before[max(before)]
    limit = stage.coils.current_limit_a
    for k in range(samples):
        current = during[start + k]
        assert np.abs(current).max() <= limit
        assert np.allclose(current - plain, rows[k], atol=5e-3), (k, current - plain, rows[k])
    for k in range(samples, samples + 30):  # ended by itself: the law's currents alone
        assert np.allclose(during[start + k], plain, atol=5e-3), (k, during[start + k] - plain)
    assert np.abs(rows).max() > 0.1
    assert 'excitation done' in node.log_text()
    again = _call(probe, client)  # a finished excitation can be started again
    assert again.success, again.message
