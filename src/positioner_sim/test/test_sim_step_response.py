"""Open-loop responses to small current steps match the analytic linear model (eq. 10)."""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import Stage, allocation_matrix
from positioner_sim import Simulator

FloatArray = npt.NDArray[np.float64]


def _linear_model() -> ModuleType:
    path = Path(__file__).with_name('linear_model.py')
    spec = importlib.util.spec_from_file_location('sim_test_linear_model_steps', path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


LM = _linear_model()


def _respond(sim: Simulator, hover: FloatArray, delta: FloatArray, steps: int) -> FloatArray:
    result = sim.run(np.tile(hover + delta, (steps, 1)))
    return result.true_pose - sim.stage.operating_pose


def test_x_step_is_first_order_plus_integrator(
    stage: Stage, hover_currents: FloatArray, hovering: Callable[..., Simulator]
) -> None:
    delta = allocation_matrix() @ np.array([0.4e-3, 0, 0, 0, 0, 0])  # u_x = 0.4 mA
    steps = 200
    x = _respond(hovering(), hover_currents, delta, steps)[:, 0]
    t = np.arange(1, steps + 1) / 1000.0
    force = stage.actuators[0].k_u0_n_a * 0.4e-3
    damping = 4 * stage.damping.linear_per_cylinder_n_s_m[0]
    lag = stage.mass_kg / damping
    expected = force / damping * (t - lag * (1.0 - np.exp(-t / lag)))
    # the d_couple coupling to the (unstable) pitch is still weak after 0.2 s
    assert np.max(np.abs(x - expected)) < 0.02 * np.max(np.abs(expected))


@pytest.mark.parametrize(
    'virtual',
    [
        (0.4e-3, 0, 0, 0, 0, 0),
        (0, 0.4e-3, 0, 0, 0, 0),
        (0, 0, 1e-3, 0, 0, 0),
        (0, 0, 0, 0.2e-3, 0, 0),
        (0, 0, 0, 0, 0.2e-3, 0),
        (0, 0, 0, 0, 0, 1e-3),
    ],
)
def test_small_steps_follow_the_coupled_linear_model(
    stage: Stage,
    hover_currents: FloatArray,
    hovering: Callable[..., Simulator],
    virtual: tuple[float, ...],
) -> None:
    delta = allocation_matrix() @ np.array(virtual)
    steps = 400
    actual = _respond(hovering(), hover_currents, delta, steps)
    times = np.arange(1, steps + 1) / 1000.0
    expected = LM.step_response(stage, hover_currents, delta, times)
    scale = np.max(np.abs(expected), axis=0)
    moving = scale > 1e-3 * np.max(scale)
    error = np.max(np.abs(actual - expected), axis=0)
    assert np.all(error[moving] < 3e-3 * scale[moving]), (error, scale)


def test_z_step_is_the_damped_oscillator_of_hydrostatic_and_gap_stiffness(
    stage: Stage, hover_currents: FloatArray, hovering: Callable[..., Simulator]
) -> None:
    delta = np.zeros(8)
    delta[4:] = 0.25e-3
    steps = 1500
    z = _respond(hovering(), hover_currents, delta, steps)[:, 2]
    k_cyl, decay = stage.actuators[4].k_u0_n_a, stage.actuators[4].gap_decay_length_m
    stiffness = stage.hydrostatic_stiffness_n_m + 4 * k_cyl * 0.055 / decay
    damping = 4 * stage.damping.linear_per_cylinder_n_s_m[2]
    omega = math.sqrt(stiffness / stage.mass_kg)
    zeta = damping / (2 * math.sqrt(stiffness * stage.mass_kg))
    omega_d = omega * math.sqrt(1 - zeta**2)
    t = np.arange(1, steps + 1) / 1000.0
    final = 4 * k_cyl * 0.25e-3 / stiffness
    expected = final * (
        1
        - np.exp(-zeta * omega * t)
        * (np.cos(omega_d * t) + zeta * omega / omega_d * np.sin(omega_d * t))
    )
    assert np.max(np.abs(z - expected)) < 3e-3 * final
