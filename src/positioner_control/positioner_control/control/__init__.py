"""Controller core (pure, no rclpy): ASMC (paper eq. 17-24), SMC and PID with eq. 9 allocation."""

from positioner_control.control.adaptation import Adaptation, AdaptiveEstimates
from positioner_control.control.allocation import (
    AllocationResult,
    allocate_currents,
    limit_currents,
)
from positioner_control.control.config import CONTROLLER_KINDS, ControllerConfig
from positioner_control.control.controller import (
    Controller,
    ControlOutput,
    make_controller,
    nominal_estimates,
)
from positioner_control.control.model import NominalModel, damping_matrix, nominal_model
from positioner_control.control.setpoint import SetpointSample, clamp_setpoint
from positioner_control.control.setpoint_buffer import SetpointBuffer, select_setpoint
from positioner_control.control.sliding import (
    boundary_layer_saturation,
    sliding_mode_acceleration,
    sliding_mode_control,
    sliding_surface,
    tracking_error,
)

__all__ = [
    'CONTROLLER_KINDS',
    'Adaptation',
    'AdaptiveEstimates',
    'AllocationResult',
    'ControlOutput',
    'Controller',
    'ControllerConfig',
    'NominalModel',
    'SetpointBuffer',
    'SetpointSample',
    'allocate_currents',
    'boundary_layer_saturation',
    'clamp_setpoint',
    'damping_matrix',
    'limit_currents',
    'make_controller',
    'nominal_estimates',
    'nominal_model',
    'select_setpoint',
    'sliding_mode_acceleration',
    'sliding_mode_control',
    'sliding_surface',
    'tracking_error',
]
