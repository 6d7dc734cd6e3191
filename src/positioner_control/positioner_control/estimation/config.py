"""Configuration of the pose estimator (frozen, validated on construction)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from positioner_control.errors import ConfigError

DOF_COUNT = 6
FILTER_KINDS = ('kinematic', 'model')
"""``EstimatorConfig.filter``: the constant-acceleration filter or the input-aware one."""


def _require_positive(value: float, what: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ConfigError(f'{what}: must be a positive finite number, got {value!r}')


@dataclass(frozen=True)
class EstimatorConfig:
    """Tuning of :class:`~positioner_control.estimation.PoseEstimator`.

    Attributes
    ----------
    dt_s
        Nominal sensor sample period [s]; the filter gains are computed for it (1 kHz).
    filter_corner_hz
        Corner (pole) frequency of each DOF's constant-acceleration Kalman filter [Hz], order
        (x, y, z, psi, phi, theta). The position response's -3 dB point is ~2.7x higher (20 Hz
        -> 54 Hz, see ``estimation.kalman``).
    measurement_noise_rms_m
        Sensor noise [m] the filter assumes; ``None`` uses the stage's noise and quantization
        (``sqrt(noise^2 + resolution^2 / 12)``).
    innovation_gate_m
        A reading further than this from the prediction is rejected as a jump [m].
    invalid_after_s
        The estimate is marked invalid once no sample was accepted for longer than this [s].
    max_iterations
        Most Gauss-Newton steps per sample.
    solver_tolerance_m
        Gauss-Newton stops when every reading matches the forward model to this [m]; with the
        solver's final step the pose is ~1000x more accurate (10 nm -> ~0.01 nm equivalent).
    travel_margin_m, travel_margin_rad
        A solved pose beyond the travel by more than these is rejected [m], [rad].
    relinearize_translation_m, relinearize_rotation_rad
        The solver's cached Jacobian is recomputed after the pose moved this far [m], [rad].
    filter
        ``'kinematic'``: the constant-acceleration filter of ``estimation.kalman``, blind to
        the currents; ``'model'``: the input-aware filter of ``estimation.model_filter`` (the
        dynamic model, the applied coil currents, a force disturbance per DOF).
    model_corner_hz
        ``'model'``: Butterworth corner of each DOF's observer [Hz], order (x, y, z, psi, phi,
        theta); it sets the disturbance's force noise density (``model_filter``).
    model_delay_periods
        ``'model'``: the plant's actuation delay in whole sample periods (1: a command acts
        from the next sample on, the ``lab`` plant and a read-compute-write DAQ; 0: at once).
    """

    dt_s: float = 1.0e-3
    filter_corner_hz: tuple[float, ...] = (20.0,) * DOF_COUNT
    measurement_noise_rms_m: float | None = None
    innovation_gate_m: float = 50.0e-6
    invalid_after_s: float = 0.02
    max_iterations: int = 10
    solver_tolerance_m: float = 1.0e-8
    travel_margin_m: float = 1.0e-3
    travel_margin_rad: float = 5.0e-3
    relinearize_translation_m: float = 0.25e-3
    relinearize_rotation_rad: float = 1.0e-3
    filter: str = 'kinematic'
    model_corner_hz: tuple[float, ...] = (20.0,) * DOF_COUNT
    model_delay_periods: int = 1

    def __post_init__(self) -> None:
        for name in (
            'dt_s',
            'innovation_gate_m',
            'invalid_after_s',
            'solver_tolerance_m',
            'travel_margin_m',
            'travel_margin_rad',
            'relinearize_translation_m',
            'relinearize_rotation_rad',
        ):
            _require_positive(getattr(self, name), name)
        if self.measurement_noise_rms_m is not None:
            _require_positive(self.measurement_noise_rms_m, 'measurement_noise_rms_m')
        corners = tuple(self.filter_corner_hz)
        if len(corners) != DOF_COUNT:
            raise ConfigError(f'filter_corner_hz: needs {DOF_COUNT} values, got {corners!r}')
        nyquist = 0.5 / self.dt_s
        for corner in corners:
            _require_positive(corner, 'filter_corner_hz')
            if corner >= 0.2 * nyquist:
                raise ConfigError(
                    f'filter_corner_hz: {corner} must stay below 0.2 x Nyquist ({0.2 * nyquist})'
                )
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ConfigError(
                f'max_iterations: must be an integer >= 1, got {self.max_iterations!r}'
            )
        if self.invalid_after_s < self.dt_s:
            raise ConfigError('invalid_after_s: must be at least one sample period dt_s')
        object.__setattr__(self, 'filter_corner_hz', tuple(float(c) for c in corners))
        if self.filter not in FILTER_KINDS:
            raise ConfigError(f'filter: must be one of {FILTER_KINDS}, got {self.filter!r}')
        model_corners = tuple(self.model_corner_hz)
        if len(model_corners) != DOF_COUNT:
            raise ConfigError(f'model_corner_hz: needs {DOF_COUNT} values, got {model_corners!r}')
        for corner in model_corners:
            _require_positive(corner, 'model_corner_hz')
            if corner >= 0.2 * nyquist:
                raise ConfigError(
                    f'model_corner_hz: {corner} must stay below 0.2 x Nyquist ({0.2 * nyquist})'
                )
        object.__setattr__(self, 'model_corner_hz', tuple(float(c) for c in model_corners))
        delay = self.model_delay_periods
        if not (isinstance(delay, int) and not isinstance(delay, bool) and 0 <= delay <= 4):
            raise ConfigError(f'model_delay_periods: must be an integer 0..4, got {delay!r}')
