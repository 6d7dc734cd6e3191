"""The loop host (``ros2 run positioner_bringup loop``): one real-time loop in one process.

Real processes over real DDS: the host holds the platen at 1 kHz real time on setpoints from an
outside default-QoS publisher, serves the controller's parameters live, ends on SIGINT with exit
0 and the coils at zero, and ``positioner run --clock realtime`` runs on it by default.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
import yaml
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter

from positioner_bringup.graph import LOOP_PRIORITY, NODES
from positioner_bringup.processes import NodeProcess
from positioner_description import load_stage
from positioner_description.topics import SETPOINT, SIM_TRUE_STATE
from positioner_msgs.msg import PlatenState, Setpoint
from positioner_runtime.affinity import format_cpu_list
from positioner_runtime.executor_node import make_executor, spin_until
from positioner_runtime.qos_node import qos_from_spec
from tests.graph_helpers import artifact_dir, metric, positioner, run_folder

pytestmark = pytest.mark.ros

OFFSET_X_M = 20e-6
"""The outside publisher's setpoint: the operating pose moved this far in x [m]."""
HOLD_XY_M = 5e-6
"""Largest true x / y error from the setpoint once settled [m]."""


def _host_files(tmp_path: Path, stage: str, extra: dict[str, Any]) -> list[Path]:
    """The loop host's params files (its own, its components', then the test's overrides)."""
    overrides = tmp_path / 'overrides.yaml'
    doc = {'loop': {'ros__parameters': {'stage': stage}}}
    for node, values in extra.items():
        doc.setdefault(node, {'ros__parameters': {}})['ros__parameters'].update(values)
    overrides.write_text(yaml.safe_dump(doc), 'utf8')
    keys = ('loop', stage, 'pose_estimator', 'controller')
    return [NODES[key].params_path for key in keys] + [overrides]


@pytest.fixture
def probe() -> Iterator[Node]:
    """An rclpy node of the test (setpoints out, truth in, parameter clients)."""
    rclpy.init()
    node = rclpy.create_node('loop_host_probe')
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _start_host(
    start_node: Callable[..., NodeProcess], tmp_path: Path, stage: str, extra: dict[str, Any]
) -> NodeProcess:
    host = start_node(
        'positioner_bringup', 'loop', params_files=_host_files(tmp_path, stage, extra)
    )
    host.wait_for_log('loop ready', timeout_s=90.0)
    return host


def test_the_loop_host_holds_the_platen_at_1_khz_on_an_outside_default_qos_setpoint(
    start_node: Callable[..., NodeProcess], tmp_path: Path, probe: Node
) -> None:
    stage = load_stage()
    target = np.array(stage.operating_pose, dtype=np.float64)
    target[0] += OFFSET_X_M
    truth: list[np.ndarray] = []
    probe.create_subscription(
        PlatenState,
        SIM_TRUE_STATE.name,
        lambda msg: truth.append(np.array(msg.pose)),
        qos_from_spec(SIM_TRUE_STATE),
    )
    publisher = probe.create_publisher(Setpoint, SETPOINT.name, 10)  # default QoS
    # the runner's real-time scheduling (SCHED_FIFO LOOP_PRIORITY on the loop and DDS threads,
    # where the OS allows it): the plant does not wait for a late loop
    realtime = {'realtime_priority': LOOP_PRIORITY, 'dds_priority': LOOP_PRIORITY}
    host = _start_host(
        start_node,
        tmp_path,
        'sim',
        {'sim': {'clock_mode': 'realtime', 'duration_s': 0.0, 'rate_hz': 1000.0, **realtime}},
    )
    executor = make_executor()
    executor.add_node(probe)
    msg = Setpoint()
    msg.pose = target.tolist()
    probe.create_timer(0.002, lambda: publisher.publish(msg))  # 500 Hz, unstamped
    assert spin_until(executor, lambda: len(truth) > 5000, 90.0, poll_s=0.05), host.log_tail(20)
    settled = np.array(truth[-1000:])
    error_xy = np.abs(settled[:, :2] - target[:2]).max()
    assert error_xy <= HOLD_XY_M, f'xy error {error_xy * 1e6:.2f} um; {host.log_tail(10)}'
    executor.shutdown()


def _call(executor: Any, client: Any, request: Any) -> Any:
    assert client.wait_for_service(timeout_sec=30.0)
    future = client.call_async(request)
    assert spin_until(executor, future.done, 10.0)
    return future.result()


@pytest.mark.parametrize(('value', 'accepted'), [(2.5, True), (-1.0, False)])
def test_a_parameter_client_changes_a_controller_gain_live_on_the_host(
    start_node: Callable[..., NodeProcess],
    tmp_path: Path,
    probe: Node,
    value: float,
    accepted: bool,
) -> None:
    _start_host(start_node, tmp_path, 'sim', {'sim': {'clock_mode': 'realtime'}})
    executor = make_executor()
    executor.add_node(probe)
    gains = [value] * 6
    set_client = probe.create_client(SetParameters, '/controller/set_parameters')
    get_client = probe.create_client(GetParameters, '/controller/get_parameters')
    request = SetParameters.Request()
    request.parameters = [
        Parameter('k_gain', Parameter.Type.DOUBLE_ARRAY, gains).to_parameter_msg()
    ]
    result = _call(executor, set_client, request).results[0]
    assert result.successful is accepted, result.reason
    got = _call(executor, get_client, GetParameters.Request(names=['k_gain'])).values[0]
    assert (list(got.double_array_value) == gains) is accepted
    executor.shutdown()


@pytest.mark.parametrize(
    ('stage', 'extra', 'zeroed'),
    [
        ('sim', {'sim': {'clock_mode': 'realtime'}}, 'loop done: sim'),
        ('driver', {'driver': {'autostart': True}}, 'loop: driver outputs zeroed'),
    ],
)
def test_sigint_ends_the_host_with_exit_0_the_coils_at_zero_and_no_traceback(
    start_node: Callable[..., NodeProcess],
    tmp_path: Path,
    stage: str,
    extra: dict[str, Any],
    zeroed: str,
) -> None:
    host = _start_host(start_node, tmp_path, stage, extra)
    deadline = time.monotonic() + 60.0
    while 'PROGRESS t=' not in host.log_text() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # mid-run
    os.kill(host.pid, signal.SIGINT)
    code = host.wait(timeout_s=30.0)
    text = host.log_text()
    assert code == 0, text[-2000:]
    assert 'Traceback' not in text, text[-2000:]
    assert zeroed in text, text[-2000:]
    assert 'late (command after the period)' in text, text[-2000:]


def test_positioner_run_z_ramp_in_real_time_runs_on_the_loop_host() -> None:
    runs = artifact_dir('loop-host-z_ramp')
    folder = run_folder(
        positioner('run', 'z_ramp', '--clock', 'realtime', '--runs-dir', str(runs))
    )
    logs = sorted(p.name for p in (folder / 'logs').glob('*.log'))
    assert logs == ['loop.log', 'recorder.log', 'trajectory.log'], logs
    assert 'loop done: sim' in (folder / 'logs' / 'loop.log').read_text('utf8')
    assert metric(folder, 'xy_steady_state_error_max', 'truth') <= 8e-6  # the paper's +-8 um


CPUS = sorted(os.sched_getaffinity(0))


@pytest.mark.parametrize(
    ('extra', 'lines'),
    [
        (
            {
                'sim': {'clock_mode': 'realtime', 'cpu_affinity': str(CPUS[0])},
                'controller': {'cpu_affinity': str(CPUS[-1])},
            },
            [f'process pinned to CPU {format_cpu_list({CPUS[0], CPUS[-1]})}'],
        ),
        (
            {
                'sim': {'clock_mode': 'realtime', 'realtime_priority': 3},
                'controller': {'realtime_priority': 7},
            },
            ['loop thread: realtime_priority 7', 'loop thread: SCHED_FIFO real-time priority 7'],
        ),
    ],
)
def test_the_host_applies_the_scheduling_its_components_ask_for(
    start_node: Callable[..., NodeProcess], tmp_path: Path, extra: dict[str, Any], lines: list[str]
) -> None:
    """Pinned to every CPU any component names; the loop thread at the highest priority (or the
    one-line refusal where SCHED_FIFO is not permitted)."""
    host = _start_host(start_node, tmp_path, 'sim', extra)
    deadline = time.monotonic() + 30.0
    while not any(line in host.log_text() for line in lines) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert any(line in host.log_text() for line in lines), host.log_tail(20)


def test_a_driver_stage_loop_that_cannot_keep_up_lands_the_platen_with_the_reason(
    start_node: Callable[..., NodeProcess], tmp_path: Path
) -> None:
    # 5 kHz: a 0.2 ms period, shorter than the loop's read -> write on any machine here
    extra = {
        'driver': {'autostart': True, 'rate_hz': 5000.0},
        'loop': {'min_answered_fraction': 0.5, 'overrun_window_s': 0.5},
    }
    host = _start_host(start_node, tmp_path, 'driver', extra)
    deadline = time.monotonic() + 60.0
    while 'loop overrun' not in host.log_text() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)  # the landing ramp
    os.kill(host.pid, signal.SIGINT)
    code = host.wait(timeout_s=30.0)
    text = host.log_text()
    assert code == 0, text[-2000:]
    assert 'samples answered in time (min_answered_fraction 0.5): landing' in text, text[-3000:]
    assert 'LANDING' in text and 'loop overrun' in text, text[-3000:]
