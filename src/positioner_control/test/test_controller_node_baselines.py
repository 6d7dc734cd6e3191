"""The controller node runs the baselines 'pid_aw' and 'lqg' (hosted, in this process).

A state off the operating pose after the activation hold must move the currents away from
the bias (eq. 12) in the right direction, and a live switch of the law must be accepted.
"""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from positioner_control.control.model import nominal_model
from positioner_control.controller_node import ControllerNode
from positioner_description import load_stage
from positioner_msgs.msg import PlatenState

pytestmark = pytest.mark.ros


def _state(pose: list[float], index: int) -> PlatenState:
    msg = PlatenState()
    msg.pose = pose
    msg.valid = True
    msg.sample_index = index
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(index * 1_000_000, 1_000_000_000)
    return msg


@pytest.mark.parametrize(('kind', 'switch_to'), [('lqg', 'pid_aw'), ('pid_aw', 'lqg')])
def test_the_node_runs_a_baseline_and_switches_law_live(
    probe: Node, kind: str, switch_to: str
) -> None:
    stage = load_stage()
    bias = nominal_model(stage).bias_currents
    node = ControllerNode(
        hosted=True,
        parameter_overrides=[
            Parameter('controller', value=kind),
            Parameter('lqg_delay_samples', value=1),
        ],
    )
    try:
        at_rest = [float(v) for v in stage.operating_pose]
        first = node._on_state(_state(at_rest, 0))  # the activation hold starts here
        assert np.allclose(first.current, bias, atol=1e-9)
        off = list(at_rest)
        off[2] -= 20e-6  # 20 um low: the z coils must push harder
        currents = [node._on_state(_state(off, k)).current for k in range(1, 30)]
        assert node.controller_kind == kind
        assert min(currents[-1][4:] - bias[4:]) > 1e-4
        results = node.set_parameters([Parameter('controller', value=switch_to)])
        assert all(result.successful for result in results)
        assert node.controller_kind == switch_to
        after = node._on_state(_state(off, 30)).current
        assert np.all(np.isfinite(after))
    finally:
        node.destroy_node()
