"""The plant, linearized numerically, has the structure of the paper's eq. 8 / 10."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import Stage, allocation_matrix, input_matrix
from positioner_sim import dynamics as dyn
from positioner_sim import linearize
from positioner_sim.plant import build_params, disturbance_table, state_vector


def _linear_model() -> ModuleType:
    path = Path(__file__).with_name('linear_model.py')
    spec = importlib.util.spec_from_file_location('sim_test_linear_model', path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


LM = _linear_model()


@pytest.mark.parametrize('axis', range(6))
def test_a_unit_wrench_accelerates_by_the_inverse_mass_matrix(stage: Stage, axis: int) -> None:
    wrench = tuple(1e-3 if k == axis else 0.0 for k in range(6))
    free = build_params(stage)
    pushed = build_params(stage, dist=disturbance_table([(0.0, 0.0, 0.0, wrench)]))
    s = state_vector(stage.operating_pose)
    base, moved = np.zeros(12), np.zeros(12)
    dyn.derivative(0.0, s, np.zeros(8), *free.kernel_args(), base)
    dyn.derivative(0.0, s, np.zeros(8), *pushed.kernel_args(), moved)
    expected = np.zeros(6)
    expected[axis] = 1e-3 / stage.mass_matrix[axis, axis]
    np.testing.assert_allclose(moved[6:] - base[6:], expected, rtol=1e-12, atol=1e-15)


def test_damping_matrix_has_the_d_couple_entries_of_eq_7(stage: Stage) -> None:
    lin = linearize(stage)
    expected = LM.damping_matrix(stage)
    np.testing.assert_allclose(lin.damping, expected, atol=1e-6)
    d, (bx, by, _) = stage.damping.couple_depth_m, stage.damping.linear_per_cylinder_n_s_m
    assert lin.damping[4, 0] == pytest.approx(4 * bx * d, rel=1e-6)  # paper: +4 b_x d_couple
    assert lin.damping[3, 1] == pytest.approx(-4 * by * d, rel=1e-6)  # paper says +; physics -


def test_input_matrix_through_the_allocation_is_the_diagonal_b_u(stage: Stage) -> None:
    lin = linearize(stage)
    np.testing.assert_allclose(
        lin.current_matrix @ allocation_matrix(), input_matrix(stage), atol=1e-9
    )
    off_diagonal = lin.current_matrix @ allocation_matrix() - np.diag(np.diag(input_matrix(stage)))
    assert np.max(np.abs(off_diagonal)) < 1e-9


def test_gap_terms_b_d_match_the_description_force_law(
    stage: Stage, hover_currents: npt.NDArray[np.float64]
) -> None:
    powered = linearize(stage, currents=hover_currents).stiffness
    unpowered = linearize(stage, currents=np.zeros(8)).stiffness
    expected = LM.actuator_stiffness(stage, hover_currents)
    np.testing.assert_allclose(powered - unpowered, expected, atol=1e-6)
    # vertical gap stiffness: 4 k_d with k_d = dk_u/dg * u0 < 0 (force falls as the gap opens)
    assert expected[2, 2] == pytest.approx(
        -4 * 0.055 * stage.actuators[4].k_u0_n_a / stage.actuators[4].gap_decay_length_m, rel=1e-5
    )


def test_hydrostatic_stiffness_emerges_from_the_immersion(stage: Stage) -> None:
    stiffness = linearize(stage, currents=np.zeros(8)).stiffness
    np.testing.assert_allclose(stiffness, LM.hydrostatic_stiffness(stage), atol=1e-6)
    assert stiffness[2, 2] == pytest.approx(-stage.hydrostatic_stiffness_n_m, rel=1e-7)


def test_tilt_is_open_loop_unstable_because_buoyancy_acts_below_the_centre_of_mass(
    stage: Stage, hover_currents: npt.NDArray[np.float64]
) -> None:
    stiffness = linearize(stage, currents=hover_currents).stiffness
    assert stiffness[3, 3] > 0.0 and stiffness[4, 4] > 0.0  # M xdd = K x, K > 0 diverges
    assert stiffness[2, 2] < 0.0  # z is stable
    assert abs(stiffness[0, 0]) < 1e-9 and abs(stiffness[5, 5]) < 1e-9  # x, theta: integrators
