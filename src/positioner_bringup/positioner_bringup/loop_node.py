"""The loop host: ONE real-time loop in ONE process (``ros2 run positioner_bringup loop``).

As ros2_control's controller manager: the stage (node ``sim`` or ``driver``), the pose
estimator (node ``pose_estimator``) and the controller (node ``controller``) are built as their
own rclpy nodes (``hosted=True``: the same parameters, validation, services and publishers as
the separate processes, minus the subscription the loop replaces), and each sample calls them
in order on one sample clock::

    read (sim step / DAQ sample) -> pose_estimator.on_sensors -> controller.on_state -> write

Only the loop bypasses topics between the cores: every loop topic is still published (sensors,
state, coil_currents, controller/status, sim/true_state and /clock, driver/status and
/diagnostics) with the separate nodes' own conversion code, and setpoints come from
/positioner/setpoint over DDS into the controller's own setpoint path. The host's own node
``loop`` (:data:`positioner_bringup.parameters.LOOP_PARAMETERS`) picks the stage and the
recorder wait, and publishes the loop timing on /diagnostics
(:class:`positioner_bringup.loop.LoopStats`: late samples, read -> write latency).

Clocks (the stage's parameters):

* sim, ``clock_mode: realtime``: sample ``k`` is taken at ``start + k / rate_hz`` (drift-free
  monotonic schedule) and stamped with that time; between samples the executor is drained
  (setpoints, parameters, services) and the thread sleeps to the deadline (``spin_wait``:
  polls instead). The plant does not wait for a late loop: the periods that end before a
  command is written run on the command held until then, and the samples taken in them are
  published but not answered (dropped and counted: gaps in the states and commands), so a late
  loop costs the platen what it would on the stage.
* sim, ``clock_mode: lockstep``: as fast as the setpoints allow, publishing /clock; with
  ``lockstep_wait_for_setpoint`` each sample waits for the setpoint of its time.
* driver: the driver's own sample-clock thread reads, estimates, controls, submits the command
  (applied at the next tick, as the DAQ's read-compute-write) and writes, all in that thread
  (its ``realtime_priority``). The executor thread serves setpoints, parameters and services;
  each of those callbacks runs holding the host's core lock, which the loop thread takes for
  each sample, so the two never touch the cores at once (a sample that cannot take the lock
  within half a period is left unanswered and counted, and the driver holds its last
  command). A stop signal lands an armed platen while rclpy is still up (the landing is
  published and logged), then the coils are zeroed.

Prints ``loop ready`` once built, ``PROGRESS t=<s>`` twice a second and a ``loop done:`` summary
at the end (also on Ctrl-C).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import String

from positioner_bringup.errors import BringupError
from positioner_bringup.loop import AnsweredWindow, DeadlineSchedule, LoopStats
from positioner_bringup.parameters import LOOP_PARAMETERS
from positioner_control.controller_node import ControllerNode
from positioner_control.errors import ControlError
from positioner_control.pose_estimator_node import PoseEstimatorNode
from positioner_description.errors import DescriptionError
from positioner_description.topics import DIAGNOSTICS
from positioner_driver.errors import DriverError
from positioner_msgs.msg import SensorReadings
from positioner_runtime.build_node import START_FAILED_STATUS, build_node
from positioner_runtime.executor_node import (
    SHUTDOWN_POLL_S,
    make_executor,
    spin_for,
    spin_once_locked,
    spin_until_deadline,
    spin_until_shutdown,
)
from positioner_runtime.parameter_node import declare_parameters
from positioner_runtime.qos_node import RecorderReady, qos_from_spec
from positioner_sim.errors import SimError

PROGRESS_PERIOD_S = 0.5
"""Wall time between ``PROGRESS t=`` lines [s]."""
DRAIN_TIMEOUT_S = 0.1
"""Longest one drain of the executor may take [s]."""
FLUSH_TIMEOUT_S = 2.0
"""Longest wait for the readers' acknowledgements at the end of the loop [s]."""
LOOP_READY = 'loop ready'
"""The line the host prints once every component is built."""


def _noop() -> None:
    pass


class LoopHost(Node):
    """Node ``loop``: builds the components and runs the loop (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__('loop')
        declare_parameters(self, LOOP_PARAMETERS)
        self.stage_kind = str(self.get_parameter('stage').value)
        self.stage: Any = self._build_stage()
        self.estimator = PoseEstimatorNode(hosted=True)
        self.controller = ControllerNode(hosted=True)
        self.components: list[Node] = [self.stage, self.estimator, self.controller]
        self.period_s = (
            self.stage.period_s
            if self.stage_kind == 'sim'
            else 1.0 / float(self.stage.get_parameter('rate_hz').value)
        )
        self.stats = LoopStats(self.period_s)
        self.command: npt.NDArray[np.float64] = np.zeros(8)
        self._diag_pub = self.create_publisher(
            DiagnosticArray, DIAGNOSTICS.name, qos_from_spec(DIAGNOSTICS)
        )
        self._diag_period_s = float(self.get_parameter('diagnostics_period_s').value)
        self._diag_at = time.monotonic()
        self._progress_at = -math.inf
        self._started = time.monotonic()
        self._core_lock = threading.Lock()
        self.skipped = 0
        self._min_answered = float(self.get_parameter('min_answered_fraction').value)
        window_s = float(self.get_parameter('overrun_window_s').value)
        self._answered = AnsweredWindow(max(1, round(window_s / self.period_s)))
        self._last_index: int | None = None
        self._wait_topics = [str(t) for t in self.get_parameter('wait_for_topics').value if t]
        self.recorder = RecorderReady(self, String) if self._wait_topics else None

    def _build_stage(self) -> Any:
        if self.stage_kind == 'sim':
            from positioner_sim.sim_node import SimNode

            return SimNode(hosted=True)
        from positioner_driver.driver_node import DriverNode

        return DriverNode(hosted=True)

    @property
    def nodes(self) -> list[Node]:
        """Every node of the process, the stage first (it logs the scheduling lines)."""
        return [*self.components, self]

    # -- one sample ------------------------------------------------------------------------
    def answer(self, sensors: SensorReadings, due_s: float, read_s: float) -> bool:
        """Estimate and control one published sample; the command in :attr:`command`.

        Returns True when the command was written within the period of ``due_s``.
        """
        state = self.estimator.on_sensors(sensors)
        if state is not None:
            currents = self.controller.on_state(state)
            self.command = np.array(currents.current, dtype=np.float64)
            if self.estimator.input_aware:  # the 'model' filter predicts with the command
                self.estimator.on_currents(currents)
        return self.stats.record(due_s, read_s, time.monotonic())

    def tick(self, time_s: float, reports: bool = True) -> None:
        """Housekeeping between samples: the controller's coil reports (``reports``; the driver
        loop flushes them holding the core lock), progress line and loop diagnostics (wall
        clock)."""
        if reports:
            self.controller.flush_coil_reports()
        now = time.monotonic()
        if now - self._progress_at >= PROGRESS_PERIOD_S:
            self._progress_at = now
            print(f'PROGRESS t={time_s:.3f}', flush=True)
        if now - self._diag_at >= self._diag_period_s:
            self._diag_at = now
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        """The loop timing as one DiagnosticStatus on /diagnostics."""
        status = DiagnosticStatus()
        status.name = 'loop: timing'
        status.hardware_id = self.stage_kind
        late = self.stats.late > 0
        status.level = DiagnosticStatus.WARN if late else DiagnosticStatus.OK
        status.message = f'{self.stats.late} late samples' if late else 'every sample in time'
        values = {'period_s': f'{self.period_s:.6g}', **self.stats.values()}
        if self.stage_kind == 'driver':
            values['loop_skipped_samples'] = str(self.skipped)
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._diag_pub.publish(msg)

    # -- waits -----------------------------------------------------------------------------
    def drain(self, executor: Any) -> None:
        """Run everything the executor has queued (a no-op task behind it, FIFO)."""
        task = executor.create_task(_noop)
        executor.spin_until_future_complete(task, timeout_sec=DRAIN_TIMEOUT_S)

    def wait_for_subscribers(self, executor: Any) -> None:
        """Until each ``wait_for_topics`` topic has a subscriber and the recorder lists it as
        ready (its reader matched the host's writer: /positioner/recorder/ready), or the
        timeout: a reader gets nothing a writer sent before the reader's side matched."""
        topics = self._wait_topics
        timeout_s = float(self.get_parameter('wait_for_subscribers_s').value)
        if not topics or timeout_s <= 0.0 or self.recorder is None:
            return
        recorder = self.recorder

        def matched() -> bool:
            subscribed = all(self.count_subscribers(topic) > 0 for topic in topics)
            return subscribed and recorder.lists(topics)

        if not spin_until_deadline(executor, time.monotonic() + timeout_s, matched, poll_s=0.05):
            missing = [t for t in topics if t not in recorder.topics]
            self.get_logger().warning(
                f'the recorder is not ready on {", ".join(missing)}; starting anyway'
            )
        spin_for(executor, 0.2)  # let the reverse matches settle

    # -- the loops -------------------------------------------------------------------------
    def run(self, executor: Any) -> None:
        """The loop of the stage, until its duration (sim) or shutdown (driver)."""
        if self.stage_kind == 'driver':
            self.configure_driver()  # its publishers exist from configure on
        self.wait_for_subscribers(executor)
        self._started = time.monotonic()
        if self.stage_kind == 'driver':
            self.run_driver(executor)
        elif self.stage.clock_mode == 'lockstep':
            self.run_lockstep(executor)
        else:
            self.run_realtime(executor)
        self.flush(executor)

    def flush(self, executor: Any) -> None:
        """Until every reliable reader acknowledged what the loop published (at most
        :data:`FLUSH_TIMEOUT_S`), as the separate sim spins before it exits: the last sample's
        messages were otherwise lost to the recorder when the process ended right after them."""
        deadline = time.monotonic() + FLUSH_TIMEOUT_S
        for node in self.components:
            for publisher in node.publishers:
                left_s = max(0.0, deadline - time.monotonic())
                publisher.wait_for_all_acked(Duration(nanoseconds=int(left_s * 1e9)))
        spin_for(executor, 0.2)

    def run_realtime(self, executor: Any) -> None:
        """Sim stage, real time: one sample per period on a drift-free deadline schedule."""
        sim_node = self.stage
        sim_node.check_graph()
        # each sample is stamped with its due time on the system clock (a hardware-clocked
        # DAQ's sample time): the estimator's clock is the stamp, so a late wake-up does not
        # distort its time steps
        wall0_ns, schedule = time.time_ns(), DeadlineSchedule(time.monotonic(), self.period_s)
        period_ns = self.period_s * 1e9
        sample, k = sim_node.sim.sample(), 0
        while _running(executor) and not sim_node.finished():
            read = time.monotonic()
            sensors = sim_node.publish(sample, wall0_ns + round(k * period_ns))
            held = self.command
            self.answer(sensors, schedule.due(k), read)
            # the plant does not wait for a late loop: each period that ended before this
            # command was written ran on the command held until then; the samples taken in
            # it are published (sensors, truth: the stage measured them) but not answered
            # (dropped: the loop goes on with the newest one, as on a DAQ)
            for _ in range(schedule.last_due_before(time.monotonic()) - k):
                sample = sim_node.sim.step(held)
                k += 1
                sim_node.publish(sample, wall0_ns + round(k * period_ns))
                self.stats.dropped += 1
            self.tick(sample.time_s)
            k += 1
            self._wait(executor, schedule.due(k))
            sample = sim_node.sim.step(self.command)
        sim_node.max_lateness_s = self.stats.latency_max_s

    def _wait(self, executor: Any, deadline: float) -> None:
        """Serve setpoints, parameters and services, then sleep (or poll) to ``deadline``."""
        self.drain(executor)
        if self.stage.spin_wait:
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.0)
            return
        remaining = deadline - time.monotonic()
        if remaining > 0.0:
            time.sleep(remaining)

    def run_lockstep(self, executor: Any) -> None:
        """Sim stage, lockstep: as fast as it can, each sample after its setpoint (if awaited)."""
        sim_node = self.stage
        sim_node.check_graph()
        timeout_s = sim_node.timeout_s
        sample = sim_node.sim.sample()
        while _running(executor):
            now = time.monotonic()
            self.answer(sim_node.publish(sample), now, now)
            self.tick(sample.time_s)
            if sim_node.finished():
                break
            sample = sim_node.sim.step(self.command)
            if not spin_until_deadline(
                executor,
                time.monotonic() + timeout_s,
                lambda t=sample.time_s: sim_node.setpoint_due(t),
            ):
                sim_node.stats['setpoint_timeouts'] += 1
            self.drain(executor)  # the controller's setpoint callback too

    def configure_driver(self) -> None:
        """Driver stage, ``autostart``: configure (DAQ open, publishers, sample-clock thread)."""
        driver_node = self.stage
        driver_node.on_sample = self._answer_in_loop_thread
        if driver_node.get_parameter('autostart').value:
            driver_node.trigger_configure()
            if driver_node.driver is None:
                self.get_logger().error('autostart: configure failed; staying unconfigured')

    def run_driver(self, executor: Any) -> None:
        """Driver stage: its sample-clock thread hands each sample to this (executor) thread;
        ``autostart`` activates (arms) once the recorder is matched."""
        driver_node = self.stage
        if driver_node.get_parameter('autostart').value and driver_node.driver is not None:
            driver_node.trigger_activate()
        self.get_logger().info('driver ready')
        # until the driver's lifecycle shutdown (its ``finished``), as the driver's own main, or
        # a stop signal: the host then lands while rclpy is still up (the driver's loop thread
        # publishes and logs the landing) and only then lets the stopping executor shut rclpy
        # down (landing in the clean-up, on a closed context, ends in a FAULT, unlogged)
        inner = getattr(executor, 'executor', executor)
        while _running(executor) and not getattr(driver_node, 'finished', False):
            spin_once_locked(inner, self._core_lock, SHUTDOWN_POLL_S)
        if rclpy.ok():
            self.land()

    def _answer_in_loop_thread(self, sensors: SensorReadings) -> None:
        """Driver loop thread, each published sample: estimate, control, submit."""
        driver = self.stage.driver
        read = time.monotonic()
        if driver is None:
            return
        index = int(sensors.sample_index)
        missed = 0 if self._last_index is None else index - self._last_index - 1
        self._last_index = index
        if not self._core_lock.acquire(timeout=0.5 * self.period_s):
            self.skipped += 1  # a setpoint / parameter / service callback holds the cores
            self._guard_overrun(driver, False, missed)
            return
        try:
            in_time = self.answer(sensors, read, read)
            driver.submit_command(self.command, index, 0.0)
            self.controller.flush_coil_reports()
        finally:
            self._core_lock.release()
        self._guard_overrun(driver, in_time, missed)
        self.tick(read - self._started, reports=False)

    def _guard_overrun(self, driver: Any, answered: bool, missed: int) -> None:
        """Land an armed platen when the loop answers too few samples in time: a loop that
        cannot keep up must land the platen, not let it drift (``min_answered_fraction``)."""
        window = self._answered
        window.record(answered, missed)
        if not window.full or window.fraction >= self._min_answered:
            return
        from positioner_driver.safety import DriverState  # only once the loop falls behind

        if driver.state != DriverState.ARMED:
            return
        reason = (
            f'loop overrun: {window.fraction * 100.0:.1f} % of the last {window.size} samples '
            f'answered in time (min_answered_fraction {self._min_answered})'
        )
        self.get_logger().error(f'{reason}: landing')
        driver.land(reason)

    # -- end -------------------------------------------------------------------------------
    def land(self) -> None:
        """Driver stage, armed: the controlled landing (the driver's loop thread ramps the
        currents down), waited for up to the landing duration + 1 s."""
        from positioner_driver.safety import DriverState

        driver = self.stage.driver
        if driver is None or driver.state != DriverState.ARMED:
            return
        driver.land()
        deadline = time.monotonic() + driver.config.landing_duration_s + 1.0
        while driver.state == DriverState.LANDING and time.monotonic() < deadline:
            time.sleep(0.01)
        print(f'loop: landed (driver {driver.state.name})', flush=True)

    def summary(self) -> str:
        """The ``loop done:`` line (samples/s over the loop's wall time, as the sim reports)."""
        wall = time.monotonic() - self._started
        rate = self.stats.samples / wall if wall > 0 else 0.0
        skipped = (
            f', {self.skipped} skipped (core lock busy)' if self.stage_kind == 'driver' else ''
        )
        return (
            f'loop done: {self.stage_kind}, {self.stats.summary()}{skipped} ({rate:.1f} samples/s)'
        )

    def shut_down(self) -> None:
        """Zero the driver's outputs (driver stage) and log the summary."""
        if self.stage_kind == 'driver':
            self.land()
            self.stage._stop()
            print('loop: driver outputs zeroed', flush=True)
        elif 'stats' in vars(self.stage):
            print(f'sim stats {self.stage.stats}', flush=True)
        print(self.summary(), flush=True)


def _running(executor: Any) -> bool:
    """rclpy is up and no stop signal is pending (``spin_until_shutdown`` hands the loop an
    executor that flags a SIGINT / SIGTERM as ``stop_requested``; the realtime loop drains the
    executor and sleeps, so it never reaches the ``spin_once`` that would act on it)."""
    return rclpy.ok() and not getattr(executor, 'stop_requested', False)


def _raise_interrupt(*_: object) -> None:
    raise KeyboardInterrupt


STARTUP_ERRORS: tuple[type[Exception], ...] = (
    SimError,
    DriverError,
    ControlError,
    DescriptionError,
    BringupError,
)
"""What a hosted node refusing its configuration raises: one log line and exit 1."""


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``loop``."""
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(
        args=list(argv) if argv is not None else sys.argv,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    signal.signal(signal.SIGINT, _raise_interrupt)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    host = build_node(LoopHost, 'loop', STARTUP_ERRORS)
    if host is None:
        return START_FAILED_STATUS
    print(f'{LOOP_READY}: {", ".join(n.get_name() for n in host.nodes)}', flush=True)

    def on_shutdown() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        host.shut_down()

    return spin_until_shutdown(
        host.nodes,
        # the driver stage runs each callback under the core lock (spin_once_locked), which
        # needs the rclpy executor's wait_for_ready_callbacks (the EventsExecutor has none)
        executor=make_executor('single' if host.stage_kind == 'driver' else 'events'),
        work=host.run,
        on_shutdown=on_shutdown,
        # the driver's loop thread applies the driver's own realtime_priority
        thread_name=None if host.stage_kind == 'driver' else 'loop thread',
    )


if __name__ == '__main__':
    sys.exit(main())
