"""The pose update that runs for every sensor sample: the estimator's compiled kernels (numba).

Everything compiled lives in this ONE file on purpose: numba's on-disk cache is invalidated
when the cached function's own source file changes, not when a kernel (or a constant) it uses
from another file does; module constants are frozen into the compiled code.

Sensor model (the same as the pure-numpy :mod:`positioner_control.estimation.sensor_model`,
itself checked against ``positioner_description.sensor_readings``): sensor ``k`` reads

    ``d = ((p - s) . R n + q . n) / (m . R n)``,   ``R = Rz(theta) Ry(phi) Rx(psi)``,

and, with ``w = R n``, ``R_k = dR/d(angle k)``:

    ``dd/dp = w / (m . w)``,   ``dd/d(angle k) = ((p - s) . R_k n - d m . R_k n) / (m . w)``.

The geometry is one float64 table ``geo`` (6, ``GEO_COLS``) built by :func:`geometry_table`
from the stage description: mount ``s``, beam ``m``, target normal ``n`` (body) and the
constant ``q . n`` per sensor.

:func:`pose_update_step` is step 1-5 of :mod:`positioner_control.estimation.estimator`
(status checks, prediction, innovation gate, Gauss-Newton chord iteration on the exact sensor
model with the analytic Jacobian, travel check, steady-state Kalman correction or coasting,
validity) in one call, so a sample costs one dispatch from Python. It is the same algorithm,
step for step, as the numpy oracle
:class:`~positioner_control.reference.estimator_oracle.PoseEstimatorOracle` (the tests hold the
two to 1e-12 m / rad). Written in numba's subset (scalar loops, float64 arrays); interpreted
when numba is missing or ``NUMBA_DISABLE_JIT=1``.

Arrays (row layouts below, width 6 = one column per DOF or sensor):

* ``mem`` (``MEM_ROWS``, 6): the mutable state -- filter state (position, velocity,
  acceleration rows, paper goal 2), cached Jacobian and inverse, linearisation pose, last
  accepted fit, warm-start pose, flags, scratch rows.
* ``par`` (``PAR_ROWS`` + 3 per gain, 6): constants -- Kalman gains, travel centre and reach,
  relinearise thresholds, scalar settings, the nominal period, then one gain (3 rows) per whole
  number of periods between corrections, 1, 2, ... (``estimation.kalman``: skipped samples).
* ``geo``: the sensor geometry table (above).
* ``out`` (``OUT_ROWS``, 6): pose, velocity, acceleration, measured pose, residual;
  ``codes`` (6,) uint8: the effective sensor status; the return value packs iterations,
  accepted and valid.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_control.estimation.sensor_model import FloatArray
from positioner_description import SensorStatus, Stage
from positioner_runtime.jit import njit

UInt8Array = npt.NDArray[np.uint8]
CodeArray = npt.NDArray[np.integer[Any]]

OK = int(SensorStatus.OK)
OUT_OF_RANGE = int(SensorStatus.OUT_OF_RANGE)
FAULT = int(SensorStatus.FAULT)
TIME_RESOLUTION_S = 1e-9
"""Stamps are nanoseconds: time differences are compared to this precision."""
REFRESH_RATIO = 0.1
"""Refresh the Jacobian when one chord step shrinks the residual by less than this factor."""

G_MOUNT, G_BEAM, G_NORMAL, G_OFFSET = 0, 3, 6, 9
GEO_COLS = 10


def geometry_table(stage: Stage) -> FloatArray:
    """The sensors' geometry as the kernels' table ``geo`` (one row per sensor)."""
    arrays = stage.sensor_arrays
    normal = np.asarray(arrays.target_normal_body, dtype=np.float64)
    target = np.asarray(arrays.target_point_body_m, dtype=np.float64)
    table = np.empty((len(stage.sensors), GEO_COLS))
    table[:, G_MOUNT : G_MOUNT + 3] = arrays.mount_m
    table[:, G_BEAM : G_BEAM + 3] = arrays.beam_dir
    table[:, G_NORMAL : G_NORMAL + 3] = normal
    table[:, G_OFFSET] = (target * normal).sum(axis=1)
    return table


@njit
def rotations(angles: FloatArray, rot: FloatArray) -> None:
    """Fill ``rot`` (4, 3, 3) with ``R`` and ``dR/dpsi``, ``dR/dphi``, ``dR/dtheta``.

    ``angles`` = (psi, phi, theta); ``R = Rz(theta) Ry(phi) Rx(psi)`` (body to stator).
    """
    cx, sx = math.cos(angles[0]), math.sin(angles[0])
    cy, sy = math.cos(angles[1]), math.sin(angles[1])
    cz, sz = math.cos(angles[2]), math.sin(angles[2])
    rot[0, 0, 0] = cz * cy
    rot[0, 0, 1] = cz * sy * sx - sz * cx
    rot[0, 0, 2] = cz * sy * cx + sz * sx
    rot[0, 1, 0] = sz * cy
    rot[0, 1, 1] = sz * sy * sx + cz * cx
    rot[0, 1, 2] = sz * sy * cx - cz * sx
    rot[0, 2, 0] = -sy
    rot[0, 2, 1] = cy * sx
    rot[0, 2, 2] = cy * cx
    # d/dpsi: only the second and third columns depend on psi
    rot[1, 0, 0] = 0.0
    rot[1, 0, 1] = cz * sy * cx + sz * sx
    rot[1, 0, 2] = -cz * sy * sx + sz * cx
    rot[1, 1, 0] = 0.0
    rot[1, 1, 1] = sz * sy * cx - cz * sx
    rot[1, 1, 2] = -sz * sy * sx - cz * cx
    rot[1, 2, 0] = 0.0
    rot[1, 2, 1] = cy * cx
    rot[1, 2, 2] = -cy * sx
    # d/dphi
    rot[2, 0, 0] = -cz * sy
    rot[2, 0, 1] = cz * cy * sx
    rot[2, 0, 2] = cz * cy * cx
    rot[2, 1, 0] = -sz * sy
    rot[2, 1, 1] = sz * cy * sx
    rot[2, 1, 2] = sz * cy * cx
    rot[2, 2, 0] = -cy
    rot[2, 2, 1] = -sy * sx
    rot[2, 2, 2] = -sy * cx
    # d/dtheta: the first two rows are (-row 1, row 0) of R, the last row is 0
    for c in range(3):
        rot[3, 0, c] = -rot[0, 1, c]
        rot[3, 1, c] = rot[0, 0, c]
        rot[3, 2, c] = 0.0


@njit
def readings(pose: FloatArray, geo: FloatArray, rot: FloatArray, out: FloatArray) -> None:
    """Noise-free distances [m] at ``pose`` into ``out`` (6,); ``rot`` is (4, 3, 3) scratch."""
    rotations(pose[3:], rot)
    for k in range(geo.shape[0]):
        numerator = geo[k, G_OFFSET]
        denominator = 0.0
        for r in range(3):
            w = (
                rot[0, r, 0] * geo[k, G_NORMAL]
                + rot[0, r, 1] * geo[k, G_NORMAL + 1]
                + rot[0, r, 2] * geo[k, G_NORMAL + 2]
            )
            numerator += (pose[r] - geo[k, G_MOUNT + r]) * w
            denominator += geo[k, G_BEAM + r] * w
        out[k] = numerator / denominator


@njit
def readings_and_jacobian(
    pose: FloatArray, geo: FloatArray, rot: FloatArray, out: FloatArray, jacobian: FloatArray
) -> None:
    """Distances into ``out`` (6,) and ``d(distances)/d(pose)`` into ``jacobian`` (6, 6)."""
    rotations(pose[3:], rot)
    for k in range(geo.shape[0]):
        numerators = np.zeros(4)
        denominators = np.zeros(4)
        for j in range(4):
            for r in range(3):
                w = (
                    rot[j, r, 0] * geo[k, G_NORMAL]
                    + rot[j, r, 1] * geo[k, G_NORMAL + 1]
                    + rot[j, r, 2] * geo[k, G_NORMAL + 2]
                )
                numerators[j] += (pose[r] - geo[k, G_MOUNT + r]) * w
                denominators[j] += geo[k, G_BEAM + r] * w
                if j == 0:
                    jacobian[k, r] = w
        along_beam = denominators[0]
        distance = (numerators[0] + geo[k, G_OFFSET]) / along_beam
        out[k] = distance
        for r in range(3):
            jacobian[k, r] /= along_beam
        for j in range(1, 4):
            jacobian[k, 2 + j] = (numerators[j] - distance * denominators[j]) / along_beam


@njit
def invert(matrix: FloatArray, inverse: FloatArray) -> None:
    """``inverse`` = ``matrix^-1`` (n x n, Gauss-Jordan with partial pivoting).

    Raises ZeroDivisionError (compiled and interpreted alike) when ``matrix`` is singular.
    """
    n = matrix.shape[0]
    work = np.zeros((n, 2 * n))
    for i in range(n):
        for j in range(n):
            work[i, j] = matrix[i, j]
        work[i, n + i] = 1.0
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(work[row, col]) > abs(work[pivot, col]):
                pivot = row
        if pivot != col:
            for j in range(2 * n):
                work[col, j], work[pivot, j] = work[pivot, j], work[col, j]
        scale = 1.0 / float(work[col, col])
        for j in range(2 * n):
            work[col, j] *= scale
        for row in range(n):
            factor = work[row, col]
            if row != col and factor != 0.0:
                for j in range(2 * n):
                    work[row, j] -= factor * work[col, j]
    for i in range(n):
        for j in range(n):
            inverse[i, j] = work[i, n + j]


# rows of ``mem``
M_FILTER = 0  # 3 rows: position, velocity, acceleration
M_JACOBIAN = 3  # 6 rows
M_INVERSE = 9  # 6 rows
M_LINEARIZATION = 15
M_FIT_POSE, M_FIT_READINGS, M_WARM = 16, 17, 18
M_FLAGS = 19  # F_* below
M_DISTANCE, M_START, M_POSE, M_READINGS, M_RESIDUAL, M_INNOVATION = 20, 21, 22, 23, 24, 25
M_ROT = 26  # 6 rows = (4, 3, 3) rotation scratch
M_SCRATCH = 32  # the readings of a Jacobian evaluation (not used: only the Jacobian is)
MEM_ROWS = 33
F_INITIALIZED, F_LAST_TIME, F_LAST_ACCEPT, F_HAS_FIT = 0, 1, 2, 3  # times NaN = none yet
# rows of ``par``
P_GAIN, P_CENTRE, P_REACH, P_RELINEARIZE, P_SCALARS, P_PERIOD = 0, 3, 4, 5, 6, 7
P_GAINS = 8  # 3 rows per gain: gain for n periods at P_GAINS + 3 (n - 1); P_GAIN = n = 1
PAR_ROWS = 8  # without the gains
S_GATE, S_INVALID_AFTER, S_TOLERANCE, S_MAX_ITERATIONS, S_RANGE_LOW, S_RANGE_HIGH = range(6)
S_DT = 0  # column of the P_PERIOD row: nominal sample period [s]
# rows of ``out`` (``OUT_ROWS``, 6); the last row holds the residual in column 0
O_POSE, O_VELOCITY, O_ACCELERATION, O_MEASURED, O_RESIDUAL = 0, 1, 2, 3, 4
OUT_ROWS = 5
# ``pose_update_step``'s return value: ACCEPTED_BIT | VALID_BIT | iterations << ITERATIONS_SHIFT
ACCEPTED_BIT, VALID_BIT, ITERATIONS_SHIFT = 1, 2, 2


@njit
def relinearize(pose: FloatArray, mem: FloatArray, geo: FloatArray) -> None:
    """Cache the analytic Jacobian at ``pose`` and its inverse."""
    rot = mem[M_ROT : M_ROT + 6].reshape((4, 3, 3))
    jacobian = mem[M_JACOBIAN : M_JACOBIAN + 6]
    readings_and_jacobian(pose, geo, rot, mem[M_SCRATCH], jacobian)
    invert(jacobian, mem[M_INVERSE : M_INVERSE + 6])
    for j in range(6):
        mem[M_LINEARIZATION, j] = pose[j]


@njit
def _forward(pose: FloatArray, mem: FloatArray, geo: FloatArray, out: FloatArray) -> None:
    readings(pose, geo, mem[M_ROT : M_ROT + 6].reshape((4, 3, 3)), out)


@njit
def _chord_step(mem: FloatArray, pose: FloatArray, residual: FloatArray) -> None:
    """``pose += J^-1 residual`` with the cached inverse Jacobian."""
    for i in range(6):
        step = 0.0
        for j in range(6):
            step += mem[M_INVERSE + i, j] * residual[j]
        pose[i] += step


@njit
def _worst(values: FloatArray) -> float:
    """``max |values|``, NaN if any is NaN (as numpy's max)."""
    worst = 0.0
    for v in values:
        a = abs(v)
        if a > worst or a != a:
            worst = a
            if a != a:
                break
    return worst


@njit
def _rms(values: FloatArray, count: int) -> float:
    total = 0.0
    for i in range(count):
        total += values[i] * values[i]
    return math.sqrt(total / count)


@njit
def _residual(mem: FloatArray) -> float:
    """residual = distance - readings (scratch rows); returns its worst magnitude."""
    for i in range(6):
        mem[M_RESIDUAL, i] = mem[M_DISTANCE, i] - mem[M_READINGS, i]
    return _worst(mem[M_RESIDUAL])


@njit
def _iterate(
    mem: FloatArray, par: FloatArray, geo: FloatArray, iterations: int
) -> tuple[bool, int, float]:
    """Gauss-Newton (chord) from ``M_POSE`` with ``M_READINGS`` = forward(pose).

    Returns (converged, iterations, RMS residual); the fit is left in ``M_POSE`` /
    ``M_READINGS`` (solver.py: final unevaluated step, readings = distance when converged).
    """
    pose, residual = mem[M_POSE], mem[M_RESIDUAL]
    tolerance = par[P_SCALARS, S_TOLERANCE]
    max_iterations = int(par[P_SCALARS, S_MAX_ITERATIONS])
    worst = _residual(mem)
    while worst > tolerance and iterations < max_iterations:
        _chord_step(mem, pose, residual)
        iterations += 1
        _forward(pose, mem, geo, mem[M_READINGS])
        previous = worst
        worst = _residual(mem)
        if worst > REFRESH_RATIO * previous:
            relinearize(pose, mem, geo)
    residual_rms = _rms(residual, 6)
    converged = worst <= tolerance
    if converged and worst > 0.0:
        _chord_step(mem, pose, residual)
        for i in range(6):
            mem[M_READINGS, i] = mem[M_DISTANCE, i]
    return converged, iterations, residual_rms


@njit
def _gated(mem: FloatArray, gate: float, codes: UInt8Array) -> bool:
    """Mark sensors whose innovation jumps past the gate as FAULT; True if any did."""
    innovation = mem[M_INNOVATION]
    if _worst(innovation) <= gate:
        return False
    for i in range(6):
        if abs(innovation[i]) > gate:
            codes[i] = FAULT
    return True


@njit
def _fit(
    mem: FloatArray, par: FloatArray, geo: FloatArray, stale: bool, codes: UInt8Array
) -> tuple[bool, int, float]:
    """Gate, solve and check one all-OK sample: (accepted, iterations, residual)."""
    start, pose, innovation = mem[M_START], mem[M_POSE], mem[M_INNOVATION]
    distance = mem[M_DISTANCE]
    gate = par[P_SCALARS, S_GATE]
    if stale or mem[M_FLAGS, F_HAS_FIT] == 0.0:
        for j in range(6):
            start[j] = pose[j] = mem[M_WARM, j]
        _forward(start, mem, geo, mem[M_READINGS])
        for i in range(6):
            innovation[i] = distance[i] - mem[M_READINGS, i]
        if not stale and _gated(mem, gate, codes):
            return False, 0, _rms(innovation, 6)
        iterations = 0
    else:
        for j in range(6):
            start[j] = mem[M_FILTER, j]
        for i in range(6):  # prediction linearised about the last fit (cached Jacobian)
            predicted = 0.0
            for j in range(6):
                predicted += mem[M_JACOBIAN + i, j] * (start[j] - mem[M_FIT_POSE, j])
            innovation[i] = distance[i] - (mem[M_FIT_READINGS, i] + predicted)
        if _gated(mem, gate, codes):
            return False, 0, _rms(innovation, 6)
        for j in range(6):  # one chord step from the last fit
            pose[j] = mem[M_FIT_POSE, j]
            mem[M_RESIDUAL, j] = distance[j] - mem[M_FIT_READINGS, j]
        _chord_step(mem, pose, mem[M_RESIDUAL])
        _forward(pose, mem, geo, mem[M_READINGS])
        iterations = 1
    converged, iterations, residual_rms = _iterate(mem, par, geo, iterations)
    inside = True
    for j in range(6):
        if not abs(pose[j] - par[P_CENTRE, j]) <= par[P_REACH, j]:
            inside = False
    if not (converged and inside):
        return False, 0, _rms(innovation, 6)
    return True, iterations, residual_rms


@njit
def _stale(mem: FloatArray, par: FloatArray, time_s: float) -> bool:
    last_accept: float = mem[M_FLAGS, F_LAST_ACCEPT]
    if mem[M_FLAGS, F_INITIALIZED] == 0.0 or math.isnan(last_accept):
        return True
    limit_s: float = par[P_SCALARS, S_INVALID_AFTER] + TIME_RESOLUTION_S
    return time_s - last_accept > limit_s


@njit
def _predict(mem: FloatArray, dt_s: float) -> None:
    """Constant-acceleration prediction over ``dt_s`` (kalman.PoseFilter.predict)."""
    if dt_s > 0.0:
        half_dt2 = 0.5 * dt_s * dt_s
        for j in range(6):
            p, v, a = mem[M_FILTER, j], mem[M_FILTER + 1, j], mem[M_FILTER + 2, j]
            mem[M_FILTER, j] = p + dt_s * v + half_dt2 * a
            mem[M_FILTER + 1, j] = v + dt_s * a


@njit
def _gain_row(par: FloatArray, elapsed_s: float) -> int:
    """First ``par`` row of the gain for ``elapsed_s`` since the last correction
    (``kalman.periods_between``: whole periods, rounded, within the table)."""
    periods: int = (par.shape[0] - P_GAINS) // 3
    if periods < 1:
        return P_GAIN
    dt_s: float = par[P_PERIOD, S_DT]
    n = int(elapsed_s / dt_s + 0.5) if elapsed_s > 0.0 else 1
    n = min(max(n, 1), periods)
    return P_GAINS + 3 * (n - 1)


@njit
def _accept(mem: FloatArray, par: FloatArray, geo: FloatArray, stale: bool, time_s: float) -> None:
    """Reset (stale) or Kalman-correct with the fit in ``M_POSE`` (the gain for the time since
    the previous correction); remember the fit."""
    pose = mem[M_POSE]
    row = P_GAIN if stale else _gain_row(par, time_s - mem[M_FLAGS, F_LAST_ACCEPT])
    for j in range(6):
        if stale:
            mem[M_FILTER, j] = pose[j]
            mem[M_FILTER + 1, j] = mem[M_FILTER + 2, j] = 0.0
        else:
            error = pose[j] - mem[M_FILTER, j]
            for i in range(3):
                mem[M_FILTER + i, j] += par[row + i, j] * error
    moved = False
    for j in range(6):
        if abs(pose[j] - mem[M_LINEARIZATION, j]) > par[P_RELINEARIZE, j]:
            moved = True
    if moved:
        relinearize(pose, mem, geo)
    for j in range(6):
        mem[M_FIT_POSE, j] = mem[M_WARM, j] = pose[j]
        mem[M_FIT_READINGS, j] = mem[M_READINGS, j]
    flags = mem[M_FLAGS]
    flags[F_INITIALIZED] = flags[F_HAS_FIT] = 1.0
    flags[F_LAST_ACCEPT] = time_s


@njit
def _innovation_of_usable(mem: FloatArray, geo: FloatArray, codes: UInt8Array) -> float:
    """RMS of readings - forward(predicted pose) over the status-OK sensors (0 if none)."""
    _forward(mem[M_FILTER], mem, geo, mem[M_READINGS])
    total = 0.0
    count = 0
    for i in range(6):
        if codes[i] == OK:
            e = mem[M_DISTANCE, i] - mem[M_READINGS, i]
            total += e * e
            count += 1
    return math.sqrt(total / count) if count else 0.0


@njit
def pose_update_step(
    distance: FloatArray,
    status: CodeArray,
    time_s: float,
    mem: FloatArray,
    par: FloatArray,
    geo: FloatArray,
    out: FloatArray,
    codes: UInt8Array,
) -> int:
    """One sensor sample through estimator.py steps 1-5: status, predict, fit, correct, validity.

    Parameters
    ----------
    distance
        Readings of s1..s6 (6,) [m]; may be NaN where flagged.
    status
        ``SensorStatus`` integer code per sensor (6,); unknown codes count as FAULT.
    time_s
        Sample time [s], finite.
    mem
        The mutable state (``MEM_ROWS``, 6), rows ``M_*``: filter state, Jacobian and inverse,
        linearisation pose, last fit, warm start, flags, scratch; updated in place.
    par
        The constants (``PAR_ROWS`` + 3 per gain, 6), rows ``P_*``: Kalman gains, travel centre
        and reach, relinearise thresholds, scalar settings ``S_*``, nominal period.
    geo
        The sensor geometry (6, ``GEO_COLS``) of :func:`geometry_table`.
    out
        Receives (``OUT_ROWS``, 6), rows ``O_*``: pose, velocity, acceleration, measured pose,
        residual [m] (column 0).
    codes
        Receives the effective sensor status (6,) uint8.

    Returns
    -------
    int
        ``ACCEPTED_BIT | VALID_BIT | iterations << ITERATIONS_SHIFT``.
    """
    low, high = par[P_SCALARS, S_RANGE_LOW], par[P_SCALARS, S_RANGE_HIGH]
    flagged = False
    for i in range(6):  # 1. effective status
        d = distance[i]
        mem[M_DISTANCE, i] = d
        code = int(status[i])
        if code < OK or code > FAULT:
            code = FAULT
        elif code == OK and not math.isfinite(d):
            code = FAULT
        elif code == OK and not (d > low and d < high):
            code = OUT_OF_RANGE
        codes[i] = code
        flagged = flagged or code != OK
    flags = mem[M_FLAGS]
    if not math.isnan(flags[F_LAST_TIME]):  # 2. predict to the sample time
        _predict(mem, time_s - flags[F_LAST_TIME])
    if flags[F_INITIALIZED] != 0.0 and math.isnan(flags[F_LAST_ACCEPT]):
        flags[F_LAST_ACCEPT] = time_s
    flags[F_LAST_TIME] = time_s
    stale = _stale(mem, par, time_s)
    accepted, iterations = False, 0
    if not flagged:  # 3. gate and solve
        accepted, iterations, residual = _fit(mem, par, geo, stale, codes)
    else:
        for j in range(6):
            mem[M_START, j] = mem[M_FILTER, j]
        residual = _innovation_of_usable(mem, geo, codes)
    if accepted:  # 4. correct or coast
        _accept(mem, par, geo, stale, time_s)
    else:
        for j in range(6):
            mem[M_FILTER + 2, j] = 0.0
    valid = flags[F_INITIALIZED] != 0.0 and not _stale(mem, par, time_s)  # 5.
    for j in range(6):
        for i in range(3):
            out[O_POSE + i, j] = mem[M_FILTER + i, j]
        out[O_MEASURED, j] = mem[M_POSE, j] if accepted else mem[M_START, j]
        out[O_RESIDUAL, j] = 0.0
    if math.isfinite(residual):
        out[O_RESIDUAL, 0] = residual
    result = iterations << ITERATIONS_SHIFT
    if accepted:
        result += ACCEPTED_BIT
    if valid and not (accepted and stale):
        result += VALID_BIT
    return result
