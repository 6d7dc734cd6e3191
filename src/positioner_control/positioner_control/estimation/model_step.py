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
M_STATE, M_SCRATCH, M_COMMAND = range(3)
"""Rows of the step's memory."""
P_POSE, P_INERTIA, P_DELAY = 12, 13, 14
"""Columns of the step's parameters after the 12 of the model's acceleration rows."""
PAR_COLUMNS = 15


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
    mem: FloatArray,
    mat: FloatArray,
    par: FloatArray,
    measured_pose: FloatArray,
    periods: int,
    mode: int,
    out: FloatArray,
) -> None:
    """Predict ``periods`` periods with the held command, then coast, correct with
    ``measured_pose`` or restart at it (``mode``); fill ``out`` (rows ``O_*``).

    ``mem`` (3, n): rows ``M_STATE`` the state ``[X - x0, dX, d, w_{k-1} .. w_{k-delay}]``,
    ``M_SCRATCH`` work space, ``M_COMMAND`` (first 6) the held command. ``mat`` (n, n + 12):
    columns ``[phi | gamma | gain]``. ``par`` (6, 15): columns ``[K0 A0 | x0 | inertia |
    delay]`` (the continuous model's acceleration rows, the operating pose, the inertia, the
    delay in periods in every row).
    """
    state = mem[M_STATE]
    scratch = mem[M_SCRATCH]
    command = mem[M_COMMAND]
    n = state.shape[0]
    delay = int(par[0, P_DELAY])
    for _ in range(periods):
        for i in range(n):
            total = 0.0
            for j in range(n):
                total += mat[i, j] * state[j]
            for j in range(AXES):
                total += mat[i, n + j] * command[j]
            scratch[i] = total
        for i in range(n):
            state[i] = scratch[i]
    for i in range(AXES):
        out[O_INNOVATION, i] = 0.0
    if mode == MODE_RESET:
        for i in range(n):
            state[i] = 0.0
        for i in range(AXES):
            state[i] = measured_pose[i] - par[i, P_POSE]
        for lag in range(delay):
            for i in range(AXES):
                state[(3 + lag) * AXES + i] = command[i]
    elif mode == MODE_CORRECT:
        for i in range(AXES):
            out[O_INNOVATION, i] = measured_pose[i] - par[i, P_POSE] - state[i]
        for i in range(n):
            total = 0.0
            for j in range(AXES):
                total += mat[i, n + AXES + j] * out[O_INNOVATION, j]
            state[i] += total
    oldest = (2 + delay) * AXES
    for i in range(AXES):
        out[O_POSE, i] = state[i] + par[i, P_POSE]
        out[O_VELOCITY, i] = state[AXES + i]
        out[O_DISTURBANCE, i] = par[i, P_INERTIA] * state[2 * AXES + i]
        acting = command[i] if delay == 0 else state[oldest + i]
        total = acting + state[2 * AXES + i]
        for j in range(2 * AXES):
            total += par[i, j] * state[j]
        out[O_ACCELERATION, i] = total
