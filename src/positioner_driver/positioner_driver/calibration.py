"""Calibration of the DAQ channels: sensor volts -> metres, coil amperes -> amplifier volts.

This is the ONE place sensor and amplifier calibration lives. The estimator receives metres,
the controller sends amperes; only the driver sees volts. A calibration file (YAML) holds, for
each of the six sensors and eight coils in order, the physical DAQ channel and its transfer
function, plus the analogue input / output voltage ranges::

    schema_version: 1
    device: Dev1                       # prefix of channels written without a '/'
    sensors:
      voltage_range_v: [-10.0, 10.0]   # AI range configured on the DAQ
      terminal_config: differential    # differential | rse | nrse | pseudo_differential
      channels:                        # s1..s6, in the stage description's order
        - {name: s1, channel: ai0, gain_m_per_v: 1.2e-3, offset_m: 4.0e-3}
        - {name: s4, channel: ai3, polynomial_m: [4.0e-3, 1.2e-3, 1.0e-6]}  # c0 + c1 v + ...
    coils:
      voltage_range_v: [-10.0, 10.0]   # AO range configured on the DAQ
      channels:                        # x1 x2 y1 y2 z1 z2 z3 z4 (paper eq. 6)
        - {name: x1, channel: ao0, gain_v_per_a: 10.0, offset_v: 0.0}

Sensor model: ``d = offset_m + gain_m_per_v * v`` or, with ``polynomial_m`` given,
``d = sum_k c_k v^k`` (must be strictly monotonic over the AI range, so it is invertible).
Amplifier model (transconductance): ``v = offset_v + gain_v_per_a * i``. An optional
``current_monitors`` section maps the amplifiers' current-monitor outputs to AI channels, an
optional ``fault_lines`` section their fault outputs to digital inputs, each all eight coils or
none (:mod:`positioner_driver.amplifier_channels`); no AI channel or line may be used twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from positioner_description import COIL_NAMES, Stage
from positioner_description.errors import config_message, yaml_reason
from positioner_driver.amplifier_channels import (
    CurrentMonitors,
    FaultLines,
    check_amplifier_channels,
    current_monitors_from_dict,
    fault_lines_from_dict,
)
from positioner_driver.calibration_values import finite as _finite
from positioner_driver.calibration_values import nonzero as _nonzero
from positioner_driver.calibration_values import voltage_range as _voltage_range
from positioner_driver.errors import CalibrationError

FloatArray = npt.NDArray[np.float64]
SENSOR_COUNT = 6
COIL_COUNT = len(COIL_NAMES)
TERMINAL_CONFIGS = ('differential', 'rse', 'nrse', 'pseudo_differential', 'default')
_MONOTONIC_CHECK_POINTS = 201
_INVERSE_ITERATIONS = 60


@dataclass(frozen=True)
class SensorChannel:
    """One optical sensor's DAQ channel and its volts -> metres transfer function."""

    name: str
    channel: str
    gain_m_per_v: float = 0.0
    offset_m: float = 0.0
    polynomial_m: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        where = f'sensor {self.name}'
        if not self.channel:
            raise CalibrationError(f'{where}: channel must be a non-empty string')
        if self.polynomial_m:
            if len(self.polynomial_m) < 2:
                raise CalibrationError(f'{where}.polynomial_m: needs at least [c0, c1]')
            for k, c in enumerate(self.polynomial_m):
                _finite(c, f'{where}.polynomial_m[{k}]')
        else:
            _nonzero(self.gain_m_per_v, f'{where}.gain_m_per_v')
            _finite(self.offset_m, f'{where}.offset_m')

    @property
    def coefficients(self) -> tuple[float, ...]:
        """Polynomial coefficients (c0, c1, ...) of ``d(v)`` [m/V^k]."""
        return self.polynomial_m or (self.offset_m, self.gain_m_per_v)

    def metres(self, volts: FloatArray | float) -> FloatArray:
        """Distance [m] for a voltage [V] (any shape)."""
        return np.asarray(
            np.polynomial.polynomial.polyval(volts, self.coefficients), dtype=np.float64
        )

    def slope(self, volts: FloatArray) -> FloatArray:
        """d(distance)/d(volts) [m/V] at ``volts``."""
        derivative = np.polynomial.polynomial.polyder(self.coefficients)
        return np.asarray(np.polynomial.polynomial.polyval(volts, derivative), dtype=np.float64)


@dataclass(frozen=True)
class CoilChannel:
    """One coil amplifier's DAQ channel and its amperes -> volts transconductance."""

    name: str
    channel: str
    gain_v_per_a: float
    offset_v: float = 0.0

    def __post_init__(self) -> None:
        if not self.channel:
            raise CalibrationError(f'coil {self.name}: channel must be a non-empty string')
        _nonzero(self.gain_v_per_a, f'coil {self.name}.gain_v_per_a')
        _finite(self.offset_v, f'coil {self.name}.offset_v')


@dataclass(frozen=True)
class Calibration:
    """All channel maps and transfer functions of the driver (validated at construction)."""

    sensors: tuple[SensorChannel, ...]
    coils: tuple[CoilChannel, ...]
    sensor_voltage_range_v: tuple[float, float] = (-10.0, 10.0)
    coil_voltage_range_v: tuple[float, float] = (-10.0, 10.0)
    device: str = ''
    terminal_config: str = 'differential'
    source: str = ''
    current_monitors: CurrentMonitors | None = None
    """The amplifiers' current-monitor inputs (None: the coil currents are not read back)."""
    fault_lines: FaultLines | None = None
    """The amplifiers' fault-line inputs (None: no fault lines are read)."""

    def __post_init__(self) -> None:
        if len(self.sensors) != SENSOR_COUNT:
            raise CalibrationError(
                f'sensors: expected {SENSOR_COUNT} channels, got {len(self.sensors)}'
            )
        if tuple(c.name for c in self.coils) != COIL_NAMES:
            raise CalibrationError(
                f'coils: names must be {COIL_NAMES} in that order, got '
                f'{tuple(c.name for c in self.coils)}'
            )
        _voltage_range(list(self.sensor_voltage_range_v), 'sensors.voltage_range_v')
        _voltage_range(list(self.coil_voltage_range_v), 'coils.voltage_range_v')
        if self.terminal_config not in TERMINAL_CONFIGS:
            raise CalibrationError(f'sensors.terminal_config: must be one of {TERMINAL_CONFIGS}')
        for kind, channels in (('sensor', self.sensors), ('coil', self.coils)):
            physical = [self.physical_channel(c.channel) for c in channels]
            if len(set(physical)) != len(physical):
                raise CalibrationError(f'{kind} channels must be distinct, got {physical}')
        check_amplifier_channels(
            {self.physical_channel(c.channel): c.name for c in self.sensors},
            self.current_monitors,
            self.fault_lines,
            self.physical_channel,
            self.device,
        )
        grid = np.linspace(*self.sensor_voltage_range_v, _MONOTONIC_CHECK_POINTS)
        for sensor in self.sensors:
            slope = sensor.slope(grid)
            if not (np.all(slope > 0.0) or np.all(slope < 0.0)):
                raise CalibrationError(
                    f'sensor {sensor.name}: transfer function must be '
                    'strictly monotonic over sensors.voltage_range_v'
                )

    @property
    def monitor_physical_channels(self) -> tuple[str, ...]:
        """Physical AI channels of the current monitors x1..z4 (empty without them)."""
        monitors = self.current_monitors
        return (
            ()
            if monitors is None
            else tuple(self.physical_channel(c.channel) for c in monitors.channels)
        )

    def physical_channel(self, channel: str) -> str:
        """Full DAQ channel name: ``channel`` as is if it names a device, else ``device/ch``."""
        if '/' in channel or not self.device:
            return channel
        return f'{self.device}/{channel}'

    @property
    def sensor_physical_channels(self) -> tuple[str, ...]:
        """Physical AI channels of s1..s6."""
        return tuple(self.physical_channel(s.channel) for s in self.sensors)

    @property
    def coil_physical_channels(self) -> tuple[str, ...]:
        """Physical AO channels of x1..z4."""
        return tuple(self.physical_channel(c.channel) for c in self.coils)

    def volts_to_metres(self, volts: npt.ArrayLike) -> FloatArray:
        """Sensor distances [m], shape (6,), from the six AI voltages [V]."""
        v = np.asarray(volts, dtype=np.float64)
        return np.array(
            [_horner(s.coefficients, float(v[k])) for k, s in enumerate(self.sensors)],
            dtype=np.float64,
        )

    def metres_to_volts(self, metres: npt.ArrayLike) -> FloatArray:
        """Inverse sensor calibration [V] (used by the simulated DAQ), clipped to the AI range.

        Newton's method from the linear guess, safeguarded by bisection over the AI range (the
        transfer function is monotonic there); non-finite distances give NaN.
        """
        d = np.asarray(metres, dtype=np.float64)
        low, high = self.sensor_voltage_range_v
        out = np.empty(SENSOR_COUNT)
        for k, sensor in enumerate(self.sensors):
            target = float(d[k])
            if not math.isfinite(target):
                out[k] = math.nan
            elif not sensor.polynomial_m:
                out[k] = (target - sensor.offset_m) / sensor.gain_m_per_v
            else:
                out[k] = _invert(sensor.coefficients, target, low, high)
        return np.clip(out, low, high)

    def amps_to_volts(self, amps: npt.ArrayLike) -> FloatArray:
        """Amplifier command voltages [V], shape (8,), for coil currents [A]."""
        a = np.asarray(amps, dtype=np.float64)
        gain = np.array([c.gain_v_per_a for c in self.coils])
        offset = np.array([c.offset_v for c in self.coils])
        result: FloatArray = offset + gain * a
        return result

    def volts_to_amps(self, volts: npt.ArrayLike) -> FloatArray:
        """Inverse amplifier calibration [A] (what the amplifier drives for a voltage)."""
        v = np.asarray(volts, dtype=np.float64)
        gain = np.array([c.gain_v_per_a for c in self.coils])
        offset = np.array([c.offset_v for c in self.coils])
        result: FloatArray = (v - offset) / gain
        return result

    def validate_for_stage(self, stage: Stage) -> None:
        """Check this calibration against the stage description (names, ranges, limits).

        Raises
        ------
        CalibrationError
            Sensor names differ from the stage's, the sensor range does not map inside the AI
            range, or the coil current limit does not map inside the AO range.
        """
        names = tuple(s.name for s in stage.sensors)
        if tuple(s.name for s in self.sensors) != names:
            raise CalibrationError(f'{self.source}: sensors: names must be {names} in order')
        low, high = self.sensor_voltage_range_v
        lo_m, hi_m = (float(x) for x in stage.sensor_range_m)
        for sensor in self.sensors:
            ends = sorted(float(sensor.metres(v)) for v in (low, high))
            if not (ends[0] <= lo_m and hi_m <= ends[1]):
                raise CalibrationError(
                    f'{self.source}: sensor {sensor.name}: the AI range {low}..{high} V maps '
                    f'to {ends[0]:.6g}..{ends[1]:.6g} m, which does not cover the sensor '
                    f'range {lo_m:.6g}..{hi_m:.6g} m (out-of-range could go undetected)'
                )
        limit = stage.coils.current_limit_a
        ao_low, ao_high = self.coil_voltage_range_v
        volts = np.concatenate(
            [self.amps_to_volts(np.full(COIL_COUNT, s * limit)) for s in (-1.0, 1.0)]
        )
        if np.any(volts < ao_low) or np.any(volts > ao_high):
            raise CalibrationError(
                f'{self.source}: coils: the current limit +-{limit} A needs '
                f'{volts.min():.4g}..{volts.max():.4g} V, outside the AO range '
                f'{ao_low}..{ao_high} V'
            )


def _horner(coefficients: tuple[float, ...], x: float) -> float:
    result = 0.0
    for c in reversed(coefficients):
        result = result * x + c
    return result


def _invert(coefficients: tuple[float, ...], target: float, low: float, high: float) -> float:
    """Solve ``poly(v) = target`` for v in [low, high] (poly strictly monotonic there)."""
    derivative = tuple(k * c for k, c in enumerate(coefficients))[1:]
    lo, hi = low, high
    rising = _horner(derivative, low) > 0.0
    v = (target - coefficients[0]) / coefficients[1] if coefficients[1] else 0.5 * (lo + hi)
    v = min(max(v, lo), hi)
    for _ in range(_INVERSE_ITERATIONS):
        error = _horner(coefficients, v) - target
        if abs(error) <= 1e-15:
            return v
        if (error < 0.0) == rising:
            lo = v
        else:
            hi = v
        slope = _horner(derivative, v)
        step = v - error / slope if slope else math.nan
        v = step if lo < step < hi else 0.5 * (lo + hi)
        if hi - lo <= 1e-12:
            break
    return v


def _section(raw: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    value = raw.get(key)
    if not isinstance(value, dict):
        raise CalibrationError(f'{where}: key {key!r}: expected a mapping, got {value!r}')
    return value


def _channels(section: dict[str, Any], where: str) -> list[dict[str, Any]]:
    channels = section.get('channels')
    if not isinstance(channels, list) or not all(isinstance(c, dict) for c in channels):
        raise CalibrationError(f'{where}.channels: expected a list of mappings')
    return channels


def _build_sensor(entry: dict[str, Any], where: str) -> SensorChannel:
    known = {'name', 'channel', 'gain_m_per_v', 'offset_m', 'polynomial_m'}
    unknown = set(entry) - known
    if unknown:
        raise CalibrationError(f'{where}: unknown keys {sorted(unknown)}; known {sorted(known)}')
    poly = entry.get('polynomial_m', ())
    if not isinstance(poly, list | tuple):
        raise CalibrationError(f'{where}.polynomial_m: expected a list of numbers')
    if not poly and 'gain_m_per_v' not in entry:
        raise CalibrationError(f'{where}: needs gain_m_per_v (+ offset_m) or polynomial_m')
    return SensorChannel(
        name=str(entry.get('name', '')),
        channel=str(entry.get('channel', '')),
        gain_m_per_v=_finite(entry.get('gain_m_per_v', 0.0), f'{where}.gain_m_per_v'),
        offset_m=_finite(entry.get('offset_m', 0.0), f'{where}.offset_m'),
        polynomial_m=tuple(_finite(c, f'{where}.polynomial_m[{k}]') for k, c in enumerate(poly)),
    )


def _build_coil(entry: dict[str, Any], where: str) -> CoilChannel:
    known = {'name', 'channel', 'gain_v_per_a', 'offset_v'}
    unknown = set(entry) - known
    if unknown:
        raise CalibrationError(f'{where}: unknown keys {sorted(unknown)}; known {sorted(known)}')
    if 'gain_v_per_a' not in entry:
        raise CalibrationError(f'{where}: key gain_v_per_a is missing')
    return CoilChannel(
        name=str(entry.get('name', '')),
        channel=str(entry.get('channel', '')),
        gain_v_per_a=_finite(entry['gain_v_per_a'], f'{where}.gain_v_per_a'),
        offset_v=_finite(entry.get('offset_v', 0.0), f'{where}.offset_v'),
    )


def calibration_from_dict(raw: Any, source: str = '<dict>') -> Calibration:
    """Build a :class:`Calibration` from parsed YAML; errors name ``source`` and the key."""
    if not isinstance(raw, dict):
        raise CalibrationError(f'{source}: top level must be a mapping')
    if raw.get('schema_version') != 1:
        raise CalibrationError(
            f'{source}: key schema_version: expected 1, got {raw.get("schema_version")!r}'
        )
    sensors = _section(raw, 'sensors', source)
    coils = _section(raw, 'coils', source)
    sensor_range_v = _voltage_range(
        sensors.get('voltage_range_v', [-10.0, 10.0]), f'{source}: sensors.voltage_range_v'
    )
    monitors = current_monitors_from_dict(raw, sensor_range_v, source)
    fault_lines = fault_lines_from_dict(raw, source)
    try:
        return Calibration(
            sensors=tuple(
                _build_sensor(e, f'{source}: sensors.channels[{k}]')
                for k, e in enumerate(_channels(sensors, f'{source}: sensors'))
            ),
            coils=tuple(
                _build_coil(e, f'{source}: coils.channels[{k}]')
                for k, e in enumerate(_channels(coils, f'{source}: coils'))
            ),
            sensor_voltage_range_v=sensor_range_v,
            coil_voltage_range_v=_voltage_range(
                coils.get('voltage_range_v', [-10.0, 10.0]), f'{source}: coils.voltage_range_v'
            ),
            device=str(raw.get('device', '')),
            terminal_config=str(sensors.get('terminal_config', 'differential')),
            source=source,
            current_monitors=monitors,
            fault_lines=fault_lines,
        )
    except CalibrationError as error:
        if str(error).startswith(source):
            raise
        raise CalibrationError(f'{source}: {error}') from error


def load_calibration(path: str | Path) -> Calibration:
    """Load and validate a calibration YAML file (see the module docstring for the format).

    Raises
    ------
    CalibrationError
        The file is missing, not YAML or not a valid calibration; the one-line message reads
        ``<file>: <key>: <reason>`` (no key when the whole file is concerned).
    """
    file = Path(path)
    try:
        raw = yaml.safe_load(file.read_text(encoding='utf-8'))
    except OSError as error:
        reason = f'cannot read calibration file: {error.strerror or error}'
        raise CalibrationError(config_message(file, '', reason)) from error
    except yaml.YAMLError as error:
        raise CalibrationError(config_message(file, '', yaml_reason(error))) from error
    return calibration_from_dict(raw, str(file))


def default_calibration_path(name: str = 'calibration_sim.yaml') -> Path:
    """Path of a calibration file shipped in ``config/`` (source tree or installed share)."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / 'config' / name]
    for parent in here.parents:
        candidates.append(parent / 'share' / 'positioner_driver' / 'config' / name)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise CalibrationError(f'calibration file {name} not found in {[str(c) for c in candidates]}')
