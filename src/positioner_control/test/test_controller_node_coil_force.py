"""The controller node leaves out a coil that makes no force (hosted, in this process).

The simulator hovers the platen under the node (states from the kinematic estimator, the
node's currents back to the plant); z1 shorts at ``ONSET_S``: it carries its current, so only
the force test can find it. With ``coil_force_check`` off nothing is excluded.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from positioner_bringup.pytest_plugin import spin_until
from positioner_control.controller_coils_node import DRIVER_LAND_SERVICE
from positioner_control.controller_node import ControllerNode
from positioner_control.estimation import PoseEstimator
from positioner_description import coil_wrench_matrix, load_stage
from positioner_msgs.msg import PlatenState
from positioner_sim import (
    CoilFault,
    SimConfig,
    Simulator,
    WrenchDisturbance,
    equilibrium_currents,
)

pytestmark = pytest.mark.ros

ONSET_S = 2.2
RUN_S = 2.5
Z1 = 4


def _hover_with_a_short(
    check: bool,
    second: tuple[CoilFault, ...] = (),
    ready: Callable[[Any], None] | None = None,
    keep: bool = False,
    load: tuple[WrenchDisturbance, ...] = (),
    run_s: float = RUN_S,
) -> tuple[list[tuple[float, bool]], str, float]:
    """(time, z1 excluded) per sample, the coil reason at the end, the largest z error [m];
    ``second``: more coil faults; ``ready``: called with the node before the run; ``keep``:
    the caller destroys the node; ``load``: outside forces instead of the short of z1."""
    stage = load_stage()
    pose = np.array(stage.operating_pose)
    sim = Simulator(
        stage,
        SimConfig(
            seed=2,
            initial_pose=tuple(pose),
            initial_currents=tuple(equilibrium_currents(stage, pose)),
            coil_faults=() if load else (CoilFault(Z1, ONSET_S, 'short'), *second),
            disturbances=load,
        ),
    )
    estimator = PoseEstimator(stage)
    node = ControllerNode(
        hosted=True, parameter_overrides=[Parameter('coil_force_check', value=check)]
    )
    if ready is not None:
        ready(node)
    excluded: list[tuple[float, bool]] = []
    worst_z = 0.0
    msg = PlatenState()
    try:
        sample = sim.sample()
        for index in range(int(run_s * 1000)):
            state = estimator.update(sample.distance, sample.status, sample.time_s)
            msg.pose, msg.velocity, msg.valid = state.pose, state.velocity, state.valid
            msg.sample_index = index
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(index * 10**6, 10**9)
            currents = np.array(node.on_state(msg).current)
            node.flush_coil_reports()  # as the loop host does between samples
            sample = sim.step(currents)
            excluded.append((sample.time_s, bool(node._coil_excluded[Z1])))
            worst_z = max(worst_z, abs(sim.true_pose[2] - pose[2]))
        return excluded, node._coil_reason, worst_z
    finally:
        if not keep:
            node.destroy_node()


def test_a_shorted_coil_is_found_and_left_out_by_the_controller_node(probe: Node) -> None:
    excluded, reason, worst_z = _hover_with_a_short(check=True)
    first = next(t for t, out in excluded if out)
    assert ONSET_S < first <= ONSET_S + 0.02
    assert excluded[-1][1]
    assert 'z1 make no force' in reason and 'force residual' in reason
    assert worst_z < 15e-6  # the lost impulse given back (30 um without)


def test_turning_the_force_check_off_takes_the_coils_it_found_back(probe: Node) -> None:
    nodes: list[Any] = []
    _hover_with_a_short(True, ready=nodes.append, keep=True)
    node = nodes[0]
    try:
        assert node._coil_excluded[Z1]
        results = node.set_parameters([Parameter('coil_force_check', value=False)])
        assert all(result.successful for result in results)
        assert not any(node._coil_excluded)
        assert node._coil_reason == ''
    finally:
        node.destroy_node()


def test_without_the_force_check_a_shorted_coil_stays_in_the_allocation(probe: Node) -> None:
    excluded, reason, _ = _hover_with_a_short(check=False)
    assert not any(out for _, out in excluded)
    assert reason == ''


def test_a_second_short_that_loses_a_dof_asks_the_driver_to_land(probe: Node) -> None:
    calls: list[float] = []

    def land(_: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        calls.append(1.0)
        response.success, response.message = True, 'landing'
        return response

    probe.create_service(Trigger, DRIVER_LAND_SERVICE, land)

    nodes: list[Any] = []

    def wait_for_the_driver(node: Any) -> None:
        nodes.append(node)
        assert node._land_client.wait_for_service(timeout_sec=10.0)

    z3 = CoilFault(6, ONSET_S + 0.15, 'short')
    _, reason, _ = _hover_with_a_short(True, (z3,), wait_for_the_driver, keep=True)
    try:
        assert 'must land' in reason
        node = nodes[0]
        assert node._landing is not None  # asked after the sample that lost the DOF
        assert spin_until(probe, lambda: bool(calls), 5.0)
        assert spin_until(node, lambda: node._landing.done(), 5.0)
    finally:
        nodes[0].destroy_node()


def test_a_load_like_a_coils_force_is_taken_back_by_the_controller_node(probe: Node) -> None:
    stage = load_stage()
    wrench = coil_wrench_matrix(stage)[:, Z1] * equilibrium_currents(stage)[Z1]
    load = (WrenchDisturbance('step', tuple(-wrench), start_s=ONSET_S),)
    excluded, reason, _ = _hover_with_a_short(True, load=load, run_s=ONSET_S + 3.0)
    assert any(out for _, out in excluded)
    assert not excluded[-1][1]
    assert reason == ''
