"""The driver node's parameters as plain data, and their translation into core configs.

The node declares each :data:`PARAMETERS` entry once (with its description, unit and range) and
passes the values to :func:`settings_from_parameters`; nothing here imports rclpy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from positioner_driver.calibration import default_calibration_path
from positioner_driver.driver import DriverConfig
from positioner_driver.errors import ConfigError
from positioner_driver.safety import STEADY_GAP_PERIODS
from positioner_driver.sim_backend import FAULT_KINDS
from positioner_runtime.affinity import AFFINITY_PARAMETER, AFFINITY_SPEC, cpus_from_value
from positioner_runtime.parameter_spec import ParameterSpec
from positioner_runtime.scheduling import (
    DDS_PRIORITY_PARAMETER,
    DDS_PRIORITY_SPEC,
    PRIORITY_PARAMETER,
    PRIORITY_SPEC,
)

ParamValue = bool | int | float | str
"""A value as the node reads it (the driver has no array parameters)."""

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('backend', 'sim', 'DAQ backend: sim | nidaqmx | any registered name'),
    ParameterSpec('rate_hz', 1000.0, 'sample clock rate [Hz]', 1.0, 20000.0),
    ParameterSpec(
        'calibration_file',
        '',
        "calibration YAML [path]; '' = the shipped config/calibration_sim.yaml (sim backend only)",
    ),
    ParameterSpec('stage_path', '', "stage description YAML [path]; '' = the package default"),
    ParameterSpec('autostart', True, 'configure + activate (= arm) at start-up [bool]'),
    ParameterSpec(
        'arm_when_steady_s',
        0.0,
        f'activate arms only once commands have arrived with no gap over {STEADY_GAP_PERIODS} '
        'periods for this long (outputs zero until then) [s]; 0 = arm at once',
        0.0,
        60.0,
    ),
    ParameterSpec(
        'watchdog_periods', 20, 'periods without a fresh command before landing [1]', 1, 100000
    ),
    ParameterSpec(
        'landing_duration_s', 0.5, 'vertical current ramp-down time of a landing [s]', 0.01, 10.0
    ),
    ParameterSpec(
        'stale_samples',
        25,
        'identical AI readings that mark a sensor STALE (stuck) [1]; 0 disables',
        0,
        100000,
    ),
    ParameterSpec('status_rate_hz', 10.0, 'rate of /positioner/driver/status [Hz]', 0.1, 100.0),
    ParameterSpec('diagnostics_rate_hz', 1.0, 'rate of /diagnostics [Hz]', 0.1, 10.0),
    PRIORITY_SPEC,
    AFFINITY_SPEC,
    DDS_PRIORITY_SPEC,
    ParameterSpec(
        'true_state_decimation',
        1,
        'sim backend: publish the true state on '
        '/positioner/sim/true_state every N samples [1]; 0 disables',
        0,
        100000,
    ),
    ParameterSpec(
        'sim.realtime',
        True,
        'sim backend: real-time software clock (false = as fast as possible) [bool]',
    ),
    ParameterSpec('sim.adc_bits', 16, 'sim backend: ADC resolution [bit]; 0 = ideal', 0, 32),
    ParameterSpec('sim.dac_bits', 16, 'sim backend: DAC resolution [bit]; 0 = ideal', 0, 32),
    ParameterSpec(
        'sim.seed', 0, 'sim backend: random seed of the plant simulator [1]', 0, 2**31 - 1
    ),
    ParameterSpec(
        'sim.fault_kind', 'none', 'sim backend: injected DAQ fault', choices=('none', *FAULT_KINDS)
    ),
    ParameterSpec('sim.fault_sensor', 0, 'sim backend: sensor index 0..5 of the fault [1]', 0, 5),
    ParameterSpec(
        'sim.fault_start_s', 0.0, 'sim backend: simulated time the fault starts [s]', 0.0, 1.0e6
    ),
    ParameterSpec(
        'sim.fault_repeat',
        False,
        "sim backend: fault 'raise' on every read after the start, not once [bool]",
    ),
    ParameterSpec(
        'sim.coil_fault_index',
        -1,
        'sim backend: coil 0..7 (coil order) that fails (sim.coil_fault_kind); -1 = none [1]',
        -1,
        7,
    ),
    ParameterSpec('sim.coil_fault_start_s', 0.0, 'sim backend: coil failure time [s]', 0.0, 1e7),
    ParameterSpec(
        'sim.coil_fault_kind',
        'open',
        "sim backend: 'open' (the plant carries no current in it, the read-back shows it) | "
        "'short' (its current flows and is read back, but it makes no force)",
        choices=('open', 'short'),
    ),
    ParameterSpec(
        'nidaqmx.timing',
        'auto',
        'nidaqmx backend: sample timing',
        choices=('auto', 'hw_single_point', 'software'),
    ),
    ParameterSpec(
        'nidaqmx.device',
        '',
        'nidaqmx backend: device prefix overriding the '
        "calibration file's (e.g. Dev1); '' = the file's",
    ),
    ParameterSpec(
        'nidaqmx.ao_clock_source',
        '',
        "nidaqmx backend: AO sample clock terminal; '' = /<AI device>/ai/SampleClock",
    ),
    ParameterSpec(
        'nidaqmx.timeout_s', 1.0, 'nidaqmx backend: read/write/wait timeout [s]', 0.001, 60.0
    ),
)


@dataclass(frozen=True)
class DriverSettings:
    """Everything the node needs to build the driver, from the parameter values."""

    backend: str
    calibration_file: Path
    stage_path: Path | None
    driver: DriverConfig
    backend_options: Mapping[str, Any]
    autostart: bool
    arm_when_steady_s: float
    status_rate_hz: float
    diagnostics_rate_hz: float
    true_state_decimation: int
    realtime_priority: int
    cpu_affinity: frozenset[int]
    dds_priority: int


def _sim_options(values: Mapping[str, ParamValue]) -> dict[str, Any]:
    options: dict[str, Any] = {
        'realtime': bool(values['sim.realtime']),
        'adc_bits': int(values['sim.adc_bits']),
        'dac_bits': int(values['sim.dac_bits']),
        'seed': int(values['sim.seed']),
    }
    kind = str(values['sim.fault_kind'])
    if kind != 'none':
        options['faults'] = (
            {
                'kind': kind,
                'sensor': int(values['sim.fault_sensor']),
                'start_s': float(values['sim.fault_start_s']),
                'repeat': bool(values['sim.fault_repeat']),
            },
        )
    coil = int(values['sim.coil_fault_index'])
    if coil >= 0:
        options['coil_faults'] = (
            (coil, float(values['sim.coil_fault_start_s']), str(values['sim.coil_fault_kind'])),
        )
    return options


def _cpu_affinity(values: Mapping[str, ParamValue]) -> frozenset[int]:
    try:
        return cpus_from_value(values[AFFINITY_PARAMETER])
    except ValueError as error:
        raise ConfigError(str(error)) from error


def settings_from_parameters(values: Mapping[str, ParamValue]) -> DriverSettings:
    """Validate the parameter values and turn them into :class:`DriverSettings`."""
    missing = [p.name for p in PARAMETERS if p.name not in values]
    if missing:
        raise ConfigError(f'missing driver parameters {missing}')
    for spec in PARAMETERS:
        value = values[spec.name]
        if spec.choices and value not in spec.choices:
            raise ConfigError(f'parameter {spec.name}: {value!r} is not one of {spec.choices}')
        if (
            spec.low is not None
            and spec.high is not None
            and not (spec.low <= float(value) <= spec.high)
        ):
            raise ConfigError(
                f'parameter {spec.name}: {value!r} outside [{spec.low}, {spec.high}]'
            )
    backend = str(values['backend'])
    calibration = str(values['calibration_file'])
    if not calibration:
        if backend != 'sim':
            raise ConfigError(
                f'parameter calibration_file is required with backend '
                f'{backend!r} (see config/calibration_lab_example.yaml)'
            )
        calibration_path = default_calibration_path()
    else:
        calibration_path = Path(calibration)
    if backend == 'sim':
        options: dict[str, Any] = _sim_options(values)
    elif backend == 'nidaqmx':
        options = {
            'timing': str(values['nidaqmx.timing']),
            'device': str(values['nidaqmx.device']),
            'ao_clock_source': str(values['nidaqmx.ao_clock_source']),
            'timeout_s': float(values['nidaqmx.timeout_s']),
        }
    else:
        options = {}
    stage = str(values['stage_path'])
    return DriverSettings(
        backend=backend,
        calibration_file=calibration_path,
        stage_path=Path(stage) if stage else None,
        driver=DriverConfig(
            rate_hz=float(values['rate_hz']),
            watchdog_periods=int(values['watchdog_periods']),
            landing_duration_s=float(values['landing_duration_s']),
            stale_samples=int(values['stale_samples']),
        ),
        backend_options=options,
        autostart=bool(values['autostart']),
        arm_when_steady_s=float(values['arm_when_steady_s']),
        status_rate_hz=float(values['status_rate_hz']),
        diagnostics_rate_hz=float(values['diagnostics_rate_hz']),
        true_state_decimation=int(values['true_state_decimation']),
        realtime_priority=int(values[PRIORITY_PARAMETER]),
        cpu_affinity=_cpu_affinity(values),
        dds_priority=int(values[DDS_PRIORITY_PARAMETER]),
    )
