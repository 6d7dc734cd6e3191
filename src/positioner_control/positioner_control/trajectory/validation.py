"""Checking a trajectory against the stage's travel and motion limits before moving."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory.sample import AXES, AXIS_UNITS, FloatArray, Trajectory
from positioner_description import Stage

ENDLESS_HORIZON_S = 60.0
"""How much of an endless trajectory (a hold) :func:`validate_trajectory` checks [s]."""


@dataclass(frozen=True)
class TrajectoryReport:
    """What :func:`validate_trajectory` found: extremes per axis over the checked times."""

    checked_s: float
    samples: int
    pose_min: FloatArray
    pose_max: FloatArray
    peak_velocity: FloatArray
    peak_acceleration: FloatArray


def validate_trajectory(
    stage: Stage,
    trajectory: Trajectory,
    dt_s: float,
    *,
    name: str = 'trajectory',
    horizon_s: float = ENDLESS_HORIZON_S,
) -> TrajectoryReport:
    """Reject a trajectory that leaves the travel or exceeds the motion limits.

    Samples ``trajectory`` every ``dt_s`` over [0, duration_s] (end included; the first
    ``horizon_s`` of an endless one) and checks the pose against ``stage.travel_lower`` /
    ``travel_upper`` and |velocity|, |acceleration| against ``stage.motion_limits``.

    Returns
    -------
    TrajectoryReport
        The extremes, when everything is inside.

    Raises
    ------
    TrajectoryError
        At the first violation, naming the axis, the time and the value against the limit.
    """
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise TrajectoryError(f'validation step dt_s must be positive and finite, got {dt_s!r}')
    span = trajectory.duration_s if math.isfinite(trajectory.duration_s) else horizon_s
    times = np.append(np.arange(0.0, span, dt_s), span)
    series = trajectory.sample_many(times)
    limits = stage.motion_limits
    for label, values in (
        ('pose', series.pose),
        ('velocity', series.velocity),
        ('acceleration', series.acceleration),
    ):
        if not np.all(np.isfinite(values)):
            row, axis = np.argwhere(~np.isfinite(values))[0]
            raise TrajectoryError(
                f'{name}: {label} of {AXES[axis]} is not finite at t = {times[row]:.4f} s'
            )
    _check_bound(
        name, times, series.pose, stage.travel_upper, 'above the travel upper bound', '', sign=1.0
    )
    _check_bound(
        name, times, series.pose, stage.travel_lower, 'below the travel lower bound', '', sign=-1.0
    )
    _check_bound(
        name,
        times,
        np.abs(series.velocity),
        limits.max_velocity,
        'exceeds the velocity limit',
        '/s',
        sign=1.0,
        magnitude='velocity',
    )
    _check_bound(
        name,
        times,
        np.abs(series.acceleration),
        limits.max_acceleration,
        'exceeds the acceleration limit',
        '/s^2',
        sign=1.0,
        magnitude='acceleration',
    )
    return TrajectoryReport(
        checked_s=float(span),
        samples=len(times),
        pose_min=series.pose.min(axis=0),
        pose_max=series.pose.max(axis=0),
        peak_velocity=np.abs(series.velocity).max(axis=0),
        peak_acceleration=np.abs(series.acceleration).max(axis=0),
    )


def _check_bound(
    name: str,
    times: FloatArray,
    values: FloatArray,
    bound: FloatArray,
    what: str,
    unit_suffix: str,
    *,
    sign: float,
    magnitude: str = '',
) -> None:
    """Raise at the first sample where ``sign * (values - bound) > 0`` (beyond rounding)."""
    excess = sign * (values - bound) > 1e-12 * np.maximum(np.abs(bound), 1.0)
    if not np.any(excess):
        return
    row = int(np.argmax(np.any(excess, axis=1)))
    axis = int(np.argmax(excess[row]))
    unit = AXIS_UNITS[axis] + unit_suffix
    quantity = f'|{magnitude} {AXES[axis]}|' if magnitude else AXES[axis]
    raise TrajectoryError(
        f'{name} {what}: {quantity} = {values[row, axis]:.6g} {unit} at t = {times[row]:.4f} s '
        f'(limit {bound[axis]:.6g} {unit})'
    )
