"""The compiled per-sample step of the input-aware filter (``estimation.model_filter``).

:class:`~positioner_control.estimation.model_filter.ModelFilter` is the same filter in numpy
(readable, the tests' oracle); :class:`~positioner_control.estimation.ModelPoseEstimator`
runs these kernels so that a sample costs one call (numba, on-disk cache; plain Python when
numba is missing, same results).
"""

from __future__ import annotations

from positioner_control.estimation.sensor_model import FloatArray
from positioner_runtime.jit import njit

AXES = 6
MODE_COAST, MODE_CORRECT, MODE_RESET = 0, 1, 2
"""What :func:`model_filter_step` does after the prediction."""
O_POSE, O_VELOCITY, O_ACCELERATION, O_INNOVATION, O_DISTURBANCE = range(5)
OUT_ROWS = 5
"""Rows of the step's output (6 columns each)."""


@njit
def command_of_currents(
    wrench_scaled: FloatArray, gravity: FloatArray, currents: FloatArray, command: FloatArray
) -> bool:
    """``command = M^-1 W currents - M^-1 G``; False (command unchanged) if a current is not
    finite."""
    coils = currents.shape[0]
    for j in range(coils):
        if not abs(currents[j]) < 1e300:
            return False
    for i in range(AXES):
        total = -gravity[i]
        for j in range(coils):
            total += wrench_scaled[i, j] * currents[j]
        command[i] = total
    return True


@njit
def model_filter_step(
    state: FloatArray,
    scratch: FloatArray,
    command: FloatArray,
    phi: FloatArray,
    gamma: FloatArray,
    gain: FloatArray,
    dynamics: FloatArray,
    operating_pose: FloatArray,
    inertia: FloatArray,
    measured_pose: FloatArray,
    periods: int,
    mode: int,
    delay: int,
    out: FloatArray,
) -> None:
    """Predict ``periods`` periods with the held ``command``, then coast, correct with
    ``measured_pose`` or restart at it (``mode``); fill ``out`` (rows ``O_*``).

    ``state`` (n,) is ``[X - x0, dX, d, w_{k-1} .. w_{k-delay}]``, ``scratch`` (n,) work space,
    ``dynamics`` (6, 12) the continuous model's acceleration rows ``[K0, A0]``.
    """
    n = state.shape[0]
    for _ in range(periods):
        for i in range(n):
            total = 0.0
            for j in range(n):
                total += phi[i, j] * state[j]
            for j in range(AXES):
                total += gamma[i, j] * command[j]
            scratch[i] = total
        for i in range(n):
            state[i] = scratch[i]
    for i in range(AXES):
        out[O_INNOVATION, i] = 0.0
    if mode == MODE_RESET:
        for i in range(n):
            state[i] = 0.0
        for i in range(AXES):
            state[i] = measured_pose[i] - operating_pose[i]
        for lag in range(delay):
            for i in range(AXES):
                state[(3 + lag) * AXES + i] = command[i]
    elif mode == MODE_CORRECT:
        for i in range(AXES):
            out[O_INNOVATION, i] = measured_pose[i] - operating_pose[i] - state[i]
        for i in range(n):
            total = 0.0
            for j in range(AXES):
                total += gain[i, j] * out[O_INNOVATION, j]
            state[i] += total
    oldest = (2 + delay) * AXES
    for i in range(AXES):
        out[O_POSE, i] = state[i] + operating_pose[i]
        out[O_VELOCITY, i] = state[AXES + i]
        out[O_DISTURBANCE, i] = inertia[i] * state[2 * AXES + i]
        acting = command[i] if delay == 0 else state[oldest + i]
        total = acting + state[2 * AXES + i]
        for j in range(2 * AXES):
            total += dynamics[i, j] * state[j]
        out[O_ACCELERATION, i] = total
