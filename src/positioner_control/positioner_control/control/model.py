"""Nominal plant model of the control law at the operating point (paper eq. 5-13).

Every matrix comes from the stage description (``positioner_description``), the same source
the simulator's plant is built from; ``test_control_model_matches_plant`` holds A, B_d and B_u
to the plant's numerical linearization.

``M ddX = A dX + B_d dD + B_u U - G`` (eq. 10) with ``dD = D - g0`` the air gaps' deviation
from the operating gap: the paper's ``B_d D`` term linearised about the operating point, whose
constant part is already carried by the bias currents (eq. 12-13). The control law works on the
normalised (per-unit-inertia) matrices ``A0 = M^-1 A``, ``B_d0 = M^-1 B_d``, ``B_u0 = M^-1 B_u``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from positioner_control.control.config import FloatArray
from positioner_control.errors import ConfigError
from positioner_description import (
    Stage,
    air_gaps,
    allocation_matrix,
    current_gains,
    damping_matrix,
    force_kinematics_matrix,
    gain_gap_slopes,
    input_matrix,
    net_gravity_wrench,
)

_GAP_JACOBIAN_STEP = 1e-7


@dataclass(frozen=True)
class NominalModel:
    """The nominal matrices of eq. 10 and the bias of eq. 12, built by :func:`nominal_model`.

    Attributes
    ----------
    mass_matrix
        M-bar, (6, 6) [kg, kg m^2].
    damping_matrix
        A, (6, 6) [N s/m, N m s/rad]: ``positioner_description.damping_matrix`` (eq. 3, 7 from
        the drag points' lever arms; the psi row's coupling is the physical ``-4 b_y d``, the
        paper prints ``+``), the same matrix the simulator's plant linearizes to.
    gap_matrix
        B_d, (6, 8) [N/m, N m/m]: ``T diag(dk_u/dg * i_bias)`` (eq. 5's k_d through eq. 6).
    input_matrix
        B_u, (6, 6) [N/A, N m/A] (eq. 10), diagonal at the operating point.
    gravity_wrench
        G, (6,) [N, N m]: the weight left after buoyancy (eq. 11-12).
    bias_control
        U_bias = B_u^-1 G (eq. 12), (6,) [A].
    bias_currents
        The coil currents of U_bias through eq. 9, (8,) [A].
    gap_jacobian
        d D / d pose at the operating point, (8, 6) [m/m, m/rad].
    operating_pose
        The linearisation point, (6,).
    operating_gap_m
        g0 [m].
    """

    mass_matrix: FloatArray
    damping_matrix: FloatArray
    gap_matrix: FloatArray
    input_matrix: FloatArray
    gravity_wrench: FloatArray
    bias_control: FloatArray
    bias_currents: FloatArray
    gap_jacobian: FloatArray
    operating_pose: FloatArray
    operating_gap_m: float

    @property
    def inverse_inertia(self) -> FloatArray:
        """Diagonal of M-bar^-1, (6,)."""
        result: FloatArray = 1.0 / np.diag(self.mass_matrix)
        return result

    def normalised(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(A0, B_d0, B_u0) = M^-1 (A, B_d, B_u)`` (the estimates' nominal values, eq. 19)."""
        inv = self.inverse_inertia[:, None]
        return inv * self.damping_matrix, inv * self.gap_matrix, inv * self.input_matrix

    def gap_deviation(self, pose: FloatArray) -> FloatArray:
        """Linearised ``D - g0`` at ``pose`` (eq. 10's air gaps about the operating point)."""
        result: FloatArray = self.gap_jacobian @ (pose - self.operating_pose)
        return result


def gap_jacobian(stage: Stage, pose: FloatArray) -> FloatArray:
    """d air_gaps / d pose at ``pose`` by central differences, (8, 6)."""
    jac = np.empty((len(stage.actuators), 6))
    for axis in range(6):
        delta = np.zeros(6)
        delta[axis] = _GAP_JACOBIAN_STEP
        jac[:, axis] = (air_gaps(stage, pose + delta) - air_gaps(stage, pose - delta)) / (
            2.0 * _GAP_JACOBIAN_STEP
        )
    return jac


def nominal_model(stage: Stage) -> NominalModel:
    """Derive A, B_d, B_u, G and the bias currents (eq. 5-13) from the stage description."""
    pose = np.array(stage.operating_pose, dtype=np.float64)
    b_u = input_matrix(stage)
    if abs(np.linalg.det(b_u)) < 1e-12:
        raise ConfigError('the nominal input matrix B_u is singular at the operating point')
    gravity = net_gravity_wrench(stage)
    bias_control = np.asarray(np.linalg.solve(b_u, gravity), dtype=np.float64)
    bias_currents = allocation_matrix() @ bias_control
    gaps = air_gaps(stage, pose)
    k_d = gain_gap_slopes(stage, gaps) * bias_currents
    b_d = force_kinematics_matrix(stage, pose) @ np.diag(k_d)
    if not np.allclose(current_gains(stage, gaps), stage.actuator_arrays.k_u0_n_a):
        raise ConfigError('the air gaps at the operating pose differ from the operating gap')
    return NominalModel(
        mass_matrix=np.array(stage.mass_matrix),
        damping_matrix=damping_matrix(stage),
        gap_matrix=b_d,
        input_matrix=b_u,
        gravity_wrench=gravity,
        bias_control=bias_control,
        bias_currents=bias_currents,
        gap_jacobian=gap_jacobian(stage, pose),
        operating_pose=pose,
        operating_gap_m=stage.air_gap_m,
    )
