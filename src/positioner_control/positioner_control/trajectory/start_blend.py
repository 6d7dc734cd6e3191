"""Starting a profile from the platen's measured pose instead of jumping to its first setpoint.

:func:`start_from` wraps a trajectory ``p(t)`` that starts at ``p(0)`` into
``p(t) + (1 - s(t / T_b)) (x0 - p(0))``: at t = 0 the measured pose ``x0`` at rest, then the
offset fades out with the minimum-jerk blend ``s`` over ``T_b`` (zero rate at both ends)
while the profile runs on its own schedule, so the profile's timing (and its metric windows)
is kept. ``T_b`` is the shortest that keeps the blend's own peak velocity (``1.875 d / T_b``)
and acceleration (``5.77 d / T_b^2``) within :data:`BLEND_SHARE` of the stage's motion limits
on every axis (``d`` the offset), and at least :data:`MIN_BLEND_S`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory.sample import FloatArray, ProfileBase, Trajectory
from positioner_control.trajectory.shapes import minimum_jerk
from positioner_control.trajectory.validation import validate_trajectory
from positioner_description import Stage

BLEND_SHARE = 0.5
"""Share of the motion limits the start blend may use (the profile keeps the rest)."""
MIN_BLEND_S = 0.1
"""Shortest start blend [s]."""
PEAK_RATE = 1.875
"""Peak ds/dt of the minimum-jerk blend times its duration."""
PEAK_CURVATURE = 5.7735
"""Peak |d2s/dt2| of the minimum-jerk blend times its duration squared."""


def blend_duration_s(stage: Stage, offset: npt.ArrayLike, share: float = BLEND_SHARE) -> float:
    """The shortest blend [s] over which ``offset`` (6,) stays within ``share`` of the limits."""
    distance = np.abs(np.asarray(offset, dtype=np.float64))
    limits = stage.motion_limits
    by_velocity = PEAK_RATE * distance / (share * limits.max_velocity)
    by_acceleration = np.sqrt(PEAK_CURVATURE * distance / (share * limits.max_acceleration))
    return float(max(MIN_BLEND_S, np.max(by_velocity), np.max(by_acceleration)))


class StartBlend(ProfileBase):
    """``trajectory`` starting at ``start_pose`` at rest, the offset faded out over
    ``blend_s``."""

    def __init__(self, trajectory: Trajectory, start_pose: npt.ArrayLike, blend_s: float) -> None:
        self.trajectory = trajectory
        self.blend_s = float(blend_s)
        first = trajectory.sample(0.0)
        self.offset: FloatArray = np.asarray(start_pose, dtype=np.float64) - first.pose
        self._duration_s = max(float(trajectory.duration_s), self.blend_s)

    @property
    def duration_s(self) -> float:
        """The profile's duration, at least the blend's [s]."""
        return self._duration_s

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The profile plus the fading offset (pose, velocity, acceleration (N, 6))."""
        series = self.trajectory.sample_many(t_s)
        value, rate, curvature = minimum_jerk(t_s, self.blend_s)
        pose = series.pose + np.outer(1.0 - value, self.offset)
        velocity = series.velocity - np.outer(rate, self.offset)
        acceleration = series.acceleration - np.outer(curvature, self.offset)
        return pose, velocity, acceleration


def start_from(
    stage: Stage,
    trajectory: Trajectory,
    measured_pose: npt.ArrayLike,
    dt_s: float,
    attempts: int = 4,
) -> StartBlend:
    """``trajectory`` starting at ``measured_pose`` (clipped into the travel), see the module.

    The blend is validated with the profile (``validate_trajectory`` every ``dt_s``); where
    both together exceed a limit the blend is made twice as long, up to ``attempts`` times.

    Raises
    ------
    TrajectoryError
        The last validation error when no blend length fits.
    """
    start = np.clip(
        np.asarray(measured_pose, dtype=np.float64), stage.travel_lower, stage.travel_upper
    )
    blend_s = blend_duration_s(stage, start - trajectory.sample(0.0).pose)
    error = TrajectoryError('start blend: no attempt made')
    for _ in range(attempts):
        blended = StartBlend(trajectory, start, blend_s)
        try:
            validate_trajectory(stage, blended, dt_s, name='start blend')
        except TrajectoryError as rejected:
            error, blend_s = rejected, 2.0 * blend_s
            continue
        return blended
    raise error
