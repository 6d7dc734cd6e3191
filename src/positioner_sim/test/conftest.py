"""Shared fixtures of the simulator tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import Stage, load_stage
from positioner_sim import SimConfig, Simulator, equilibrium_currents


@pytest.fixture(scope='session')
def stage() -> Stage:
    return load_stage()


@pytest.fixture(scope='session')
def hover_currents(stage: Stage) -> npt.NDArray[np.float64]:
    return equilibrium_currents(stage)


HoverFactory = Callable[..., Simulator]


@pytest.fixture(scope='session')
def hovering(stage: Stage, hover_currents: npt.NDArray[np.float64]) -> HoverFactory:
    """Factory: a noise-free simulator levitated at the operating pose, hover currents on.

    The plant is ``ideal`` (the exact physics of the noise-free plant) unless overridden.
    """

    def make(**overrides: object) -> Simulator:
        fields: dict[str, object] = {
            'initial_pose': stage.operating_pose,
            'initial_currents': hover_currents,
            'noise_rms_m': 0.0,
            'quantization_m': 0.0,
            'plant_profile': 'ideal',
        }
        fields.update(overrides)
        return Simulator(stage, SimConfig(**fields))  # type: ignore[arg-type]

    return make
