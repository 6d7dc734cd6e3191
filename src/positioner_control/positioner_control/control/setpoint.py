"""Clamping setpoints to the stage's travel (pure).

``SetpointSample`` is the trajectory package's (one definition, re-exported here for the
controller's users).
"""

from __future__ import annotations

import numpy as np

from positioner_control.trajectory.sample import SetpointSample
from positioner_description import Stage

__all__ = ['SetpointSample', 'clamp_setpoint']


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
