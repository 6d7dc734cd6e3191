"""Controller core (pure, no rclpy): ASMC (paper eq. 17-24), SMC and PID with eq. 9 allocation.

The law that runs each control period is
:func:`positioner_control.control.control_law.control_law_step`; its numpy oracles are in
:mod:`positioner_control.reference`.
"""

from positioner_control.control.adaptation import Adaptation, AdaptiveEstimates
from positioner_control.control.config import CONTROLLER_KINDS, ControllerConfig
from positioner_control.control.controller import (
    Controller,
    ControlOutput,
    make_controller,
    nominal_estimates,
)
from positioner_control.control.model import NominalModel, nominal_model
from positioner_control.control.setpoint import (
    SetpointSample,
    clamp_setpoint,
    extrapolate_setpoint,
)
from positioner_control.control.setpoint_buffer import SetpointBuffer, select_setpoint
from positioner_control.control.setpoint_shaper import (
    SetpointCheck,
    SetpointShaper,
    ShaperLimits,
    check_setpoint,
)
from positioner_description import damping_matrix

__all__ = [
    'CONTROLLER_KINDS',
    'Adaptation',
    'AdaptiveEstimates',
    'ControlOutput',
    'Controller',
    'ControllerConfig',
    'NominalModel',
    'SetpointBuffer',
    'SetpointCheck',
    'SetpointSample',
    'SetpointShaper',
    'ShaperLimits',
    'check_setpoint',
    'clamp_setpoint',
    'damping_matrix',
    'extrapolate_setpoint',
    'make_controller',
    'nominal_estimates',
    'nominal_model',
    'select_setpoint',
]
