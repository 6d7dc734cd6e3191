"""The parameter tables of the controller, pose_estimator and trajectory nodes (pure).

One row per parameter, declared once by its node (name, default, description with unit, range
or choices): :data:`CONTROLLER_PARAMETERS` (live changes validated by
:func:`config_with_changes`), :data:`POSE_ESTIMATOR_PARAMETERS` and
:data:`TRAJECTORY_PARAMETERS` (read once at start). ``docs/parameters.md`` is generated from
them.
"""

from __future__ import annotations

import math

from positioner_control.control.config import (
    CONTROLLER_KINDS,
    MAX_LQG_DELAY_SAMPLES,
    MIN_LQG_BANDWIDTH_RAD_S,
    ControllerConfig,
)
from positioner_control.control.excitation import ExcitationConfig
from positioner_control.errors import ConfigError
from positioner_control.estimation.calibration_monitor import CalibrationMonitorConfig
from positioner_control.estimation.config import FILTER_KINDS, EstimatorConfig
from positioner_control.trajectory import experiment_presets, profile_names
from positioner_runtime.affinity import AFFINITY_SPEC
from positioner_runtime.parameter_spec import ParameterSpec, ParamValue
from positioner_runtime.scheduling import DDS_PRIORITY_SPEC, PRIORITY_SPEC

PROCESS_PARAMETERS: tuple[ParameterSpec, ...] = (PRIORITY_SPEC, AFFINITY_SPEC, DDS_PRIORITY_SPEC)
"""The scheduling rows of every loop node (read-only, applied before spinning)."""

LIVE = False
"""``read_only`` of the rows that may change while the node runs (checked by
:func:`config_with_changes`)."""

_DEFAULTS = ControllerConfig()
_EXCITATION = ExcitationConfig()

COIL_PARAMETER = 'excluded_coils'
"""The coils the controller's allocation leaves out (live; names, comma separated)."""
FORCE_CHECK_PARAMETER = 'coil_force_check'
"""Whether the controller runs the coil-force monitor (live)."""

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
    (
        'pid_bandwidth',
        "'pid_aw': triple closed-loop pole of each axis (pole placement) [rad/s]",
        1e-3,
        1e4,
    ),
    (
        'lqg_bandwidth',
        "'lqg': LQR Butterworth corner of each axis [rad/s]",
        MIN_LQG_BANDWIDTH_RAD_S,
        1e4,
    ),
    (
        'lqg_observer_bandwidth',
        "'lqg': Kalman filter Butterworth corner of each axis [rad/s]",
        MIN_LQG_BANDWIDTH_RAD_S,
        1e4,
    ),
)

CONTROLLER_PARAMETERS: tuple[ParameterSpec, ...] = (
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
        'stage_path', '', "stage description YAML [path]; '' = the shipped one", read_only=True
    ),
    ParameterSpec(
        'adaptation_path',
        'adaptation.json',
        'default file of save_adaptation / load_adaptation (JSON) [path]',
        read_only=LIVE,
    ),
    ParameterSpec(
        'wait_for_driver_armed',
        False,
        'commands count as applied only while /positioner/driver/status reports ARMED; until '
        'then the output is the bias currents (eq. 12) and nothing adapts or integrates '
        '(bumpless take-off) [bool]',
        read_only=True,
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
        'lqg_delay_samples',
        _DEFAULTS.lqg_delay_samples,
        "'lqg': actuation delay its model carries (sample to applied command) [samples]",
        0,
        MAX_LQG_DELAY_SAMPLES,
        read_only=LIVE,
    ),
    ParameterSpec(
        'leak_to_nominal',
        _DEFAULTS.leak_to_nominal,
        'sigma-modification leaks towards the nominal model (False: towards zero, as in eq. 24)',
        read_only=LIVE,
    ),
    ParameterSpec(
        'setpoint_max_velocity',
        (0.0,) * 6,
        "shaped setpoints' |velocity| limit per axis [m/s | rad/s]; 0 = the stage "
        "description's motion_limits.max_velocity (larger values are refused)",
        0.0,
        1e3,
    ),
    ParameterSpec(
        'setpoint_max_acceleration',
        (0.0,) * 6,
        "shaped setpoints' |acceleration| limit per axis [m/s^2 | rad/s^2]; 0 = the stage "
        "description's motion_limits.max_acceleration (larger values are refused)",
        0.0,
        1e6,
    ),
    ParameterSpec(
        'setpoint_extrapolation_max_s',
        0.02,
        'a stamped setpoint with velocity / acceleration is carried forward at its constant '
        'acceleration from its stamp to each later state (a stream slower than the loop, or '
        'late by its transport, is not a lagging staircase), for at most this long; then it '
        'rests at the pose reached; 0 = hold each setpoint as it is [s]',
        0.0,
        1.0,
        read_only=LIVE,
    ),
    ParameterSpec(
        'setpoint_travel_margin',
        (0.0,) * 6,
        "setpoints are clamped into the stage description's travel narrowed by this on both "
        'sides, per axis [m | rad]',
        0.0,
        1.0,
    ),
    ParameterSpec(
        'excitation_duration_s',
        _EXCITATION.duration_s,
        "length of the sensor calibration check's excitation that ~/start_excitation adds to "
        'the coil currents (docs/calibration.md) [s]',
        0.5,
        600.0,
    ),
    ParameterSpec(
        'excitation_seed',
        _EXCITATION.seed,
        "seed of the excitation's random telegraph (the same seed, rate and duration give "
        'the same currents) [1]',
        0,
        2**31 - 1,
    ),
    ParameterSpec(
        COIL_PARAMETER,
        '',
        "coils the allocation leaves out, by name: 'y1' or 'y1, z3' (paper eq. 6, 9 solved "
        'again over the others, least power); at most one of x1 x2 y1 y2 and one of z1..z4 '
        '(else refused with the reason); coils the driver reports failed are left out too; '
        "'' = all eight [names]",
        read_only=LIVE,
    ),
    ParameterSpec(
        FORCE_CHECK_PARAMETER,
        True,
        'watch the force residual of every coil (estimation/coil_force_monitor.py): a coil '
        'whose current makes no force (a shorted winding, which a current read-back cannot '
        'see) is left out of the allocation as a failed one; set false, the coils only it '
        'found are taken back (it was not the coil) [bool]',
        read_only=LIVE,
    ),
    *PROCESS_PARAMETERS,
)

GAIN_NAMES: tuple[str, ...] = tuple(row[0] for row in _GAIN_ROWS) + (
    'bu_lower_fraction',
    'bu_upper_fraction',
    'leak_to_nominal',
    'lqg_delay_samples',
)
"""Parameters that map one-to-one onto :class:`ControllerConfig` fields."""

EXTRAPOLATION_PARAMETER = 'setpoint_extrapolation_max_s'
"""How long a stamped setpoint is carried forward at its own rates [s] (live)."""

SHAPER_NAMES: tuple[str, ...] = (
    'setpoint_max_velocity',
    'setpoint_max_acceleration',
    'setpoint_travel_margin',
)
"""Parameters of the setpoint shaper (read-only): ``ShaperLimits.from_stage`` arguments."""

_BY_NAME = {spec.name: spec for spec in CONTROLLER_PARAMETERS}


def spec_of(name: str) -> ParameterSpec:
    """The row of the controller's parameter ``name``."""
    try:
        return _BY_NAME[name]
    except KeyError as error:
        raise ConfigError(f'unknown parameter {name!r}') from error


def check_value(name: str, value: ParamValue) -> None:
    """Raise ConfigError with a reason when ``value`` is outside the controller row's range or
    choices."""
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


_ESTIMATOR = EstimatorConfig()
_CALIBRATION = CalibrationMonitorConfig()

POSE_ESTIMATOR_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        'stage_path', '', "stage description YAML [path]; '' = the one shipped with the package"
    ),
    ParameterSpec('dt_s', _ESTIMATOR.dt_s, 'nominal sensor sample period [s]', 1e-5, 0.1),
    ParameterSpec(
        'innovation_gate_m',
        _ESTIMATOR.innovation_gate_m,
        'a reading this far from the prediction is rejected as a jump [m]',
        1e-7,
        0.01,
    ),
    ParameterSpec(
        'invalid_after_s',
        _ESTIMATOR.invalid_after_s,
        'state invalid after this long without an accepted sample [s]',
        1e-5,
        10.0,
    ),
    ParameterSpec(
        'solver_tolerance_m',
        _ESTIMATOR.solver_tolerance_m,
        'Gauss-Newton stops when every reading fits to this [m]',
        1e-14,
        1e-6,
    ),
    ParameterSpec(
        'travel_margin_m',
        _ESTIMATOR.travel_margin_m,
        'solved poses beyond the travel by more than this are rejected [m]',
        1e-6,
        0.01,
    ),
    ParameterSpec(
        'travel_margin_rad',
        _ESTIMATOR.travel_margin_rad,
        'solved rotations beyond the travel by more than this are rejected [rad]',
        1e-6,
        0.1,
    ),
    ParameterSpec(
        'measurement_noise_rms_m',
        0.0,
        "sensor noise the filter assumes [m]; 0 = the stage description's",
        0.0,
        1e-3,
    ),
    ParameterSpec(
        'filter_corner_hz',
        tuple(_ESTIMATOR.filter_corner_hz),
        'Kalman filter corner per DOF x y z psi phi theta [Hz] (position -3 dB is ~2.7x higher)',
        constraints='6 values, each in (0, 0.2 x Nyquist)',
    ),
    ParameterSpec(
        'max_iterations',
        _ESTIMATOR.max_iterations,
        'most Gauss-Newton steps per sample [1]',
        1,
        100,
    ),
    ParameterSpec(
        'filter',
        _ESTIMATOR.filter,
        "'kinematic': constant-acceleration filter; 'model': input-aware (dynamic model, "
        'applied coil currents, a force disturbance per DOF)',
        choices=FILTER_KINDS,
    ),
    ParameterSpec(
        'model_corner_hz',
        tuple(_ESTIMATOR.model_corner_hz),
        "'model' filter: observer Butterworth corner per DOF x y z psi phi theta [Hz]",
        constraints='6 values, each in (0, 0.2 x Nyquist)',
    ),
    ParameterSpec(
        'model_delay_periods',
        _ESTIMATOR.model_delay_periods,
        "'model' filter: the plant's actuation delay in sample periods (1: lab plant, DAQ) [1]",
        0,
        4,
    ),
    ParameterSpec(
        'calibration_window_s',
        _CALIBRATION.window_s,
        "'model' filter: sliding window of the sensor-calibration monitor's tests [s]",
        1.0,
        3600.0,
    ),
    ParameterSpec(
        'calibration_threshold',
        _CALIBRATION.threshold,
        "'model' filter: |z| of the monitor's windowed innovation-mean test that warns [1]",
        0.5,
        100.0,
    ),
    ParameterSpec(
        'calibration_cusum_threshold',
        _CALIBRATION.cusum_threshold,
        "'model' filter: CUSUM of the monitor's offset-change test that warns, in innovation "
        'standard deviations [1]',
        1.0,
        1000.0,
    ),
    ParameterSpec(
        'calibration_gain_threshold',
        _CALIBRATION.gain_threshold,
        "'model' filter: |t| of the monitor's gain test that warns [1]",
        0.5,
        100.0,
    ),
    ParameterSpec(
        'calibration_gain_tolerance',
        _CALIBRATION.gain_tolerance,
        "'model' filter: smallest |gain error| of a sensor the monitor warns about [1]",
        0.0,
        0.5,
    ),
    *PROCESS_PARAMETERS,
)
"""The pose estimator's parameters (all read-only); EstimatorConfig validates their values,
CalibrationMonitorConfig the ``calibration_*`` ones."""

MAX_LEAD_TICKS = 32
"""Most ticks the trajectory publishes ahead of /clock (below the controller's 64-setpoint
buffer); a clock jump of more ticks than this skips the passed ones (counted as missed)."""
ON_FINISH = ('hold', 'exit')
"""What the trajectory does after the profile."""

TRAJECTORY_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        'profile',
        'hold',
        'profile name; profile parameters go in params or param.<name>',
        choices=profile_names(),
    ),
    ParameterSpec(
        'preset',
        '',
        "paper experiment preset; overrides 'profile'; '' = none",
        choices=('', *experiment_presets()),
    ),
    ParameterSpec('params', '{}', 'profile parameters as a YAML/JSON mapping, SI units'),
    ParameterSpec(
        'rate_hz',
        1000.0,
        'setpoint rate [Hz] (wall clock; with sim time: at most one per tick)',
        constraints='> 0, finite',
    ),
    ParameterSpec(
        'on_finish',
        'hold',
        "after the profile: 'hold' (keep publishing the last setpoint) or 'exit'",
        choices=ON_FINISH,
    ),
    ParameterSpec(
        'start_delay_s',
        0.0,
        'time the first setpoint is held before the profile starts [s]',
        constraints='>= 0',
    ),
    ParameterSpec(
        'sim_lead_ticks',
        1,
        'with sim time: setpoints are published this many ticks (of rate_hz) ahead of /clock [1]',
        0,
        MAX_LEAD_TICKS,
    ),
    ParameterSpec(
        'wall_lead_ticks',
        20,
        'with wall time: each setpoint is published this many ticks (of rate_hz) before its '
        'stamp; the controller buffers it until due, so a stall of this node shorter than the '
        'lead costs nothing [1]',
        0,
        MAX_LEAD_TICKS,
    ),
    ParameterSpec('stage_path', '', "stage description YAML [path]; '' = the shipped one"),
    ParameterSpec(
        'start_from_state',
        True,
        "begin at the platen's measured pose (the first valid /positioner/state) and blend "
        'into the profile instead of jumping to its first setpoint [bool]',
    ),
    ParameterSpec(
        'start_state_timeout_s',
        10.0,
        "wall time to wait for that state (from the schedule's start; under sim time from the "
        "first /clock) before starting at the profile's first setpoint [s]",
        0.0,
        600.0,
    ),
    ParameterSpec(
        'wait_for_driver',
        False,
        'wall clock: start the schedule only once the driver status shows it ARMED and '
        'applying commands (the loop is closed) [bool]',
    ),
)
"""The trajectory's parameters (read once at start); ``param.<name>`` ones come on top."""
