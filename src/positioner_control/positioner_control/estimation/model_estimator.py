"""The input-aware pose estimator (``EstimatorConfig.filter = 'model'``) and the factory.

:class:`ModelPoseEstimator` takes each sample's measurement from the kinematic
:class:`~positioner_control.estimation.PoseEstimator` (status checks, innovation gate,
Gauss-Newton solve, travel check, validity: its module docstring) and filters the solved pose
with the dynamic model and the applied coil currents (``estimation.model_filter``, paper eq.
5-13) instead of the constant-acceleration model. Per sample:

1. predict the model filter by the whole periods since the previous sample, with the command
   the caller reported through :meth:`ModelPoseEstimator.apply` (held: a DAQ output keeps its
   value until the next write);
2. an accepted sample that the kinematic estimator reports valid is a correction; the
   innovation (solved minus predicted pose) is returned on the Estimate;
3. an accepted sample it reports invalid (the first one, or after ``invalid_after_s`` without
   an accepted one) restarts the filter at the solved pose, at rest, with no disturbance;
4. a rejected or flagged sample coasts: the prediction alone (the model with the held command
   and the disturbance estimate; the kinematic filter instead drops its acceleration).

Call order per sample: ``update(readings)`` -> control -> ``apply(currents)``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from positioner_control.errors import EstimationError
from positioner_control.estimation.config import EstimatorConfig
from positioner_control.estimation.estimator import Estimate, PoseEstimator
from positioner_control.estimation.kalman import MAX_GAIN_PERIODS
from positioner_control.estimation.model_filter import (
    AXES,
    ModelFilterDesign,
    model_filter_design,
)
from positioner_control.estimation.model_step import (
    M_COMMAND,
    M_STATE,
    MODE_COAST,
    MODE_CORRECT,
    MODE_RESET,
    O_ACCELERATION,
    O_DISTURBANCE,
    O_INNOVATION,
    O_POSE,
    O_VELOCITY,
    OUT_ROWS,
    P_DELAY,
    P_INERTIA,
    P_POSE,
    PAR_COLUMNS,
    command_of_currents,
    model_filter_step,
)
from positioner_control.estimation.sensor_model import FloatArray
from positioner_description import Stage

_FLOAT64 = np.dtype(np.float64)


def kernel_arrays(
    design: ModelFilterDesign,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(mat, par, wrench, gravity)``: the arguments of the compiled filter step
    (:func:`~positioner_control.estimation.model_step.model_filter_step`) and of
    :func:`~positioner_control.estimation.model_step.command_of_currents` for ``design``."""
    mat = np.ascontiguousarray(np.hstack([design.phi, design.gamma, design.gain]))
    par = np.zeros((AXES, PAR_COLUMNS))
    par[:, : 2 * AXES] = design.continuous_f[AXES:]
    par[:, P_POSE] = design.operating_pose
    par[:, P_INERTIA] = 1.0 / design.inverse_inertia
    par[:, P_DELAY] = design.delay_periods
    wrench = np.ascontiguousarray(design.inverse_inertia[:, None] * design.wrench_of_currents)
    return mat, par, wrench, np.ascontiguousarray(design.gravity_acceleration)


class ModelPoseEstimator:
    """Sensor readings and applied currents to pose, velocity, acceleration, disturbance.

    Parameters
    ----------
    stage
        Stage description (sensor geometry and noise, the nominal model).
    config
        Estimator tuning; ``model_corner_hz`` and ``model_delay_periods`` set this filter.
    """

    def __init__(self, stage: Stage, config: EstimatorConfig | None = None) -> None:
        self.config = config if config is not None else EstimatorConfig(filter='model')
        self.stage = stage
        self.measurement = PoseEstimator(stage, self.config)
        cfg = self.config
        self.pose_noise_std = self.measurement.pose_noise_std
        self.design = design = model_filter_design(
            stage,
            cfg.dt_s,
            self.pose_noise_std,
            np.array(cfg.model_corner_hz),
            cfg.model_delay_periods,
        )
        self._mat, self._par, self._wrench, self._gravity = kernel_arrays(design)
        self._coils = (len(stage.actuators),)
        # no views of it kept: a deep copy must stay one piece
        self._mem = np.zeros((3, design.phi.shape[0]))
        self._periods_per_s = 1.0 / cfg.dt_s
        self._time_s = math.nan
        self._started = False

    @property
    def innovation_std(self) -> FloatArray:
        """The innovations' standard deviation the design expects per DOF [m, rad] (6,)."""
        result: FloatArray = np.sqrt(np.diag(self.design.innovation_covariance))
        return result

    @property
    def state(self) -> FloatArray:
        """A copy of the filter state ``[X - x0, dX, d, w history]`` (``model_filter``)."""
        result: FloatArray = self._mem[M_STATE].copy()
        return result

    @property
    def command(self) -> FloatArray:
        """The acceleration per unit inertia of the currents last applied, (6,)."""
        result: FloatArray = self._mem[M_COMMAND, :AXES].copy()
        return result

    def reset(self, pose: npt.ArrayLike | None = None) -> None:
        """Forget the state; with ``pose``, restart from it at rest (as the kinematic one)."""
        self.measurement.reset(pose)
        self._time_s = math.nan
        self._started = pose is not None
        if pose is not None:
            self._step(np.asarray(pose, dtype=np.float64), 0, MODE_RESET)

    def apply(self, currents: npt.ArrayLike) -> None:
        """The coil currents (x1, x2, y1, y2, z1..z4) [A] commanded after the latest sample:
        the input of the next prediction (held until the next call, as a DAQ output).

        Raises
        ------
        EstimationError
            When there are not eight currents or one is not finite.
        """
        if not (type(currents) is np.ndarray and currents.dtype is _FLOAT64):
            currents = np.asarray(currents, dtype=np.float64)
        if currents.shape != self._coils or not command_of_currents(
            self._wrench, self._gravity, currents, self._mem[M_COMMAND]
        ):
            raise EstimationError(
                f'currents: expected {self._coils[0]} finite values, got {currents}'
            )

    def _step(self, measured_pose: FloatArray, periods: int, mode: int) -> FloatArray:
        out = np.empty((OUT_ROWS, AXES))
        model_filter_step(self._mem, self._mat, self._par, measured_pose, periods, mode, out)
        out.setflags(write=False)
        return out

    def update(self, distance: npt.ArrayLike, status: npt.ArrayLike, time_s: float) -> Estimate:
        """Process one sensor sample (module docstring) and return the new estimate.

        Raises
        ------
        EstimationError
            As :meth:`PoseEstimator.update`.
        """
        measured = self.measurement.update(distance, status, time_s)
        periods = 0
        if self._started:
            elapsed = measured.time_s - self._time_s
            if elapsed > 0.0:
                periods = min(int(elapsed * self._periods_per_s + 0.5), MAX_GAIN_PERIODS)
        self._time_s = measured.time_s
        if not measured.accepted:
            if not self._started:
                return measured
            mode = MODE_COAST
        elif measured.valid and self._started:
            mode = MODE_CORRECT
        else:
            mode = MODE_RESET
            self._started = True
        out = self._step(measured.measured_pose, periods, mode)
        return Estimate(
            out[O_POSE],
            out[O_VELOCITY],
            out[O_ACCELERATION],
            measured.fit_residual_m,
            measured.valid,
            measured.sensor_status,
            measured.iterations,
            measured.measured_pose,
            measured.accepted,
            measured.time_s,
            out[O_INNOVATION],
            out[O_DISTURBANCE],
        )


def make_estimator(
    stage: Stage, config: EstimatorConfig | None = None
) -> PoseEstimator | ModelPoseEstimator:
    """The estimator ``config.filter`` names (default config: the kinematic one)."""
    config = config if config is not None else EstimatorConfig()
    if config.filter == 'model':
        return ModelPoseEstimator(stage, config)
    return PoseEstimator(stage, config)


def warm_up_model(estimator: ModelPoseEstimator) -> None:
    """Compile (or load from numba's cache) the model filter's kernels for the argument types
    of :meth:`ModelPoseEstimator.update` and ``reset(pose)``, then forget the state."""
    from positioner_description import sensor_readings

    pose = np.array(estimator.stage.operating_pose, dtype=np.float64)
    readings = sensor_readings(estimator.stage, pose)
    status = np.zeros(len(estimator.stage.sensors), dtype=np.uint8)
    estimator.reset(pose)
    for k in range(2):
        estimator.update(readings, status, k * estimator.config.dt_s)
        estimator.apply(np.zeros(len(estimator.stage.actuators)))
    estimator.reset()
