"""Coil-force monitor: a coil whose current makes no force, from the model's force residual.

A current read-back (``positioner_driver.coil_monitor``) sees an open coil, not a short
across the winding: the amplifier's current flows, the force does not. Only the motion can
show it. The monitor runs its own input-aware filter (``estimation.model_filter``, paper eq.
5-13: the nominal model, the applied currents, a force disturbance per DOF) on the pose the
caller has, and compares the disturbance it estimates with what each coil's missing force
would look like.

Per sample, with ``d`` the filter's disturbance acceleration (the acceleration the model does
not explain, (6,)), ``i`` the currents applied (per coil, (8,)) and ``M^-1 W`` the wrench per
unit current and unit inertia (eq. 6 at the operating gap):

* in each window ``(smoothing_tau_s, baseline_tau_s)`` of ``windows``: ``e = d_s - b``, the
  disturbance smoothed over ``smoothing_tau_s`` minus its baseline ``b`` (an exponential mean
  over ``baseline_tau_s``). The per-axis spread ``sigma`` of ``e`` is learnt alike
  (exponential mean of ``e^2``): what the model does not explain on a healthy stage (sensor
  noise, floor vibration, model error) sets the scale. A short window catches a coil that
  loses a large force (the vertical coils' bias) within milliseconds, a long one a coil that
  carries only the small currents of a motion (the horizontal coils in the Y sine);
* a coil ``k`` that makes no force leaves ``e = alpha s_k`` with ``s_k = -(M^-1 W)_k i_k``
  (its current's acceleration, smoothed as ``d``) and ``alpha = 1`` (0.5: half its force);
  weighted by ``sigma^-2`` the least-squares ``alpha_k``, the significance
  ``z_k = |alpha_k| |s_k|`` and the misfit (the share of ``e`` that ``alpha_k s_k`` leaves
  unexplained) are computed for every coil;
* coil ``k`` is a candidate while, in some window, ``alpha_k`` lies in ``[min_missing,
  max_missing]``, ``z_k >= z_threshold`` and the misfit is at most ``max_misfit``; a
  candidate for ``confirm_s`` in a row is flagged (it stays until
  :meth:`CoilForceMonitor.reset`, or until the check below takes it back).

A window's baseline and spread stop learning while some coil is more than half way to the
significance threshold there with a fitting ``alpha`` (so an onset is not absorbed), for at
most ``freeze_max_s``. The monitor judges only while the caller says the commands are applied and
the state is valid, the pose is ``clearance_m`` inside the travel (no stop contact forces)
and, after a (re)start, ``settle_s`` has passed (the baseline and spread have been learnt).
A flag is checked after ``verify_s`` of judged samples (time out of flight, and the learning
after it, does not count), when the caller has left the coil out
(its current 0, so its force is in neither the model nor the plant): the long window's
disturbance, against that window's baseline when the flag was raised, is fitted to the force
found missing. Still missing (share ``>= min_missing``, significance ``>= z_threshold / 2``)
means that an outside force equal to the coil's own appeared (e.g. a load of its weight put on
the coil's magnet), not a failure: the flag is taken back (:attr:`CoilForceMonitor.cleared`)
and the baselines are learnt again with that force in them. A flagged coil the caller keeps
in the allocation (its current not below a tenth of what it carried when flagged) cannot be
checked that way, its force missing in both cases: its flag stays. A coil carrying no current
has no force to lose and is not judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from positioner_control.errors import ConfigError
from positioner_control.estimation.coil_force_step import (
    JUDGED,
    L_CONFIRM,
    L_FREEZE,
    L_MAX_MISFIT,
    L_MAX_MISSING,
    L_MIN_MISSING,
    L_SETTLE,
    L_VERIFY,
    L_Z,
    LIMITS,
    BoolArray,
    coil_force_step,
)
from positioner_control.estimation.model_estimator import kernel_arrays
from positioner_control.estimation.model_filter import AXES, model_filter_design
from positioner_control.estimation.model_step import M_COMMAND, P_POSE, command_of_currents
from positioner_control.estimation.sensor_model import FloatArray
from positioner_description import Stage


@dataclass(frozen=True)
class CoilForceMonitorConfig:
    """Settings of the coil-force monitor (module docstring).

    Attributes
    ----------
    dt_s
        Sample period [s].
    corner_hz
        Corner of the monitor's filter per DOF [Hz] (``model_filter``'s Butterworth rule).
    delay_periods
        Actuation delay of the plant in whole periods [1].
    windows
        ``(smoothing_tau_s, baseline_tau_s)`` of each window: the time constants of the
        disturbance's smoothing and of its baseline and spread [s].
    settle_s
        Judging starts this long after a (re)start [s].
    confirm_s
        A candidate is flagged after this long in a row [s].
    verify_s
        A flag is checked this long after it was raised [s] (module docstring).
    freeze_max_s
        The baseline stops learning at most this long for a candidate [s].
    min_missing, max_missing
        The range of the missing share of a coil's force that is a failure [1].
    z_threshold
        Significance of the missing force in units of the spread [1].
    max_misfit
        Largest share of the disturbance's weighted energy left unexplained [1].
    clearance_m
        Distance from the travel's translation bounds below which nothing is judged [m].
    """

    dt_s: float = 1e-3
    corner_hz: float = 60.0
    delay_periods: int = 1
    windows: tuple[tuple[float, float], ...] = ((2e-3, 1.0), (0.2, 8.0))
    settle_s: float = 2.0
    confirm_s: float = 2e-3
    verify_s: float = 0.4
    freeze_max_s: float = 0.5
    min_missing: float = 0.5
    max_missing: float = 1.5
    z_threshold: float = 8.0
    max_misfit: float = 0.3
    clearance_m: float = 2.5e-4

    def __post_init__(self) -> None:
        positive = (
            'dt_s',
            'corner_hz',
            'confirm_s',
            'verify_s',
            'freeze_max_s',
            'z_threshold',
            'max_misfit',
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(
                    f'coil force monitor {name}: must be finite and > 0, got {value!r}'
                )
        if not self.windows or not all(
            len(w) == 2 and all(math.isfinite(v) and v > 0.0 for v in w) for w in self.windows
        ):
            raise ConfigError(
                'coil force monitor windows: need (smoothing_tau_s, baseline_tau_s) pairs, '
                f'all finite and > 0, got {self.windows!r}'
            )
        for name in ('settle_s', 'clearance_m'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(
                    f'coil force monitor {name}: must be finite and >= 0, got {value!r}'
                )
        if not 0.0 < self.min_missing < 1.0 < self.max_missing:
            raise ConfigError(
                'coil force monitor: need 0 < min_missing < 1 < max_missing, got '
                f'{self.min_missing!r}, {self.max_missing!r}'
            )
        if isinstance(self.delay_periods, bool) or not (
            isinstance(self.delay_periods, int) and 0 <= self.delay_periods <= 10
        ):
            raise ConfigError(
                f'coil force monitor delay_periods: must be an int in 0..10, got '
                f'{self.delay_periods!r}'
            )


class CoilForceMonitor:
    """The module docstring's test; :meth:`update` once per sample, then :meth:`apply`.

    Parameters
    ----------
    stage
        Stage description (the nominal model, the coils' wrench, the travel).
    config
        Settings; the defaults suit the ``lab`` plant at 1 kHz.
    pose_noise
        Single-sample noise of the pose the caller feeds, per DOF [m, rad]; default the six
        sensors' noise through their Jacobian (the kinematic estimator's value).
    """

    def __init__(
        self,
        stage: Stage,
        config: CoilForceMonitorConfig | None = None,
        pose_noise: FloatArray | None = None,
    ) -> None:
        self.config = cfg = config or CoilForceMonitorConfig()
        if pose_noise is None:
            from positioner_control.estimation.config import EstimatorConfig
            from positioner_control.estimation.estimator import pose_noise_std

            pose_noise = pose_noise_std(stage, EstimatorConfig())
        design = model_filter_design(
            stage, cfg.dt_s, pose_noise, np.full(AXES, cfg.corner_hz), cfg.delay_periods
        )
        self._mat, self._par, self._wrench, self._gravity = kernel_arrays(design)
        self._mem = np.zeros((3, design.phi.shape[0]))
        self._signature = np.ascontiguousarray(
            -design.inverse_inertia[:, None] * design.wrench_of_currents
        )
        coils = self._signature.shape[1]
        self._lower = np.asarray(stage.travel_lower, dtype=np.float64).copy()
        self._upper = np.asarray(stage.travel_upper, dtype=np.float64).copy()
        self._lower[:3] += cfg.clearance_m
        self._upper[:3] -= cfg.clearance_m
        smoothing = np.array([w[0] for w in cfg.windows])
        self._keep = np.exp(-cfg.dt_s / smoothing)
        self._rate = cfg.dt_s / np.array([w[1] for w in cfg.windows])
        windows = len(cfg.windows)
        self._windows = np.zeros((windows, AXES + coils))
        self._base = np.zeros((windows, AXES))
        self._spread2 = np.zeros((windows, AXES))
        self._frozen = np.zeros(windows, dtype=np.int64)
        self._count = np.zeros(coils, dtype=np.int64)
        self._failed = np.zeros(coils, dtype=np.bool_)
        self._new = np.zeros(coils, dtype=np.bool_)
        self._cleared = np.zeros(coils, dtype=np.bool_)
        self._verify = np.zeros(coils, dtype=np.int64)
        self._verify_rows = np.zeros((coils, 2 * AXES + 1))
        self._rise = np.zeros(coils, dtype=np.int64)
        self._counters = np.zeros(2, dtype=np.int64)
        self._limits = np.zeros(LIMITS)
        self._limits[L_MIN_MISSING] = cfg.min_missing
        self._limits[L_MAX_MISSING] = cfg.max_missing
        self._limits[L_MAX_MISFIT] = cfg.max_misfit
        self._limits[L_Z] = cfg.z_threshold
        self._limits[L_FREEZE] = max(1, round(cfg.freeze_max_s / cfg.dt_s))
        self._limits[L_CONFIRM] = max(1, round(cfg.confirm_s / cfg.dt_s))
        self._limits[L_SETTLE] = max(1, round(cfg.settle_s / cfg.dt_s))
        self._limits[L_VERIFY] = max(1, round(cfg.verify_s / cfg.dt_s))
        self._current = np.zeros(coils)
        self.missing = np.zeros(coils)
        """The latest ``alpha_k`` per coil [1] (0 while not judging)."""
        self.significance = np.zeros(coils)
        """The latest ``z_k`` per coil [1] (0 while not judging)."""
        self._judged = False

    @property
    def failed(self) -> BoolArray:
        """Per coil: flagged as making no force (a copy)."""
        return self._failed.copy()

    @property
    def onset_s(self) -> FloatArray:
        """Per coil: how long its missing force has been rising in the short window [s] (at a
        coil's flag: the time since the fault showed, about the detection delay; 0 while its
        significance there is below 1)."""
        result: FloatArray = self._rise.astype(np.float64) * self.config.dt_s
        return result

    @property
    def smoothed_currents(self) -> FloatArray:
        """The coil currents (8,) [A] smoothed as the short window's disturbance."""
        result: FloatArray = self._windows[0, AXES:].copy()
        return result

    @property
    def cleared(self) -> BoolArray:
        """Per coil: its flag was taken back at the latest sample (a copy; module docstring)."""
        return self._cleared.copy()

    @property
    def judging(self) -> bool:
        """True while the latest sample was judged."""
        return self._judged

    def reset(self) -> None:
        """Forget the flags; the next usable sample restarts the filter and the learning."""
        self._failed[:] = False
        self._verify[:] = 0
        self.update(np.full(AXES, np.nan), False)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the step for the argument types of
        :meth:`update` and :meth:`apply`, then forget everything (a fresh monitor)."""
        self.apply(np.zeros(self._current.shape))
        self.update(np.asarray(self._par[:, P_POSE]), True)
        self.reset()
        self._current[:] = 0.0
        self._mem[:] = 0.0

    def apply(self, currents: FloatArray) -> None:
        """The coil currents (8,) [A] applied after this sample (the filter's next input).

        Raises
        ------
        ConfigError
            When there are not eight currents or one is not finite.
        """
        currents = np.asarray(currents, dtype=np.float64)
        if currents.shape != self._current.shape or not command_of_currents(
            self._wrench, self._gravity, currents, self._mem[M_COMMAND]
        ):
            raise ConfigError(f'coil force monitor: expected 8 finite currents, got {currents}')
        self._current[:] = currents

    def update(self, pose: FloatArray, valid: bool, applied: bool = True) -> BoolArray:
        """Take one sample's pose [m, rad] (``valid``: the estimator's word; ``applied``: the
        stage applies the commands); the coils newly flagged at this sample (8,), a copy."""
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (AXES,):
            raise ConfigError(f'coil force monitor: expected a pose of 6, got {pose.shape}')
        done = coil_force_step(
            self._mem,
            self._mat,
            self._par,
            pose,
            bool(valid) and bool(applied),
            self._lower,
            self._upper,
            self._current,
            self._signature,
            self._keep,
            self._rate,
            self._windows,
            self._base,
            self._spread2,
            self._frozen,
            self._count,
            self._failed,
            self._verify,
            self._verify_rows,
            self._rise,
            self._counters,
            self._limits,
            self.missing,
            self.significance,
            self._new,
            self._cleared,
        )
        self._judged = done == JUDGED
        return self._new.copy()
