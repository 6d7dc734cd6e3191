"""The controller node's parameter table (pure): one row per parameter, declared once.

Each row gives the name, default, description with unit and the allowed range; the node turns
the rows into ROS parameter descriptors and validates live changes with
:func:`config_with_changes`.
"""

from __future__ import annotations

import math

from positioner_control.control.config import CONTROLLER_KINDS, ControllerConfig
from positioner_control.errors import ConfigError
from positioner_runtime.parameter_spec import ParameterSpec, ParamValue

LIVE = False
"""``read_only`` of the rows that may change while the node runs (checked by
:func:`config_with_changes`)."""

_DEFAULTS = ControllerConfig()

_GAIN_ROWS: tuple[tuple[str, str, float, float], ...] = (
    ('lambda_gain', 'sliding-surface slope Lambda, eq. 17 [1/s]', 1e-3, 1e4),
    ('k_gain', 'reaching gain K, eq. 19 [1/s]', 1e-3, 1e4),
    ('n_gain', 'switching gain N per unit inertia, eq. 19 [m/s^2 | rad/s^2]', 0.0, 1e3),
    ('epsilon', 'boundary-layer width eps of sat(S/eps), eq. 20 [m/s | rad/s]', 1e-9, 1.0),
    ('gamma_a', 'adaptation gain Gamma_1 of A0_hat, eq. 24 [1/m^2 s ...]', 0.0, 1e9),
    ('gamma_bd', 'adaptation gain Gamma_2 of B_d0_hat, eq. 24 [1/m^2 ...]', 0.0, 1e9),
    ('gamma_bu', 'adaptation gain Gamma_3 of B_u0_hat, eq. 24 [A^-2 ...]', 0.0, 1e9),
    ('gamma_wc', 'adaptation gain Gamma_4 of W_c0_hat, eq. 24 [1/s]', 0.0, 1e9),
    ('sigma_a', 'sigma-modification Sigma_1 of A0_hat, eq. 24 [1]', 0.0, 1e3),
    ('sigma_bd', 'sigma-modification Sigma_2 of B_d0_hat, eq. 24 [1]', 0.0, 1e3),
    ('sigma_bu', 'sigma-modification Sigma_3 of B_u0_hat, eq. 24 [1]', 0.0, 1e3),
    ('sigma_wc', 'sigma-modification Sigma_4 of W_c0_hat, eq. 24 [1]', 0.0, 1e3),
    ('pid_kp', 'PID proportional gain per unit inertia [1/s^2]', 0.0, 1e7),
    ('pid_ki', 'PID integral gain per unit inertia [1/s^3]', 0.0, 1e9),
    ('pid_kd', 'PID derivative gain (on velocity) per unit inertia [1/s]', 0.0, 1e4),
    ('pid_integral_limit', 'PID integrator clamp [m s | rad s]', 1e-12, 1.0),
)

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        'controller',
        'asmc',
        f'control law, one of {CONTROLLER_KINDS}',
        choices=CONTROLLER_KINDS,
        read_only=LIVE,
    ),
    ParameterSpec(
        'dt_s',
        1e-3,
        'control period used by the adaptive laws and PID [s]',
        1e-5,
        0.1,
        read_only=True,
    ),
    ParameterSpec(
        'stage_path', '', 'stage description YAML; empty = the shipped one', read_only=True
    ),
    ParameterSpec(
        'adaptation_path',
        'adaptation.json',
        'default file of save_adaptation / load_adaptation (JSON)',
        read_only=LIVE,
    ),
    *(
        ParameterSpec(
            name,
            tuple(getattr(_DEFAULTS, name)),
            f'{text}; order x y z psi phi theta',
            low,
            high,
            read_only=LIVE,
        )
        for name, text, low, high in _GAIN_ROWS
    ),
    ParameterSpec(
        'bu_lower_fraction',
        _DEFAULTS.bu_lower_fraction,
        'projection: lower bound of B_u0_hat diagonal / nominal [1]',
        0.01,
        0.99,
        read_only=LIVE,
    ),
    ParameterSpec(
        'bu_upper_fraction',
        _DEFAULTS.bu_upper_fraction,
        'projection: upper bound of B_u0_hat diagonal / nominal [1]',
        1.01,
        100.0,
        read_only=LIVE,
    ),
    ParameterSpec(
        'leak_to_nominal',
        _DEFAULTS.leak_to_nominal,
        'sigma-modification leaks towards the nominal model (False: towards zero, as in eq. 24)',
        read_only=LIVE,
    ),
)

GAIN_NAMES: tuple[str, ...] = tuple(row[0] for row in _GAIN_ROWS) + (
    'bu_lower_fraction',
    'bu_upper_fraction',
    'leak_to_nominal',
)
"""Parameters that map one-to-one onto :class:`ControllerConfig` fields."""

_BY_NAME = {spec.name: spec for spec in PARAMETERS}


def spec_of(name: str) -> ParameterSpec:
    """The row of parameter ``name``."""
    try:
        return _BY_NAME[name]
    except KeyError as error:
        raise ConfigError(f'unknown parameter {name!r}') from error


def check_value(name: str, value: ParamValue) -> None:
    """Raise ConfigError with a reason when ``value`` is outside the row's range or choices."""
    spec = spec_of(name)
    if spec.choices and value not in spec.choices:
        raise ConfigError(f'{name}: {value!r} is not one of {spec.choices}')
    if isinstance(spec.default, tuple):
        if not isinstance(value, (tuple, list)) or len(value) != 6:
            raise ConfigError(f'{name}: expected six numbers, got {value!r}')
        numbers = [float(v) for v in value]
    elif isinstance(spec.default, float):
        numbers = [float(value)]  # type: ignore[arg-type]
    else:
        return
    for number in numbers:
        if not math.isfinite(number):
            raise ConfigError(f'{name}: {number} is not finite')
        if spec.low is not None and number < spec.low:
            raise ConfigError(f'{name}: {number} is below the minimum {spec.low}')
        if spec.high is not None and number > spec.high:
            raise ConfigError(f'{name}: {number} is above the maximum {spec.high}')


def config_with_changes(
    config: ControllerConfig, changes: dict[str, ParamValue]
) -> ControllerConfig:
    """``config`` with the gain ``changes`` applied, every value range-checked and validated."""
    gains: dict[str, ParamValue] = {}
    for name, value in changes.items():
        check_value(name, value)
        if name in GAIN_NAMES:
            if isinstance(value, (list, tuple)):
                gains[name] = tuple(float(v) for v in value)
            else:
                gains[name] = value
    return config.replaced(**gains)
