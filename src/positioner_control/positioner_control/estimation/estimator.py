"""Pose estimator: six distance readings -> pose, velocity, acceleration (paper goal 2).

Input contract
    Distances in metres in the stage's sensor geometry. Volts-to-metres calibration lives ONLY
    in the driver (``positioner_driver``); sensor mount errors are handled through the stage
    description (a stage YAML with the measured mounts), never here.

Per sample (``PoseEstimator.update``)
    1. Effective status per sensor: the driver's status; a non-finite reading becomes FAULT, a
       reading outside the stage's sensor range OUT_OF_RANGE.
    2. Predict the filter state to the sample time (constant-acceleration model, real dt).
    3. If all six sensors are OK: innovation = readings - forward(predicted pose). A sensor whose
       innovation exceeds ``innovation_gate_m`` is marked FAULT (a jump). Otherwise solve the
       pose by Gauss-Newton warm-started at the prediction (the innovation is its first
       residual) and accept it if it converged and lies inside the travel (plus margin).
    4. Accepted: Kalman correction with the solved pose (steady-state gains; after skipped
       samples the gain for the whole periods since the previous correction). Rejected or any
       sensor flagged: coast -- the acceleration estimate is dropped and the pose extrapolated
       at constant velocity, so the output never jumps. Six sensors for six DOF leave no
       redundancy: the remaining five cannot fix the pose, so nothing is solved from them.
    5. ``valid`` is False before the first accepted sample and once no sample was accepted for
       more than ``invalid_after_s``. The next fully OK sample after that re-initialises the
       filter at the solved pose (no gate; velocity zero); that sample is still reported
       invalid (its velocity is unknown), the following accepted ones are valid. A jump that
       lasts (e.g. the platen really dropped) is thus coasted through for ``invalid_after_s``,
       flagged invalid once and then followed. Nothing returned is ever NaN.

Consistency
    The fit is square, so its residual is ~0 whenever Gauss-Newton converges; it cannot reveal
    a wrong reading. Inconsistency is detected by the status/range flags, the innovation gate,
    non-convergence and the travel check, and leads to coasting as above. ``fit_residual_m`` is
    the RMS residual of the accepted fit; when the sample was not accepted it is the RMS
    innovation (readings - forward(predicted pose)) of the readings that could be compared:
    all six after a gate/solver/travel rejection, the status-OK ones when some are flagged
    (0 if none is). It is the message's ``fit_residual`` (RMS, not the norm).

Measured (default config: 1 kHz, 20 Hz filter corner; stage noise 2 um RMS + 1 um rounding;
paper's 0.25 Hz, 2 mm y sine; ``bench/bench_estimator.py``, asserted by the tests)
    * round trip pose -> readings -> pose over a 3^6 grid of the travel (corners included):
      worst 1e-14 m, 2e-14 rad (``solve_pose``, <= 5 steps from the operating pose);
    * single-sample pose noise (sensor noise through ``J^-1``): x 1.43, y 2.02, z 1.24 um,
      psi 19.0, phi 22.0, theta 47.6 urad;
    * filtered pose RMS error: x 0.63, y 0.88, z 0.53 um, psi 8.3, phi 9.5, theta 21.6 urad
      (0.44 of the single-sample noise on every DOF);
    * velocity RMS error on y: 107 um/s (peak velocity 3142 um/s); velocity lag at 0.25 Hz:
      3.4 us, gain error 3e-4 (filter response; the 8 s simulation resolves |lag| < 1 ms);
    * position bandwidth (-3 dB) 54 Hz, response peak 1.5 near 30 Hz; phase +3 deg at 10 Hz,
      -17 deg at 20 Hz. Velocity noise grows as corner^1.5: 10 Hz -> 38 um/s, 30 Hz -> 194.
    Compute time per sample: ``docs/estimation.md``.

Implementation
    ``update`` checks and converts its arguments in Python and runs steps 1-5 as ONE compiled
    kernel (:func:`positioner_control.estimation.pose_update.pose_update_step`, numba, on-disk
    cache) on state held in arrays. The pure-numpy implementation it replaced is kept as the
    test oracle :class:`positioner_control.reference.estimator_oracle.PoseEstimatorOracle`; the
    two agree to <= 1e-12 m / rad (tests). :func:`warm_up` compiles (or loads from the cache)
    every kernel for the argument types the callers pass; call it once after installation to
    fill the cache (``docs/estimation.md``: compile and start-up times).
"""

from __future__ import annotations

import itertools
import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from positioner_control.errors import EstimationError
from positioner_control.estimation import pose_update
from positioner_control.estimation.config import EstimatorConfig
from positioner_control.estimation.kalman import PoseFilter, gain_periods
from positioner_control.estimation.sensor_model import FloatArray, SensorModel
from positioner_control.estimation.solver import checked_vector
from positioner_description import Stage, load_stage, sensor_readings

UInt8Array = pose_update.UInt8Array
_FLOAT64 = np.dtype(np.float64)
_CODE_TYPES: tuple[np.dtype[Any], ...] = (np.dtype(np.uint8), np.dtype(np.int64))
_NAN = float('nan')
ZERO_VECTOR: FloatArray = np.zeros(6)
ZERO_VECTOR.setflags(write=False)


class Estimate(NamedTuple):
    """One estimator output (immutable; all arrays read-only, never NaN).

    Attributes
    ----------
    pose, velocity, acceleration
        Filtered state (x, y, z, psi, phi, theta) [m, rad], its rate and second derivative.
    fit_residual_m
        RMS fit residual or innovation [m] (see module docstring).
    valid
        False before the first accepted sample, after ``invalid_after_s`` without one, and on
        the sample that re-initialises the filter.
    sensor_status
        Effective status of s1..s6 (``SensorStatus`` codes) used for this estimate.
    iterations
        Gauss-Newton steps taken for this sample (0 if no fit).
    measured_pose
        The solved (unfiltered) pose of this sample; the prediction when none was accepted.
    accepted
        True when this sample's readings were fitted and accepted into the filter.
    time_s
        Sample time [s].
    innovation
        Measured (solved) minus predicted pose [m, rad] of an accepted sample, the filter's
        innovation (``'model'`` filter; zero when not accepted and for the ``'kinematic'``
        filter, whose compiled update does not return it).
    disturbance
        ``'model'`` filter: the force and torque the model does not explain [N, N m] (the
        disturbance state times the inertia); zero for the ``'kinematic'`` filter.
    """

    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    fit_residual_m: float
    valid: bool
    sensor_status: UInt8Array
    iterations: int
    measured_pose: FloatArray
    accepted: bool
    time_s: float
    innovation: FloatArray = ZERO_VECTOR
    disturbance: FloatArray = ZERO_VECTOR


def measurement_noise_per_dof(stage: Stage, sensor_noise_rms_m: float) -> FloatArray:
    """Noise (1 sigma) of the solved pose per DOF for independent sensor noise [m, rad]."""
    _, jacobian = SensorModel(stage).readings_and_jacobian(np.array(stage.operating_pose))
    inverse = np.linalg.inv(jacobian)
    result: FloatArray = sensor_noise_rms_m * np.sqrt(np.sum(inverse * inverse, axis=1))
    return result


def pose_noise_std(stage: Stage, config: EstimatorConfig) -> FloatArray:
    """Single-sample pose noise per DOF for ``config`` (default: the stage's sensor noise)."""
    noise = config.measurement_noise_rms_m
    if noise is None:
        noise = math.hypot(stage.sensor_noise_rms_m, stage.sensor_resolution_m / math.sqrt(12))
    return measurement_noise_per_dof(stage, noise)


def checked_status(status: npt.ArrayLike, shape: tuple[int, ...]) -> pose_update.CodeArray:
    """``status`` as int64 codes of ``shape``; raise EstimationError otherwise."""
    try:
        codes = np.array(status, dtype=np.int64)
    except (TypeError, ValueError, OverflowError) as error:
        raise EstimationError(f'status: expected 6 codes, got {status!r}') from error
    if codes.shape != shape:
        raise EstimationError(f'status: expected shape {shape}, got {codes.shape}')
    return codes


class PoseEstimator:
    """Sensor readings to pose, velocity and acceleration; see the module docstring.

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
        cfg = self.config
        self.pose_noise_std = pose_noise_std(stage, cfg)
        self._sensor_count = len(stage.sensors)
        self._shape = (self._sensor_count,)
        self._geo = pose_update.geometry_table(stage)
        gains = PoseFilter(
            cfg.dt_s,
            self.pose_noise_std,
            np.array(cfg.filter_corner_hz),
            gain_periods(cfg.dt_s, cfg.invalid_after_s),
        ).gains
        par = np.zeros((pose_update.PAR_ROWS + 3 * len(gains), 6))
        par[pose_update.P_GAIN : pose_update.P_GAIN + 3] = gains[0]
        par[pose_update.P_GAINS :] = gains.reshape(-1, 6)
        par[pose_update.P_PERIOD, pose_update.S_DT] = cfg.dt_s
        lower, upper = np.array(stage.travel_lower), np.array(stage.travel_upper)
        margins = np.array([cfg.travel_margin_m] * 3 + [cfg.travel_margin_rad] * 3)
        par[pose_update.P_CENTRE] = 0.5 * (lower + upper)
        par[pose_update.P_REACH] = 0.5 * (upper - lower) + margins
        par[pose_update.P_RELINEARIZE] = [cfg.relinearize_translation_m] * 3 + [
            cfg.relinearize_rotation_rad
        ] * 3
        scalars = par[pose_update.P_SCALARS]
        scalars[pose_update.S_GATE] = cfg.innovation_gate_m
        scalars[pose_update.S_INVALID_AFTER] = cfg.invalid_after_s
        scalars[pose_update.S_TOLERANCE] = cfg.solver_tolerance_m
        scalars[pose_update.S_MAX_ITERATIONS] = cfg.max_iterations
        scalars[pose_update.S_RANGE_LOW], scalars[pose_update.S_RANGE_HIGH] = stage.sensor_range_m
        self._par = par
        self._mem = np.zeros((pose_update.MEM_ROWS, 6))
        self._mem[pose_update.M_WARM] = stage.operating_pose
        pose_update.relinearize(self._mem[pose_update.M_WARM].copy(), self._mem, self._geo)
        self.reset()

    def apply(self, currents: npt.ArrayLike) -> None:
        """The coil currents commanded after this sample: ignored (the kinematic filter knows
        nothing of the inputs; the ``'model'`` filter's :meth:`ModelPoseEstimator.apply`)."""

    @property
    def filter_gain(self) -> FloatArray:
        """Steady-state Kalman gains, rows (position, velocity, acceleration), one column/DOF."""
        result: FloatArray = self._par[pose_update.P_GAIN : pose_update.P_GAIN + 3].copy()
        return result

    def reset(self, pose: npt.ArrayLike | None = None) -> None:
        """Forget the state; with ``pose``, restart from it at rest (trusted as accepted)."""
        mem = self._mem
        if pose is not None:
            start = checked_vector(pose, 6, 'pose')
            if not np.all(np.isfinite(start)):
                raise EstimationError(f'reset pose must be finite, got {start}')
            mem[pose_update.M_WARM] = start
        flags = mem[pose_update.M_FLAGS]
        flags[:] = 0.0
        flags[pose_update.F_LAST_TIME] = flags[pose_update.F_LAST_ACCEPT] = _NAN
        flags[pose_update.F_INITIALIZED] = 0.0 if pose is None else 1.0
        mem[pose_update.M_FILTER : pose_update.M_FILTER + 3] = 0.0
        mem[pose_update.M_FILTER] = mem[pose_update.M_WARM]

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
        # float64 / uint8 / int64 vectors go to the kernel as they are (no copy, no re-check)
        if not (
            type(distance) is np.ndarray
            and distance.dtype is _FLOAT64
            and distance.shape == self._shape
        ):
            distance = checked_vector(distance, self._sensor_count, 'distance')
        if not (
            type(status) is np.ndarray
            and status.dtype in _CODE_TYPES
            and status.shape == self._shape
        ):
            status = checked_status(status, distance.shape)
        if not math.isfinite(time_s):
            raise EstimationError(f'time_s must be finite, got {time_s!r}')
        time_s = float(time_s)
        out = np.empty((pose_update.OUT_ROWS, 6))
        codes = np.empty(self._sensor_count, dtype=np.uint8)
        result = pose_update.pose_update_step(
            distance, status, time_s, self._mem, self._par, self._geo, out, codes
        )
        out.setflags(write=False)
        codes.setflags(write=False)
        return Estimate(
            out[pose_update.O_POSE],
            out[pose_update.O_VELOCITY],
            out[pose_update.O_ACCELERATION],
            out.item(pose_update.O_RESIDUAL, 0),
            result & pose_update.VALID_BIT != 0,
            codes,
            result >> pose_update.ITERATIONS_SHIFT,
            out[pose_update.O_MEASURED],
            result & pose_update.ACCEPTED_BIT != 0,
            time_s,
        )


def warm_up(stage: Stage | None = None) -> None:
    """Compile (or load from numba's on-disk cache) every estimator kernel, for every argument
    type the callers pass: float64 readings and uint8 or int64 status, each writable (messages,
    tests) or read-only (the simulator's samples). Call once after installing to fill the cache
    (later processes then load instead of compiling)."""
    stage = stage if stage is not None else load_stage()
    estimator = PoseEstimator(stage)
    distance = sensor_readings(stage, stage.operating_pose)
    for readings_writable, status_writable, dtype in itertools.product(
        (True, False), (True, False), _CODE_TYPES
    ):
        readings = distance.copy()
        status = np.zeros(estimator._sensor_count, dtype=dtype)
        readings.setflags(write=readings_writable)
        status.setflags(write=status_writable)
        estimator.reset()
        estimator.update(readings, status, 0.0)
