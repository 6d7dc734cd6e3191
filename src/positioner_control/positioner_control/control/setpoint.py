"""Setpoint samples and their clamping to the stage's travel (pure)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_control.control.config import FloatArray
from positioner_control.errors import ConfigError
from positioner_description import Stage


def _vector6(values: npt.ArrayLike, what: str) -> FloatArray:
    array = np.array(values, dtype=np.float64).reshape(-1)
    if array.shape != (6,) or not np.all(np.isfinite(array)):
        raise ConfigError(f'{what}: expected six finite numbers, got {values!r}')
    return array


@dataclass(frozen=True)
class SetpointSample:
    """Desired pose X_d, velocity dX_d and acceleration ddX_d, each (6,) (paper eq. 16-19)."""

    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, 'pose', _vector6(self.pose, 'setpoint pose'))
        object.__setattr__(self, 'velocity', _vector6(self.velocity, 'setpoint velocity'))
        object.__setattr__(self, 'acceleration',
                           _vector6(self.acceleration, 'setpoint acceleration'))

    @classmethod
    def hold(cls, pose: npt.ArrayLike) -> SetpointSample:
        """Hold ``pose`` at rest (zero velocity and acceleration)."""
        return cls(np.asarray(pose, dtype=np.float64), np.zeros(6), np.zeros(6))


def clamp_setpoint(stage: Stage, setpoint: SetpointSample) -> tuple[SetpointSample, bool]:
    """Clamp the pose into ``[travel_lower, travel_upper]``; clamped axes get zero rates.

    Returns the (possibly new) setpoint and whether anything was clamped.
    """
    pose = np.clip(setpoint.pose, stage.travel_lower, stage.travel_upper)
    outside = pose != setpoint.pose
    if not np.any(outside):
        return setpoint, False
    velocity = np.where(outside, 0.0, setpoint.velocity)
    acceleration = np.where(outside, 0.0, setpoint.acceleration)
    return SetpointSample(pose, velocity, acceleration), True
