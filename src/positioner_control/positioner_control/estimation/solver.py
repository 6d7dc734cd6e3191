"""Pose from the six distance readings: inverse of the sensor forward model (paper goal 2).

Linear solution
    At the operating point the readings are ``d = d0 + J0 (pose - pose0)``; with six sensors
    for six DOF ``J0`` is square and invertible (condition number ~41 for the shipped layout),
    so ``pose = pose0 + J0^-1 (d - d0)``. At the travel's corners (3 x 3 x 4 mm, +-5 mrad) that
    linear answer is off by up to 19 um (x, y), 15 um (z) and 25 urad (psi, phi): ten times
    the sensor noise, hence the refinement.

Exact refinement
    Gauss-Newton on ``r(pose) = d - forward(pose)`` with a cached inverse Jacobian (chord
    iteration). Each step costs one forward evaluation; the Jacobian (analytic, several times
    dearer) is refreshed when an iteration converges slowly (contraction > ``REFRESH_RATIO``)
    or when the caller asks for it (the estimator refreshes after the pose has moved).
    Warm-started from the previous pose, one or two steps reach 1 nm.

Final step
    Once the residual is within tolerance, one more chord step is applied without a new
    forward evaluation: it shrinks the pose error by the contraction factor again (~1e-3), so
    the returned pose is ~1000x more accurate than the tolerance. The reported residual is the
    last evaluated one (an upper bound) and ``PoseFit.readings`` is its first-order value at
    the final pose (``= distance``).

Residual
    Six equations, six unknowns: a converged fit has residual ~0 (< 1e-12 m) by construction,
    whatever the readings. The residual therefore only reveals non-convergence; it does NOT
    detect a wrong reading. Inconsistent readings are caught by the estimator instead (status
    flags, range check, innovation gate against the prediction, travel check).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_control.errors import EstimationError
from positioner_control.estimation.pose_update import REFRESH_RATIO
from positioner_control.estimation.sensor_model import FloatArray, SensorModel
from positioner_description import Stage


@dataclass(frozen=True)
class PoseFit:
    """Result of one solve: pose, forward model there, RMS residual [m], steps, convergence."""

    pose: FloatArray
    readings: FloatArray
    residual_rms_m: float
    iterations: int
    converged: bool


def checked_vector(values: npt.ArrayLike, length: int, what: str) -> FloatArray:
    """``values`` as a fresh float64 vector of ``length``; raise EstimationError otherwise."""
    try:
        vector = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise EstimationError(f'{what}: expected {length} numbers, got {values!r}') from error
    if vector.shape != (length,):
        raise EstimationError(f'{what}: expected shape ({length},), got {vector.shape}')
    return vector


class PoseSolver:
    """Gauss-Newton inverse of the sensor model with a cached inverse Jacobian.

    Parameters
    ----------
    stage
        Stage description (sensor geometry).
    tolerance_m
        Converged when every reading matches the forward model to this [m].
    max_iterations
        Most Gauss-Newton steps per solve.
    linearization_pose
        Where the Jacobian is first evaluated; default the stage's operating pose.
    """

    def __init__(
        self,
        stage: Stage,
        tolerance_m: float = 1e-12,
        max_iterations: int = 20,
        linearization_pose: FloatArray | None = None,
    ) -> None:
        self.model = SensorModel(stage)
        self.tolerance_m = tolerance_m
        self.max_iterations = max_iterations
        self.linearization_pose: FloatArray = np.array(
            stage.operating_pose if linearization_pose is None else linearization_pose,
            dtype=np.float64,
        )
        self.jacobian: FloatArray = np.eye(6)
        self.inverse_jacobian: FloatArray = np.eye(6)
        self.relinearize(self.linearization_pose)

    def relinearize(self, pose: FloatArray) -> None:
        """Recompute the cached Jacobian and its inverse at ``pose`` (analytic Jacobian)."""
        _, self.jacobian = self.model.readings_and_jacobian(pose)
        self.inverse_jacobian = np.asarray(np.linalg.inv(self.jacobian), dtype=np.float64)
        self.linearization_pose = pose.copy()

    def predicted_readings(self, previous: PoseFit, pose: FloatArray) -> FloatArray:
        """Readings expected at ``pose``, linearised about a previous fit (cached Jacobian)."""
        result: FloatArray = previous.readings + self.jacobian @ (pose - previous.pose)
        return result

    def linear_step(
        self, distance: FloatArray, pose: FloatArray, readings: FloatArray
    ) -> FloatArray:
        """One linear (Jacobian) solution ``pose + J^-1 (distance - readings)``."""
        result: FloatArray = pose + self.inverse_jacobian @ (distance - readings)
        return result

    def solve(
        self,
        distance: FloatArray,
        initial_pose: FloatArray,
        initial_readings: FloatArray | None = None,
    ) -> PoseFit:
        """Refine ``initial_pose`` until the forward model reproduces ``distance``.

        Parameters
        ----------
        distance
            Six finite readings [m].
        initial_pose
            Starting guess (warm start), e.g. the previous or predicted pose.
        initial_readings
            ``forward(initial_pose)`` when the caller has it already (saves one evaluation).
        """
        pose = initial_pose.copy()
        readings = self.model.readings(pose) if initial_readings is None else initial_readings
        return self._iterate(distance, pose, readings, 0)

    def solve_from(self, previous: PoseFit, distance: FloatArray) -> PoseFit:
        """Solve ``distance`` starting with one chord step from a previous fit (warm start)."""
        pose = self.linear_step(distance, previous.pose, previous.readings)
        return self._iterate(distance, pose, self.model.readings(pose), 1)

    def _iterate(
        self, distance: FloatArray, pose: FloatArray, readings: FloatArray, iterations: int
    ) -> PoseFit:
        residual = distance - readings
        worst = float(np.abs(residual).max())
        while worst > self.tolerance_m and iterations < self.max_iterations:
            pose = pose + self.inverse_jacobian @ residual
            iterations += 1
            readings = self.model.readings(pose)
            residual = distance - readings
            previous, worst = worst, float(np.abs(residual).max())
            if worst > REFRESH_RATIO * previous:
                self.relinearize(pose)
        residual_rms = math.sqrt(float(residual @ residual) / residual.size)
        converged = worst <= self.tolerance_m
        if converged and worst > 0.0:
            pose = pose + self.inverse_jacobian @ residual
            readings = distance.copy()
        return PoseFit(pose, readings, residual_rms, iterations, converged)


def linear_pose(stage: Stage, distance: npt.ArrayLike) -> FloatArray:
    """Linear (operating-point Jacobian) solution of the readings for the pose.

    Exact only at the operating point; use :func:`solve_pose` for the exact pose.
    """
    readings = checked_vector(distance, len(stage.sensors), 'distance')
    solver = PoseSolver(stage)
    pose0 = np.array(stage.operating_pose, dtype=np.float64)
    return solver.linear_step(readings, pose0, solver.model.readings(pose0))


def solve_pose(
    stage: Stage, distance: npt.ArrayLike, initial_pose: npt.ArrayLike | None = None
) -> tuple[FloatArray, float, int]:
    """Exact pose from six distance readings (inverse of ``sensor_readings``).

    Parameters
    ----------
    stage
        Stage description (sensor geometry).
    distance
        Readings of sensors s1..s6 [m], finite.
    initial_pose
        Warm start (x, y, z, psi, phi, theta); default the stage's operating pose.

    Returns
    -------
    pose, residual, iterations
        The pose, the RMS of ``distance - sensor_readings(pose)`` [m] (~1e-15 when converged:
        the system is square) and the number of Gauss-Newton steps.

    Raises
    ------
    EstimationError
        When ``distance`` is not six finite numbers.
    """
    readings = checked_vector(distance, len(stage.sensors), 'distance')
    if not np.all(np.isfinite(readings)):
        raise EstimationError(f'distance must be finite, got {readings}')
    start = (
        np.array(stage.operating_pose, dtype=np.float64)
        if initial_pose is None
        else checked_vector(initial_pose, 6, 'initial_pose')
    )
    solver = PoseSolver(stage, linearization_pose=start)
    fit = solver.solve(readings, start)
    return fit.pose, fit.residual_rms_m, fit.iterations


def raw_poses(stage: Stage, distance: npt.ArrayLike, status: npt.ArrayLike) -> FloatArray:
    """The pose of each raw sensor sample solved alone: no filter, no history (paper goal 2).

    What the paper measured its errors with. Each sample is solved from the operating pose
    (the exact inverse of the sensor model, as :func:`solve_pose`), so a sample's pose does not
    depend on the others or on their order.

    Parameters
    ----------
    stage
        Stage description (sensor geometry).
    distance
        Readings ``(m, 6)`` [m].
    status
        Sensor status codes ``(m, 6)`` (``SensorStatus``); 0 is OK.

    Returns
    -------
    FloatArray
        Poses ``(m, 6)``; NaN rows where a sensor was not OK, a reading is not finite or the
        solve did not converge.
    """
    readings = np.asarray(distance, dtype=np.float64)
    codes = np.asarray(status)
    count = len(stage.sensors)
    if readings.ndim != 2 or readings.shape[1] != count or codes.shape != readings.shape:
        raise EstimationError(
            f'distance and status must both have shape (m, {count}), '
            f'got {readings.shape} and {codes.shape}'
        )
    solver = PoseSolver(stage)
    start = np.array(stage.operating_pose, dtype=np.float64)
    start_readings = solver.model.readings(start)
    out = np.full((readings.shape[0], 6), np.nan)
    usable = np.all(codes == 0, axis=1) & np.all(np.isfinite(readings), axis=1)
    for k in np.flatnonzero(usable):
        fit = solver.solve(readings[k], start, start_readings)
        if fit.converged:
            out[k] = fit.pose
    return out
