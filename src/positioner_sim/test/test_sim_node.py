"""The sim node as a separate process over real DDS, answered by this test process."""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from positioner_description import load_stage
from positioner_description.topics import CLOCK, COIL_CURRENTS, SENSORS, SIM_TRUE_STATE
from positioner_msgs.msg import CoilCurrents, PlatenState, SensorReadings
from positioner_runtime.affinity import thread_affinities
from positioner_runtime.scheduling import dds_threads, fifo_threads
from positioner_sim import equilibrium_currents
from positioner_sim.errors import ConfigError
from positioner_sim.parameters import config_from_parameters
from positioner_sim.sim_node import qos_from_spec

pytestmark = pytest.mark.ros


@dataclass
class Answerer:
    """Answers every sensor sample with the hover currents and its sample_index."""

    node: Node
    currents: list[float]
    indices: list[int] = field(default_factory=list)
    arrivals: list[float] = field(default_factory=list)
    stamps: list[float] = field(default_factory=list)
    truth: list[int] = field(default_factory=list)
    clock_ns: list[int] = field(default_factory=list)
    answer: bool = True

    def __post_init__(self) -> None:
        self.pub = self.node.create_publisher(
            CoilCurrents, COIL_CURRENTS.name, qos_from_spec(COIL_CURRENTS)
        )
        self.node.create_subscription(
            SensorReadings, SENSORS.name, self._on_sensors, qos_from_spec(SENSORS)
        )
        self.node.create_subscription(
            PlatenState,
            SIM_TRUE_STATE.name,
            lambda m: self.truth.append(int(m.sample_index)),
            qos_from_spec(SIM_TRUE_STATE),
        )
        self.node.create_subscription(
            Clock,
            CLOCK.name,
            lambda m: self.clock_ns.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
            qos_from_spec(CLOCK),
        )
        self.msg = CoilCurrents()
        self.msg.current = self.currents

    def _on_sensors(self, msg: SensorReadings) -> None:
        self.indices.append(int(msg.sample_index))
        self.arrivals.append(time.monotonic())
        self.stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        if self.answer:
            self.msg.sample_index = msg.sample_index
            self.pub.publish(self.msg)


@pytest.fixture
def answerer() -> Iterator[Answerer]:
    rclpy.init()
    node = Node('sim_test_answerer')
    hover = equilibrium_currents(load_stage())
    try:
        yield Answerer(node, [round(float(c), 12) for c in hover])
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _spin_while_running(answerer: Answerer, sim: Any, timeout_s: float) -> None:
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    executor.add_node(answerer.node)
    deadline = time.monotonic() + timeout_s
    try:
        while sim.is_running() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
    assert not sim.is_running(), 'sim did not stop after its duration'
    assert sim.returncode == 0


def _summary(log: str) -> dict[str, float]:
    head = re.search(
        r'sim done: (\d+) samples, ([\d.]+) s simulated in [\d.]+ s wall, loop ([\d.]+) s', log
    )
    stats = re.search(r"'overruns': (\d+), 'timeouts': (\d+)", log)
    cpu = re.search(r'loop thread CPU ([\d.]+) s', log)
    assert head and stats and cpu, log
    return {
        'loop_cpu_s': float(cpu.group(1)),
        'samples': float(head.group(1)),
        'sim_s': float(head.group(2)),
        'loop_s': float(head.group(3)),
        'overruns': float(stats.group(1)),
        'timeouts': float(stats.group(2)),
    }


def test_lockstep_advances_once_per_answered_sample(start_node: Any, answerer: Answerer) -> None:
    params = {
        'clock_mode': 'lockstep',
        'duration_s': 2.0,
        'lockstep_timeout_s': 2.0,
        'initial_pose': [0.0, 0.0, 2e-3, 0.0, 0.0, 0.0],
        'initial_currents': answerer.currents,
    }
    sim = start_node('positioner_sim', 'sim', parameters=params)
    _spin_while_running(answerer, sim, timeout_s=60.0)
    assert answerer.indices == list(range(2001))  # every sample, in order, none lost
    summary = _summary(sim.log_text())
    assert summary['timeouts'] == 0 and summary['samples'] == 2000
    assert answerer.clock_ns[-1] == 2_000_000_000
    assert np.all(np.diff(answerer.clock_ns) == 1_000_000)
    assert len(answerer.truth) > 1900 and answerer.truth[-1] == 2000
    print(f'lockstep: {summary["samples"] / summary["loop_s"]:.0f} samples/s')


def test_lockstep_holds_the_last_command_after_its_timeout(
    start_node: Any, answerer: Answerer
) -> None:
    answerer.answer = False
    params = {
        'clock_mode': 'lockstep',
        'duration_s': 0.02,
        'lockstep_timeout_s': 0.05,
        'wait_for_peers_s': 10.0,
    }
    sim = start_node('positioner_sim', 'sim', parameters=params)
    _spin_while_running(answerer, sim, timeout_s=30.0)
    summary = _summary(sim.log_text())
    assert summary['samples'] == 20 and summary['timeouts'] == 20
    assert summary['loop_s'] >= 20 * 0.05


def test_realtime_samples_at_the_rate_on_a_drift_free_schedule(
    start_node: Any, answerer: Answerer
) -> None:
    params = {
        'clock_mode': 'realtime',
        'duration_s': 3.0,
        'rate_hz': 1000.0,
        'initial_pose': [0.0, 0.0, 2e-3, 0.0, 0.0, 0.0],
        'initial_currents': answerer.currents,
    }
    sim = start_node('positioner_sim', 'sim', parameters=params)
    _spin_while_running(answerer, sim, timeout_s=60.0)
    summary = _summary(sim.log_text())
    assert summary['samples'] == 3000
    assert 3.0 <= summary['loop_s'] < 3.5
    indices = np.array(answerer.indices)
    assert np.all(np.diff(indices) > 0) and indices[-1] == 3000
    # depth-1 reliable: a reader that falls behind skips samples (how many depends on the load)
    assert len(indices) > 0.2 * 3000
    # absolute schedule: sample k is stamped at start + k ms + its lateness, so the least
    # offset stamp - k ms of a window (a sample published on time) does not drift; load only
    # adds lateness (an rclpy timer at 90-97 % of its rate drifts 90-300 ms over these 3 s)
    offsets = np.array(answerer.stamps) - indices * 1e-3
    drift = np.min(offsets[-500:]) - np.min(offsets[:500])
    assert abs(drift) < 0.02, drift
    # the loop thread's CPU per wall second (it sleeps between samples) is a benchmark row:
    # python -m bench sim, 'realtime 1 kHz: loop thread CPU per wall s'
    print(f'realtime: {len(indices)} of 3000 samples answered, overruns {summary["overruns"]}')


def test_spin_wait_busy_waits_between_samples_on_the_same_schedule(
    start_node: Any, answerer: Answerer
) -> None:
    params = {
        'clock_mode': 'realtime',
        'duration_s': 1.0,
        'rate_hz': 1000.0,
        'spin_wait': True,
        'initial_pose': [0.0, 0.0, 2e-3, 0.0, 0.0, 0.0],
        'initial_currents': answerer.currents,
    }
    sim = start_node('positioner_sim', 'sim', parameters=params)
    _spin_while_running(answerer, sim, timeout_s=60.0)
    summary = _summary(sim.log_text())
    assert summary['samples'] == 1000
    assert 1.0 <= summary['loop_s'] < 1.5
    assert answerer.indices and answerer.indices[-1] == 1000
    # the loop thread never sleeps: it is on the CPU for (nearly) the whole loop
    assert summary['loop_cpu_s'] > 0.5 * summary['loop_s'], summary


def test_spin_wait_with_a_realtime_priority_is_refused_with_the_reason() -> None:
    with pytest.raises(ConfigError, match='spin_wait with realtime_priority 10'):
        config_from_parameters({'spin_wait': True, 'realtime_priority': 10})


def test_node_parameters_translate_into_the_sim_config() -> None:
    config = config_from_parameters(
        {
            'rate_hz': 500.0,
            'seed': 4,
            'noise_rms_m': 0.0,
            'quantization_m': -1.0,
            'disturbance_kind': 'sine',
            'disturbance_wrench': [0, 0, 1e-3, 0, 0, 0],
            'disturbance_frequency_hz': 3.0,
            'sensor_fault_kind': 'dropout',
            'sensor_fault_index': 2,
            'sensor_fault_end_s': 0.0,
            'coil_fault_index': 5,
            'mass_scale': 1.2,
        }
    )
    assert config.rate_hz == 500.0 and config.seed == 4 and config.noise_rms_m == 0.0
    assert config.quantization_m is None
    assert config.disturbances[0].frequency_hz == 3.0
    assert config.sensor_faults[0].sensor == 2 and config.sensor_faults[0].end_s == np.inf
    assert config.coil_faults[0].coil == 5 and config.mismatch.mass_scale == 1.2


def test_cpu_affinity_pins_every_thread_of_the_sim_process(start_node: Any) -> None:
    cpu = max(os.sched_getaffinity(0))
    sim = start_node(
        'positioner_sim', 'sim', parameters={'cpu_affinity': str(cpu), 'wait_for_peers_s': 30.0}
    )
    sim.wait_for_log(f'process pinned to CPU {cpu} (cpu_affinity)', timeout_s=30.0)
    threads = thread_affinities(sim.pid)
    assert len(threads) >= 8, threads  # the Python threads and Fast DDS's
    assert set(threads.values()) == {frozenset({cpu})}, threads


def test_dds_priority_with_spin_wait_raises_the_fast_dds_threads_not_the_loop(
    start_node: Any,
) -> None:
    sim = start_node(
        'positioner_sim',
        'sim',
        parameters={'dds_priority': 30, 'spin_wait': True, 'wait_for_peers_s': 30.0},
    )
    sim.wait_for_log('dds_priority 30', timeout_s=30.0)  # applied or refused, before the loop
    threads = fifo_threads(sim.pid)
    dds = dds_threads(sim.pid)
    assert len(dds) >= 5, dds
    if 'Fast DDS threads under SCHED_FIFO' in sim.log_text():
        assert threads == dict.fromkeys(dds, 30), (threads, dds)
        assert sim.pid not in threads  # the (spinning) loop thread keeps normal scheduling
    else:  # refused by the OS: a warning saying how to allow it, normal scheduling
        assert 'ulimit -r' in sim.log_text() and threads == {}


def test_realtime_priority_puts_the_loop_thread_under_sched_fifo(start_node: Any) -> None:
    sim = start_node(
        'positioner_sim', 'sim', parameters={'realtime_priority': 20, 'wait_for_peers_s': 30.0}
    )
    sim.wait_for_log('sim loop thread: ', timeout_s=30.0)  # applied or refused, before the loop
    threads = fifo_threads(sim.pid)
    log = sim.log_text()
    if 'sim loop thread: SCHED_FIFO real-time priority 20' in log:
        assert threads == {sim.pid: 20}, log  # the main thread runs the loop; no other thread
    else:  # refused by the OS: a warning saying how to allow it, normal scheduling
        assert 'realtime_priority 20 not applied' in log and 'ulimit -r' in log, log
        assert threads == {}
