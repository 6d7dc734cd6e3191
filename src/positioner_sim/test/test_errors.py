"""Errors of the simulator: one base class; a bad configuration is a ValueError naming the key."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from positioner_description import load_stage
from positioner_sim import CoilFault, SensorFault, SimConfig, Simulator, WrenchDisturbance
from positioner_sim.errors import ConfigError, SimError


@pytest.mark.parametrize(
    ('build', 'key'),
    [
        (lambda: SimConfig(seed=-1), 'seed'),
        (lambda: SimConfig(substeps=0), 'substeps'),
        (lambda: SimConfig(rate_hz=float('nan')), 'rate_hz'),
        (lambda: WrenchDisturbance('gust', (0.0,) * 6), 'disturbance.kind'),
        (lambda: SensorFault('dropout', 9), 'sensor fault.sensor'),
        (lambda: CoilFault(8), 'coil fault.coil'),
    ],
    ids=['seed', 'substeps', 'rate', 'disturbance_kind', 'fault_sensor', 'fault_coil'],
)
def test_a_bad_sim_config_value_names_the_key_and_the_reason(
    build: Callable[[], object], key: str
) -> None:
    with pytest.raises(ConfigError) as caught:
        build()
    message = str(caught.value)
    assert message.startswith(f'{key}: '), message
    assert '\n' not in message


def test_coil_currents_of_the_wrong_shape_are_a_sim_error() -> None:
    simulator = Simulator(load_stage(), SimConfig())
    with pytest.raises(SimError, match='shape'):
        simulator.step(np.zeros(7))
