"""The controller's nominal model (eq. 10: A, B_d, B_u) against the simulated plant.

The plant's matrices are the simulator's own dynamics linearized here by central differences
of its net wrench about the operating pose with the bias currents; the controller's come from
the stage description (``control/model.py``). Element by element: the paper's printed sign of
the psi row's coupling (``+4 b_y d ydot``) must fail the comparison.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from positioner_control.control import NominalModel, nominal_model
from positioner_description import Stage, allocation_matrix, load_stage
from positioner_sim.plant import PlantParams, build_params, wrench_at

FloatArray = np.ndarray
VELOCITY_STEP = 1e-8
"""[m/s, rad/s]: small, so the quadratic drag (eq. 1-2) adds nothing measurable."""
POSE_STEP = 1e-7
CURRENT_STEP = 1e-3
MODEL_RTOL = {'A': 1e-4, 'B_u': 1e-4, 'B_d dD/dX': 2e-2}
"""Element-wise relative tolerance. B_d of eq. 10 carries the gaps' change of the actuator
force; the plant adds the lever arms' rotation under the bias forces (< 1 % of the tilt
stiffness), which the 2 % admits and a sign or a missing term does not."""


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def _central(f: Callable[[FloatArray], FloatArray], size: int, step: float) -> FloatArray:
    out = np.empty((6, size))
    for k in range(size):
        e = np.zeros(size)
        e[k] = step
        out[:, k] = (f(e) - f(-e)) / (2.0 * step)
    return out


def _plant_matrices(stage: Stage, model: NominalModel) -> dict[str, FloatArray]:
    params: PlantParams = build_params(stage)
    pose, bias = model.operating_pose, model.bias_currents
    zero = np.zeros_like(bias)

    def actuators(e: FloatArray) -> FloatArray:
        result: FloatArray = wrench_at(params, pose + e, bias) - wrench_at(params, pose + e, zero)
        return result

    return {
        'A': _central(lambda e: wrench_at(params, pose, bias, e), 6, VELOCITY_STEP),
        'B_u': _central(lambda e: wrench_at(params, pose, bias + e), 8, CURRENT_STEP)
        @ allocation_matrix(),
        'B_d dD/dX': _central(actuators, 6, POSE_STEP),
    }


def _model_matrices(model: NominalModel) -> dict[str, FloatArray]:
    return {
        'A': model.damping_matrix,
        'B_u': model.input_matrix,
        'B_d dD/dX': model.gap_matrix @ model.gap_jacobian,
    }


def _mismatches(model: FloatArray, plant: FloatArray, rtol: float) -> list[str]:
    floor = 1e-6 * float(np.max(np.abs(plant)))
    bad = np.abs(model - plant) > rtol * np.abs(plant) + floor
    return [
        f'[{r}, {c}]: model {model[r, c]:.6g}, plant {plant[r, c]:.6g}'
        for r, c in zip(*np.nonzero(bad), strict=True)
    ]


@pytest.mark.parametrize('name', ['A', 'B_u', 'B_d dD/dX'])
def test_controller_nominal_matrix_equals_the_simulated_plants_linearization(
    stage: Stage, name: str
) -> None:
    model = nominal_model(stage)
    plant = _plant_matrices(stage, model)[name]
    assert np.max(np.abs(plant)) > 0.0
    assert _mismatches(_model_matrices(model)[name], plant, MODEL_RTOL[name]) == []


@pytest.mark.parametrize(
    ('row', 'column', 'what'),
    [(3, 1, "eq. 7's printed +4 b_y d in the psi row"), (1, 3, 'no reciprocal term on y')],
)
def test_the_papers_printed_psi_coupling_fails_the_comparison(
    stage: Stage, row: int, column: int, what: str
) -> None:
    model = nominal_model(stage)
    damping = model.damping_matrix.copy()
    assert damping[row, column] < 0.0
    damping[row, column] = -damping[row, column] if row == 3 else 0.0
    found = _mismatches(damping, _plant_matrices(stage, model)['A'], MODEL_RTOL['A'])
    assert found, what
    assert found[0].startswith(f'[{row}, {column}]')
