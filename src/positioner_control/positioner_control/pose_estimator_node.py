"""Pose estimator node: one /positioner/state per /positioner/sensors sample (event-driven).

Thin shell around :class:`positioner_control.estimation.PoseEstimator`: SensorReadings ->
arrays -> ``update`` -> PlatenState, with the sample's header (stamp, frame_id) and
``sample_index`` carried through. The estimator's clock is the message stamp (relative to the
first stamp seen, in integer nanoseconds, so it works under lockstep ``/clock`` and keeps full
precision); the node's own clock is never read, so ``use_sim_time`` is switched off at start
(it would only add a ``/clock`` subscription, one callback per lockstep sample). Parameters are
read-only (declared once from ``positioner_control.parameters``); ``~/reset`` forgets the
state.
Distances arrive in metres: calibration is the driver's job.

With ``filter: model`` the estimator is input-aware (``estimation.model_estimator``): it needs
the coil currents commanded after each sample. The node subscribes to /positioner/coil_currents
for them (subscribed before /positioner/sensors; a command not yet received when the next
sample arrives leaves the previous one held for that prediction); the loop host, which runs no
subscriptions, calls :meth:`PoseEstimatorNode.on_currents` right after the controller.

With ``filter: model`` the node also runs the sensor-calibration monitor
(``estimation.calibration_monitor``) on each corrected sample and publishes its judgement on
``/diagnostics`` as the status ``pose_estimator: calibration``: WARN with the suspect sensor
and its estimated gain error or offset change (and the sensors the motion cannot tell it
from), OK otherwise, every sensor's statistics as values ('gain not judged (not excited)'
where the motion does not excite its gain); at once on a change, else once per second of
samples (the ``calibration_*`` parameters).
"""

from __future__ import annotations

import sys
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from positioner_control.errors import ControlError
from positioner_control.estimation import (
    EstimatorConfig,
    ModelPoseEstimator,
    make_estimator,
    warm_up,
)
from positioner_control.estimation.calibration_monitor import (
    CalibrationMonitor,
    CalibrationMonitorConfig,
)
from positioner_control.estimation.model_estimator import warm_up_model
from positioner_control.parameters import POSE_ESTIMATOR_PARAMETERS
from positioner_description import DescriptionError, load_stage
from positioner_description.topics import COIL_CURRENTS, DIAGNOSTICS, SENSORS, STATE
from positioner_msgs.msg import CoilCurrents, PlatenState, SensorReadings
from positioner_runtime.affinity import AFFINITY_PARAMETER, cpus_from_value
from positioner_runtime.build_node import START_FAILED_STATUS, build_node
from positioner_runtime.parameter_node import declare_parameters
from positioner_runtime.ros_node import (
    publisher_match_events,
    qos_from_spec,
    spin_until_shutdown,
    subscription_match_events,
)

NANOSECONDS = 1_000_000_000
CALIBRATION_STATUS = 'pose_estimator: calibration'
CALIBRATION_PREFIX = 'calibration_'


class PoseEstimatorNode(Node):
    """The pose estimator as a composable rclpy node (``PoseEstimatorNode(**node_kwargs)``)."""

    def __init__(self, *, hosted: bool = False, **kwargs: Any) -> None:
        """``hosted``: no sensors subscription; the loop host calls :meth:`on_sensors`."""
        super().__init__('pose_estimator', **kwargs)
        self._lockstep = bool(self.get_parameter('use_sim_time').value)  # sim time: lockstep
        if self._lockstep:
            # the clock is the sample stamp: drop the time source's /clock subscription
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])
            self.get_logger().info('use_sim_time not needed (the clock is the sample stamp): off')
        self._declare_parameters()
        stage_path = str(self.get_parameter('stage_path').value)
        self._estimator = make_estimator(load_stage(stage_path or None), self._config())
        # load the compiled update (numba cache) for every argument type now, not on the first
        # sample (in-process the readings arrive read-only: another signature to load)
        warm_up(self._estimator.stage)
        self.input_aware = isinstance(self._estimator, ModelPoseEstimator)
        """True for the 'model' filter: it needs :meth:`on_currents` after each command."""
        self._monitor: CalibrationMonitor | None = None
        if isinstance(self._estimator, ModelPoseEstimator):
            warm_up_model(self._estimator)
            self._monitor = CalibrationMonitor(
                self._estimator.stage,
                self._estimator.design,
                self._calibration_config(),
            )
            self._diagnostics_pub = self.create_publisher(
                DiagnosticArray, DIAGNOSTICS.name, qos_from_spec(DIAGNOSTICS, 'publisher')
            )
            blocks_per_s = 1.0 / (self._monitor.config.block_samples * self._estimator.config.dt_s)
            self._blocks_per_report = max(1, int(round(blocks_per_s)))
            self._blocks_since_report = 0
            self._reported: tuple[bool, str | None, str | None] | None = None
            self._monitor_empty = True
        self._epoch_ns: int | None = None
        self._state_msg = PlatenState()
        self._state_pub = self.create_publisher(
            PlatenState,
            STATE.name,
            qos_from_spec(STATE, 'publisher'),
            event_callbacks=publisher_match_events(self, STATE.name),
        )
        self._update = self._estimator.update  # bound once: called per sample
        self._publish = self._state_pub.publish
        if self.input_aware and not hosted:
            self.create_subscription(
                CoilCurrents,
                COIL_CURRENTS.name,
                self.on_currents,
                qos_from_spec(COIL_CURRENTS, 'subscriber' if self._lockstep else 'newest'),
                event_callbacks=subscription_match_events(self, COIL_CURRENTS.name),
            )
        if not hosted:
            self.create_subscription(
                SensorReadings,
                SENSORS.name,
                self._on_sensors,
                # lockstep: reliable, one sample in flight; real time: the newest, best effort
                qos_from_spec(SENSORS, 'subscriber' if self._lockstep else 'newest'),
                event_callbacks=subscription_match_events(self, SENSORS.name),
            )
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.get_logger().info(f'ready: pose estimator, {self._estimator.config}')

    def _declare_parameters(self) -> None:
        # realtime_priority, cpu_affinity, dds_priority too: read-only, applied before spinning
        declare_parameters(self, POSE_ESTIMATOR_PARAMETERS)
        cpus_from_value(self.get_parameter(AFFINITY_PARAMETER).value)  # a malformed list stops

    def _config(self) -> EstimatorConfig:
        values = {
            p.name: float(self.get_parameter(p.name).value)
            for p in POSE_ESTIMATOR_PARAMETERS
            if isinstance(p.default, float) and not p.name.startswith(CALIBRATION_PREFIX)
        }
        noise = values.pop('measurement_noise_rms_m')
        return EstimatorConfig(
            **values,
            measurement_noise_rms_m=noise if noise > 0.0 else None,
            filter_corner_hz=tuple(float(v) for v in self.get_parameter('filter_corner_hz').value),
            max_iterations=int(self.get_parameter('max_iterations').value),
            filter=str(self.get_parameter('filter').value),
            model_corner_hz=tuple(float(v) for v in self.get_parameter('model_corner_hz').value),
            model_delay_periods=int(self.get_parameter('model_delay_periods').value),
        )

    def _calibration_config(self) -> CalibrationMonitorConfig:
        values = {
            p.name.removeprefix(CALIBRATION_PREFIX): float(self.get_parameter(p.name).value)
            for p in POSE_ESTIMATOR_PARAMETERS
            if p.name.startswith(CALIBRATION_PREFIX)
        }
        return CalibrationMonitorConfig(**values, dt_s=self._estimator.config.dt_s)

    def _monitor_sample(self, estimate: Any, stamp: Any) -> None:
        """Feed a corrected sample to the calibration monitor (a restart of the filter
        restarts its window); publish the judgement on a change or once per second."""
        monitor = self._monitor
        assert monitor is not None
        if not (estimate.valid and estimate.accepted):
            if not self._monitor_empty:
                monitor.reset()
                self._monitor_empty = True
            return
        self._monitor_empty = False
        if not monitor.update(estimate.innovation, estimate.disturbance, estimate.pose):
            return
        report = monitor.report
        key = (report.ready, report.suspect, report.kind)
        self._blocks_since_report += 1
        if key != self._reported or self._blocks_since_report >= self._blocks_per_report:
            if key != self._reported and report.suspect is not None:
                self.get_logger().warning(f'sensor calibration: {report.message}')
            self._reported = key
            self._blocks_since_report = 0
            self._publish_calibration(report, stamp)

    def _publish_calibration(self, report: Any, stamp: Any) -> None:
        status = DiagnosticStatus(name=CALIBRATION_STATUS, hardware_id='positioner')
        status.level = DiagnosticStatus.WARN if report.suspect else DiagnosticStatus.OK
        status.message = report.message
        names = self._monitor.names if self._monitor is not None else ()
        status.values = [KeyValue(key='suspect', value=report.suspect or '')] + [
            KeyValue(
                key=name,
                value=(
                    f'gain {report.gain_error[i]:+.4f} (t {report.gain_t[i]:.1f})'
                    if report.excited[i] or not report.ready
                    else 'gain not judged (not excited)'
                )
                + f', offset {1e6 * report.bias_m[i]:+.3f} um (z {report.offset_z[i]:.1f}), '
                f'offset change {1e6 * report.offset_step_m[i]:+.3f} um '
                f'(CUSUM {report.offset_cusum[i]:.1f})',
            )
            for i, name in enumerate(names)
        ]
        array = DiagnosticArray(status=[status])
        array.header.stamp = stamp
        self._diagnostics_pub.publish(array)

    def on_currents(self, msg: CoilCurrents) -> None:
        """The commanded coil currents (the controller's answer to the latest sample): the
        'model' filter's input for the next prediction; ignored by the kinematic filter."""
        try:
            self._estimator.apply(msg.current)
        except ControlError as error:
            self.get_logger().error(
                f'command {msg.sample_index} ignored: {error}', throttle_duration_sec=1.0
            )

    def _on_sensors(self, msg: SensorReadings) -> PlatenState | None:
        """SensorReadings -> ``update`` -> PlatenState (published and returned; None if the
        sample was dropped), with as little Python as possible.

        The message's float64 / uint8 arrays go to the estimator as they are (it checks them);
        the stamp becomes seconds since the first stamp, from integer nanoseconds.
        """
        header = msg.header
        stamp = header.stamp
        stamp_ns = stamp.sec * NANOSECONDS + stamp.nanosec
        epoch_ns = self._epoch_ns
        if epoch_ns is None:
            epoch_ns = self._epoch_ns = stamp_ns
        try:
            estimate = self._update(msg.distance, msg.status, (stamp_ns - epoch_ns) / NANOSECONDS)
        except ControlError as error:
            self.get_logger().error(
                f'sample {msg.sample_index} dropped: {error}', throttle_duration_sec=1.0
            )
            return None
        state = self._state_msg
        state.header = header
        state.pose = estimate.pose  # float64 arrays go in as they are (no list round trip)
        state.velocity = estimate.velocity
        state.fit_residual = estimate.fit_residual_m
        state.valid = estimate.valid
        state.sample_index = msg.sample_index
        state.sensor_status = estimate.sensor_status
        self._publish(state)
        if self._monitor is not None:
            self._monitor_sample(estimate, stamp)
        return state

    on_sensors = _on_sensors
    """The per-sample entry point the loop host calls (the subscription's callback)."""

    def _on_reset(self, _: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._estimator.reset()
        self._epoch_ns = None
        if self._monitor is not None:
            self._monitor.reset()
            self._monitor_empty = True
        response.success, response.message = True, 'pose estimator reset'
        self.get_logger().info(response.message)
        return response


def main(argv: list[str] | None = None) -> int:
    """Console script ``pose_estimator``."""
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = build_node(PoseEstimatorNode, 'pose_estimator', (ControlError, DescriptionError))
    if node is None:
        return START_FAILED_STATUS
    return spin_until_shutdown(node)


if __name__ == '__main__':
    sys.exit(main())
