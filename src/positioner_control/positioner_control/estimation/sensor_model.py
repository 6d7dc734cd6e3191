"""Fast sensor forward model with its analytic Jacobian, for the pose solver.

The model is exactly the description's (``positioner_description.sensor_readings``): sensor
``i`` casts a beam from the stator mount ``s`` along ``m`` onto the platen's flat target (point
``q``, normal ``n`` in the body frame), and reads

    ``d = ((p + R q - s) . R n) / (m . R n)``,   ``R = Rz(theta) Ry(phi) Rx(psi)``.

Its derivatives are analytic: with ``w = R n``, ``a = p + R q - s`` and ``R_k = dR/d(angle k)``,

    ``dd/dp = w / (m . w)``,
    ``dd/d(angle k) = ((p - s) . R_k n - d m . R_k n) / (m . w)``,

using ``(R q) . (R n) = q . n`` (constant), i.e. ``d = ((p - s) . R n + q . n) / (m . R n)``.

The geometry (mounts, beams, targets) is read from the stage description; nothing is copied.
The tests check readings and Jacobian against the description's functions.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from positioner_description import Stage

FloatArray = npt.NDArray[np.float64]


def _elementary_rotations(angles: FloatArray) -> tuple[FloatArray, ...]:
    """``Rx(psi), Ry(phi), Rz(theta)`` and their derivatives, in that order (six 3x3)."""
    cx, sx = math.cos(angles[0]), math.sin(angles[0])
    cy, sy = math.cos(angles[1]), math.sin(angles[1])
    cz, sz = math.cos(angles[2]), math.sin(angles[2])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    drx = np.array([[0.0, 0.0, 0.0], [0.0, -sx, -cx], [0.0, cx, -sx]])
    dry = np.array([[-sy, 0.0, cy], [0.0, 0.0, 0.0], [-cy, 0.0, -sy]])
    drz = np.array([[-sz, -cz, 0.0], [cz, -sz, 0.0], [0.0, 0.0, 0.0]])
    return rx, ry, rz, drx, dry, drz


def body_rotation(angles: FloatArray) -> FloatArray:
    """Body-to-stator rotation ``Rz(theta) @ Ry(phi) @ Rx(psi)`` (description's convention)."""
    cx, sx = math.cos(angles[0]), math.sin(angles[0])
    cy, sy = math.cos(angles[1]), math.sin(angles[1])
    cz, sz = math.cos(angles[2]), math.sin(angles[2])
    return np.array(
        [
            [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx],
        ]
    )


class SensorModel:
    """The six sensors' forward model ``pose -> distances`` and its Jacobian.

    Parameters
    ----------
    stage
        The stage description; its sensor mounts, beams and targets define the model.
    """

    def __init__(self, stage: Stage) -> None:
        arrays = stage.sensor_arrays
        self._mount: FloatArray = np.array(arrays.mount_m)
        self._beam: FloatArray = np.array(arrays.beam_dir)
        self._target: FloatArray = np.array(arrays.target_point_body_m)
        self._normal: FloatArray = np.array(arrays.target_normal_body)
        self._target_offset: FloatArray = (self._target * self._normal).sum(axis=1)
        self.sensor_count = len(stage.sensors)
        # rows s_k (x) n_k and m_k (x) n_k: their dot with vec(R) is s_k . R n_k, m_k . R n_k
        self._mount_and_beam_terms: FloatArray = np.vstack(
            [
                np.einsum('ki,kj->kij', self._mount, self._normal).reshape(self.sensor_count, 9),
                np.einsum('ki,kj->kij', self._beam, self._normal).reshape(self.sensor_count, 9),
            ]
        )

    def readings(self, pose: FloatArray) -> FloatArray:
        """Noise-free distances [m] of the sensors at ``pose`` (x, y, z, psi, phi, theta).

        Uses ``(R q) . (R n) = q . n``: ``d = (p . R n - s . R n + q . n) / (m . R n)``, the
        ``s`` and ``m`` terms as one product with ``vec(R)`` (fewer array operations).
        """
        rot = body_rotation(pose[3:])
        terms = self._mount_and_beam_terms @ rot.ravel()
        count = self.sensor_count
        numerator = self._normal @ (pose[:3] @ rot) - terms[:count] + self._target_offset
        result: FloatArray = numerator / terms[count:]
        return result

    def readings_and_jacobian(self, pose: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Distances [m] and ``d(distances)/d(pose)`` (shape (6, 6)) at ``pose``."""
        rx, ry, rz, drx, dry, drz = _elementary_rotations(pose[3:])
        rot = rz @ ry @ rx
        stacked_t = np.hstack([rot.T, (rz @ ry @ drx).T, (rz @ dry @ rx).T, (drz @ ry @ rx).T])
        rotated = (self._normal @ stacked_t).reshape(self.sensor_count, 4, 3)
        offsets = (pose[:3] - self._mount)[:, None, :]
        numerators = (offsets * rotated).sum(axis=2)
        denominators = (self._beam[:, None, :] * rotated).sum(axis=2)
        along_beam = denominators[:, :1]
        distances = (numerators[:, 0] + self._target_offset) / along_beam[:, 0]
        jacobian = np.empty((self.sensor_count, 6))
        jacobian[:, :3] = rotated[:, 0, :] / along_beam
        jacobian[:, 3:] = (
            numerators[:, 1:] - distances[:, None] * denominators[:, 1:]
        ) / along_beam
        return distances, jacobian
