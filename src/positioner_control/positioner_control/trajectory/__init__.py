"""Setpoint trajectories: profiles, the paper's experiment presets, validation, contour error.

Pure core (no rclpy). Every trajectory maps its own time ``t_s`` to a :class:`SetpointSample`
(pose, velocity, acceleration, (6,) each in pose order (x, y, z, psi, phi, theta), SI) whose
velocity and acceleration are the analytic derivatives of the pose.
"""

from positioner_control.trajectory.presets import (
    PAPER_METRICS,
    ExperimentPreset,
    experiment_presets,
)
from positioner_control.trajectory.profiles import (
    Chain,
    Harmonic,
    Hold,
    Move,
    Quintic,
    SpiralGrowth,
    chain,
    steady_sine,
)
from positioner_control.trajectory.registry import (
    build_profile,
    profile_names,
    profile_parameters,
    stage_rest_pose,
)
from positioner_control.trajectory.sample import (
    AXES,
    SetpointSample,
    SetpointSeries,
    Trajectory,
)
from positioner_control.trajectory.validation import TrajectoryReport, validate_trajectory
from positioner_control.trajectory.waypoints import (
    WAYPOINT_COLUMNS,
    read_waypoints,
    waypoint_trajectory,
)

__all__ = [
    'AXES',
    'PAPER_METRICS',
    'WAYPOINT_COLUMNS',
    'Chain',
    'ExperimentPreset',
    'Harmonic',
    'Hold',
    'Move',
    'Quintic',
    'SetpointSample',
    'SetpointSeries',
    'SpiralGrowth',
    'Trajectory',
    'TrajectoryReport',
    'build_profile',
    'chain',
    'experiment_presets',
    'profile_names',
    'profile_parameters',
    'read_waypoints',
    'stage_rest_pose',
    'steady_sine',
    'validate_trajectory',
    'waypoint_trajectory',
]
