"""Sim node: stands in for the driver on the same topics, with a realtime or lockstep clock.

Subscribes ``/positioner/coil_currents`` and publishes ``/positioner/sensors`` and the ground
truth ``/positioner/sim/true_state`` (plus ``/clock`` in lockstep). Two clocks
(parameter ``clock_mode``):

* ``realtime``: sample ``k`` is taken at ``start + k / rate_hz`` on the monotonic clock (an
  absolute, drift-free schedule, not an rclpy timer); the newest received command is held
  (ZOH). A sample taken more than one period late counts as an overrun; the schedule is never
  shifted, so after a stall the missed samples follow back to back (as a hardware-clocked
  acquisition delivers its buffered samples) and sim time stays locked to wall time.
* ``lockstep``: sim time only; ``/clock`` is published with each sample, and the plant advances
  when the command answering the last ``sample_index`` has arrived, or after
  ``lockstep_timeout_s`` with the last command held (counted as a timeout).

The loop is single-threaded: it spins the executor with finite timeouts between samples. In
realtime, with a commands publisher matched, it spins only until the command answering the last
sample has arrived and then sleeps (``time.sleep``) to the next deadline: one wake-up fewer per
cycle than spinning to the deadline, and a sleep costs less CPU than the executor's timed wait
(docs/realtime.md). Anything else arriving meanwhile (setpoints, service calls) is handled at
the start of the next cycle, at most one period later: once the answer is in, both loops call
``serve`` (a drain of the executor's queue every ``SERVE_PERIOD_S``) for timers, services and
outside messages. The wait predicates are checked before any spin, so an answer that is
already in costs no wait. Hosted by the loop host (``positioner_bringup.loop_node``), the node
runs none of these loops: the host steps the simulator and calls the controller itself.
``/positioner/sim/true_state`` is only published while it has a subscriber (re-checked every
``GRAPH_CHECK_PERIOD_S`` of wall time and when the loop starts).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from positioner_description import DescriptionError, load_stage
from positioner_description.topics import (
    CLOCK,
    COIL_CURRENTS,
    SENSORS,
    SETPOINT,
    SIM_TRUE_STATE,
)
from positioner_msgs.msg import CoilCurrents, PlatenState, SensorReadings, Setpoint
from positioner_runtime.affinity import AFFINITY_PARAMETER, cpus_from_value
from positioner_runtime.build_node import START_FAILED_STATUS, build_node
from positioner_runtime.executor_node import (
    make_executor,
    spin_for,
    spin_until_deadline,
    spin_until_shutdown,
)
from positioner_runtime.parameter_node import descriptor_of
from positioner_runtime.qos_node import RecorderReady, qos_from_spec
from positioner_runtime.scheduling import DDS_PRIORITY_PARAMETER, PRIORITY_PARAMETER
from positioner_sim.errors import ConfigError, SimError
from positioner_sim.parameters import PARAMETERS, config_from_parameters
from positioner_sim.simulator import SensorSample, Simulator, warm_up

GRAPH_CHECK_PERIOD_S = 0.5
"""Wall time between re-checks of the truth subscribers / commands publishers [s]."""
PEER_SETTLE_S = 1.0
"""Wait after the sim's own matches before the first sample [s]: the sim sees only its side of
its own matches, not the reverse ones nor the estimator's match of the controller's state
reader (the controller starts last), which can come a few hundred ms after the sim's on a busy
machine; a link matched late loses the first samples."""
SERVE_PERIOD_S = 0.005
"""Wall time between the loops' drains of the executor (``serve``) once a sample's command is
in: timers, services and the other messages."""
SERVE_TIMEOUT_S = 0.1
"""Longest one drain may take [s]."""


def _noop() -> None:
    pass


class SimNode(Node):
    """The simulator behind the driver's topics. ``run()`` drives it until done."""

    def __init__(self, *, hosted: bool = False, **kwargs: Any) -> None:
        """``hosted``: no commands subscription; the loop host steps :attr:`sim` itself."""
        super().__init__('sim', **kwargs)
        values: dict[str, Any] = {}
        for spec in PARAMETERS:
            values[spec.name] = self.declare_parameter(
                spec.name, spec.declared_default, descriptor_of(spec)
            ).value
        self.clock_mode = str(values['clock_mode'])
        if self.clock_mode not in ('realtime', 'lockstep'):
            raise ConfigError(
                f"clock_mode: must be 'realtime' or 'lockstep', got {self.clock_mode!r}"
            )
        self.timeout_s = float(values['lockstep_timeout_s'])
        self.wait_for_setpoint = bool(values['lockstep_wait_for_setpoint'])
        self.duration_s = float(values['duration_s'])
        self.wait_for_peers_s = float(values['wait_for_peers_s'])
        self.wait_for_recorder = [str(t) for t in values['wait_for_recorder'] if t]
        self.recorder = RecorderReady(self, String) if self.wait_for_recorder else None
        # lockstep: reliable, one command in flight; real time: the newest, best effort
        self._commands_qos = qos_from_spec(
            COIL_CURRENTS, 'subscriber' if self.clock_mode == 'lockstep' else 'newest'
        )
        stage = load_stage(str(values['stage_path']) or None)
        self.executor_kind = str(values['executor'])
        self.realtime_priority = int(values[PRIORITY_PARAMETER])  # applied by the loop's thread
        self.cpu_affinity = cpus_from_value(values[AFFINITY_PARAMETER])  # applied by main
        self.dds_priority = int(values[DDS_PRIORITY_PARAMETER])  # applied by main
        self.spin_wait = bool(values['spin_wait'])
        self.sim = Simulator(stage, config_from_parameters(values))
        warm_up(stage)  # load every sim kernel from numba's cache now, not in the loop
        self.loop_started = math.nan
        self.period_s = self.sim.config.period_s
        self.command: npt.NDArray[np.float64] = np.zeros(8)
        self.command_index = -1
        self.stats = {
            'commands': 0,
            'rejected': 0,
            'stale': 0,
            'overruns': 0,
            'timeouts': 0,
            'setpoint_timeouts': 0,
        }
        self.max_lateness_s = 0.0
        self._sensors_pub = self.create_publisher(
            SensorReadings, SENSORS.name, qos_from_spec(SENSORS, 'publisher')
        )
        self._truth_pub = self.create_publisher(
            PlatenState, SIM_TRUE_STATE.name, qos_from_spec(SIM_TRUE_STATE, 'publisher')
        )
        self._clock_pub = (
            self.create_publisher(Clock, CLOCK.name, qos_from_spec(CLOCK, 'publisher'))
            if self.clock_mode == 'lockstep'
            else None
        )
        self._commands_sub = (
            None
            if hosted
            else self.create_subscription(
                CoilCurrents, COIL_CURRENTS.name, self._on_command, self._commands_qos
            )
        )
        # lockstep: the newest setpoint stamp published, so a sample never overtakes its setpoint
        self.setpoint_stamp_ns = -1
        self._setpoint_sub = (
            self.create_subscription(
                Setpoint,
                SETPOINT.name,
                self._on_setpoint,
                qos_from_spec(replace(SETPOINT, depth=64)),
            )
            if self.clock_mode == 'lockstep' and self.wait_for_setpoint
            else None
        )
        self._setpoints_published = False
        self._sensors_msg = SensorReadings()
        self._sensors_msg.header.frame_id = 'stator'
        self._truth_msg = PlatenState()
        self._truth_msg.header.frame_id = 'stator'
        self._truth_msg.valid = True
        self._clock_msg = Clock()
        # realtime without sim time: the stamp written into the reused messages (cheaper per
        # sample than ``get_clock().now().to_msg()``)
        self._wall_stamp = (
            None if self.get_parameter('use_sim_time').value else self._sensors_msg.header.stamp
        )
        self._graph_checked_at = -math.inf
        self._served_at = -math.inf
        self._truth_subscribed = True
        self._commands_published = True
        self.get_logger().info(
            f'ready: sim {self.clock_mode} at {self.sim.config.rate_hz} Hz, plant '
            f'{self.sim.config.plant_profile}, seed {self.sim.config.seed}, duration '
            f'{self.duration_s or math.inf} s'
        )

    # -- commands ----------------------------------------------------------------------------
    def _on_command(self, msg: CoilCurrents) -> None:
        # a copy: the command is held for the next periods
        currents = np.array(msg.current, dtype=np.float64)
        if currents.shape != (8,) or not np.all(np.isfinite(currents)):
            self.stats['rejected'] += 1
            return
        index = int(msg.sample_index)
        if index < self.command_index:
            self.stats['stale'] += 1
            return
        self.command = currents
        self.command_index = index
        self.stats['commands'] += 1

    def _on_setpoint(self, msg: Setpoint) -> None:
        stamp = msg.header.stamp
        self.setpoint_stamp_ns = max(
            self.setpoint_stamp_ns, int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
        )

    def setpoint_due(self, time_s: float) -> bool:
        """True when no setpoint is awaited for ``time_s`` (or it has been published)."""
        if self._setpoint_sub is None or not self._setpoints_published:
            return True
        return self.setpoint_stamp_ns >= round(time_s * 1e9) - 1000  # 1 us of stamp rounding

    # -- graph -------------------------------------------------------------------------------
    def check_graph(self, now: float | None = None) -> None:
        """Re-read who subscribes to the truth and who publishes commands (cheap)."""
        self._graph_checked_at = time.monotonic() if now is None else now
        self._truth_subscribed = self._truth_pub.get_subscription_count() > 0
        self._commands_published = (
            self._commands_sub is not None and self._commands_sub.get_publisher_count() > 0
        )
        if self._setpoint_sub is not None:
            self._setpoints_published = self._setpoint_sub.get_publisher_count() > 0

    def _graph_check_due(self) -> None:
        now = time.monotonic()
        if now - self._graph_checked_at >= GRAPH_CHECK_PERIOD_S:
            self.check_graph(now)

    def serve(self, executor: Any) -> None:
        """Every ``SERVE_PERIOD_S`` of wall time: run everything the executor has queued.

        A no-op task is queued behind the pending events and the executor is spun until it
        has run (FIFO): the whole backlog in one call, and cheaper when idle than an idle
        ``spin_once(timeout_sec=0)``, which handles at most one event (docs/realtime.md).
        """
        now = time.monotonic()
        if now - self._served_at >= SERVE_PERIOD_S:
            self._served_at = now
            task = executor.create_task(_noop)
            executor.spin_until_future_complete(task, timeout_sec=SERVE_TIMEOUT_S)

    @property
    def expects_commands(self) -> bool:
        """A commands publisher was matched at the last graph check."""
        return self._commands_published

    # -- output ------------------------------------------------------------------------------
    def publish(self, sample: SensorSample, stamp_ns: int | None = None) -> SensorReadings:
        """Publish ``/clock`` (lockstep), the sensor sample and (if subscribed) the true state.

        Realtime: stamped ``stamp_ns`` (the loop host passes the sample's due time on the
        system clock, as a hardware-clocked DAQ stamps its samples), else the time of the
        publish. Returns the (reused) SensorReadings message, for the loop host's estimator.
        """
        self._graph_check_due()
        if self._clock_pub is not None:
            seconds = int(sample.time_s)
            nanoseconds = int(round((sample.time_s - seconds) * 1e9))
            self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = seconds, nanoseconds
            self._clock_pub.publish(self._clock_msg)
            stamp = self._clock_msg.clock
        elif self._wall_stamp is not None:  # the ROS clock is the system clock: no Time objects
            stamp = self._wall_stamp
            now_ns = time.time_ns() if stamp_ns is None else stamp_ns
            stamp.sec, stamp.nanosec = divmod(now_ns, 1_000_000_000)
        else:
            stamp = self.get_clock().now().to_msg()
        msg = self._sensors_msg
        msg.header.stamp = stamp
        msg.distance = sample.distance
        msg.status = sample.status
        msg.sample_index = sample.sample_index
        self._sensors_pub.publish(msg)
        if not self._truth_subscribed:
            return msg
        truth = self._truth_msg
        truth.header.stamp = stamp
        truth.pose = self.sim.true_pose
        truth.velocity = self.sim.true_velocity
        truth.sample_index = sample.sample_index
        truth.sensor_status = sample.status
        self._truth_pub.publish(truth)
        return msg

    def finished(self) -> bool:
        """True once ``duration_s`` of simulated time has run (never when it is 0)."""
        return self.duration_s > 0.0 and self.sim.time_s >= self.duration_s - 0.5 * self.period_s

    def peers_ready(self) -> bool:
        """A sensors subscriber and a commands publisher are matched."""
        return self._sensors_pub.get_subscription_count() > 0 and (
            self._commands_sub is None or self._commands_sub.get_publisher_count() > 0
        )


def recorder_ready(node: SimNode) -> bool:
    """The recorder lists every ``wait_for_recorder`` topic as ready (its subscription there
    matched every publisher it expects: /positioner/recorder/ready), and on the sim's own
    topics its publisher has matched every subscription there.

    The bag then starts with the first sample: a volatile reliable reader gets nothing a
    writer sent before the READER matched that writer, and the sim cannot see the recorder's
    side of the matches with the estimator's and controller's writers; the recorder can.
    """
    if node.recorder is None:
        return True
    if not node.recorder.lists(node.wait_for_recorder):
        return False
    own = {SENSORS.name: node._sensors_pub, SIM_TRUE_STATE.name: node._truth_pub}
    for topic in node.wait_for_recorder:
        publisher = own.get(topic)
        if publisher is not None and publisher.get_subscription_count() < node.count_subscribers(
            topic
        ):
            return False
    return True


def wait_for_peers(node: SimNode, executor: Any) -> None:
    """Wait up to ``wait_for_peers_s`` for a sensors subscriber and a commands publisher, and
    for the recorder's subscriptions (``wait_for_recorder``)."""
    if node.wait_for_peers_s <= 0.0:
        return
    # graph changes do not wake the executor: poll
    if not spin_until_deadline(
        executor,
        time.monotonic() + node.wait_for_peers_s,
        lambda: node.peers_ready() and recorder_ready(node),
        poll_s=0.05,
    ):
        node.get_logger().warning(
            'no sensors subscriber / commands publisher matched'
            + (
                f' or the recorder not ready on all of {node.wait_for_recorder}'
                if node.wait_for_recorder
                else ''
            )
            + '; starting anyway'
        )
    spin_for(executor, PEER_SETTLE_S)
    node.check_graph()


def _wait_realtime(node: SimNode, executor: Any, deadline: float) -> None:
    """Until the monotonic ``deadline``: spin until the answering command, then sleep."""
    index = node.sim.sample_index
    if node.spin_wait:
        _poll_until(node, executor, deadline, index)
        return
    if not node.expects_commands:  # nothing to wait for: one timed wait serves any callbacks
        spin_until_deadline(executor, deadline)
        return
    if spin_until_deadline(executor, deadline, lambda: node.command_index >= index):
        node.serve(executor)
        remaining = deadline - time.monotonic()
        if remaining > 0.0:
            time.sleep(remaining)


def _poll_until(node: SimNode, executor: Any, deadline: float, index: int) -> None:
    """``spin_wait``: poll (never block) until ``deadline``, serving the answering command.

    The CPU never goes idle, so it never waits to be woken up (an idle virtual CPU can be woken
    late, docs/realtime.md).
    """
    waiting = node.expects_commands
    while time.monotonic() < deadline:
        if waiting and node.command_index >= index:
            node.serve(executor)
            waiting = False
        if waiting or not node.expects_commands:
            executor.spin_once(timeout_sec=0.0)


def run_realtime(node: SimNode, executor: Any) -> None:
    """Sample on the absolute schedule ``start + k * period``; apply the newest command."""
    wait_for_peers(node, executor)
    period = node.period_s
    node.loop_started = time.monotonic()
    node.publish(node.sim.sample())
    start, k = node.loop_started, 0
    while rclpy.ok() and not node.finished():
        k += 1
        deadline = start + k * period
        _wait_realtime(node, executor, deadline)
        lateness = time.monotonic() - deadline
        node.max_lateness_s = max(node.max_lateness_s, lateness)
        if lateness > period:
            node.stats['overruns'] += 1
        node.publish(node.sim.step(node.command))


def run_lockstep(node: SimNode, executor: Any) -> None:
    """Advance one period per answered sample (or per timeout, holding the last command)."""
    wait_for_peers(node, executor)
    node.loop_started = time.monotonic()
    node.publish(node.sim.sample())
    while rclpy.ok() and not node.finished():
        node.serve(executor)
        index = node.sim.sample_index
        answered = spin_until_deadline(
            executor,
            time.monotonic() + node.timeout_s,
            lambda index=index: node.command_index >= index,
        )
        if not answered:
            node.stats['timeouts'] += 1
        sample = node.sim.step(node.command)
        if not spin_until_deadline(
            executor,
            time.monotonic() + node.timeout_s,
            lambda t=sample.time_s: node.setpoint_due(t),
        ):
            node.stats['setpoint_timeouts'] += 1
        node.publish(sample)


def main(argv: list[str] | None = None) -> int:
    """Console script ``sim``."""
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = build_node(SimNode, 'sim', (SimError, DescriptionError))
    if node is None:
        return START_FAILED_STATUS
    started = {'wall': time.monotonic(), 'cpu': time.thread_time(), 'loop': math.nan}

    def run(executor: Any) -> None:
        started['wall'], started['cpu'] = time.monotonic(), time.thread_time()
        if node.clock_mode == 'lockstep':
            run_lockstep(node, executor)
        else:
            run_realtime(node, executor)
        started['loop'] = time.monotonic() - node.loop_started
        spin_for(executor, 0.2)  # let reliable deliveries finish

    def report() -> None:
        wall = time.monotonic() - started['wall']
        loop = started['loop']
        samples = node.sim.sample_index
        node.get_logger().info(
            f'sim done: {samples} samples, {node.sim.time_s:.3f} s simulated in {wall:.3f} s '
            f'wall, loop {loop:.3f} s ({samples / loop if loop > 0 else 0.0:.1f} samples/s), '
            f'stats {node.stats}, '
            f'max lateness {node.max_lateness_s * 1e3:.3f} ms, '
            f'loop thread CPU {time.thread_time() - started["cpu"]:.3f} s'
        )

    return spin_until_shutdown(
        node,
        executor=make_executor(node.executor_kind),
        work=run,
        on_shutdown=report,
        thread_name='sim loop thread',
    )


if __name__ == '__main__':
    sys.exit(main())
