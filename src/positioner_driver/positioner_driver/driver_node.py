"""Driver node: a managed (lifecycle) node around :class:`positioner_driver.driver.Driver`.

* configure: load stage + calibration, open the DAQ backend, start the sample-clock loop thread
  (it publishes ``/positioner/sensors`` every tick; outputs stay at zero current).
* activate: arm (the safety supervisor then applies ``/positioner/coil_currents``).
* deactivate: controlled landing, then zero.  cleanup / shutdown: stop the loop, zero, close.

The loop runs in its own thread on the backend's clock (hardware-timed or drift-free
software), never on an rclpy timer. Status goes to ``/positioner/driver/status`` and
``/diagnostics``; ``~/arm``, ``~/disarm``, ``~/land`` are std_srvs/Trigger services.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_srvs.srv import Trigger

from positioner_description import COIL_NAMES, DescriptionError, load_stage
from positioner_description.topics import (
    COIL_CURRENTS,
    DIAGNOSTICS,
    DRIVER_STATUS,
    SENSORS,
    SIM_TRUE_STATE,
)
from positioner_driver.calibration import load_calibration
from positioner_driver.daq import DaqConfig, SampleTick, create_backend
from positioner_driver.driver import CycleResult, Driver
from positioner_driver.errors import DriverError
from positioner_driver.lifecycle_follow import ACTIVATE, lifecycle_transition
from positioner_driver.parameters import PARAMETERS, DriverSettings, settings_from_parameters
from positioner_driver.safety import STATE_LOG, DriverState
from positioner_msgs.msg import CoilCurrents, DriverStatus, PlatenState, SensorReadings
from positioner_runtime.affinity import apply_affinity_and_report
from positioner_runtime.build_node import START_FAILED_STATUS, build_node
from positioner_runtime.executor_node import spin_until_shutdown, spin_while_ok
from positioner_runtime.parameter_node import declare_parameters
from positioner_runtime.qos_node import qos_from_spec
from positioner_runtime.scheduling import apply_and_report, apply_dds_priority

FIRST_SAMPLE_S = 30.0
"""Most wall time activate waits for the first good sensor sample [s]. The first cycle of the
sim backend compiles the plant's numba kernels when their cache is cold (a fresh checkout, or
changed code), which takes seconds. Returns as soon as the sample is in."""

LIFECYCLE_FOLLOW_PERIOD_S = 0.05
"""How often the lifecycle state is brought in line with the safety state [s]
(:mod:`positioner_driver.lifecycle_follow`)."""

OUTPUTS_ZEROED = 'driver stopped'
"""Logged once the outputs are zeroed and the DAQ closed (cleanup, shutdown, exit)."""

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


class DriverNode(LifecycleNode):
    """The coil driver / sensor DAQ node (see the module docstring)."""

    def __init__(self, *, hosted: bool = False) -> None:
        """``hosted``: no commands subscription; the loop host sets :attr:`on_sample`, which the
        loop thread calls with each published sample (it submits the command itself)."""
        super().__init__('driver')
        self.hosted = hosted
        self.on_sample: Callable[[SensorReadings], None] | None = None
        self._stamp_epoch_ns: int | None = None
        self._clock_ticks: int | None = None
        declare_parameters(self, PARAMETERS)
        self.settings: DriverSettings | None = None
        self.driver: Driver | None = None
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._first_sample = threading.Event()
        self._pubs: dict[str, Any] = {}
        self._sub: Any = None
        self._last_power = 0.0
        self._last_error_logged = ''
        self._last_status: DriverStatus | None = None
        self._logged_state = DriverState.UNCONFIGURED
        self._coil_reason = ''
        self.finished = False
        """True once the lifecycle shutdown ran: ``main()`` then ends (status 0)."""
        self.create_timer(LIFECYCLE_FOLLOW_PERIOD_S, self._follow_safety)
        for name, handler in (
            ('~/arm', self._on_arm),
            ('~/disarm', self._on_disarm),
            ('~/land', self._on_land),
        ):
            self.create_service(Trigger, name, handler)

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the DAQ backend and start the loop thread (outputs at zero current)."""
        try:
            values = {p.name: self.get_parameter(p.name).value for p in PARAMETERS}
            self.settings = settings_from_parameters(values)
            stage = load_stage(self.settings.stage_path)
            calibration = load_calibration(self.settings.calibration_file)
            backend = create_backend(
                self.settings.backend,
                DaqConfig(
                    stage, calibration, self.settings.driver.rate_hz, self.settings.backend_options
                ),
            )
            driver = Driver(backend, stage, calibration, self.settings.driver)
            capabilities = driver.open()
        except (DriverError, ValueError, OSError) as error:
            self.get_logger().error(f'configure failed: {error}')
            return FAILURE
        self.driver = driver
        self.get_logger().info(f'DAQ open: {capabilities}')
        self._pubs = {
            'sensors': self.create_publisher(
                SensorReadings, SENSORS.name, qos_from_spec(SENSORS, 'publisher')
            ),
            'status': self.create_publisher(
                DriverStatus, DRIVER_STATUS.name, qos_from_spec(DRIVER_STATUS, 'publisher')
            ),
            'diagnostics': self.create_publisher(
                DiagnosticArray, DIAGNOSTICS.name, qos_from_spec(DIAGNOSTICS, 'publisher')
            ),
        }
        if self.settings.true_state_decimation > 0 and hasattr(driver.backend, 'true_state'):
            self._pubs['true_state'] = self.create_publisher(
                PlatenState, SIM_TRUE_STATE.name, qos_from_spec(SIM_TRUE_STATE, 'publisher')
            )
        if not self.hosted:
            self._sub = self.create_subscription(
                CoilCurrents,
                COIL_CURRENTS.name,
                self._on_command,
                qos_from_spec(COIL_CURRENTS, 'newest'),  # real time: the newest, best effort
            )
        self._first_sample.clear()
        self._stamp_epoch_ns = self._clock_ticks = None  # a new DAQ clock
        logger = self.get_logger()  # the process first, so the loop thread inherits it
        apply_affinity_and_report(self.settings.cpu_affinity, logger.info, logger.warning)
        apply_dds_priority(self.settings.dds_priority, logger.info, logger.warning)
        self._running.set()
        self._thread = threading.Thread(target=self._loop, name='driver-loop', daemon=True)
        self._thread.start()
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Arm the outputs (refused if no good sensor sample within :data:`FIRST_SAMPLE_S`)."""
        if self.driver is None:
            return FAILURE
        self._first_sample.wait(timeout=FIRST_SAMPLE_S)
        assert self.settings is not None
        if self.driver.state == DriverState.ARMED:  # armed by ~/arm: the lifecycle follows
            self.get_logger().info('activated: already armed')
            return super().on_activate(state)
        steady_s = self.settings.arm_when_steady_s
        try:
            if steady_s > 0.0:
                periods = max(1, math.ceil(steady_s * self.settings.driver.rate_hz))
                self.driver.arm_when_steady(periods)
            else:
                self.driver.arm()
        except DriverError as error:
            self.get_logger().error(f'activate: arming refused: {error}')
            return FAILURE
        if steady_s > 0.0:
            self.get_logger().info(
                f'activated: arming once commands have been steady for {steady_s:g} s '
                f'({periods} periods; outputs zero until then)'
            )
        else:
            self.get_logger().info('armed')
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Controlled landing, then zero current."""
        if self.driver is not None:
            self.driver.land()
            assert self.settings is not None
            deadline = time.monotonic() + self.settings.driver.landing_duration_s + 1.0
            while self.driver.state == DriverState.LANDING and time.monotonic() < deadline:
                time.sleep(0.01)
            self.driver.disarm()
            self.get_logger().info(f'landed and disarmed (state {self.driver.state.name})')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the loop, zero the outputs, close the DAQ."""
        self._stop()
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Same as cleanup, from any state; then the process ends (:attr:`finished`)."""
        self._stop()
        self.finished = True
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Zero the outputs and close the DAQ."""
        self._stop()
        return SUCCESS

    def _stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self.driver is not None:
            self.driver.close()
            self.driver = None
            self.get_logger().info(f'{OUTPUTS_ZEROED}: outputs at 0 A, DAQ closed')
        if self._sub is not None:
            self.destroy_subscription(self._sub)
            self._sub = None
        for pub in self._pubs.values():
            self.destroy_publisher(pub)
        self._pubs = {}

    def _follow_safety(self) -> None:
        """Deactivate when the outputs stop being live, activate when ``~/arm`` armed."""
        driver = self.driver
        if driver is None:
            return
        label = self._state_machine.current_state[1]
        transition = lifecycle_transition(label, driver.state, driver.safety.arm_pending)
        if transition is None:
            return
        self.get_logger().info(f'lifecycle {transition}: driver {driver.state.name}')
        if transition == ACTIVATE:
            self.trigger_activate()
        else:
            self.trigger_deactivate()

    # -- commands and services ---------------------------------------------------------------
    def _on_command(self, msg: CoilCurrents) -> None:
        if self.driver is not None:
            stamp = msg.header.stamp
            sent_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            # the controller stamps with its (wall) clock; same machine, same clock
            transport_s = (time.time_ns() - sent_ns) * 1e-9 if sent_ns > 0 else math.nan
            self.driver.submit_command(
                np.asarray(msg.current, dtype=np.float64), int(msg.sample_index), transport_s
            )

    def _service(self, action: str, response: Trigger.Response) -> Trigger.Response:
        if self.driver is None:
            response.success, response.message = False, 'driver not configured'
            return response
        try:
            getattr(self.driver, action)()
        except DriverError as error:
            response.success, response.message = False, str(error)
            return response
        response.success, response.message = True, f'state {self.driver.state.name}'
        self.get_logger().info(f'{action}: {response.message}')
        return response

    def _on_arm(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._service('arm', response)

    def _on_disarm(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._service('disarm', response)

    def _on_land(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        return self._service('land', response)

    # -- the loop thread ---------------------------------------------------------------------
    def _loop(self) -> None:
        driver, settings = self.driver, self.settings
        assert driver is not None and settings is not None
        logger = self.get_logger()
        apply_and_report(
            settings.realtime_priority, 'driver loop thread', logger.info, logger.warning
        )
        status_every = max(1, round(settings.driver.rate_hz / settings.status_rate_hz))
        diag_every = max(1, round(settings.driver.rate_hz / settings.diagnostics_rate_hz))
        cycles = 0
        while self._running.is_set():
            try:
                cycles += 1
                self._one_cycle(
                    driver, settings, cycles % status_every == 0, cycles % diag_every == 0
                )
            except Exception as error:  # noqa: BLE001 - any failure here must zero the outputs
                driver.fail_safe(f'driver loop: {type(error).__name__}: {error}')
                if not rclpy.ok():
                    break
                self._log_error_once(f'driver loop: {error}')
                time.sleep(settings.driver.period_s)

    def _one_cycle(
        self, driver: Driver, settings: DriverSettings, status: bool, diagnostics: bool
    ) -> None:
        result = driver.cycle()
        if result.error:
            self._log_error_once(result.error)
            time.sleep(settings.driver.period_s)
        else:
            sample = self._publish_sample(result)
            self._first_sample.set()
            if self.on_sample is not None:
                self.on_sample(sample)
        self._last_power = driver.safety.config.power_w(result.currents_a)
        if result.state != self._logged_state:
            self._log_state_change(driver, result.state)
            status = True  # at once: the controller waits for ARMED to apply its commands
        if driver.coil_reason != self._coil_reason:
            self._coil_reason = driver.coil_reason
            self.get_logger().error(driver.coil_reason)
            status = diagnostics = True  # at once: the controller re-allocates on it
        if status:
            self._publish_status(driver)
        if diagnostics:
            self._publish_diagnostics(driver)

    def _log_state_change(self, driver: Driver, state: DriverState) -> None:
        safety = driver.safety
        reason = safety.fault_reason or (
            safety.landing_reason if state == DriverState.LANDING else ''
        )
        text = f'{STATE_LOG} {self._logged_state.name} -> {state.name}' + (
            f': {reason}' if reason else ''
        )
        self._logged_state = state
        if state in (DriverState.LANDING, DriverState.FAULT):
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _log_error_once(self, error: str) -> None:
        if error != self._last_error_logged:
            self.get_logger().error(f'DAQ failure, outputs zeroed, FAULT latched: {error}')
            self._last_error_logged = error

    def _sample_stamp(self, tick: SampleTick) -> Time:
        """Hosted: the tick's time on the sample clock, on the system clock (the epoch from the
        first tick), as a DAQ stamps its samples, so the estimator's time steps (its clock is
        the stamp) stay whole periods whatever the loop thread's wake-up; else ``now()``.

        The clock's tick count is the larger of the sample index and the ticks elapsed (one
        per wait plus the ticks it reports missed): the simulated DAQ catches its plant up by
        at most ``max_catch_up_ticks`` after a stall, so its sample index falls behind the
        clock, and setpoints, stamped on the system clock, must still be selected for the
        right time. A stamp is never later than the system clock: the epoch moves back when it
        would be (the first tick returned late, e.g. while the plant's kernels compiled).
        """
        if not self.hosted or self.settings is None:
            return self.get_clock().now().to_msg()
        period_ns = 1e9 / self.settings.driver.rate_hz
        index = max(0, int(tick.index))
        if self._stamp_epoch_ns is None or self._clock_ticks is None:
            self._clock_ticks = index
            self._stamp_epoch_ns = time.time_ns() - round(index * period_ns)
        else:
            self._clock_ticks = max(index, self._clock_ticks + 1 + max(0, int(tick.missed)))
        stamp_ns = self._stamp_epoch_ns + round(self._clock_ticks * period_ns)
        now_ns = time.time_ns()
        if stamp_ns > now_ns:  # never ahead of the system clock (a late first tick)
            self._stamp_epoch_ns -= stamp_ns - now_ns
            stamp_ns = now_ns
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        return Time(sec=sec, nanosec=nanosec)

    def _publish_sample(self, result: CycleResult) -> SensorReadings:
        stamp = self._sample_stamp(result.tick)
        msg = SensorReadings()
        msg.header.stamp = stamp
        msg.header.frame_id = 'stator'
        msg.distance = [float(x) for x in result.distance_m]
        msg.status = [int(s) for s in result.status]
        msg.sample_index = max(0, int(result.tick.index))
        self._pubs['sensors'].publish(msg)
        pub = self._pubs.get('true_state')
        assert self.settings is not None and self.driver is not None
        if pub is not None and result.tick.index % self.settings.true_state_decimation == 0:
            _, pose, velocity = self.driver.backend.true_state()  # type: ignore[attr-defined]
            truth = PlatenState()
            truth.header.stamp = stamp
            truth.header.frame_id = 'stator'
            truth.pose = [float(x) for x in pose]
            truth.velocity = [float(x) for x in velocity]
            truth.valid = True
            truth.sample_index = msg.sample_index
            pub.publish(truth)
        return msg

    def _publish_status(self, driver: Driver) -> None:
        window = driver.take_timing_window()
        msg = DriverStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.state = int(driver.state)
        msg.fault_reason = driver.safety.fault_reason
        msg.period_mean = float(window.period_mean_s) if window.periods_s else 0.0
        msg.period_max = float(window.period_max_s)
        msg.lateness_max = float(window.lateness_max_s)
        msg.overruns = int(driver.overruns)
        msg.rejected_commands = int(driver.safety.rejected_commands)
        age = driver.command_age_s()
        msg.command_age = float(age) if math.isfinite(age) else -1.0
        msg.coil_power = float(self._last_power)
        msg.coil_failed = driver.coil_failed.tolist()  # bool[N] wants Python bools
        msg.coil_reason = driver.coil_reason
        self._pubs['status'].publish(msg)
        self._last_status = msg

    def _publish_diagnostics(self, driver: Driver) -> None:
        last = self._last_status
        status = DiagnosticStatus()
        status.name = f'{self.get_name()}: DAQ and safety'
        status.hardware_id = driver.capabilities.description if driver.capabilities else ''
        state = driver.state
        status.level = (
            DiagnosticStatus.ERROR
            if state == DriverState.FAULT
            else DiagnosticStatus.WARN
            if state == DriverState.LANDING
            else DiagnosticStatus.OK
        )
        status.message = state.name + (
            f': {driver.safety.fault_reason}' if driver.safety.fault_reason else ''
        )
        if driver.coil_failed.any() and status.level == DiagnosticStatus.OK:
            status.level = DiagnosticStatus.WARN  # running on seven coils
            status.message += f'; {driver.coil_reason}'
        caps = driver.capabilities
        commands = driver.take_command_window()
        values = {
            'backend': caps.backend if caps else '',
            'hardware_timed': str(caps.hardware_timed if caps else False),
            'rate_hz': f'{driver.config.rate_hz:g}',
            'period_mean_s': f'{last.period_mean:.6g}' if last else '',
            'period_max_s': f'{last.period_max:.6g}' if last else '',
            'lateness_max_s': f'{last.lateness_max:.6g}' if last else '',
            'overruns': str(driver.overruns),
            'missed_ticks': str(driver.missed_ticks),
            'rejected_commands': str(driver.safety.rejected_commands),
            'clamped_commands': str(driver.safety.clamped_commands),
            'watchdog_trips': str(driver.safety.watchdog_trips),
            'command_age_s': f'{driver.command_age_s():.6g}',
            'commands': str(commands.count),
            'command_gap_max_s': f'{commands.gap_max_s:.6g}',
            'command_transport_max_s': f'{commands.transport_max_s:.6g}',
            'command_lag_max_periods': str(commands.lag_max_periods),
            'coil_power_w': f'{self._last_power:.6g}',
            'landing_reason': driver.safety.landing_reason,
            'current_readback': str(caps.current_readback if caps else False),
            'amplifier_fault_lines': str(caps.amplifier_fault_lines if caps else False),
            'coil_failed': ' '.join(
                name for name, bad in zip(COIL_NAMES, driver.coil_failed, strict=True) if bad
            ),
            'coil_reason': driver.coil_reason,
            'daq_errors': str(driver.errors),
            'last_error': driver.last_error,
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._pubs['diagnostics'].publish(msg)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``driver`` executable."""
    rclpy.init(args=args if args is not None else sys.argv)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = build_node(DriverNode, 'driver', (DriverError, DescriptionError))
    if node is None:
        return START_FAILED_STATUS

    def serve(executor: Any) -> None:
        if node.get_parameter('autostart').value:
            node.trigger_configure()
            if node.driver is None:
                node.get_logger().error('autostart: configure failed; staying unconfigured')
            else:
                node.trigger_activate()
        node.get_logger().info('driver ready')
        spin_while_ok(executor, lambda: node.finished)

    # the scheduling parameters are the driver's own: configure pins, the loop thread raises
    return spin_until_shutdown(
        node,
        work=serve,
        on_shutdown=node._stop,  # zero outputs whatever happened
        thread_name=None,
    )


if __name__ == '__main__':
    sys.exit(main())
