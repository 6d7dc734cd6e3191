"""Sliding-mode pieces in numpy: error coordinates, sliding surface, boundary layer, control law.

Paper eq. 16-20, one function per equation: the oracle the compiled
:func:`~positioner_control.control.control_law.control_law_step` is checked against (through
:class:`~positioner_control.reference.controller_oracle.ControllerOracle`), not the code that
runs. Everything works on arrays in axis order (x, y, z, psi, phi, theta).
"""

from __future__ import annotations

import numpy as np

from positioner_control.control.config import FloatArray


def tracking_error(pose: FloatArray, desired_pose: FloatArray) -> FloatArray:
    """Error coordinates ``E = X - X_d`` (paper eq. 16)."""
    result: FloatArray = pose - desired_pose
    return result


def sliding_surface(
    error: FloatArray, error_rate: FloatArray, lambda_gain: FloatArray
) -> FloatArray:
    """Sliding surface ``S = dE + Lambda E`` with diagonal Lambda (paper eq. 17)."""
    result: FloatArray = error_rate + lambda_gain * error
    return result


def boundary_layer_saturation(surface: FloatArray, epsilon: FloatArray) -> FloatArray:
    """``sat(S / eps)`` element-wise: ``S_i / eps_i`` inside the layer, ``sign(S_i)`` outside.

    Paper eq. 20 (written there as ``sat(S)`` with the layer width ``eps_i``).
    """
    result: FloatArray = np.clip(surface / epsilon, -1.0, 1.0)
    return result


def sliding_mode_acceleration(
    velocity: FloatArray,
    gap_deviation: FloatArray,
    desired_acceleration: FloatArray,
    error_rate: FloatArray,
    surface: FloatArray,
    a0_hat: FloatArray,
    bd0_hat: FloatArray,
    wc0_hat: FloatArray,
    lambda_gain: FloatArray,
    k_gain: FloatArray,
    n_gain: FloatArray,
    epsilon: FloatArray,
) -> FloatArray:
    """The bracket of eq. 19, a per-unit-inertia acceleration demand [m/s^2, rad/s^2].

    ``v = -A0_hat dX - B_d0_hat dD + ddX_d - W_c0_hat - Lambda dE - K S - N sat(S/eps)``.
    The paper folds M-bar into the estimates (``A0 = M^-1 A`` ...): the control is then
    ``U_AS = B_u0_hat^-1 v`` (= ``B_u_hat^-1 M v`` in physical units), see
    :func:`sliding_mode_control`.
    """
    result: FloatArray = (
        desired_acceleration
        - a0_hat @ velocity
        - bd0_hat @ gap_deviation
        - wc0_hat
        - lambda_gain * error_rate
        - k_gain * surface
        - n_gain * boundary_layer_saturation(surface, epsilon)
    )
    return result


def sliding_mode_control(
    acceleration_demand: FloatArray, bu0_hat_diagonal: FloatArray
) -> FloatArray:
    """``U_AS = B_u0_hat^-1 v`` (paper eq. 19) for the diagonal (projected) ``B_u0_hat``."""
    result: FloatArray = acceleration_demand / bu0_hat_diagonal
    return result
