"""Clamping setpoints to the stage's travel, and carrying one forward in time (pure).

``SetpointSample`` is the trajectory package's (one definition, re-exported here for the
controller's users).
"""

from __future__ import annotations

import numpy as np

from positioner_control.trajectory.sample import SetpointSample
from positioner_description import Stage

__all__ = ['SetpointSample', 'clamp_setpoint', 'extrapolate_setpoint']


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


def extrapolate_setpoint(setpoint: SetpointSample, dt_s: float, max_s: float) -> SetpointSample:
    """The setpoint ``dt_s`` after its own stamp, at its constant acceleration.

    ``pose + v dt + a dt^2 / 2``, ``v + a dt``, ``a``: the motion a setpoint with rates
    describes, so a stream published at a lower rate than the loop's, or arriving a transport
    delay after its stamp, is not a staircase lagging the intended motion. Beyond ``max_s``
    [s] the stream counts as stopped: the pose is the one reached at ``max_s``, at rest (a
    publisher that dies mid-motion must not drag the platen on along its last velocity).

    Parameters
    ----------
    setpoint
        The setpoint, for its own stamp.
    dt_s
        State time minus the setpoint's stamp [s]; ``<= 0`` (or ``max_s == 0``) returns the
        setpoint as it is.
    max_s
        Longest extrapolation [s]; ``0`` turns it off.
    """
    if dt_s <= 0.0 or max_s <= 0.0:
        return setpoint
    if not (np.any(setpoint.velocity) or np.any(setpoint.acceleration)):
        return setpoint
    dt = min(dt_s, max_s)
    pose = setpoint.pose + setpoint.velocity * dt + 0.5 * setpoint.acceleration * dt * dt
    if dt_s > max_s:
        return SetpointSample.at_rest(pose)
    velocity = setpoint.velocity + setpoint.acceleration * dt
    return SetpointSample(pose, velocity, setpoint.acceleration)
