"""The driver node over real DDS: a PD loop in this process levitates the simulated platen
through the driver process, and stopping the loop (controller killed) lands it.

Ground truth: ``/positioner/sim/true_state``, published by the driver with the sim backend.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from pd_loop import PdLoop
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from positioner_bringup.processes import NodeProcess
from positioner_description import load_stage
from positioner_description.topics import SENSORS
from positioner_driver.driver_node import OUTPUTS_ZEROED
from positioner_msgs.msg import CoilCurrents, DriverStatus, PlatenState, SensorReadings
from positioner_runtime.affinity import thread_affinities
from positioner_runtime.qos_node import qos_from_spec
from positioner_runtime.scheduling import fifo_threads

QOS1 = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
QOS50 = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


class Loop:
    """This process's node: PD controller on /positioner/sensors, recorder of truth/status."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.pd = PdLoop(load_stage(), 1e-3, bandwidth_hz=4.0)
        self.last_index = -1
        self.executor = EventsExecutor()
        self.executor.add_node(node)
        self.enabled = True
        self.truth: list[tuple[float, np.ndarray]] = []
        self.status: list[DriverStatus] = []
        self.samples = 0
        self.pub = node.create_publisher(CoilCurrents, '/positioner/coil_currents', QOS1)
        # a real-time loop reader, as the nodes' (best effort, the newest sample): a reliable
        # reader of the driver's deep-history writer waits for re-sent old samples after the
        # pytest process stalls, and the PD loop then starves
        node.create_subscription(
            SensorReadings, SENSORS.name, self.on_sensors, qos_from_spec(SENSORS, 'newest')
        )
        node.create_subscription(PlatenState, '/positioner/sim/true_state', self.on_truth, QOS50)
        node.create_subscription(
            DriverStatus, '/positioner/driver/status', self.status.append, QOSProfile_10()
        )

    def on_sensors(self, msg: SensorReadings) -> None:
        self.samples += 1
        if not self.enabled:
            return
        out = CoilCurrents()
        out.header.stamp = msg.header.stamp
        periods = msg.sample_index - self.last_index if self.last_index >= 0 else 1
        self.last_index = msg.sample_index
        out.current = [float(x) for x in self.pd.command(np.array(msg.distance), periods)]
        out.sample_index = msg.sample_index
        self.pub.publish(out)

    def on_truth(self, msg: PlatenState) -> None:
        self.truth.append((time.monotonic(), np.array(msg.pose)))

    def spin(self, seconds: float, until: Callable[[], bool] | None = None) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not (until and until()):
            self.executor.spin_once(timeout_sec=0.01)

    def z_m(self) -> float:
        return float(self.truth[-1][1][2]) if self.truth else float('nan')


def QOSProfile_10() -> QoSProfile:  # noqa: N802 - reads like the constant it stands for
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture()
def loop(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[Loop, NodeProcess]]:
    # a domain of its own for this test only (restored afterwards for the rest of the session)
    monkeypatch.setenv('ROS_DOMAIN_ID', str(120 + os.getpid() % 90))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init()
    node = rclpy.create_node('driver_node_test')
    driver = NodeProcess(
        'positioner_driver',
        'driver',
        log_dir=tmp_path,
        # the PD loop runs in this (pytest) process, which a loaded 2-core machine can stall
        # for tens of ms: a 0.2 s watchdog keeps that from landing the platen mid-test, while
        # stopping the loop still lands it well within the 2 s this test waits (the 20-period
        # default's reaction is covered by test_safety.py and test_driver_sim.py)
        parameters={'sim.seed': 5, 'status_rate_hz': 20.0, 'watchdog_periods': 200},
    )
    try:
        driver.start()
        driver.wait_for_log('driver ready', timeout_s=20.0)
        yield Loop(node), driver
    finally:
        driver.stop()
        node.destroy_node()
        rclpy.try_shutdown()


def call(rig: Loop, name: str) -> Any:
    client = rig.node.create_client(Trigger, name)
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    rig.spin(5.0, until=future.done)
    return future.result()


def test_driver_levitates_and_holds_then_lands_when_the_controller_stops(
    loop: tuple[Loop, NodeProcess],
) -> None:
    rig, driver = loop
    rig.spin(10.0, until=lambda: rig.samples > 100)
    rig.spin(2.5)
    held = [pose for t, pose in rig.truth if t > time.monotonic() - 0.5]
    assert held, driver.log_tail()
    z = np.array([p[2] for p in held])
    last = rig.status[-1]
    assert np.abs(z - 2.0e-3).max() < 50e-6, (
        last.state,
        last.fault_reason,
        rig.samples,
        driver.log_tail(),
    )
    period = [s.period_mean for s in rig.status[-10:]]
    print(
        f'loop period mean {np.mean(period) * 1e3:.3f} ms, max '
        f'{max(s.period_max for s in rig.status[-10:]) * 1e3:.2f} ms, lateness max '
        f'{max(s.lateness_max for s in rig.status[-10:]) * 1e3:.2f} ms, overruns '
        f'{rig.status[-1].overruns}, rejected {rig.status[-1].rejected_commands}'
    )
    assert rig.status[-1].state == DriverStatus.ARMED
    rig.enabled = False  # the controller dies
    rig.spin(2.0)
    assert rig.z_m() < 20e-6, driver.log_tail()
    assert rig.status[-1].state == DriverStatus.DISARMED
    assert rig.status[-1].coil_power == 0.0


def test_services_arm_disarm_and_land_change_the_state(loop: tuple[Loop, NodeProcess]) -> None:
    rig, _ = loop
    rig.enabled = False
    rig.spin(5.0, until=lambda: bool(rig.status))
    # the state is read from the 20 Hz status stream: wait for the next status that shows it
    # (a loaded machine may deliver statuses late), instead of assuming a fixed delay
    assert call(rig, '/driver/disarm').success
    rig.spin(3.0, until=lambda: rig.status[-1].state == DriverStatus.DISARMED)
    assert rig.status[-1].state == DriverStatus.DISARMED
    assert call(rig, '/driver/arm').success
    rig.spin(3.0, until=lambda: rig.status[-1].state == DriverStatus.ARMED)
    assert rig.status[-1].state == DriverStatus.ARMED
    assert call(rig, '/driver/land').success


def test_cpu_affinity_pins_the_driver_process_and_a_bad_list_fails_configure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv('ROS_DOMAIN_ID', str(120 + os.getpid() % 90))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    cpu = max(os.sched_getaffinity(0))
    pinned = NodeProcess(
        'positioner_driver', 'driver', log_dir=tmp_path, parameters={'cpu_affinity': [cpu]}
    )
    with pinned:
        pinned.wait_for_log('driver ready', timeout_s=20.0)
        threads = thread_affinities(pinned.pid)
        log = pinned.log_text()
    assert f'process pinned to CPU {cpu} (cpu_affinity)' in log, log
    assert len(threads) >= 8 and set(threads.values()) == {frozenset({cpu})}, threads
    bad = NodeProcess(
        'positioner_driver',
        'driver',
        log_dir=tmp_path / 'bad',
        parameters={'cpu_affinity': 'one'},
    )
    with bad:
        bad.wait_for_log('configure failed', timeout_s=20.0)
        log = bad.log_text()
    assert "configure failed: cpu_affinity 'one'" in log, log


def test_realtime_priority_puts_the_sample_loop_thread_alone_under_sched_fifo(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv('ROS_DOMAIN_ID', str(120 + os.getpid() % 90))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    driver = NodeProcess(
        'positioner_driver', 'driver', log_dir=tmp_path, parameters={'realtime_priority': 30}
    )
    with driver:
        driver.wait_for_log('driver ready', timeout_s=20.0)
        threads = fifo_threads(driver.pid)
        log = driver.log_text()
    if 'driver loop thread: SCHED_FIFO real-time priority 30' in log:
        assert list(threads.values()) == [30], log  # one thread: the loop, not the executor's
        assert driver.pid not in threads
    else:  # refused by the OS: a warning saying how to allow it, normal scheduling
        assert 'realtime_priority 30 not applied' in log and 'ulimit -r' in log, log
        assert threads == {}


def lifecycle_state(rig: Loop) -> str:
    """The driver's lifecycle state label, from its GetState service."""
    client = rig.node.create_client(GetState, '/driver/get_state')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(GetState.Request())
    rig.spin(5.0, until=future.done)
    result = future.result()
    assert result is not None
    return str(result.current_state.label)


def change_state(rig: Loop, transition: int) -> bool:
    client = rig.node.create_client(ChangeState, '/driver/change_state')
    assert client.wait_for_service(timeout_sec=5.0)
    request = ChangeState.Request()
    request.transition.id = transition
    future = client.call_async(request)
    rig.spin(10.0, until=future.done)
    result = future.result()
    return bool(result is not None and result.success)


def wait_for_lifecycle(rig: Loop, label: str, timeout_s: float = 3.0) -> str:
    deadline = time.monotonic() + timeout_s
    state = lifecycle_state(rig)
    while state != label and time.monotonic() < deadline:
        rig.spin(0.1)
        state = lifecycle_state(rig)
    return state


def test_a_watchdog_landing_deactivates_the_driver_and_activating_re_arms_it(
    loop: tuple[Loop, NodeProcess],
) -> None:
    rig, driver = loop
    rig.spin(10.0, until=lambda: bool(rig.status) and rig.status[-1].state == DriverStatus.ARMED)
    rig.spin(1.0)
    assert lifecycle_state(rig) == 'active', driver.log_tail()
    rig.enabled = False  # the controller stops: the watchdog lands the platen
    rig.spin(3.0, until=lambda: rig.status[-1].state == DriverStatus.DISARMED)
    assert rig.status[-1].state == DriverStatus.DISARMED, driver.log_tail()
    assert wait_for_lifecycle(rig, 'inactive') == 'inactive', driver.log_tail()
    rig.enabled = True
    assert change_state(rig, Transition.TRANSITION_ACTIVATE), driver.log_tail()
    rig.spin(3.0, until=lambda: rig.status[-1].state == DriverStatus.ARMED)
    assert rig.status[-1].state == DriverStatus.ARMED, driver.log_tail()
    assert lifecycle_state(rig) == 'active'


@pytest.mark.parametrize('service', ['/driver/disarm', '/driver/land'])
def test_disarming_or_landing_by_service_deactivates_and_arm_activates_the_driver(
    loop: tuple[Loop, NodeProcess], service: str
) -> None:
    rig, driver = loop
    rig.enabled = False
    assert wait_for_lifecycle(rig, 'active') == 'active', driver.log_tail()
    assert call(rig, service).success
    assert wait_for_lifecycle(rig, 'inactive') == 'inactive', driver.log_tail()
    assert call(rig, '/driver/arm').success
    assert wait_for_lifecycle(rig, 'active') == 'active', driver.log_tail()


def test_a_lifecycle_shutdown_zeroes_the_outputs_and_ends_the_process_with_status_0(
    loop: tuple[Loop, NodeProcess],
) -> None:
    rig, driver = loop
    rig.spin(10.0, until=lambda: bool(rig.status) and rig.status[-1].state == DriverStatus.ARMED)
    assert change_state(rig, Transition.TRANSITION_ACTIVE_SHUTDOWN), driver.log_tail()
    assert driver.wait(timeout_s=10.0) == 0, driver.log_tail()
    log = driver.log_text()
    assert OUTPUTS_ZEROED in log
    assert 'Traceback' not in log and 'Fatal Python error' not in log, log
