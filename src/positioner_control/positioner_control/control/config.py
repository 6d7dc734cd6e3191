"""Frozen, validated gain sets of the controllers (ASMC eq. 17-24, SMC, PID baseline)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_control.errors import ConfigError

FloatArray = npt.NDArray[np.float64]
Vector6 = tuple[float, float, float, float, float, float]

CONTROLLER_KINDS = ('asmc', 'smc', 'pid', 'pid_aw', 'lqg')
"""Control laws :func:`make_controller` builds ('pid_aw' and 'lqg': the baselines of
:mod:`positioner_control.control.pid` and :mod:`positioner_control.control.lqg`)."""

MIN_LQG_BANDWIDTH_RAD_S = 1.0
"""Below this the LQG's Riccati equations are numerically singular at 10 us periods."""
MAX_LQG_DELAY_SAMPLES = 3
"""Most sample periods of actuation delay the LQG's model may carry."""


def _six(values: float, rotational: float) -> Vector6:
    return (values, values, values, rotational, rotational, rotational)


@dataclass(frozen=True)
class ControllerConfig:
    """Every gain of the three control laws; 6-vectors in axis order (x, y, z, psi, phi, theta).

    Sliding mode (eq. 17, 19, 20): ``lambda_gain`` Lambda [1/s], ``k_gain`` K [1/s],
    ``n_gain`` N [m/s^2 or rad/s^2, per unit inertia], ``epsilon`` boundary layer eps [m/s or
    rad/s]. Adaptation (eq. 24, per unit inertia): ``gamma_*`` Gamma_1..4 and ``sigma_*``
    Sigma_1..4 (sigma-modification). ``bu_lower_fraction``/``bu_upper_fraction`` bound the
    diagonal of B_u0_hat relative to nominal (projection). PID (baseline): ``pid_kp`` [1/s^2],
    ``pid_ki`` [1/s^3], ``pid_kd`` [1/s], ``pid_integral_limit`` [m s or rad s].
    PID with anti-windup ('pid_aw'): ``pid_bandwidth`` [rad/s], the triple closed-loop pole of
    each axis. LQG ('lqg'): ``lqg_bandwidth`` [rad/s], the LQR's Butterworth corner per axis;
    ``lqg_observer_bandwidth`` [rad/s], the Kalman filter's per axis; ``lqg_delay_samples``
    the actuation delay [samples] its model carries. The baselines' defaults give the ASMC's
    default hold noise in the batch loop (``python -m bench baselines``, docs/control.md).
    """

    lambda_gain: Vector6 = _six(20.0, 20.0)
    k_gain: Vector6 = _six(20.0, 20.0)
    n_gain: Vector6 = _six(2.0e-3, 6.0e-2)
    epsilon: Vector6 = _six(1.0e-3, 3.0e-2)
    gamma_a: Vector6 = _six(2.0e3, 2.0e3)
    gamma_bd: Vector6 = _six(2.0e3, 2.0e3)
    gamma_bu: Vector6 = _six(2.0, 2.0)
    gamma_wc: Vector6 = _six(600.0, 600.0)
    sigma_a: Vector6 = _six(1.0e-3, 1.0e-3)
    sigma_bd: Vector6 = _six(1.0e-3, 1.0e-3)
    sigma_bu: Vector6 = _six(1.0e-2, 1.0e-2)
    sigma_wc: Vector6 = _six(1.0e-6, 1.0e-6)
    bu_lower_fraction: float = 0.3
    bu_upper_fraction: float = 3.0
    leak_to_nominal: bool = True
    pid_kp: Vector6 = _six(400.0, 400.0)
    pid_ki: Vector6 = _six(2000.0, 2000.0)
    pid_kd: Vector6 = _six(40.0, 40.0)
    pid_integral_limit: Vector6 = _six(1.0e-4, 1.0e-3)
    pid_bandwidth: Vector6 = _six(16.0, 16.0)
    lqg_bandwidth: Vector6 = _six(17.5, 17.5)
    lqg_observer_bandwidth: Vector6 = _six(70.0, 70.0)
    lqg_delay_samples: int = 0

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool):
                continue
            if isinstance(value, tuple):
                object.__setattr__(self, item.name, _validated_six(item.name, value))
        _require_positive_six(
            self,
            (
                'lambda_gain',
                'k_gain',
                'epsilon',
                'pid_integral_limit',
                'pid_bandwidth',
                'lqg_bandwidth',
                'lqg_observer_bandwidth',
            ),
        )
        for name in ('lqg_bandwidth', 'lqg_observer_bandwidth'):
            if min(getattr(self, name)) < MIN_LQG_BANDWIDTH_RAD_S:
                raise ConfigError(
                    f'{name}: every entry must be >= {MIN_LQG_BANDWIDTH_RAD_S} rad/s, '
                    f'got {getattr(self, name)}'
                )
        delay = self.lqg_delay_samples
        if not (
            isinstance(delay, int)
            and not isinstance(delay, bool)
            and 0 <= delay <= MAX_LQG_DELAY_SAMPLES
        ):
            raise ConfigError(
                f'lqg_delay_samples: must be an int in 0..{MAX_LQG_DELAY_SAMPLES}, got {delay!r}'
            )
        _require_non_negative_six(
            self,
            (
                'n_gain',
                'gamma_a',
                'gamma_bd',
                'gamma_bu',
                'gamma_wc',
                'sigma_a',
                'sigma_bd',
                'sigma_bu',
                'sigma_wc',
                'pid_kp',
                'pid_ki',
                'pid_kd',
            ),
        )
        if not 0.0 < self.bu_lower_fraction < 1.0 < self.bu_upper_fraction:
            raise ConfigError(
                'bu_lower_fraction: must lie in (0, 1) and bu_upper_fraction > 1, '
                f'got {self.bu_lower_fraction}, {self.bu_upper_fraction}'
            )
        if not math.isfinite(self.bu_upper_fraction):
            raise ConfigError('bu_upper_fraction: must be finite')

    def array(self, name: str) -> FloatArray:
        """The 6-vector field ``name`` as a float array."""
        return np.array(getattr(self, name), dtype=np.float64)

    def replaced(self, **changes: Any) -> ControllerConfig:
        """A copy with ``changes`` applied (validated); scalars broadcast to 6-vectors."""
        values = {item.name: getattr(self, item.name) for item in fields(self)}
        for name, value in changes.items():
            if name not in values:
                raise ConfigError(f'{name}: unknown controller gain')
            if isinstance(values[name], tuple) and isinstance(value, (int, float)):
                value = (float(value),) * 6
            values[name] = value
        return ControllerConfig(**values)


def _validated_six(name: str, value: tuple[Any, ...]) -> Vector6:
    try:
        numbers = tuple(float(v) for v in value)
    except (TypeError, ValueError) as error:
        raise ConfigError(f'{name}: expected six numbers, got {value!r}') from error
    if len(numbers) != 6 or not all(math.isfinite(v) for v in numbers):
        raise ConfigError(f'{name}: expected six finite numbers, got {value!r}')
    return (numbers[0], numbers[1], numbers[2], numbers[3], numbers[4], numbers[5])


def _require_positive_six(config: ControllerConfig, names: tuple[str, ...]) -> None:
    for name in names:
        if min(getattr(config, name)) <= 0.0:
            raise ConfigError(f'{name}: every entry must be > 0, got {getattr(config, name)}')


def _require_non_negative_six(config: ControllerConfig, names: tuple[str, ...]) -> None:
    for name in names:
        if min(getattr(config, name)) < 0.0:
            raise ConfigError(f'{name}: every entry must be >= 0, got {getattr(config, name)}')
