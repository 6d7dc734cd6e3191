"""The setpoint shaper (pure): steps become limited motions, feasible profiles pass unchanged,
non-finite setpoints are rejected and poses outside the travel clamped, each with a reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from positioner_control.control import (
    SetpointSample,
    SetpointShaper,
    ShaperLimits,
    check_setpoint,
    make_controller,
)
from positioner_control.errors import ConfigError
from positioner_control.estimation import PoseEstimator
from positioner_control.trajectory import experiment_presets
from positioner_description import Stage, load_stage
from positioner_sim.config import SimConfig
from positioner_sim.simulator import Simulator

DT_S = 1e-3
EXACT = 1.0 + 1e-9  # rounding of the last bit only


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def _shaped_run(
    shaper: SetpointShaper, targets: list[SetpointSample]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pose, velocity, acceleration (N, 6) and the limited flags (N,) of shaping ``targets``."""
    pose, velocity, acceleration = (np.empty((len(targets), 6)) for _ in range(3))
    limited = np.empty(len(targets), dtype=bool)
    for k, target in enumerate(targets):
        limited[k] = shaper.shape(target)
        pose[k], velocity[k], acceleration[k] = shaper.pose, shaper.velocity, shaper.acceleration
    return pose, velocity, acceleration, limited


def _rest_to_rest_s(distance: float, v_max: float, a_max: float) -> float:
    """Time-optimal duration of a rest-to-rest move under |v| <= v_max, |a| <= a_max [s]."""
    if distance >= v_max**2 / a_max:
        return distance / v_max + v_max / a_max
    return 2.0 * math.sqrt(distance / a_max)


@pytest.mark.parametrize(
    ('axis', 'distance'),
    [(2, 3.5e-3), (2, 1e-3), (0, 1.4e-3), (1, -2.9e-3), (3, 4e-3), (5, -1e-4), (2, 3e-5)],
)
def test_a_step_becomes_a_rate_and_acceleration_limited_approach_that_stops_on_the_target(
    stage: Stage, axis: int, distance: float
) -> None:
    limits = ShaperLimits.from_stage(stage)
    start = np.array(stage.operating_pose)
    start[axis] = limits.travel_lower[axis] if distance > 0 else limits.travel_upper[axis]
    target = start.copy()
    target[axis] += distance
    shaper = SetpointShaper(limits, DT_S)
    shaper.start(start)
    steps = 3000
    pose, velocity, acceleration, limited = _shaped_run(
        shaper, [SetpointSample.at_rest(target)] * steps
    )
    v_max, a_max = limits.max_velocity[axis], limits.max_acceleration[axis]
    previous_velocity = np.vstack([np.zeros(6), velocity[:-1]])
    previous_pose = np.vstack([start, pose[:-1]])
    assert np.all(np.abs(velocity) <= limits.max_velocity * EXACT)
    assert np.all(np.abs(acceleration) <= limits.max_acceleration * EXACT)
    assert np.all(np.abs(velocity - previous_velocity) <= limits.max_acceleration * DT_S * EXACT)
    assert np.all(np.abs(pose - previous_pose) <= limits.max_velocity * DT_S * EXACT)
    moved = pose[:, axis] - start[axis]
    assert np.all(moved * np.sign(distance) <= abs(distance) * EXACT)  # no overshoot
    arrived = int(np.argmin(limited))  # the first period it passes the target unchanged
    assert not np.any(limited[arrived:])
    assert np.array_equal(pose[arrived:], np.tile(target, (steps - arrived, 1)))
    assert arrived * DT_S <= _rest_to_rest_s(abs(distance), v_max, a_max) + 3 * DT_S
    others = [i for i in range(6) if i != axis]
    assert np.array_equal(pose[:, others], np.tile(start[others], (steps, 1)))


@pytest.mark.parametrize('preset', sorted(experiment_presets()))
def test_a_profile_within_the_limits_passes_bit_for_bit(stage: Stage, preset: str) -> None:
    trajectory = experiment_presets()[preset].factory(stage)
    series = trajectory.sample_many(np.arange(0.0, trajectory.duration_s, DT_S))
    shaper = SetpointShaper(ShaperLimits.from_stage(stage), DT_S)
    shaper.start(series.pose[0])
    pose, velocity, acceleration, limited = _shaped_run(
        shaper, [series[k] for k in range(len(series))]
    )
    assert not np.any(limited)
    assert np.array_equal(pose, series.pose)
    assert np.array_equal(velocity, series.velocity)
    assert np.array_equal(acceleration, series.acceleration)


def test_a_ramp_faster_than_the_limit_is_followed_at_the_velocity_limit(stage: Stage) -> None:
    limits = ShaperLimits.from_stage(stage)
    v_max = float(limits.max_velocity[1])
    start = np.array(stage.operating_pose)
    start[1] = -1e-3
    shaper = SetpointShaper(limits, DT_S)
    shaper.start(start)
    targets = []
    for k in range(150):  # 2 v_max for 0.15 s: 3 mm, from -1 mm to +1 mm ... clamped at 1.5 mm
        pose, velocity = start.copy(), np.zeros(6)
        pose[1] += min(2.0 * v_max * k * DT_S, 2.5e-3)
        velocity[1] = 2.0 * v_max
        targets.append(SetpointSample(pose, velocity, np.zeros(6)))
    pose, velocity, _, limited = _shaped_run(shaper, targets)
    assert np.all(limited)
    assert np.max(np.abs(velocity[:, 1])) == pytest.approx(v_max, rel=1e-12)
    assert np.all(np.diff(pose[:, 1]) >= 0.0)


@pytest.mark.parametrize('field', ['pose', 'velocity', 'acceleration'])
@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('axis', [0, 4])
def test_a_non_finite_setpoint_is_rejected_with_a_reason_naming_the_field_and_axis(
    stage: Stage, field: str, value: float, axis: int
) -> None:
    arrays = {name: np.zeros(6) for name in ('pose', 'velocity', 'acceleration')}
    arrays['pose'][:] = stage.operating_pose
    arrays[field][axis] = value
    checked = check_setpoint(ShaperLimits.from_stage(stage), **arrays)
    assert checked.setpoint is None
    axis_name = ('x', 'y', 'z', 'psi', 'phi', 'theta')[axis]
    assert checked.reason == f'rejected: {field} {axis_name} is {value} (not finite)'


@pytest.mark.parametrize(
    ('axis', 'value', 'nearest'), [(0, 3.5e-3, 1.5e-3), (2, -1e-3, 0.0), (2, 7.5e-3, 4e-3)]
)
def test_a_pose_outside_the_travel_is_clamped_to_the_nearest_pose_inside_with_a_reason(
    stage: Stage, axis: int, value: float, nearest: float
) -> None:
    pose = np.array(stage.operating_pose)
    pose[axis] = value
    checked = check_setpoint(ShaperLimits.from_stage(stage), pose, np.full(6, 1e-4), np.ones(6))
    assert checked.clamped and checked.setpoint is not None
    assert checked.setpoint.pose[axis] == nearest
    assert checked.setpoint.velocity[axis] == 0.0 and checked.setpoint.acceleration[axis] == 0.0
    others = [i for i in range(6) if i != axis]
    assert np.array_equal(checked.setpoint.pose[others], pose[others])
    assert np.array_equal(checked.setpoint.velocity[others], np.full(5, 1e-4))
    axis_name = ('x', 'y', 'z')[axis]
    assert checked.reason == f'clamped into the travel: {axis_name} {value:.6g} -> {nearest:.6g} m'


def test_a_setpoint_inside_the_travel_is_accepted_unchanged_without_a_reason(
    stage: Stage,
) -> None:
    checked = check_setpoint(
        ShaperLimits.from_stage(stage), stage.operating_pose, np.zeros(6), np.zeros(6)
    )
    assert checked.setpoint is not None and not checked.clamped and checked.reason == ''


def test_the_limits_default_to_the_stage_description_and_may_only_be_lowered(
    stage: Stage,
) -> None:
    default = ShaperLimits.from_stage(stage)
    assert np.array_equal(default.max_velocity, stage.motion_limits.max_velocity)
    assert np.array_equal(default.max_acceleration, stage.motion_limits.max_acceleration)
    assert np.array_equal(default.travel_lower, stage.travel_lower)
    assert np.array_equal(default.travel_upper, stage.travel_upper)
    lowered = ShaperLimits.from_stage(stage, max_velocity=[1e-3, 0, 0, 0, 0, 0])
    assert lowered.max_velocity[0] == 1e-3
    assert np.array_equal(lowered.max_velocity[1:], stage.motion_limits.max_velocity[1:])
    narrowed = ShaperLimits.from_stage(stage, travel_margin=[1e-4, 0, 5e-4, 0, 0, 0])
    assert narrowed.travel_upper[0] == pytest.approx(stage.travel_upper[0] - 1e-4)
    assert narrowed.travel_lower[2] == pytest.approx(stage.travel_lower[2] + 5e-4)


@pytest.mark.parametrize(
    ('keyword', 'value', 'message'),
    [
        ('max_velocity', [0.02, 0, 0, 0, 0, 0], 'setpoint_max_velocity: x 0.02 exceeds'),
        ('max_acceleration', [0, 0, 0, 0, 0, -1], 'setpoint_max_acceleration: expected six'),
        ('travel_margin', [0, 0, 2e-3, 0, 0, 0], 'setpoint_travel_margin: '),
        ('travel_margin', [0, 0, 0, 0, 0, math.nan], 'setpoint_travel_margin: expected six'),
    ],
)
def test_limits_beyond_the_stage_description_or_malformed_are_refused(
    stage: Stage, keyword: str, value: list[float], message: str
) -> None:
    with pytest.raises(ConfigError, match=message.replace('.', r'\.')):
        ShaperLimits.from_stage(stage, **{keyword: value})


def test_the_controller_shapes_a_jump_and_starts_the_shaper_at_the_first_valid_pose(
    stage: Stage,
) -> None:
    controller = make_controller('asmc', stage)
    rest = np.array(stage.operating_pose)
    rest[2] = 0.0
    target = SetpointSample.at_rest(np.array(stage.operating_pose) + [0, 0, 1.5e-3, 0, 0, 0])
    first = controller.step(rest, np.zeros(6), target, valid=False)
    assert not first.setpoint_limited and not controller.shaper.started
    out = controller.step(rest, np.zeros(6), target)
    assert out.setpoint_limited
    # E = X - X_d with X_d one period of a_max from rest: 0.5 a dt^2 ... trapezoid a dt^2 / 2
    a_max = stage.motion_limits.max_acceleration[2]
    assert out.tracking_error[2] == pytest.approx(-0.5 * a_max * DT_S**2, rel=1e-9)


def test_a_three_and_a_half_millimetre_step_is_followed_in_closed_loop_without_losing_the_platen(
    stage: Stage,
) -> None:
    """Simulator, estimator and controller at 1 kHz; the setpoint jumps z 0 -> 3.5 mm at once."""
    sim = Simulator(stage, SimConfig(initial_pose=(0.0,) * 6))
    estimator = PoseEstimator(stage)
    controller = make_controller('asmc', stage)
    target = SetpointSample.at_rest([0.0, 0.0, 3.5e-3, 0.0, 0.0, 0.0])
    sample = sim.sample()
    errors = []
    for _ in range(2500):
        estimate = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(estimate.pose, estimate.velocity, target, estimate.valid)
        sample = sim.step(out.currents)
        if controller.shaper.started:  # from the first valid estimate on
            errors.append(sim.true_pose - controller.shaper.pose)
    error = np.abs(np.array(errors))
    assert len(errors) >= 2490
    # follows the shaped setpoint throughout (unshaped, the estimate is lost within 0.25 s):
    # z lags or leads by at most 0.2 mm while moving at up to 10 mm/s, x and y stay put
    assert np.max(error[:, 2]) <= 200e-6
    assert np.max(error[:, :2]) <= 5e-6
    assert estimate.valid
    assert np.max(np.abs(sim.true_pose - target.pose)[:3]) <= 5e-6  # and arrives
    assert not out.saturated
