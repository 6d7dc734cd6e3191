"""Compiled sensor-model kernels: forward model, analytic Jacobian, 6x6 inverse (numba).

The same model as :mod:`positioner_control.estimation.sensor_model` (the pure-numpy reference,
itself checked against ``positioner_description.sensor_readings``), written in the subset of
Python that numba compiles (scalar loops over float64 arrays, no objects, no allocation in the
per-sample path), so it also runs -- slowly -- interpreted when numba is missing or
``NUMBA_DISABLE_JIT=1``. Sensor ``k`` reads (paper sec. 2, ray-plane intersection)

    ``d = ((p - s) . R n + q . n) / (m . R n)``,   ``R = Rz(theta) Ry(phi) Rx(psi)``,

and, with ``w = R n``, ``R_k = dR/d(angle k)``:

    ``dd/dp = w / (m . w)``,   ``dd/d(angle k) = ((p - s) . R_k n - d m . R_k n) / (m . w)``.

The geometry is one float64 table ``geo`` (6, ``GEO_COLS``) built by :func:`geometry_table`
from the stage description: mount ``s``, beam ``m``, target normal ``n`` (body) and the
constant ``q . n`` per sensor.
"""

from __future__ import annotations

import math

import numpy as np

from positioner_control.estimation.sensor_model import FloatArray
from positioner_description import Stage
from positioner_description.jit import njit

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
