"""Trajectory node: publishes /positioner/setpoint from a named profile or paper preset.

Thin shell around :mod:`positioner_control.trajectory` (contract: ``docs/setpoints.md``).
The profile is built and checked against the travel and motion limits *before* anything
moves; a rejected profile logs the reason and exits with status 2.

Every setpoint is stamped with the time it is *for* (the controller applies the newest
setpoint not later than each state's stamp). Wall clock (default): an absolute schedule
``t0 + k / rate_hz`` on the monotonic clock (no drift), each setpoint stamped with its tick
time and published ``wall_lead_ticks`` ticks before it (the controller buffers it until due,
so a stall of this node shorter than the lead leaves no gap; a tick whose stamp has passed
when it could be published is skipped and counted). Simulated
time (``use_sim_time: true``, a lockstep simulator publishing /clock): published ahead; when
/clock reaches ``t`` the node publishes every not yet published tick of ``rate_hz`` up to
``t + sim_lead_ticks / rate_hz`` (at 1 kHz: the setpoint for the next sample ``t + 1 ms``;
on the first /clock also the one for ``t``), each sampled at and stamped with its tick time,
so the setpoint for a sample is there before the sample (no race with the loop). Profile
time 0 is the first tick (plus ``start_delay_s``; before it the first setpoint is held).

``wait_for_driver`` (wall clock, the driver stage): the first setpoint is held and the
schedule starts only once ``/positioner/driver/status`` reports the driver ARMED and applying
commands (``command_age >= 0``), i.e. once the loop driver -> pose_estimator -> controller ->
driver is closed, and this node's setpoint publisher is matched with the ``controller`` node's
subscription. DDS discovery and first-call start-up take seconds on a loaded machine; a profile
that ran meanwhile would start the loop far from its setpoint (or reach a late-matched
controller as one big step).

``start_from_state`` (default): the profile starts from the platen's measured pose. The node
publishes nothing until the first valid ``/positioner/state`` (at most
``start_state_timeout_s`` of wall time from the schedule's start, under sim time from the first
/clock; then it starts at the profile's first setpoint), then
publishes :func:`~positioner_control.trajectory.start_blend.start_from` of the profile: the
measured pose at rest at profile time 0, blended into the profile (no jump). The controller
holds the pose it measures until then. Under sim time the ticks since the first /clock are
published as soon as the state is in (the lockstep simulator waits for them).
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
import rclpy
import yaml
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from positioner_control.errors import ControlError, TrajectoryError
from positioner_control.parameters import MAX_LEAD_TICKS, ON_FINISH, TRAJECTORY_PARAMETERS
from positioner_control.trajectory import (
    Trajectory,
    build_profile,
    experiment_presets,
    validate_trajectory,
)
from positioner_control.trajectory.start_blend import start_from
from positioner_description import DescriptionError, Stage, load_stage
from positioner_description.topics import STATE, topic_by_name
from positioner_msgs.msg import DriverStatus, PlatenState, Setpoint
from positioner_runtime.build_node import START_FAILED_STATUS, build_node
from positioner_runtime.parameter_node import declare_over_overrides
from positioner_runtime.ros_node import qos_from_spec, spin_until_shutdown, spin_while_ok

EXIT_REJECTED = 2
"""Exit status when the profile is rejected before moving."""
INDIVIDUAL_PREFIX = 'param'
"""Individual profile parameters are given as ``param.<name>`` (e.g. ``param.axis:=y``)."""
LOOP_CLOSED = 'loop closed'
"""Logged when ``wait_for_driver`` sees the driver apply commands (the schedule starts)."""


def _plain(value: Any) -> Any:
    """ROS parameter values as plain Python (arrays to lists)."""
    return (
        value.tolist()
        if hasattr(value, 'tolist')
        else (
            list(value)
            if isinstance(value, list | tuple) or type(value).__name__ == 'array'
            else value
        )
    )


def profile_request(
    profile: str, preset: str, params_text: str, individual: Mapping[str, Any]
) -> tuple[str, dict[str, Any]]:
    """The profile name and its parameters from the node's parameters (pure, for tests)."""
    try:
        params = yaml.safe_load(params_text) if params_text.strip() else {}
    except yaml.YAMLError as error:
        raise TrajectoryError(f"parameter 'params' is not YAML/JSON: {error}") from error
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise TrajectoryError(f"parameter 'params' must be a mapping, got {params_text!r}")
    both = sorted(set(params) & set(individual))
    if both:
        raise TrajectoryError(
            f"profile parameters given twice ('params' and "
            f"'{INDIVIDUAL_PREFIX}.*'): {', '.join(both)}"
        )
    params.update(individual)
    if preset:
        if params:
            raise TrajectoryError(
                f'preset {preset!r} takes no parameters, got {", ".join(sorted(params))}'
            )
        return preset, {}
    return profile, params


def build_trajectory(
    stage: Stage, profile: str, preset: str, params: dict[str, Any]
) -> Trajectory:
    """The trajectory of a preset (if given) or of a named profile."""
    if preset:
        presets = experiment_presets()
        if preset not in presets:
            raise TrajectoryError(
                f'unknown preset {preset!r}; known presets: {", ".join(presets)}'
            )
        return presets[preset].factory(stage)
    return build_profile(profile, stage, **params)


class TrajectoryNode(Node):
    """Publishes the setpoints of one validated trajectory (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(
            'trajectory',
            allow_undeclared_parameters=True,
            automatically_declare_parameters_from_overrides=True,
        )
        # the rows with their descriptors (read-only); a rejected value is reported by prepare
        self._rejected = declare_over_overrides(self, TRAJECTORY_PARAMETERS)
        # a queue for the ticks published at once (lead, filled gaps): KEEP_LAST 1 would drop them
        spec = replace(topic_by_name('/positioner/setpoint'), depth=MAX_LEAD_TICKS + 1)
        self._publisher = self.create_publisher(
            Setpoint, '/positioner/setpoint', qos_from_spec(spec)
        )
        self._msg = Setpoint()
        self._msg.header.frame_id = 'stator'
        self._trajectory: Trajectory | None = None
        self._finished = False
        self._exit_requested = False
        self._clock_base_ns: int | None = None
        self._next_tick_ns = 0
        self._lead_ns = 0
        self.published = 0
        self.missed = 0
        self._start_pending = False
        self._pending_since = 0.0
        self._last_clock: Clock | None = None
        self._state_sub: Any = None

    def _value(self, name: str) -> Any:
        return _plain(self.get_parameter(name).value)

    def prepare(self) -> None:
        """Build and validate the trajectory; raises :class:`ControlError` if rejected."""
        if self._rejected:
            raise TrajectoryError('; '.join(self._rejected))
        rate = float(self._value('rate_hz'))
        if not (rate > 0.0 and math.isfinite(rate)):
            raise TrajectoryError(f'rate_hz must be positive, got {rate}')
        self._period_ns = round(1e9 / rate)
        self._spin_every = max(1, round(0.01 * rate))
        self._delay_ns = round(1e9 * float(self._value('start_delay_s')))
        if self._delay_ns < 0:
            raise TrajectoryError('start_delay_s must be >= 0')
        lead_ticks = int(self._value('sim_lead_ticks'))
        if not 0 <= lead_ticks <= MAX_LEAD_TICKS:
            raise TrajectoryError(
                f'sim_lead_ticks must be in [0, {MAX_LEAD_TICKS}], got {lead_ticks}'
            )
        self._lead_ns = lead_ticks * self._period_ns
        self._wall_lead_ticks = int(self._value('wall_lead_ticks'))
        if not 0 <= self._wall_lead_ticks <= MAX_LEAD_TICKS:
            raise TrajectoryError(
                f'wall_lead_ticks must be in [0, {MAX_LEAD_TICKS}], got {self._wall_lead_ticks}'
            )
        self._on_finish = str(self._value('on_finish'))
        if self._on_finish not in ON_FINISH:
            raise TrajectoryError(f'on_finish must be one of {ON_FINISH}, got {self._on_finish!r}')
        stage_path = str(self._value('stage_path'))
        stage = load_stage(stage_path or None)
        individual = {
            name: _plain(p.value)
            for name, p in self.get_parameters_by_prefix(INDIVIDUAL_PREFIX).items()
        }
        preset = str(self._value('preset'))
        name, params = profile_request(
            str(self._value('profile')), preset, str(self._value('params')), individual
        )
        trajectory = build_trajectory(stage, name, preset, params)
        report = validate_trajectory(stage, trajectory, self._period_ns * 1e-9, name=name)
        self._trajectory, self._name = trajectory, name
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        if self._sim_time:
            self.create_subscription(
                Clock,
                '/clock',
                self._on_clock,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
            )
        self._stage, self._profile = stage, trajectory
        self._start_timeout_s = float(self._value('start_state_timeout_s'))
        # the pose to start from is the one once the loop is closed (the platen may drift
        # on its stops while the driver waits to arm)
        self._waiting_for_driver = bool(self._value('wait_for_driver')) and not self._sim_time
        if bool(self._value('start_from_state')):
            self._start_pending, self._pending_since = True, math.inf  # counted from below
            self._state_sub = self.create_subscription(
                PlatenState, STATE.name, self._on_state, qos_from_spec(STATE)
            )
        else:
            self._publish(self.get_clock().now().nanoseconds, 0.0)  # latched start setpoint
        self.get_logger().info(
            f'ready: {"preset" if preset else "profile"} {name} {json.dumps(params)} '
            f'duration {trajectory.duration_s:.3f} s at {rate:g} Hz, '
            f'{"sim time" if self._sim_time else "wall clock"}; peak |v| '
            f'{np.round(report.peak_velocity, 6).tolist()}, peak |a| '
            f'{np.round(report.peak_acceleration, 6).tolist()}'
        )

    def _publish(self, stamp_ns: int, t_s: float) -> None:
        assert self._trajectory is not None
        sample = self._trajectory.sample(t_s)
        msg = self._msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.pose = sample.pose.tolist()
        msg.velocity = sample.velocity.tolist()
        msg.acceleration = sample.acceleration.tolist()
        self._publisher.publish(msg)
        self.published += 1
        if not self._finished and t_s >= self._trajectory.duration_s:
            self._finished = True
            self.get_logger().info(
                f'finished: {self._name} after {t_s:.3f} s, '
                f'{self.published} setpoints, {self.missed} ticks missed; '
                f'{self._on_finish}'
            )
            self._exit_requested = self._on_finish == 'exit'

    def _on_state(self, msg: PlatenState) -> None:
        if self._waiting_for_driver:
            return
        if self._start_pending and msg.valid and np.all(np.isfinite(msg.pose)):
            self._begin(np.array(msg.pose, dtype=np.float64))

    def _begin(self, measured_pose: Any) -> None:
        """Start the profile from ``measured_pose`` (None: at its own first setpoint)."""
        self._start_pending = False
        if self._state_sub is not None:
            self.destroy_subscription(self._state_sub)
            self._state_sub = None
        if measured_pose is None:
            self.get_logger().warning(
                f'no valid {STATE.name} within {self._start_timeout_s:g} s: starting at the '
                "profile's first setpoint"
            )
        else:
            try:
                blended = start_from(
                    self._stage, self._profile, measured_pose, self._period_ns * 1e-9
                )
            except TrajectoryError as error:
                self.get_logger().warning(
                    f'cannot blend from the measured pose ({error}): starting at the '
                    "profile's first setpoint"
                )
            else:
                self._trajectory = blended
                self.get_logger().info(
                    f'starting from the measured pose {np.round(blended.sample(0.0).pose, 9)}'
                    f' (blend {blended.blend_s:.3f} s into {self._name})'
                )
        self._publish(self.get_clock().now().nanoseconds, 0.0)  # latched start setpoint
        if self._last_clock is not None:  # sim time: the ticks held back meanwhile
            self._on_clock(self._last_clock)

    def _start_overdue(self) -> bool:
        return time.monotonic() - self._pending_since > self._start_timeout_s

    def _on_clock(self, msg: Clock) -> None:
        if self._start_pending:
            if self._last_clock is None:  # the simulation runs: the wait for a state starts
                self._pending_since = time.monotonic()
            self._last_clock = msg
            if not self._start_overdue():
                return
            self._begin(None)
            return
        now_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self._clock_base_ns is None:
            self._clock_base_ns = now_ns
            self._next_tick_ns = now_ns
        base = self._clock_base_ns
        due_ns = now_ns + self._lead_ns
        late = (now_ns - self._next_tick_ns) // self._period_ns  # ticks the clock passed
        if late > MAX_LEAD_TICKS:  # a jump of the clock: no burst of stale setpoints
            self._next_tick_ns += late * self._period_ns
            self.missed += late
        while self._next_tick_ns <= due_ns:  # normally one: the tick after ``now``
            tick_ns = self._next_tick_ns
            self._publish(tick_ns, (tick_ns - base - self._delay_ns) * 1e-9)
            self._next_tick_ns = tick_ns + self._period_ns

    def _wait_for_driver(self, executor: Any) -> None:
        """Spin until the driver reports ARMED with a command applied (see the module doc)."""
        closed: list[DriverStatus] = []

        def on_status(msg: DriverStatus) -> None:
            if msg.state == DriverStatus.ARMED and msg.command_age >= 0.0:
                closed.append(msg)

        spec = topic_by_name('/positioner/driver/status')
        sub = self.create_subscription(DriverStatus, spec.name, on_status, qos_from_spec(spec))
        self.get_logger().info(
            'waiting for the driver to apply commands and the controller to subscribe to '
            'the setpoints (wait_for_driver)'
        )
        t0 = time.monotonic()
        # graph changes do not wake the executor: poll
        spin_while_ok(executor, lambda: bool(closed) and self._controller_matched(), 0.05)
        self.destroy_subscription(sub)
        self._waiting_for_driver = False
        if closed:
            self.get_logger().info(
                f'{LOOP_CLOSED} after {time.monotonic() - t0:.2f} s (driver command age '
                f'{closed[0].command_age * 1e3:.1f} ms): the profile starts'
            )

    def _controller_matched(self) -> bool:
        """The controller's setpoint subscription is discovered and every one is matched."""
        infos = self.get_subscriptions_info_by_topic(self._publisher.topic_name)
        return any(info.node_name == 'controller' for info in infos) and (
            self._publisher.get_subscription_count() >= len(infos)
        )

    @property
    def done(self) -> bool:
        """The profile finished and ``on_finish`` is ``exit``."""
        return self._exit_requested

    def run(self, executor: Any) -> None:
        """Publish until shutdown (or the end, with ``on_finish: exit``)."""
        if self._sim_time:
            spin_while_ok(executor, lambda: self.done)
            return
        if bool(self._value('wait_for_driver')):
            self._wait_for_driver(executor)
        if self._start_pending:
            self._pending_since = time.monotonic()
            spin_while_ok(executor, lambda: not self._start_pending or self._start_overdue(), 0.01)
            if self._start_pending:
                self._begin(None)
        start_mono = time.monotonic_ns()
        start_ros = self.get_clock().now().nanoseconds
        self.get_logger().info(
            f'start: tick 0 at stamp {start_ros} ns, period {self._period_ns} ns'
        )
        tick, lead = 0, self._wall_lead_ticks
        while rclpy.ok() and not self.done:
            # tick ``k`` is stamped start + k periods and published ``lead`` periods earlier
            wait_ns = start_mono + (tick - lead) * self._period_ns - time.monotonic_ns()
            if wait_ns > 2_000_000:
                executor.spin_once(timeout_sec=(wait_ns - 1_000_000) * 1e-9)
                continue
            if wait_ns > 0:
                time.sleep(wait_ns * 1e-9)
            elif wait_ns < -(lead + 1) * self._period_ns:  # its stamp passed: skip to now
                skipped = -wait_ns // self._period_ns - lead
                tick += skipped
                self.missed += skipped
            offset_ns = tick * self._period_ns
            self._publish(start_ros + offset_ns, (offset_ns - self._delay_ns) * 1e-9)
            tick += 1
            if tick % self._spin_every == 0:  # parameter services etc., every ~10 ms
                executor.spin_once(timeout_sec=0.0)


def main(argv: list[str] | None = None) -> int:
    """Console script ``trajectory``; exit status 2 if the profile is rejected."""
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = build_node(TrajectoryNode, 'trajectory', (ControlError, DescriptionError))
    if node is None:
        return START_FAILED_STATUS
    try:
        node.prepare()
    except (ControlError, DescriptionError) as error:
        node.get_logger().error(f'rejected before moving: {error}')
        node.destroy_node()
        rclpy.try_shutdown()
        return EXIT_REJECTED
    return spin_until_shutdown(node, work=node.run)


if __name__ == '__main__':
    sys.exit(main())
