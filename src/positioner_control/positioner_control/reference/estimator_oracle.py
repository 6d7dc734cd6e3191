"""The pose estimator's numpy oracle: what the compiled per-sample update is tested against.

:class:`PoseEstimatorOracle` is the implementation that
:class:`~positioner_control.estimation.PoseEstimator` replaced; it does not run in the graph.
The same algorithm (see :mod:`positioner_control.estimation.estimator`) is built here from numpy
array operations, the :class:`~positioner_control.estimation.PoseSolver` (Gauss-Newton chord
iteration on :class:`~positioner_control.estimation.SensorModel`) and the
:class:`~positioner_control.estimation.PoseFilter`. The tests hold the compiled
:func:`~positioner_control.estimation.pose_update.pose_update_step` to it (<= 1e-12 m / rad on
the same inputs) and ``bench/bench_estimator.py`` times both side by side.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from positioner_control.errors import EstimationError
from positioner_control.estimation.config import EstimatorConfig
from positioner_control.estimation.estimator import Estimate, measurement_noise_per_dof
from positioner_control.estimation.kalman import PoseFilter, gain_periods
from positioner_control.estimation.pose_update import (
    FAULT,
    OK,
    OUT_OF_RANGE,
    TIME_RESOLUTION_S,
    UInt8Array,
)
from positioner_control.estimation.sensor_model import FloatArray
from positioner_control.estimation.solver import PoseFit, PoseSolver, checked_vector
from positioner_description import Stage


def _rms(values: FloatArray) -> float:
    return float(np.sqrt((values * values).mean())) if values.size else 0.0


class PoseEstimatorOracle:
    """The numpy oracle of :class:`~positioner_control.estimation.PoseEstimator` (same API).

    Parameters
    ----------
    stage
        Stage description (sensor geometry, range, noise, travel).
    config
        Estimator tuning.
    """

    def __init__(self, stage: Stage, config: EstimatorConfig | None = None) -> None:
        self.stage = stage
        self.config = config if config is not None else EstimatorConfig()
        noise = self.config.measurement_noise_rms_m
        if noise is None:
            noise = math.hypot(stage.sensor_noise_rms_m, stage.sensor_resolution_m / math.sqrt(12))
        self.pose_noise_std = measurement_noise_per_dof(stage, noise)
        self._solver = PoseSolver(
            stage, self.config.solver_tolerance_m, self.config.max_iterations
        )
        self._filter = PoseFilter(
            self.config.dt_s,
            self.pose_noise_std,
            np.array(self.config.filter_corner_hz),
            gain_periods(self.config.dt_s, self.config.invalid_after_s),
        )
        margins = np.array([self.config.travel_margin_m] * 3 + [self.config.travel_margin_rad] * 3)
        lower, upper = np.array(stage.travel_lower), np.array(stage.travel_upper)
        self._travel_centre = 0.5 * (lower + upper)
        self._travel_reach = 0.5 * (upper - lower) + margins
        self._relinearize_after = np.array(
            [self.config.relinearize_translation_m] * 3
            + [self.config.relinearize_rotation_rad] * 3
        )
        self._range_low, self._range_high = (float(v) for v in stage.sensor_range_m)
        self._sensor_count = len(stage.sensors)
        self._initialized = False
        self._last_time_s: float | None = None
        self._last_accept_s: float | None = None
        self._last_fit: PoseFit | None = None
        self._warm_pose = np.array(stage.operating_pose, dtype=np.float64)
        self.reset()

    @property
    def filter_gain(self) -> FloatArray:
        """Steady-state Kalman gains, rows (position, velocity, acceleration), one column/DOF."""
        return self._filter.gain.copy()

    def reset(self, pose: npt.ArrayLike | None = None) -> None:
        """Forget the state; with ``pose``, restart from it at rest (trusted as accepted)."""
        self._last_time_s = None
        self._last_accept_s = None
        self._last_fit = None
        if pose is None:
            self._initialized = False
            self._filter.reset(self._warm_pose)
            return
        start = checked_vector(pose, 6, 'pose')
        if not np.all(np.isfinite(start)):
            raise EstimationError(f'reset pose must be finite, got {start}')
        self._filter.reset(start)
        self._warm_pose = start.copy()
        self._initialized = True

    def _effective_status(self, distance: FloatArray, status: npt.ArrayLike) -> UInt8Array:
        try:
            codes = np.array(status, dtype=np.int64)
        except (TypeError, ValueError) as error:
            raise EstimationError(f'status: expected 6 codes, got {status!r}') from error
        if codes.shape != distance.shape:
            raise EstimationError(f'status: expected shape {distance.shape}, got {codes.shape}')
        in_range = (distance > self._range_low) & (distance < self._range_high)
        if not codes.any() and in_range.all():
            return np.zeros(self._sensor_count, dtype=np.uint8)
        codes[(codes < OK) | (codes > FAULT)] = FAULT
        usable = codes == OK
        codes[usable & ~np.isfinite(distance)] = FAULT
        codes[(codes == OK) & ~in_range] = OUT_OF_RANGE
        return codes.astype(np.uint8)

    def _stale(self, time_s: float) -> bool:
        if not self._initialized or self._last_accept_s is None:
            return True
        return time_s - self._last_accept_s > self.config.invalid_after_s + TIME_RESOLUTION_S

    def _advance_to(self, time_s: float) -> None:
        if self._last_time_s is not None:
            self._filter.predict(time_s - self._last_time_s)
        if self._initialized and self._last_accept_s is None:
            self._last_accept_s = time_s
        self._last_time_s = time_s

    def _fit(
        self, distance: FloatArray, codes: UInt8Array, stale: bool
    ) -> tuple[PoseFit | None, FloatArray, float]:
        """Gate, solve and check one all-OK sample; returns (accepted fit, start, innovation)."""
        last = self._last_fit
        if stale or last is None:
            start = self._warm_pose
            predicted = self._solver.model.readings(start)
            innovation = distance - predicted
            if not stale and self._gated(innovation, codes):
                return None, start, _rms(innovation)
            fit = self._solver.solve(distance, start, predicted)
        else:
            start = self._filter.state[0].copy()
            innovation = distance - self._solver.predicted_readings(last, start)
            if self._gated(innovation, codes):
                return None, start, _rms(innovation)
            fit = self._solver.solve_from(last, distance)
        inside = bool((np.abs(fit.pose - self._travel_centre) <= self._travel_reach).all())
        if not (fit.converged and inside):
            return None, start, _rms(innovation)
        return fit, start, fit.residual_rms_m

    def _gated(self, innovation: FloatArray, codes: UInt8Array) -> bool:
        """Mark sensors whose innovation jumps past the gate as FAULT; True if any did."""
        magnitude = np.abs(innovation)
        if magnitude.max() <= self.config.innovation_gate_m:
            return False
        codes[magnitude > self.config.innovation_gate_m] = FAULT
        return True

    def _innovation_of_usable(self, distance: FloatArray, codes: UInt8Array) -> float:
        usable = codes == OK
        if not usable.any():
            return 0.0
        predicted = self._solver.model.readings(self._filter.state[0])
        return _rms((distance - predicted)[usable])

    def update(self, distance: npt.ArrayLike, status: npt.ArrayLike, time_s: float) -> Estimate:
        """Process one sensor sample and return the new estimate.

        Parameters
        ----------
        distance
            Readings of s1..s6 [m] (may be NaN where flagged).
        status
            ``SensorStatus`` code per sensor (uint8); unknown codes count as FAULT.
        time_s
            Acquisition time of the sample [s] (e.g. the message stamp).

        Raises
        ------
        EstimationError
            When the arrays do not have six entries or ``time_s`` is not finite.
        """
        readings = checked_vector(distance, self._sensor_count, 'distance')
        codes = self._effective_status(readings, status)
        if not math.isfinite(time_s):
            raise EstimationError(f'time_s must be finite, got {time_s!r}')
        self._advance_to(time_s)
        stale = self._stale(time_s)
        fit: PoseFit | None = None
        if not codes.any():
            fit, start, residual = self._fit(readings, codes, stale)
        else:
            start = self._filter.state[0].copy()
            residual = self._innovation_of_usable(readings, codes)
        if fit is not None:
            self._accept(fit, stale, time_s)
        else:
            self._filter.hold_velocity()
        valid = self._initialized and not self._stale(time_s) and not (fit is not None and stale)
        return self._estimate(fit, start, residual, codes, time_s, valid)

    def _accept(self, fit: PoseFit, stale: bool, time_s: float) -> None:
        if stale:
            self._filter.reset(fit.pose)
        else:
            assert self._last_accept_s is not None  # not stale
            self._filter.correct(fit.pose, time_s - self._last_accept_s)
        if (np.abs(fit.pose - self._solver.linearization_pose) > self._relinearize_after).any():
            self._solver.relinearize(fit.pose)
        self._last_fit = fit
        self._warm_pose = fit.pose
        self._initialized = True
        self._last_accept_s = time_s

    def _estimate(
        self,
        fit: PoseFit | None,
        start: FloatArray,
        residual: float,
        codes: UInt8Array,
        time_s: float,
        valid: bool,
    ) -> Estimate:
        state = self._filter.state.copy()
        state.setflags(write=False)
        codes.setflags(write=False)
        measured = start if fit is None else fit.pose
        measured.setflags(write=False)
        return Estimate(
            pose=state[0],
            velocity=state[1],
            acceleration=state[2],
            fit_residual_m=residual if math.isfinite(residual) else 0.0,
            valid=valid,
            sensor_status=codes,
            iterations=0 if fit is None else fit.iterations,
            measured_pose=measured,
            accepted=fit is not None,
            time_s=time_s,
        )
