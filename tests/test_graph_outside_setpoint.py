"""Setpoints in closed loop over real DDS: a step from an outside node (sim in lockstep,
estimator and controller as processes; this process is the user's node, rclpy's default QoS),
and a ``positioner run`` whose profile starts away from the resting platen."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import rclpy
from rclpy.node import Node
from std_msgs.msg import String

from positioner_bringup.pytest_plugin import spin_until
from positioner_description import load_stage
from positioner_description.topics import RECORDER_READY, SETPOINT, SIM_TRUE_STATE
from positioner_msgs.msg import PlatenState, Setpoint
from positioner_runtime.qos_node import qos_from_spec
from tests.graph_helpers import artifact_dir, metric, positioner, run_folder

pytestmark = pytest.mark.ros

STEP_Z_M = 3.5e-3
DURATION_S = 2.5


@pytest.fixture
def user_node() -> Iterator[Node]:
    rclpy.init()
    node = Node('outside_setpoint_user')
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_a_three_and_a_half_millimetre_z_step_from_an_outside_node_is_followed_without_loss(
    start_node: Any, user_node: Node
) -> None:
    stage = load_stage()
    sim_time = {'use_sim_time': True}
    controller = start_node('positioner_control', 'controller', parameters=sim_time)
    start_node('positioner_control', 'pose_estimator', parameters=sim_time)
    controller.wait_for_log('ready', timeout_s=30.0)
    truth: list[PlatenState] = []
    # this process records the truth: deep history as the recorder reads, and the sim's first
    # sample waits for its readiness (the recorder's protocol) so the bag-like list is whole
    truth_sub = user_node.create_subscription(
        PlatenState, SIM_TRUE_STATE.name, truth.append, qos_from_spec(SIM_TRUE_STATE, 'recorder')
    )
    ready = user_node.create_publisher(
        String, RECORDER_READY.name, qos_from_spec(RECORDER_READY, 'publisher')
    )
    publisher = user_node.create_publisher(Setpoint, SETPOINT.name, 10)  # rclpy's default QoS
    controller.wait_for_matches(SETPOINT.name, 'publisher', 1, timeout_s=20.0)
    assert spin_until(user_node, lambda: publisher.get_subscription_count() > 0, 20.0)
    step = Setpoint()  # unstamped: from now on
    step.pose = [0.0, 0.0, STEP_Z_M, 0.0, 0.0, 0.0]
    publisher.publish(step)
    sim = start_node(
        'positioner_sim',
        'sim',
        parameters={
            'clock_mode': 'lockstep',
            'duration_s': DURATION_S,
            'lockstep_wait_for_setpoint': False,
            'wait_for_recorder': [SIM_TRUE_STATE.name],
        },
    )
    assert spin_until(user_node, lambda: truth_sub.get_publisher_count() > 0, 60.0)
    ready.publish(String(data=SIM_TRUE_STATE.name))
    assert spin_until(user_node, lambda: sim.returncode is not None, 120.0), sim.log_tail()
    assert sim.returncode == 0, sim.log_tail()
    spin_until(user_node, lambda: False, 0.5)  # the last truth samples
    pose = np.array([m.pose for m in truth])
    velocity = np.array([m.velocity for m in truth])
    assert len(pose) >= 0.9 * DURATION_S * 1000
    v_max = stage.motion_limits.max_velocity[2]
    assert np.max(np.abs(velocity[:, 2])) <= 1.3 * v_max  # a limited approach, not a jump
    assert np.max(pose[:, 2]) <= STEP_Z_M + 10e-6  # no overshoot beyond the noise
    assert np.max(np.abs(pose[:, :2])) <= 10e-6  # x and y held throughout
    assert abs(pose[-1, 2] - STEP_Z_M) <= 5e-6  # arrived: the platen was not lost


def test_a_lissajous_run_starts_from_the_resting_platen_instead_of_jumping_to_2_mm() -> None:
    """The lissajous is centred at the operating height, 2 mm above the resting platen."""
    result = positioner(
        'run',
        'lissajous',
        '--duration',
        '3',
        '--topology',
        'processes',
        '--clock',
        'lockstep',
        '--runs-dir',
        str(artifact_dir('lissajous_start')),
    )
    folder = run_folder(result)
    log = (folder / 'logs' / 'trajectory.log').read_text('utf8')
    assert 'starting from the measured pose' in log, log
    assert metric(folder, 'setpoint_clamped_fraction', 'recorded') == 0.0  # nothing left to shape
    # against the recorded setpoints; jumping to the profile's start it was the whole 2 mm
    assert metric(folder, 'z_start_peak_error', 'truth') <= 0.25e-3
    assert metric(folder, 'x_start_peak_error', 'truth') <= 10e-6
