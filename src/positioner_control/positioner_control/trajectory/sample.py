"""Setpoint samples and the trajectory protocol every profile follows.

A trajectory maps its own time ``t_s`` (0 at its start) to a setpoint: pose, velocity and
acceleration, each (6,) in pose order (x, y, z, psi, phi, theta), SI [m, rad]. Velocity and
acceleration are the analytic first and second time derivatives of the pose. Before 0 a
trajectory holds its first setpoint, after ``duration_s`` its last one (every profile here
starts and ends at rest, so holding is exact).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from positioner_control.errors import TrajectoryError

FloatArray = npt.NDArray[np.float64]

AXES = ('x', 'y', 'z', 'psi', 'phi', 'theta')
"""Pose order (the description's AXIS_NAMES)."""
AXIS_UNITS = ('m', 'm', 'm', 'rad', 'rad', 'rad')


def _vector6(values: npt.ArrayLike, what: str) -> FloatArray:
    array = np.array(values, dtype=np.float64)
    if array.shape != (6,):
        raise TrajectoryError(f'{what}: expected shape (6,), got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise TrajectoryError(f'{what}: values must be finite, got {array}')
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class SetpointSample:
    """One setpoint: desired pose, velocity and acceleration, each (6,) in pose order.

    Units: pose [m, m, m, rad, rad, rad], velocity [m/s, rad/s], acceleration [m/s^2, rad/s^2].
    The arrays are copied and made read-only.
    """

    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    def __post_init__(self) -> None:
        for name in ('pose', 'velocity', 'acceleration'):
            object.__setattr__(self, name, _vector6(getattr(self, name), f'SetpointSample.{name}'))

    @classmethod
    def at_rest(cls, pose: npt.ArrayLike) -> SetpointSample:
        """A setpoint holding ``pose`` with zero velocity and acceleration."""
        return cls(np.asarray(pose, dtype=np.float64), np.zeros(6), np.zeros(6))


@dataclass(frozen=True)
class SetpointSeries:
    """Setpoints at many times: ``t_s`` (N,), ``pose``/``velocity``/``acceleration`` (N, 6)."""

    t_s: FloatArray
    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def __getitem__(self, index: int) -> SetpointSample:
        return SetpointSample(self.pose[index], self.velocity[index], self.acceleration[index])


@runtime_checkable
class Trajectory(Protocol):
    """What the trajectory node and the analysis need from a setpoint profile."""

    @property
    def duration_s(self) -> float:
        """Length of the profile [s]; ``inf`` for an endless hold."""
        ...

    def sample(self, t_s: float) -> SetpointSample:
        """The setpoint at profile time ``t_s`` [s]."""
        ...

    def sample_many(self, t_s: npt.ArrayLike) -> SetpointSeries:
        """The setpoints at the profile times ``t_s`` (N,) [s], vectorised."""
        ...


class ProfileBase(abc.ABC):
    """Implements :class:`Trajectory` from one vectorised :meth:`evaluate`."""

    @property
    @abc.abstractmethod
    def duration_s(self) -> float:
        """Length of the profile [s]."""

    @abc.abstractmethod
    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Pose, velocity, acceleration (N, 6) at times ``t_s`` (N,) within [0, duration_s]."""

    def sample(self, t_s: float) -> SetpointSample:
        """The setpoint at profile time ``t_s`` [s]."""
        return self.sample_many(np.array([t_s], dtype=np.float64))[0]

    def sample_many(self, t_s: npt.ArrayLike) -> SetpointSeries:
        """The setpoints at times ``t_s`` [s]; held at the ends outside [0, duration_s]."""
        times = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        if times.ndim != 1 or not np.all(np.isfinite(times)):
            raise TrajectoryError(f'sample times must be a finite 1-D array, got {t_s!r}')
        clipped = np.clip(times, 0.0, self.duration_s)
        pose, velocity, acceleration = self.evaluate(clipped)
        outside = times != clipped
        if np.any(outside):
            velocity = velocity.copy()
            acceleration = acceleration.copy()
            velocity[outside] = 0.0
            acceleration[outside] = 0.0
        return SetpointSeries(times, pose, velocity, acceleration)
