"""The control law that runs every control period: one compiled kernel (numba).

:func:`control_law_step` does everything :meth:`Controller.step` promises in one call: error
coordinates (eq. 16), sliding surface (eq. 17), the law of eq. 19-20 (ASMC / SMC) or the PID
baseline, allocation ``u = P U`` (eq. 9), the direction-preserving current and power limiting
(eq. 13), the ASMC adaptation of eq. 24 with sigma-modification and the B_u0 projection, the
PID integrator with anti-windup, and the output quantities (wrench, power, estimate norms).
The arithmetic follows the numpy oracle
(:class:`positioner_control.reference.controller_oracle.ControllerOracle`) operation by
operation; only the summation order of the small matrix products may differ (agreement ~1e-15
relative, tested to 1e-12).

It is written in the subset numba compiles (scalar loops over float64 arrays, no objects), so
with numba missing or ``NUMBA_DISABLE_JIT=1`` the same function runs interpreted (slowly).
Shapes come from the arrays: ``axes`` = 6, ``coils`` = len(bias), ``inputs`` = axes + coils + 1
(the regressor ``phi = [dX; dD; 1]`` of the packed ``Theta = [A0_hat | B_d0_hat | W_c0_hat]``).
Constant data travel in a few packed arrays whose rows are named below, passed as one tuple
(:data:`LawConstants`), the estimates as another (:data:`LawEstimates`); the controller
(:mod:`positioner_control.control.controller`) fills them.
"""

from __future__ import annotations

import math

import numpy as np

from positioner_control.control.config import CONTROLLER_KINDS, FloatArray
from positioner_runtime.jit import njit

KIND_ASMC = CONTROLLER_KINDS.index('asmc')
KIND_SMC = CONTROLLER_KINDS.index('smc')
KIND_PID = CONTROLLER_KINDS.index('pid')

# Rows of ``gains`` (rows, 6).
G_LAMBDA, G_K, G_N, G_EPSILON, G_INV_EPSILON = 0, 1, 2, 3, 4
G_KP, G_KI, G_KD, G_INTEGRAL_LIMIT = 5, 6, 7, 8
G_OPERATING_POSE, G_BIAS_CONTROL, G_BU_NOMINAL = 9, 10, 11
G_BU_STEP, G_BU_KEEP, G_BU_LEAK, G_BU_LOW, G_BU_HIGH = 12, 13, 14, 15, 16
GAIN_ROWS = 17
# Planes of ``theta_gains`` (3, 6, inputs): the per-element Euler step of eq. 24.
T_STEP, T_KEEP, T_LEAK = 0, 1, 2
# Planes of ``maps`` (3, coils, 6).
M_GAP_JACOBIAN, M_ALLOCATION, M_WRENCH_T = 0, 1, 2
# Entries of ``scalars``.
S_CURRENT_LIMIT, S_RESISTANCE, S_POWER_LIMIT, S_DT = 0, 1, 2, 3
SCALARS = 4
# Slices of ``out`` (OUT_SIZE,) for 8 coils and 6 axes.
O_CURRENTS, O_VIRTUAL, O_WRENCH, O_ERROR, O_SURFACE = 0, 8, 14, 20, 26
OUT_SIZE = 32
# Return codes.
OK, BIAS_OVER_CURRENT_LIMIT, BIAS_OVER_POWER_LIMIT = 0, 1, 2

LawConstants = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
"""``(gains, theta_gains, maps, bias, scalars)``: the law's constant inputs."""
LawEstimates = tuple[FloatArray, FloatArray, FloatArray]
"""``(theta, bu0, integral)``: the law's state, updated in place."""


@njit
def _limit(
    bias: FloatArray,
    control_currents: FloatArray,
    scalars: FloatArray,
    currents: FloatArray,
    coil_saturated: np.ndarray,
) -> tuple[int, float]:
    """Eq. 13 limiting of ``bias + s control_currents`` into ``currents``; (code, s).

    Same cases as :func:`positioner_control.reference.allocation_oracle.limit_currents`: the
    demand met (s = 1), else the largest common s meeting every coil's current limit, then the
    power limit (root of a quadratic in s).
    """
    limit = scalars[S_CURRENT_LIMIT]
    coils = bias.shape[0]
    met = True
    power = 0.0
    for k in range(coils):
        demand = bias[k] + control_currents[k]
        currents[k] = demand
        power += demand * demand
        if not (demand <= limit and demand >= -limit):
            met = False
    if met and power * scalars[S_RESISTANCE] <= scalars[S_POWER_LIMIT]:
        for k in range(coils):
            coil_saturated[k] = False
        return OK, 1.0
    for k in range(coils):
        if abs(bias[k]) > limit:
            return BIAS_OVER_CURRENT_LIMIT, 0.0
    scale = 1.0
    for k in range(coils):
        coil_saturated[k] = abs(currents[k]) > limit
        b, c = bias[k], control_currents[k]
        if abs(b + c) <= limit:
            continue
        bound = (math.copysign(limit, c) - b) / c
        scale = min(scale, max(0.0, bound))
    budget = scalars[S_POWER_LIMIT] / scalars[S_RESISTANCE]
    qa, qb, qc = 0.0, 0.0, 0.0
    for k in range(coils):
        qa += control_currents[k] * control_currents[k]
        qb += bias[k] * control_currents[k]
        qc += bias[k] * bias[k]
    qb = 2.0 * qb
    qc = qc - budget
    if not qa * scale * scale + qb * scale + qc <= 0.0:
        if qc > 0.0:
            return BIAS_OVER_POWER_LIMIT, 0.0
        root = (-qb + math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
        scale = max(0.0, min(scale, root))
    for k in range(coils):
        currents[k] = min(max(bias[k] + scale * control_currents[k], -limit), limit)
    return OK, scale


limit_step = _limit
"""Eq. 13 limiting of ``bias + s control_currents`` (compiled; see ``_limit``)."""


@njit
def _adapt(
    surface: FloatArray,
    regressor: FloatArray,
    applied: FloatArray,
    gains: FloatArray,
    theta_gains: FloatArray,
    theta: FloatArray,
    bu0: FloatArray,
) -> None:
    """Eq. 24: ``theta <- theta keep + leak + step S phi^T``; B_u0 likewise, then projected."""
    for i in range(theta.shape[0]):
        for j in range(theta.shape[1]):
            theta[i, j] = (theta[i, j] * theta_gains[T_KEEP, i, j] + theta_gains[T_LEAK, i, j]) + (
                surface[i] * regressor[j]
            ) * theta_gains[T_STEP, i, j]
        b = (bu0[i] * gains[G_BU_KEEP, i] + gains[G_BU_LEAK, i]) + (
            gains[G_BU_STEP, i] * surface[i]
        ) * applied[i]
        if b < gains[G_BU_LOW, i]:
            b = gains[G_BU_LOW, i]
        if b > gains[G_BU_HIGH, i]:
            b = gains[G_BU_HIGH, i]
        bu0[i] = b


@njit
def _norms(theta: FloatArray, bu0: FloatArray, axes: int) -> tuple[float, float, float, float]:
    """Frobenius norms of (A0_hat, B_d0_hat, B_u0_hat, W_c0_hat) from the packed storage."""
    na, nbd, nbu, nwc = 0.0, 0.0, 0.0, 0.0
    last = theta.shape[1] - 1
    for i in range(theta.shape[0]):
        for j in range(axes):
            na += theta[i, j] * theta[i, j]
        for j in range(axes, last):
            nbd += theta[i, j] * theta[i, j]
        nwc += theta[i, last] * theta[i, last]
        nbu += bu0[i] * bu0[i]
    return math.sqrt(na), math.sqrt(nbd), math.sqrt(nbu), math.sqrt(nwc)


@njit
def control_law_step(
    kind: int,
    valid: bool,
    frozen: bool,
    applied: bool,
    state: FloatArray,
    setpoint_pose: FloatArray,
    setpoint_velocity: FloatArray,
    setpoint_acceleration: FloatArray,
    constants: LawConstants,
    estimates: LawEstimates,
    out: FloatArray,
    coil_saturated: np.ndarray,
) -> tuple[int, float, bool, float, tuple[float, float, float, float]]:
    """One control period of the law (eq. 16-20, 9, 13, 24); the code that runs each period.

    ASMC (eq. 17-20): ``U = B_u0_hat^-1 (ddX_d - Theta phi - Lambda dE - K S - N sat(S/eps))``;
    SMC the same law on the frozen estimates; PID ``U = B_u0^-1 (ddX_d - Kp E - Ki int E -
    Kd dE)``. Then ``u = P U`` (eq. 9), the common-factor limiting around the bias (eq. 13),
    eq. 24 (ASMC, not limited, not ``frozen``) and the PID integrator (not limited; clamped).
    While the commands are not ``applied`` the output is the bias currents (eq. 12) and
    neither eq. 24 nor the integrator runs: nothing winds up before take-off (bumpless).

    Parameters
    ----------
    kind
        The law: ``KIND_ASMC``, ``KIND_SMC`` or ``KIND_PID`` (index in ``CONTROLLER_KINDS``).
    valid
        False when the pose is unknown. A non-finite entry of ``state`` makes it False too; an
        invalid state is taken as zero (the output is then the bias currents, eq. 12, and
        adaptation and integrator hold).
    frozen
        Adaptation frozen by the user (the ``freeze`` service): eq. 24 holds.
    applied
        False while the stage does not apply the commands (the driver not armed): E and S are
        formed as usual, the output is the bias currents (eq. 12), and the estimates and the
        PID integrator hold.
    state
        (2, 6) = (pose X [m, rad], velocity dX [m/s, rad/s]); zeroed in place when invalid.
    setpoint_pose, setpoint_velocity, setpoint_acceleration
        X_d, dX_d, ddX_d (6,) of eq. 16 and 19.
    constants
        ``(gains, theta_gains, maps, bias, scalars)``, built once per configuration:
        ``gains`` (``GAIN_ROWS``, 6), rows ``G_*`` (Lambda, K, N, eps and 1/eps, PID gains and
        clamp, operating pose, U_bias, nominal B_u0, the B_u0 Euler step and bounds);
        ``theta_gains`` (3, 6, inputs), planes ``T_*`` (step, keep, leak of eq. 24 per element
        of Theta); ``maps`` (3, coils, 6), planes ``M_*`` (gap Jacobian, allocation P, wrench
        of currents transposed); ``bias`` the bias currents ``P U_bias`` (coils,) [A];
        ``scalars`` (``SCALARS``,), entries ``S_*`` (current limit [A], coil resistance
        [ohm], power limit [W], period dt [s]).
    estimates
        ``(theta, bu0, integral)``, the controller's own arrays, updated in place: ``theta``
        the packed ``Theta = [A0_hat | B_d0_hat | W_c0_hat]`` (6, inputs), ``bu0`` the
        B_u0_hat diagonal (6,), ``integral`` the PID integrator (6,).
    out
        Receives (``OUT_SIZE``,), slices ``O_*``: currents, U, wrench, E, S.
    coil_saturated
        Receives the per-coil flags (coils,) bool.

    Returns
    -------
    tuple
        (code, scale s, adapted, coil power [W], estimate norms (A0, B_d0, B_u0, W_c0)). A code
        other than ``OK`` means the bias currents alone break a limit (nothing was changed).
    """
    gains, theta_gains, maps, bias, scalars = constants
    theta, bu0, integral = estimates
    axes = state.shape[1]
    coils = bias.shape[0]
    inputs = theta.shape[1]
    if valid:
        for i in range(axes):
            if not (math.isfinite(state[0, i]) and math.isfinite(state[1, i])):
                valid = False
    if not valid:
        for i in range(axes):
            state[0, i] = 0.0
            state[1, i] = 0.0
    error = out[O_ERROR : O_ERROR + axes]
    surface = out[O_SURFACE : O_SURFACE + axes]
    rate = np.empty(axes)
    delta = np.empty(axes)
    regressor = np.empty(inputs)
    for i in range(axes):
        error[i] = state[0, i] - setpoint_pose[i]
        rate[i] = state[1, i] - setpoint_velocity[i]
        surface[i] = rate[i] + gains[G_LAMBDA, i] * error[i]
        delta[i] = state[0, i] - gains[G_OPERATING_POSE, i]
        regressor[i] = state[1, i]
    for k in range(coils):
        gap = 0.0
        for j in range(axes):
            gap += maps[M_GAP_JACOBIAN, k, j] * delta[j]
        regressor[axes + k] = gap
    regressor[inputs - 1] = 1.0
    control = np.zeros(axes)
    if valid and applied and kind == KIND_PID:
        for i in range(axes):
            demand = (
                setpoint_acceleration[i]
                - gains[G_KP, i] * error[i]
                - gains[G_KI, i] * integral[i]
                - gains[G_KD, i] * rate[i]
            )
            control[i] = demand / gains[G_BU_NOMINAL, i]
    elif valid and applied:
        for i in range(axes):
            model = 0.0
            for j in range(inputs):
                model += theta[i, j] * regressor[j]
            if kind == KIND_ASMC:
                layer = surface[i] * gains[G_INV_EPSILON, i]
            else:
                layer = surface[i] / gains[G_EPSILON, i]
            layer = min(max(layer, -1.0), 1.0)
            demand = (
                setpoint_acceleration[i]
                - model
                - gains[G_LAMBDA, i] * rate[i]
                - gains[G_K, i] * surface[i]
                - gains[G_N, i] * layer
            )
            control[i] = demand / bu0[i]
    control_currents = np.empty(coils)
    for k in range(coils):
        current = 0.0
        for j in range(axes):
            current += maps[M_ALLOCATION, k, j] * control[j]
        control_currents[k] = current
    currents = out[O_CURRENTS : O_CURRENTS + coils]
    code, scale = _limit(bias, control_currents, scalars, currents, coil_saturated)
    if code != OK:
        return code, 0.0, False, 0.0, (0.0, 0.0, 0.0, 0.0)
    limited_control = np.empty(axes)
    for i in range(axes):
        limited_control[i] = scale * control[i]
        out[O_VIRTUAL + i] = gains[G_BIAS_CONTROL, i] + limited_control[i]
    limited = scale < 1.0
    adapted = valid and applied and kind == KIND_ASMC and not limited and not frozen
    if adapted:
        _adapt(surface, regressor, limited_control, gains, theta_gains, theta, bu0)
    if valid and applied and kind == KIND_PID and not limited:
        for i in range(axes):
            value = integral[i] + scalars[S_DT] * error[i]
            limit = gains[G_INTEGRAL_LIMIT, i]
            integral[i] = min(max(value, -limit), limit)
    power = 0.0
    for k in range(coils):
        power += currents[k] * currents[k]
    for i in range(axes):
        wrench = 0.0
        for k in range(coils):
            wrench += maps[M_WRENCH_T, k, i] * currents[k]
        out[O_WRENCH + i] = wrench
    return OK, scale, adapted, power * scalars[S_RESISTANCE], _norms(theta, bu0, axes)
