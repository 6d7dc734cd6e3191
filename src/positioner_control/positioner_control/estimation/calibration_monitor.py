"""Online sensor-calibration monitor on the input-aware filter (``filter = 'model'``).

Six sensors for six DOF leave no redundancy: a sensor's gain or offset error moves the solved
pose and nothing in one sample shows it. Only the dynamics can (the model of paper eq. 5-13,
``estimation.model_filter``): the monitor compares, per sensor, what the model filter saw
with what the model explains. Everything is mapped to sensor space through the sensors'
Jacobian ``J = dd/dX`` at the operating pose (``SensorModel``), so that an offset of sensor
``i`` shows in row ``i`` alone and its gain error as its own signature.

Three tests per sensor; the window tests over a sliding window of ``window_s`` of
corrected samples, in blocks of ``block_s`` (recomputed at each block's end):

* offset change (CUSUM, per sample). ``e_i = (J nu)_i / sigma_i`` (below) feeds Page's
  two-sided CUSUM ``S+ = max(0, S+ + e - k)``, ``S- = max(0, S- - e - k)`` with the drift
  ``k = cusum_drift``; ``S > cusum_threshold`` warns at once and the warning stays until
  :meth:`CalibrationMonitor.reset` (the filter absorbs the offset within a few ``1 / corner``
  and nothing shows it afterwards). An offset ``b`` appearing on sensor ``i`` is an
  innovation of exactly ``b`` on that sensor alone, decaying as the filter's response ``r``
  (the design's innovations after a unit step, computed once); the estimate is ``sigma_i
  (S + k n) / sum(r[:n])`` over the ``n`` samples of the excursion. A crossing counts only
  with the shape of a step: within the response's positive lobe (``n`` at most the samples
  to the peak of ``sum(r[:n])``, 6-7 at 20 Hz; a longer excursion is a model error, e.g. at
  take-off) and not within the 200 samples after a (re)start or after a change detected on
  that sensor (the filter's innovation turns negative before it settles). For white
  innovations
  the average run between false alarms of one side is about ``(exp(2 k h') - 2 k h' - 1) /
  (2 k^2)`` samples, ``h' = h + 1.166`` (Siegmund): 5e13 at ``k = 1``, ``h = 15``.
* offset (innovation bias, window). ``e = J nu`` with ``nu`` the filter's innovation (solved minus
  predicted pose), normalised by its expected standard deviation ``sigma_i = sqrt((J S J')
  _ii)`` (``S`` the design's innovation covariance). Statistic ``z_i = sum(e_i) / (sigma_i
  sqrt(N))`` over the window's ``N`` samples: standard normal for white innovations, so
  ``|z_i| > threshold`` has the false-alarm probability ``2 Phi(-threshold)`` per sensor and
  evaluation (5.7e-7 at 5). Estimated bias ``mean(e_i)`` [m]. An offset that stays is NOT
  seen by it: the filter's disturbance state (a random walk per DOF) absorbs a constant pose
  error within a few ``1 / corner`` and the innovation returns to zero mean; nor is a change:
  the filter has integral action on the pose error, so the innovations after a step sum to
  zero (the CUSUM above sees the change, before it is absorbed).
* gain (motion the forces do not explain; one hypothesis per sensor). A gain error ``g`` of
  sensor ``i`` leaves in sensor space ``r = J M^-1 D`` (``D`` the disturbance estimate [N,
  N m]) the signature ``g A_i ddX`` (``calibration_statistics.gain_signatures``: its own
  scaled motion, and the coils acting at the pose its offset ``g d0`` moves the platen to).
  Per block the means of ``D`` and of the pose (``ddX`` their second difference); over the
  window each hypothesis ``r = g_i A_i ddX`` is fitted alone on all six rows at once
  (``signature_fit``: ``g_i``, its t, the residual ratio). The suspect is the best-fitting
  sensor among those with ``|t_i| > gain_threshold`` and ``|g_i| > gain_tolerance``, named
  with the sensors whose signatures this motion cannot tell from its own (``|cos| >=
  INDISTINGUISHABLE_COS`` of ``calibration_statistics``: in a y sine s4 ``+g`` and s5 ``-g``
  turn the platen alike). A sensor whose signature's RMS is below ``min_excitation_m_s2`` per
  unit gain is not excited and not judged (s1..s3 in a y sine). A coil force gain or mass
  error along a signature looks the same (docs/estimation.md gives the lab plant's floor).

A constant offset, and a gain error on a sensor at rest (an offset ``g d0`` at the operating
reading ``d0``), move the true pose until the disturbance balances the stiffness there: the
disturbance changes by the stiffness times the pose error, which cannot be told from a real
steady force (a payload); the monitor does not try.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from positioner_control.errors import ConfigError, EstimationError
from positioner_control.estimation.calibration_statistics import (
    CALIBRATION_KINDS,
    CalibrationReport,
    gain_signatures,
    gain_suspects,
    signature_fit,
    step_response_sums,
)
from positioner_control.estimation.model_filter import ModelFilterDesign
from positioner_control.estimation.sensor_model import FloatArray, SensorModel
from positioner_description import Stage

AXES = 6
__all__ = [
    'CALIBRATION_KINDS',
    'CalibrationMonitor',
    'CalibrationMonitorConfig',
    'CalibrationReport',
]


@dataclass(frozen=True)
class CalibrationMonitorConfig:
    """Tuning of :class:`CalibrationMonitor` (module docstring).

    Attributes
    ----------
    window_s
        Sliding window of both tests [s].
    threshold
        ``|z|`` of the offset test that warns [1] (false alarms ``2 Phi(-threshold)`` per
        sensor and evaluation with white innovations).
    gain_threshold
        ``|t|`` of the gain test that warns [1] (the fit's t is conservative: its residual
        is not white over the blocks; docs/estimation.md gives the measured spread).
    gain_tolerance
        Smallest ``|gain error|`` reported [1] (the model's own floor is below it).
    min_excitation_m_s2
        RMS over the window of a sensor's gain signature (the unexplained acceleration per
        unit gain error) below which its gain is not judged: not excited [m/s^2].
    block_s
        Block of the gain test's means [s] (whitens the force noise; the second difference
        of the block means is the pose acceleration).
    cusum_drift, cusum_threshold
        ``k`` and ``h`` of the offset-change CUSUM, in innovation standard deviations [1].
    dt_s
        Sample period [s].
    """

    window_s: float = 40.0
    threshold: float = 5.0
    gain_threshold: float = 3.0
    gain_tolerance: float = 0.03
    min_excitation_m_s2: float = 5e-4
    block_s: float = 0.25
    cusum_drift: float = 1.0
    cusum_threshold: float = 15.0
    dt_s: float = 1e-3

    def __post_init__(self) -> None:
        for name, low, high in (
            ('dt_s', 1e-5, 0.1),
            ('block_s', 1e-3, 10.0),
            ('window_s', 0.01, 3600.0),
            ('threshold', 0.5, 100.0),
            ('gain_threshold', 0.5, 100.0),
            ('gain_tolerance', 0.0, 0.5),
            ('min_excitation_m_s2', 0.0, 100.0),
            ('cusum_drift', 0.1, 10.0),
            ('cusum_threshold', 1.0, 1000.0),
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and low <= value <= high):
                raise ConfigError(
                    f'calibration monitor {name}: must be in [{low}, {high}], got {value!r}'
                )
        if self.block_s < self.dt_s or self.window_s < 4.0 * self.block_s:
            raise ConfigError(
                'calibration monitor: needs dt_s <= block_s <= window_s / 4, got '
                f'dt_s={self.dt_s}, block_s={self.block_s}, window_s={self.window_s}'
            )

    @property
    def block_samples(self) -> int:
        """Samples per block."""
        return max(1, int(round(self.block_s / self.dt_s)))

    @property
    def window_blocks(self) -> int:
        """Blocks per window."""
        return max(4, int(round(self.window_s / (self.block_samples * self.dt_s))))


class CalibrationMonitor:
    """Per-sensor offset and gain tests on the model filter's output (module docstring).

    Parameters
    ----------
    stage
        Stage description (sensor geometry, names, the platen's inertia, operating pose).
    design
        The model filter's design (``ModelPoseEstimator.design``): the innovations'
        covariance it expects and its response to an offset step.
    config
        Window, threshold and the rest (:class:`CalibrationMonitorConfig`).
    """

    def __init__(
        self,
        stage: Stage,
        design: ModelFilterDesign,
        config: CalibrationMonitorConfig | None = None,
    ) -> None:
        self.config = cfg = config if config is not None else CalibrationMonitorConfig()
        covariance = np.asarray(design.innovation_covariance, dtype=np.float64)
        if covariance.shape != (AXES, AXES) or not np.all(np.isfinite(covariance)):
            raise ConfigError(
                f'calibration monitor: expected a finite 6x6 covariance, got {covariance}'
            )
        self.names = tuple(s.name for s in stage.sensors)
        self.operating_pose: FloatArray = np.array(stage.operating_pose, dtype=np.float64)
        model = SensorModel(stage)
        _, self.jacobian = model.readings_and_jacobian(self.operating_pose)
        sensor_variance = np.diag(self.jacobian @ covariance @ self.jacobian.T)
        if np.any(sensor_variance <= 0.0):
            raise ConfigError('calibration monitor: the innovation covariance is not positive')
        self.sensor_std: FloatArray = np.sqrt(sensor_variance)
        """Expected standard deviation of each sensor's innovation ``(J nu)_i`` [m]."""
        inertia = np.diag(np.asarray(stage.mass_matrix, dtype=np.float64))
        self._force_to_sensor: FloatArray = self.jacobian / inertia[None, :]
        self.signatures: FloatArray = gain_signatures(stage, model, self.operating_pose)
        """Per sensor its gain signature ``A_i`` (6, 6): sensor-space unexplained acceleration
        per unit gain error and unit pose acceleration."""
        self._signatures_t = np.ascontiguousarray(self.signatures.transpose(0, 2, 1))
        self._block = cfg.block_samples
        self._blocks = cfg.window_blocks
        # per block: [innovation sum (6) | disturbance mean (6) | pose mean (6)], per DOF
        self._history: FloatArray = np.zeros((self._blocks + 2, 3 * AXES))
        self._sums: FloatArray = np.zeros(3 * AXES)
        self._parts = (self._sums[:AXES], self._sums[AXES : 2 * AXES], self._sums[2 * AXES :])
        self.dropped_blocks = 0
        """Blocks left out because a sample in them was not finite."""
        normalise = self.jacobian / self.sensor_std[:, None]
        self._normalise: FloatArray = np.vstack([normalise, -normalise])
        self._step_response = step_response_sums(design, self.jacobian, self.operating_pose)
        self._lobe = np.argmax(self._step_response, axis=1) + 1
        """Samples of the positive lobe of each sensor's step response (its sum's peak)."""
        # rows: [S+ | S-] and the samples of each excursion
        self._cusum: FloatArray = np.zeros((2, 2 * AXES))
        self._offset_step: FloatArray = np.zeros(AXES)
        self._report = self._empty()
        self.reset()

    def _empty(self) -> CalibrationReport:
        zeros, ones = np.zeros(AXES), np.ones(AXES)
        none = np.zeros(AXES, dtype=np.bool_)
        return CalibrationReport(
            False, None, None, zeros, zeros, zeros, zeros, zeros, zeros, zeros, none, ones
        )

    def reset(self) -> None:
        """Forget the window and any offset change detected (after a filter restart: its
        disturbance starts again at 0)."""
        self._history[:] = 0.0
        self._sums[:] = 0.0
        self._cusum[:] = 0.0
        self._offset_step = np.zeros(AXES)
        self._samples = 0
        self._quiet_until = np.full(AXES, self._step_response.shape[1], dtype=np.int64)
        self._count = 0
        self._filled = 0
        self._report = self._empty()

    def _cusum_step(self, innovation: FloatArray) -> bool:
        """One sample of the two-sided CUSUM; True when it detected an offset change."""
        cfg = self.config
        stat, count = self._cusum  # S+ then S- (12,), the samples of each excursion (12,)
        stat += self._normalise @ innovation
        stat -= cfg.cusum_drift
        np.maximum(stat, 0.0, out=stat)
        count += 1.0
        count *= stat > 0.0
        self._samples += 1
        if stat.max() <= cfg.cusum_threshold:
            return False
        side = int(np.argmax(stat))
        i, sign = side % AXES, 1.0 if side < AXES else -1.0
        n = int(count[side])
        if self._samples < self._quiet_until[i] or n > self._lobe[i]:
            # the response to a change just detected, the filter settling after a (re)start,
            # or a slow excursion (longer than a step's positive lobe: a model error, not an
            # offset change)
            stat[side] = count[side] = 0.0
            return False
        self._quiet_until[i] = self._samples + self._step_response.shape[1]
        response = self._step_response[i, min(n, self._step_response.shape[1]) - 1]
        step = np.array(self._offset_step)
        total = stat[side] + cfg.cusum_drift * n
        step[i] = sign * self.sensor_std[i] * total / max(response, 1e-12)
        self._offset_step = step
        stat[[i, i + AXES]] = 0.0
        count[[i, i + AXES]] = 0.0
        self._report = self._with_cusum(self._report)
        return True

    def _with_cusum(self, report: CalibrationReport) -> CalibrationReport:
        """``report`` with the CUSUM's state and, when no gain is warned about, the latest
        offset change detected as the suspect."""
        cusum = np.maximum(self._cusum[0, :AXES], self._cusum[0, AXES:])
        suspect, kind = report.suspect, report.kind
        if kind != 'gain' and np.any(self._offset_step != 0.0):
            suspect = self.names[int(np.argmax(np.abs(self._offset_step)))]
            kind = 'offset'
        return replace(
            report, suspect=suspect, kind=kind, offset_cusum=cusum, offset_step_m=self._offset_step
        )

    @property
    def report(self) -> CalibrationReport:
        """The judgement at the latest block's end."""
        return self._report

    def update(self, innovation: FloatArray, disturbance: FloatArray, pose: FloatArray) -> bool:
        """Take one corrected sample of the model filter: its innovation [m, rad], disturbance
        estimate [N, N m] and pose [m, rad], each (6,). Returns True when a block ended (the
        report is new). A block with a sample that is not finite is left out (counted in
        :attr:`dropped_blocks`): the check is once per block, on its sums.

        Raises
        ------
        EstimationError
            When an argument is not six numbers.
        """
        for part, value in zip(self._parts, (innovation, disturbance, pose), strict=True):
            if np.shape(value) != (AXES,):
                raise EstimationError(
                    f'calibration monitor: expected six values, got {np.shape(value)}'
                )
            part += value
        detected = self._cusum_step(innovation) if np.isfinite(innovation).all() else False
        self._count += 1
        if self._count < self._block:
            return detected
        sums = self._sums
        if not np.all(np.isfinite(sums)):
            sums[:] = 0.0
            self._count = 0
            self.dropped_blocks += 1
            return detected
        history = self._history
        history[:-1] = history[1:]
        history[-1, :AXES] = sums[:AXES]
        history[-1, AXES:] = sums[AXES:] / self._count
        sums[:] = 0.0
        self._count = 0
        self._filled = min(self._filled + 1, history.shape[0])
        if self._filled == history.shape[0]:
            self._report = self._with_cusum(self._judge())
        return True

    def _judge(self) -> CalibrationReport:
        cfg = self.config
        history = self._history
        jac = self.jacobian
        window = history[2:]
        samples = window.shape[0] * self._block
        innovation_sum = window[:, :AXES].sum(axis=0) @ jac.T
        offset_z = innovation_sum / (self.sensor_std * math.sqrt(samples))
        bias_m = innovation_sum / samples
        force = history[1:-1, AXES : 2 * AXES] @ self._force_to_sensor.T
        pose = history[:, 2 * AXES :]
        block_period_s = self._block * cfg.dt_s
        accel = (pose[2:] - 2.0 * pose[1:-1] + pose[:-2]) / block_period_s**2
        signatures = accel @ self._signatures_t
        excitation = np.sqrt(np.mean(np.sum(signatures**2, axis=2), axis=1))
        excited = excitation >= cfg.min_excitation_m_s2
        gain_error, gain_t, ratio, cosine = signature_fit(force, signatures)
        gain_error, gain_t = np.where(excited, gain_error, 0.0), np.where(excited, gain_t, 0.0)
        ratio = np.where(excited, ratio, 1.0)
        named = gain_suspects(
            gain_error, gain_t, ratio, cosine, cfg.gain_threshold, cfg.gain_tolerance
        )
        offset_flag = np.abs(offset_z) > cfg.threshold
        suspect: str | None = None
        kind: str | None = None
        candidates = tuple(self.names[j] for j in named)
        if candidates:
            suspect, kind = candidates[0], 'gain'
        elif np.any(offset_flag):
            suspect = self.names[int(np.argmax(np.abs(offset_z)))]
            kind = 'offset'
        zeros = np.zeros(AXES)
        statistics = (offset_z, bias_m, gain_t, gain_error, excitation, zeros, zeros)
        return CalibrationReport(True, suspect, kind, *statistics, excited, ratio, candidates)
