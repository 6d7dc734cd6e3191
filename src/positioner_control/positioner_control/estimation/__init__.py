"""Pose estimation: sensor distances -> platen pose, velocity, acceleration (paper goal 2).

Pure core (no rclpy). Calibration volts -> metres is the driver's job; the estimator works in
metres in the stage description's sensor geometry.
"""

from positioner_control.estimation.config import FILTER_KINDS, EstimatorConfig
from positioner_control.estimation.estimator import (
    Estimate,
    PoseEstimator,
    measurement_noise_per_dof,
    warm_up,
)
from positioner_control.estimation.kalman import PoseFilter, frequency_response, steady_state_gain
from positioner_control.estimation.model_estimator import ModelPoseEstimator, make_estimator
from positioner_control.estimation.model_filter import ModelFilter, model_filter_design
from positioner_control.estimation.sensor_model import SensorModel
from positioner_control.estimation.solver import (
    PoseFit,
    PoseSolver,
    linear_pose,
    raw_poses,
    solve_pose,
)

__all__ = [
    'FILTER_KINDS',
    'ModelFilter',
    'ModelPoseEstimator',
    'make_estimator',
    'model_filter_design',
    'Estimate',
    'EstimatorConfig',
    'PoseEstimator',
    'PoseFilter',
    'PoseFit',
    'PoseSolver',
    'SensorModel',
    'frequency_response',
    'linear_pose',
    'measurement_noise_per_dof',
    'raw_poses',
    'solve_pose',
    'steady_state_gain',
    'warm_up',
]
