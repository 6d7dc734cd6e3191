"""Simulator of the 6-DOF fluid-floated, magnetically actuated positioner (plant and sensors)."""

from positioner_sim.config import (
    COIL_FAULT_KINDS,
    PLANT_PROFILES,
    PROFILES,
    CoilFault,
    Mismatch,
    PlantProfile,
    SensorFault,
    SimConfig,
    WrenchDisturbance,
)
from positioner_sim.errors import ConfigError, SimError
from positioner_sim.plant import Linearization, equilibrium_currents, linearize
from positioner_sim.schedule import SCHEDULE_PARAMETERS, PlantChange
from positioner_sim.simulator import BatchResult, SensorSample, Simulator, warm_up

__all__ = [
    'PLANT_PROFILES',
    'PROFILES',
    'SCHEDULE_PARAMETERS',
    'COIL_FAULT_KINDS',
    'BatchResult',
    'CoilFault',
    'ConfigError',
    'Linearization',
    'Mismatch',
    'PlantChange',
    'PlantProfile',
    'SensorFault',
    'SensorSample',
    'SimConfig',
    'SimError',
    'Simulator',
    'WrenchDisturbance',
    'equilibrium_currents',
    'linearize',
    'warm_up',
]
