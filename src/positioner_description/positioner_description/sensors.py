"""Exact sensor forward model: platen pose to the six optical distance readings.

Each sensor casts a beam from a stator mount ``s`` along ``m``; the reading is the distance to
the platen's flat target (point ``q``, normal ``n`` in the body frame):
``d = ((p + R q - s) . R n) / (m . R n)`` -- a ray-plane intersection, exact for any rotation.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_description.kinematics import rotation_matrix
from positioner_description.stage import FloatArray, Stage


def sensor_readings(stage: Stage, pose: npt.ArrayLike) -> FloatArray:
    """Noise-free distance reading of each sensor [m] at ``pose``, shape (6,)."""
    p = np.asarray(pose, dtype=np.float64)
    rot = rotation_matrix(p[3:])
    arrays = stage.sensor_arrays
    points = p[:3] + arrays.target_point_body_m @ rot.T
    normals = arrays.target_normal_body @ rot.T
    numerator = np.einsum('ij,ij->i', points - arrays.mount_m, normals)
    denominator = np.einsum('ij,ij->i', arrays.beam_dir, normals)
    result: FloatArray = numerator / denominator
    return result


def sensor_jacobian(stage: Stage, pose: npt.ArrayLike, step: float = 1e-7) -> FloatArray:
    """d(readings)/d(pose) at ``pose`` by central differences, shape (6, 6)."""
    p = np.asarray(pose, dtype=np.float64)
    jac = np.empty((len(stage.sensors), 6))
    for k in range(6):
        delta = np.zeros(6)
        delta[k] = step
        jac[:, k] = (sensor_readings(stage, p + delta) - sensor_readings(stage, p - delta)) / (
            2.0 * step
        )
    return jac
