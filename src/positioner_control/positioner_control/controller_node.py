"""Controller node: one /positioner/coil_currents per /positioner/state (event-driven).

Thin shell around :mod:`positioner_control.control`: converts messages to arrays, calls
``Controller.step`` and publishes the currents (with the state's ``sample_index``) and a
ControllerStatus (only while the status topic has a subscriber, re-checked every
``STATUS_CHECK_PERIOD_S`` of wall time). No timer is in the loop. With no setpoint received it
holds the pose of the first valid state. Setpoints outside the travel are clamped (logged once
per setpoint), non-finite ones rejected with a reason, and every setpoint is shaped to the
velocity / acceleration limits by the controller core (``docs/setpoints.md``); a second
publisher of the sensors or the coil currents (two graphs on one ROS domain) is reported.
Each state gets the newest setpoint stamped not later than the state (``SetpointBuffer``,
contract in ``docs/setpoints.md``), carried forward from its stamp to the state's at its own
rates (``extrapolate_setpoint``, at most ``setpoint_extrapolation_max_s``); unstamped
setpoints apply from their arrival, as they are.
Under ``use_sim_time`` (lockstep) the currents carry the state's stamp: sim time stands still
until the command is in, so that is the sim time of the computation, and the node needs no
``/clock`` subscription (one callback and one wake-up per sample fewer): ``use_sim_time`` is
switched off at start. With wall time the stamp is the node clock's ``now()``.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from positioner_control.control import (
    ControllerConfig,
    ControlOutput,
    SetpointBuffer,
    SetpointSample,
    ShaperLimits,
    check_setpoint,
    clamp_setpoint,
    extrapolate_setpoint,
    make_controller,
)
from positioner_control.control.coil_failover import CoilExclusion
from positioner_control.control.setpoint_buffer import UNSTAMPED_NS
from positioner_control.controller_coils_node import ControllerCoils
from positioner_control.controller_services_node import ControllerServices
from positioner_control.errors import ControlError
from positioner_control.graph_watch_node import GraphWatch
from positioner_control.parameters import (
    COIL_PARAMETER,
    CONTROLLER_PARAMETERS,
    EXTRAPOLATION_PARAMETER,
    FORCE_CHECK_PARAMETER,
    GAIN_NAMES,
    SHAPER_NAMES,
    config_with_changes,
)
from positioner_description import DescriptionError, load_stage
from positioner_description.topics import (
    COIL_CURRENTS,
    CONTROLLER_STATUS,
    DRIVER_STATUS,
    SETPOINT_SUBSCRIPTION,
    STATE,
)
from positioner_msgs.msg import CoilCurrents, ControllerStatus, DriverStatus, PlatenState, Setpoint
from positioner_runtime.affinity import AFFINITY_PARAMETER, cpus_from_value
from positioner_runtime.build_node import START_FAILED_STATUS, build_node
from positioner_runtime.parameter_node import declare_parameters
from positioner_runtime.ros_node import (
    publisher_match_events,
    qos_from_spec,
    spin_until_shutdown,
    subscription_match_events,
)

SETPOINT_BUFFER_SIZE = SETPOINT_SUBSCRIPTION.depth
"""Setpoints buffered by stamp (and the setpoint subscription's queue depth)."""

STATUS_CHECK_PERIOD_S = 0.5
"""Wall time between re-checks of the status topic's subscriber count [s]."""

DRIVER_STATE_NAMES = {
    DriverStatus.UNCONFIGURED: 'UNCONFIGURED',
    DriverStatus.DISARMED: 'DISARMED',
    DriverStatus.ARMED: 'ARMED',
    DriverStatus.LANDING: 'LANDING',
    DriverStatus.FAULT: 'FAULT',
}
"""DriverStatus.state values by name (for the log)."""


class ControllerNode(ControllerCoils, ControllerServices, Node):
    """The controller as a composable rclpy node (``ControllerNode(**node_kwargs)``); its
    services are :class:`~positioner_control.controller_services_node.ControllerServices`'."""

    def __init__(self, *, hosted: bool = False, **kwargs: Any) -> None:
        """``hosted``: no state subscription; the loop host calls :meth:`on_state`."""
        super().__init__('controller', **kwargs)
        self._stamp_from_state = bool(self.get_parameter('use_sim_time').value)
        if self._stamp_from_state:  # see the module docstring
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])
        # realtime_priority, cpu_affinity, dds_priority too: read-only, applied before spinning
        declare_parameters(self, CONTROLLER_PARAMETERS)
        cpus_from_value(self.get_parameter(AFFINITY_PARAMETER).value)  # a malformed list stops
        stage_path = str(self.get_parameter('stage_path').value)
        self._stage = load_stage(stage_path or None)
        self._dt_s = float(self.get_parameter('dt_s').value)
        self._kind = str(self.get_parameter('controller').value)
        changes = {name: self._param(name) for name in GAIN_NAMES}
        self._config = config_with_changes(ControllerConfig(), changes)
        self._shaper_limits = ShaperLimits.from_stage(
            self._stage, *(self._param(name) for name in SHAPER_NAMES)
        )
        self._controller = make_controller(
            self._kind, self._stage, self._config, self._dt_s, self._shaper_limits
        )
        # the coils left out: the excluded_coils parameter and the driver's failed coils
        self._coils = CoilExclusion(self._controller)
        self._coils.set_listed(str(self._param(COIL_PARAMETER)))
        self._coil_excluded = self._coils.excluded.tolist()
        self._coil_reason = self._coils.reason
        self._create_force_check(self._stage, self._dt_s, bool(self._param(FORCE_CHECK_PARAMETER)))
        # (setpoint, clamped) by stamp; the activation hold until the first one is due
        self._setpoints: SetpointBuffer[tuple[SetpointSample, bool]] = SetpointBuffer(
            SETPOINT_BUFFER_SIZE
        )
        self._activation_hold: tuple[SetpointSample, bool] | None = None
        self._no_state_hold = (SetpointSample.at_rest(self._stage.operating_pose), False)
        # load (or compile) the kernel now, not on the first state (~0.3 s from numba's cache);
        # an invalid step changes neither estimates nor integrator
        warm = self._controller.step(np.zeros(6), np.zeros(6), self._no_state_hold[0], valid=False)
        # and its limit kernel (the excitation, the lost impulse): ~6 ms when first needed
        self._controller.with_added_currents(warm, np.zeros(len(self._stage.actuators)))
        self._setpoint_clamped = False
        self._extrapolation_max_s = float(self._param(EXTRAPOLATION_PARAMETER))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        currents, status = COIL_CURRENTS, CONTROLLER_STATUS
        self._currents_pub = self.create_publisher(
            CoilCurrents,
            currents.name,
            qos_from_spec(currents, 'publisher'),
            event_callbacks=publisher_match_events(self, currents.name),
        )
        self._status_pub = self.create_publisher(
            ControllerStatus,
            status.name,
            qos_from_spec(status, 'publisher'),
            event_callbacks=publisher_match_events(self, status.name),
        )
        setpoint = SETPOINT_SUBSCRIPTION  # volatile: hears volatile and latched publishers
        self.create_subscription(
            Setpoint,
            setpoint.name,
            self._on_setpoint,
            qos_from_spec(setpoint),
            event_callbacks=subscription_match_events(self, setpoint.name),
        )
        if not hosted:
            self.create_subscription(
                PlatenState,
                STATE.name,
                self._on_state_message,
                # lockstep (sim time): reliable; real time: the newest state, best effort
                qos_from_spec(STATE, 'subscriber' if self._stamp_from_state else 'newest'),
                event_callbacks=subscription_match_events(self, STATE.name),
            )
        # the calibration check's excitation (~/start_excitation): rows by sample_index
        self._excitation: np.ndarray | None = None
        self._excitation_from = 0
        self._last_state: tuple[int, bool] | None = None  # (sample_index, valid)
        self._create_services()
        self._wait_for_armed = bool(self.get_parameter('wait_for_driver_armed').value)
        self._applied = not self._wait_for_armed
        # ARMED (see set_commands_applied) and the coils the driver's read-back found failed
        self.create_subscription(
            DriverStatus,
            DRIVER_STATUS.name,
            self._on_driver_status,
            qos_from_spec(DRIVER_STATUS),
            event_callbacks=subscription_match_events(self, DRIVER_STATUS.name),
        )
        self._currents_msg = CoilCurrents()
        self._status_msg = ControllerStatus()
        self._status_checked_at = -math.inf
        self._status_subscribed = True
        self._setpoint_rejected = False
        self._graph = GraphWatch(self)
        self._report_coils(at_once=True)
        stamps = 'the states (sim time)' if self._stamp_from_state else 'now'
        self.get_logger().info(
            f'ready: controller {self._kind} at dt {self._dt_s} s, stamps {stamps}'
        )

    def _param(self, name: str) -> Any:
        value = self.get_parameter(name).value
        return (
            tuple(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value
        )

    @property
    def controller_kind(self) -> str:
        """The active control law."""
        return self._kind

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        kind = self._kind
        for param in params:
            value = param.value
            if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
                value = tuple(float(v) for v in value)
            if param.name == 'controller':
                kind = str(value)
            changes[param.name] = value
        coils = self._coils
        try:
            config = config_with_changes(self._config, changes)
            controller = self._controller
            if kind != self._kind:
                controller = make_controller(
                    kind, self._stage, config, self._dt_s, self._shaper_limits
                )
            if kind != self._kind or COIL_PARAMETER in changes:  # refused: nothing changed
                text = changes.get(COIL_PARAMETER)
                listed = coils.check_on(controller, None if text is None else str(text))
        except ControlError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if kind != self._kind:
            controller.shaper = self._controller.shaper  # the shaped setpoint goes on
            self._controller, self._kind = controller, kind
            coils.controller = controller
            self.get_logger().info(f'controller switched to {kind}')
        if COIL_PARAMETER in changes:
            coils.listed = listed
            self._report_coils()
        self._config = config
        self._controller.configure(config)
        if EXTRAPOLATION_PARAMETER in changes:
            self._extrapolation_max_s = float(changes[EXTRAPOLATION_PARAMETER])
        if FORCE_CHECK_PARAMETER in changes:
            self.set_force_check(bool(changes[FORCE_CHECK_PARAMETER]))
        self.flush_coil_reports()
        return SetParametersResult(successful=True)

    def _on_setpoint(self, msg: Setpoint) -> None:
        checked = check_setpoint(self._shaper_limits, msg.pose, msg.velocity, msg.acceleration)
        if checked.setpoint is None:
            self._setpoint_rejected = True
            self.get_logger().error(
                f'setpoint {checked.reason}; the previous one stays', throttle_duration_sec=1.0
            )
            self._graph.report_setpoint(checked.reason)
            return
        if checked.clamped:
            self.get_logger().warning(f'setpoint {checked.reason}')
        self._graph.report_setpoint(checked.reason)  # '' once a setpoint passes unchanged
        self._setpoint_rejected = False
        stamp = msg.header.stamp
        self._setpoints.add(
            stamp.sec * 1_000_000_000 + stamp.nanosec, (checked.setpoint, checked.clamped)
        )

    def _on_state(self, msg: PlatenState) -> CoilCurrents:
        """PlatenState -> ``Controller.step`` -> CoilCurrents (published and returned)."""
        # The message's float64[6] fields are numpy arrays: they go to the controller as they
        # are (copied once into its state buffer); the kernel treats a non-finite state as
        # invalid, so no finiteness check here (measured in bench_controller: node overhead).
        state_stamp = msg.header.stamp
        state_ns = state_stamp.sec * 1_000_000_000 + state_stamp.nanosec
        chosen = self._setpoints.select(state_ns)
        if chosen is None:  # no setpoint due yet
            chosen = self._hold(msg)
        setpoint, self._setpoint_clamped = chosen
        given_ns = self._setpoints.current_stamp_ns
        if given_ns != UNSTAMPED_NS and chosen is self._setpoints.current:
            dt_s = (state_ns - given_ns) * 1e-9
            setpoint = extrapolate_setpoint(setpoint, dt_s, self._extrapolation_max_s)
        added = None if self._excitation is None else self._excitation_row(msg)
        self._check_coil_forces(msg)
        out = self._controller.step(msg.pose, msg.velocity, setpoint, msg.valid, self._applied)
        if added is not None:
            out = self._controller.with_added_currents(out, added)
        given_back = self._lost_impulse_currents()
        if given_back is not None:
            out = self._controller.with_added_currents(out, given_back)
        self._apply_coil_forces(out.currents)
        self._last_state = (msg.sample_index, bool(msg.valid))
        stamp = state_stamp if self._stamp_from_state else self.get_clock().now().to_msg()
        currents = self._currents_msg
        currents.header.stamp = stamp
        currents.current = out.currents  # float64 arrays go in as they are (no list round trip)
        currents.sample_index = msg.sample_index
        self._currents_pub.publish(currents)
        if self._status_wanted():
            self._publish_status(out, msg.sample_index, stamp)
        return currents

    on_state = _on_state
    """The per-sample entry point the loop host calls (it flushes the coil reports between
    samples: :meth:`flush_coil_reports`)."""

    def _on_state_message(self, msg: PlatenState) -> None:
        """The state subscription: the sample, then (its command published) the coil reports."""
        self._on_state(msg)
        self.flush_coil_reports()

    def set_commands_applied(self, applied: bool, reason: str = '') -> None:
        """Whether the stage applies the commands (``Controller.step``'s ``applied``).

        With ``wait_for_driver_armed`` the driver's status sets it (ARMED: applied); until
        then, and whenever the driver is not ARMED, the output is the bias currents and the
        estimates and integrator hold, so arming starts control bumplessly. Logged on change.
        """
        if bool(applied) != self._applied:
            self._applied = bool(applied)
            text = 'applied' if applied else 'not applied: bias currents, adaptation held'
            self.get_logger().info(f'commands {text}' + (f' ({reason})' if reason else ''))

    def _on_driver_status(self, msg: DriverStatus) -> None:
        if self._wait_for_armed:
            name = DRIVER_STATE_NAMES.get(msg.state, str(msg.state))
            self.set_commands_applied(msg.state == DriverStatus.ARMED, f'driver {name}')
        self._on_failed_coils_reported(msg.coil_failed, msg.coil_reason)

    def _hold(self, msg: PlatenState) -> tuple[SetpointSample, bool]:
        """The setpoint before the first one is due: the valid pose at activation, else the
        operating pose.

        While the commands are not applied (the driver not ARMED yet) the held pose follows the
        measured one: an unpowered platen drifts on its stops, and arming must start from where
        it is, not from where it was when the controller started (a sideways pull at take-off).
        """
        if msg.valid and (self._activation_hold is None or not self._applied):
            pose = np.array(msg.pose, dtype=np.float64)
            if np.all(np.isfinite(pose)) and np.all(np.isfinite(msg.velocity)):
                first = self._activation_hold is None
                held, _ = clamp_setpoint(self._stage, SetpointSample.at_rest(pose))
                self._activation_hold = (held, False)
                if first:
                    self.get_logger().info(f'holding the activation pose {held.pose.tolist()}')
        return self._activation_hold or self._no_state_hold

    def _status_wanted(self) -> bool:
        now = time.monotonic()
        if now - self._status_checked_at >= STATUS_CHECK_PERIOD_S:
            self._status_checked_at = now
            self._status_subscribed = self._status_pub.get_subscription_count() > 0
            self._graph.check()
        return self._status_subscribed

    def _publish_status(self, out: ControlOutput, sample_index: int, stamp: Any) -> None:
        status = self._status_msg
        status.header.stamp = stamp
        status.sample_index = sample_index
        status.controller = self._kind
        status.tracking_error = out.tracking_error
        status.sliding_surface = out.sliding_surface
        status.wrench_command = out.wrench_command
        status.virtual_control = out.virtual_control
        status.saturated = out.saturated
        status.coil_saturated = out.coil_saturated.tolist()  # bool[N] wants Python bools
        status.saturation_scale = out.saturation_scale
        (status.norm_a_hat, status.norm_bd_hat, status.norm_bu_hat, status.norm_wc_hat) = (
            out.estimate_norms
        )
        status.adaptation_frozen = out.adaptation_frozen
        status.coil_power = out.coil_power_w
        # the applied setpoint is not the requested one: clamped, shaped, or the last rejected
        status.coil_excluded = self._coil_excluded
        status.coil_reason = self._coil_reason
        status.setpoint_clamped = (
            self._setpoint_clamped or out.setpoint_limited or self._setpoint_rejected
        )
        self._status_pub.publish(status)


def main(argv: list[str] | None = None) -> int:
    """Console script ``controller``."""
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = build_node(ControllerNode, 'controller', (ControlError, DescriptionError))
    if node is None:
        return START_FAILED_STATUS
    return spin_until_shutdown(node)


if __name__ == '__main__':
    sys.exit(main())
