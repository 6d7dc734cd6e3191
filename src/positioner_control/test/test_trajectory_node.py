"""Trajectory node over real DDS: the node as a process, a subscriber in this one."""

from __future__ import annotations

import json
import re
import time
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from positioner_bringup.pytest_plugin import spin_until as _spin_until
from positioner_control.errors import TrajectoryError
from positioner_control.trajectory import build_profile
from positioner_control.trajectory_node import EXIT_REJECTED, profile_request, qos_from_spec
from positioner_description import load_stage
from positioner_description.topics import topic_by_name
from positioner_msgs.msg import Setpoint

pytestmark = pytest.mark.ros

SINE = {'axis': 'y', 'amplitude_m': 5e-4, 'frequency_hz': 2.0, 'cycles': 6, 'fade_s': 0.5}
NO_STATE = {'start_from_state': False}
"""No estimator here: the profile starts at its own first setpoint at once."""


def _stamp_ns(msg: Setpoint) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _subscribe(probe: Node) -> list[Setpoint]:
    received: list[Setpoint] = []
    spec = topic_by_name('/positioner/setpoint')
    # the contract's QoS but a deep queue: this probe must not lose samples while it is slow
    probe.create_subscription(
        Setpoint, '/positioner/setpoint', received.append, qos_from_spec(replace(spec, depth=500))
    )
    return received


def test_the_node_publishes_a_sine_at_its_rate_on_a_drift_free_schedule(
    start_node: Any, probe: Node
) -> None:
    rate_hz, period_ns = 500.0, 2_000_000
    received = _subscribe(probe)
    node = start_node(
        'positioner_control',
        'trajectory',
        parameters={**NO_STATE, 'profile': 'sine', 'params': json.dumps(SINE), 'rate_hz': rate_hz},
    )
    node.wait_for_log('start: tick 0', timeout_s=20.0)
    start_ns = int(re.search(r'tick 0 at stamp (\d+) ns', node.log_text()).group(1))
    assert _spin_until(probe, lambda: len(received) > 0, 10.0)
    received.clear()
    window_s = 2.0
    began = time.monotonic()
    _spin_until(probe, lambda: False, window_s)
    elapsed = time.monotonic() - began
    # rate: stamps on the absolute grid, arriving at (nearly) the rate on this shared machine
    stamps = np.array([_stamp_ns(m) for m in received])
    assert np.all((stamps - start_ns) % period_ns == 0)
    assert np.all(np.diff(stamps) > 0)
    assert len(received) >= 0.8 * rate_hz * elapsed
    assert (stamps[-1] - stamps[0]) * 1e-9 == pytest.approx(elapsed, abs=0.25)
    # values: exactly the core's samples at the stamps' profile times
    expected = build_profile('sine', load_stage(), **SINE)
    series = expected.sample_many((stamps - start_ns) * 1e-9)
    pose = np.array([m.pose for m in received])
    velocity = np.array([m.velocity for m in received])
    acceleration = np.array([m.acceleration for m in received])
    assert np.array_equal(pose, series.pose)
    assert np.array_equal(velocity, series.velocity)
    assert np.array_equal(acceleration, series.acceleration)
    assert np.ptp(pose[:, 1]) > 0.5e-3  # it really moved
    # consistency: velocity is the derivative of the published poses (consecutive ticks)
    step = np.diff(stamps) == period_ns
    fd = (pose[2:, 1] - pose[:-2, 1]) / (2 * period_ns * 1e-9)
    both = step[1:] & step[:-1]
    assert np.count_nonzero(both) > 100
    peak = np.abs(velocity[:, 1]).max()
    assert np.abs(fd[both] - velocity[1:-1, 1][both]).max() < 2e-3 * peak


@pytest.mark.parametrize('lead_ticks', [0, 10])
def test_with_wall_time_each_setpoint_is_published_its_lead_before_its_stamp(
    start_node: Any, probe: Node, lead_ticks: int
) -> None:
    rate_hz, period_s = 500.0, 2e-3
    arrivals: list[tuple[int, int]] = []  # (stamp, arrival on the system clock) [ns]
    spec = topic_by_name('/positioner/setpoint')
    probe.create_subscription(
        Setpoint,
        '/positioner/setpoint',
        lambda msg: arrivals.append((_stamp_ns(msg), time.time_ns())),
        qos_from_spec(replace(spec, depth=500)),
    )
    parameters = {**NO_STATE, 'profile': 'sine', 'params': json.dumps(SINE), 'rate_hz': rate_hz}
    node = start_node(
        'positioner_control',
        'trajectory',
        parameters={**parameters, 'wall_lead_ticks': lead_ticks},
    )
    node.wait_for_log('start: tick 0', timeout_s=20.0)
    assert _spin_until(probe, lambda: len(arrivals) > 0, 10.0)
    arrivals.clear()
    _spin_until(probe, lambda: False, 1.0)
    ahead_s = np.median([stamp - arrival for stamp, arrival in arrivals]) * 1e-9
    lead_s = lead_ticks * period_s
    # published ``lead`` ticks before its stamp, received after a transport delay (< 5 ms)
    assert lead_s - 5e-3 < ahead_s <= lead_s + 0.5e-3, (ahead_s, lead_s)


def test_under_sim_time_each_clock_advance_publishes_the_setpoint_for_the_next_tick(
    start_node: Any, probe: Node
) -> None:
    received = _subscribe(probe)
    clock_pub = probe.create_publisher(
        Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    )
    node = start_node(
        'positioner_control',
        'trajectory',
        parameters={
            **NO_STATE,
            'profile': 'sine',
            'params': json.dumps(SINE),
            'use_sim_time': True,
            'rate_hz': 1000.0,
            'start_delay_s': 0.01,
        },
    )
    node.wait_for_log('ready', timeout_s=20.0)
    assert _spin_until(probe, lambda: clock_pub.get_subscription_count() >= 2, 10.0)
    assert _spin_until(probe, lambda: len(received) > 0, 10.0)  # the latched start setpoint
    assert _stamp_ns(received[0]) == 0  # unstamped: it applies at once
    expected = build_profile('sine', load_stage(), **SINE)
    base_ns = 100 * 1_000_000_000
    half_ms, one_ms = 500_000, 1_000_000
    published: list[int] = []
    for k in range(600):  # 0.5 ms sim steps: the next 1 ms tick at every second advance
        now_ns = base_ns + k * half_ms
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(now_ns, 1_000_000_000)
        count = len(received)
        clock_pub.publish(msg)
        if k % 2 == 0:
            want = count + (2 if k == 0 else 1)  # the first clock: its own tick and the next
            assert _spin_until(probe, lambda w=want: len(received) >= w, 5.0), f'step {k}'
            published.extend([now_ns, now_ns + one_ms] if k == 0 else [now_ns + one_ms])
            assert _stamp_ns(received[-1]) == now_ns + one_ms  # one tick ahead of /clock
        else:
            _spin_until(probe, lambda c=count: len(received) > c, 0.005)
    stamps = [_stamp_ns(m) for m in received[1:]]
    assert stamps == published
    t_s = (np.array(stamps) - base_ns - 10_000_000) * 1e-9  # start_delay_s 0.01
    series = expected.sample_many(t_s)
    assert np.array_equal(np.array([m.pose for m in received[1:]]), series.pose)
    assert np.array_equal(np.array([m.velocity for m in received[1:]]), series.velocity)
    assert np.abs(series.velocity[:, 1]).max() > 0.0


def test_under_sim_time_skipped_clock_ticks_are_filled_in(start_node: Any, probe: Node) -> None:
    received = _subscribe(probe)
    clock_pub = probe.create_publisher(
        Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    )
    node = start_node(
        'positioner_control',
        'trajectory',
        parameters={
            **NO_STATE,
            'profile': 'sine',
            'params': json.dumps(SINE),
            'use_sim_time': True,
        },
    )
    node.wait_for_log('ready', timeout_s=20.0)
    assert _spin_until(probe, lambda: clock_pub.get_subscription_count() >= 2, 10.0)
    assert _spin_until(probe, lambda: len(received) > 0, 10.0)
    base_ns, one_ms = 7 * 1_000_000_000, 1_000_000
    for tick in (0, 1, 4, 5):  # the trajectory never sees clocks 2 and 3
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(base_ns + tick * one_ms, 1_000_000_000)
        clock_pub.publish(msg)
        assert _spin_until(
            probe, lambda t=tick: _stamp_ns(received[-1]) == base_ns + (t + 1) * one_ms, 5.0
        ), f'tick {tick}'
    assert [_stamp_ns(m) - base_ns for m in received[1:]] == [k * one_ms for k in range(7)]


@pytest.mark.parametrize(
    ('parameters', 'message'),
    [
        (
            {'profile': 'sine', 'params': '{axis: y, amplitude_m: 2.0e-3}'},
            'rejected before moving: sine above the travel upper bound: y = ',
        ),
        (
            {'profile': 'sine', 'params': json.dumps({'frequency_hz': 2.0})},
            'sine exceeds the velocity limit',
        ),
        ({'profile': 'sinus'}, 'unknown profile .sinus.; known profiles: hold, takeoff'),
        ({'preset': 'x_sine'}, 'unknown preset .x_sine.; known presets: z_ramp, y_sine, spiral'),
        ({'profile': 'sine', 'param.amplitude': 1e-3}, 'no parameter amplitude'),
    ],
)
def test_an_invalid_profile_is_rejected_before_moving_with_a_non_zero_exit(
    start_node: Any, parameters: dict[str, Any], message: str
) -> None:
    node = start_node('positioner_control', 'trajectory', parameters=parameters)
    assert node.wait(timeout_s=20.0) == EXIT_REJECTED
    assert re.search(message, node.log_text()), node.log_tail()
    assert 'ready' not in node.log_text()


def test_with_on_finish_exit_the_node_ends_after_the_profile(start_node: Any) -> None:
    node = start_node(
        'positioner_control',
        'trajectory',
        parameters={
            **NO_STATE,
            'profile': 'takeoff',
            'param.duration_s': 0.5,
            'on_finish': 'exit',
            'rate_hz': 200.0,
        },
    )
    assert node.wait(timeout_s=20.0) == 0
    assert 'finished: takeoff after 0.50' in node.log_text()


@pytest.mark.parametrize(
    ('args', 'expected'),
    [
        (('sine', '', '{amplitude_m: 1.0e-3}', {}), ('sine', {'amplitude_m': 1.0e-3})),
        (('sine', '', '', {'axis': 'x'}), ('sine', {'axis': 'x'})),
        (('sine', '', '{"cycles": 2}', {'axis': 'x'}), ('sine', {'cycles': 2, 'axis': 'x'})),
        (('hold', 'y_sine', '{}', {}), ('y_sine', {})),
    ],
)
def test_profile_parameters_come_from_yaml_and_individual_parameters(
    args: tuple[Any, ...], expected: tuple[str, dict[str, Any]]
) -> None:
    assert profile_request(*args) == expected


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (('sine', '', '[1, 2]', {}), 'must be a mapping'),
        (('sine', '', '{a: [}', {}), 'not YAML/JSON'),
        (('sine', '', '{axis: x}', {'axis': 'y'}), 'given twice'),
        (('sine', 'spiral', '{axis: x}', {}), 'takes no parameters'),
    ],
)
def test_malformed_profile_parameters_are_rejected(args: tuple[Any, ...], message: str) -> None:
    with pytest.raises(TrajectoryError, match=message):
        profile_request(*args)
