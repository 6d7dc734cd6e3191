"""The allocation (paper eq. 9, 13) over the coils in use, and its errors.

The allocation and limiting that run every control period are compiled into
:func:`~positioner_control.control.control_law.control_law_step`; their numpy oracle is
:mod:`positioner_control.reference.allocation_oracle`. Both raise the error built here.

With coils excluded (open or shorted, or switched off on purpose) eq. 9 is solved again once,
over the remaining columns of eq. 6: :func:`reduced_allocation` gives the new ``P`` (its rows
of excluded coils zero) and the control law runs on it unchanged, so a step costs the same.
The bias moves with it onto fewer coils, and with it the force noise that scales with a coil's
force: :func:`bandwidth_scale` gives the per-axis factor on the sliding-mode gains that follows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from positioner_control.control.config import FloatArray
from positioner_control.errors import AllocationError, CoilFailureError
from positioner_description import COIL_NAMES, unactuated_axes

BoolArray = np.ndarray


def allocation_error(
    power: bool, bias_currents: FloatArray, current_limit_a: float, power_limit_w: float
) -> AllocationError:
    """The error of bias currents that break the power limit (``power``) or a current limit."""
    if power:
        return AllocationError(f'the bias currents alone exceed the power limit {power_limit_w} W')
    return AllocationError(f'bias currents {bias_currents} exceed the limit {current_limit_a} A')


def coil_mask(excluded: Sequence[int], coils: int = len(COIL_NAMES)) -> BoolArray:
    """The per-coil exclusion flags (coils,) of the coil indices ``excluded`` (coil order)."""
    mask = np.zeros(coils, dtype=np.bool_)
    for index in excluded:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise CoilFailureError(f'coil index {index!r}: must be an integer 0..{coils - 1}')
        if not 0 <= int(index) < coils:
            raise CoilFailureError(f'coil index {index}: must lie in 0..{coils - 1}')
        mask[int(index)] = True
    return mask


def parse_coils(text: str) -> BoolArray:
    """The per-coil flags of a list of coil names, e.g. ``'y1'`` or ``'y1, z3'`` ('' = none).

    Names (``COIL_NAMES``) or indices 0..7 (coil order), separated by commas or spaces.
    """
    mask = np.zeros(len(COIL_NAMES), dtype=np.bool_)
    for item in text.replace(',', ' ').split():
        name = item.strip().lower()
        if name in COIL_NAMES:
            mask[COIL_NAMES.index(name)] = True
        elif name.isdigit() and int(name) < len(COIL_NAMES):
            mask[int(name)] = True
        else:
            raise CoilFailureError(
                f'unknown coil {item!r}: give names of {", ".join(COIL_NAMES)} (or 0..7)'
            )
    return mask


def excluded_names(mask: BoolArray) -> str:
    """The names of the excluded coils, e.g. ``'y1, z3'`` (``'none'`` for none)."""
    names = [COIL_NAMES[k] for k in np.flatnonzero(mask)]
    return ', '.join(names) if names else 'none'


def reduced_allocation(
    wrench_of_currents: FloatArray, input_matrix: FloatArray, excluded: BoolArray
) -> FloatArray:
    """``P`` of eq. 9 over the coils not ``excluded``: the same ``B_u``, minimum coil power.

    Solves ``W_r P_r = B_u`` (eq. 6 without the excluded columns, eq. 10's ``B_u = W P``) in
    the least-norm sense, ``P_r = pinv(W_r) B_u``: for every virtual control ``U`` the currents
    ``P_r U`` are the smallest (least power) that give the wrench ``B_u U`` the full set gives,
    so ``U`` keeps its meaning (bias ``U_bias``, estimates, gains).

    Parameters
    ----------
    wrench_of_currents
        ``W = T diag(k_u)`` (6, coils) [N/A, N m/A]: the wrench of unit coil currents (eq. 6).
    input_matrix
        ``B_u`` (6, 6) of eq. 10 [N/A, N m/A].
    excluded
        Per coil (coils,) bool: the coils that carry no current.

    Returns
    -------
    FloatArray
        ``P`` (coils, 6) [1]; the rows of excluded coils are zero.

    Raises
    ------
    CoilFailureError
        When the remaining coils cannot produce every wrench direction (a DOF lost), naming
        the excluded coils and the directions left without actuation.
    """
    live = np.flatnonzero(~np.asarray(excluded, dtype=np.bool_))
    axes = unactuated_axes(wrench_of_currents, excluded)
    if axes:
        raise CoilFailureError(
            f'coils {excluded_names(np.asarray(excluded))} excluded: the other '
            f'{live.size} cannot actuate {", ".join(axes)} (a DOF uncontrollable)'
        )
    columns = wrench_of_currents[:, live]
    allocation = np.zeros((wrench_of_currents.shape[1], input_matrix.shape[1]))
    allocation[live] = np.linalg.pinv(columns) @ input_matrix
    return allocation


TILT_AXES = (3, 4)
"""psi, phi: the axes whose gains follow their bias torque's ripple (:func:`bandwidth_scale`)."""


def bandwidth_scale(
    wrench_of_currents: FloatArray, bias_currents: FloatArray, reference_bias: FloatArray
) -> FloatArray:
    """Per-axis factor (6,) on Lambda and K (eq. 17, 19) for the bias ``bias_currents``.

    Force noise that scales with a coil's force (force-constant ripple, a factor ``1 + r`` on
    ``k_u i``, eq. 5) drives axis ``a`` with the RMS wrench ``||W[a] * i_bias||`` (eq. 6) about
    the bias. A loop of bandwidth ``w`` has ``S_d / w^3`` of error from a white wrench noise of
    PSD ``S_d`` and ``S_n w`` from the sensor noise, least at ``w ~ S_d^(1/4)``: on the tilt
    axes (``TILT_AXES``), whose error that ripple dominates, the bandwidth follows the square
    root of the ratio of those RMS wrenches to the ``reference_bias``'s (the eight coils').
    z1 open: z3 and z4 carry twice the bias, psi's ripple torque doubles, psi's gains scale by
    ``sqrt(2)``. An axis whose bias wrench fell keeps its gains (1): its sensor noise is the
    same. x, y, theta carry no bias; in z the sensor noise dominates the error, so a higher
    bandwidth there costs more than it gains (docs/control.md): 1 on those.

    Parameters
    ----------
    wrench_of_currents
        ``W = T diag(k_u)`` (6, coils) [N/A, N m/A] (eq. 6).
    bias_currents, reference_bias
        The bias currents (coils,) [A] in use and those the gains were set for (eq. 12).

    Returns
    -------
    FloatArray
        (6,) >= 1 [1].
    """
    rows = wrench_of_currents[list(TILT_AXES)]
    now = np.sqrt(np.sum((rows * bias_currents) ** 2, axis=1))
    then = np.sqrt(np.sum((rows * reference_bias) ** 2, axis=1))
    ratio = np.divide(now, then, out=np.ones_like(now), where=then > 0.0)
    result: FloatArray = np.ones(wrench_of_currents.shape[0])
    result[list(TILT_AXES)] = np.sqrt(np.maximum(ratio, 1.0))
    return result
