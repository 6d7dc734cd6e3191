"""positioner_description: the stage's one source of truth (geometry, masses, limits)."""

from positioner_description.errors import (
    ConfigError,
    DescriptionError,
    UnknownTopicError,
    config_message,
)
from positioner_description.fluid import damping_matrix, drag_points_body
from positioner_description.kinematics import (
    air_gaps,
    allocation_matrix,
    coil_power,
    coil_wrench_matrix,
    current_gains,
    force_kinematics_matrix,
    gain_gap_slopes,
    input_matrix,
    magnet_positions,
    net_gravity_wrench,
    paper_force_kinematics_matrix,
    rotation_matrix,
    unactuated_axes,
)
from positioner_description.sensors import sensor_jacobian, sensor_readings
from positioner_description.stage import AXIS_NAMES, COIL_NAMES, Stage
from positioner_description.stage_loader import default_stage_path, load_stage
from positioner_description.status import SensorStatus

__all__ = [
    'AXIS_NAMES',
    'COIL_NAMES',
    'ConfigError',
    'DescriptionError',
    'SensorStatus',
    'Stage',
    'UnknownTopicError',
    'air_gaps',
    'allocation_matrix',
    'coil_power',
    'coil_wrench_matrix',
    'config_message',
    'current_gains',
    'damping_matrix',
    'default_stage_path',
    'drag_points_body',
    'force_kinematics_matrix',
    'gain_gap_slopes',
    'input_matrix',
    'load_stage',
    'magnet_positions',
    'net_gravity_wrench',
    'paper_force_kinematics_matrix',
    'rotation_matrix',
    'sensor_jacobian',
    'sensor_readings',
    'unactuated_axes',
]
