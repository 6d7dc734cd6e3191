"""The amplifiers' optional read-back channels of a calibration file: current monitors and
fault lines.

Many coil amplifiers output a voltage proportional to the coil current they drive (a current
monitor). Wired to eight analogue inputs of the DAQ, they let a backend read the coil currents
back (:attr:`~positioner_driver.daq.DaqCapabilities.current_readback`), so the driver's
open-coil test (:mod:`positioner_driver.coil_monitor`) runs on the real stage. The section of
the calibration file, all eight coils or none::

    current_monitors:
      voltage_range_v: [-10.0, 10.0]   # AI range of these channels (default: the sensors')
      channels:                        # x1 x2 y1 y2 z1 z2 z3 z4 (paper eq. 6)
        - {name: x1, channel: ai8, scale_a_per_v: 0.1, offset_a: 0.0}

Monitor model: ``i = offset_a + scale_a_per_v * v``. The channels are read in the sensors'
AI task with the sensors' terminal configuration.

Amplifiers with a fault output (over-temperature, over-current, output stage disabled) wired to
eight digital inputs flag their coil failed the sample the line is asserted; all eight or
none::

    fault_lines:
      active_level: low                # the level of an asserted line: high | low
      channels:                        # x1 x2 y1 y2 z1 z2 z3 z4
        - {name: x1, line: port0/line0}
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_description import COIL_NAMES
from positioner_driver.calibration_values import finite, nonzero, voltage_range
from positioner_driver.errors import CalibrationError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
SECTION = 'current_monitors'
FAULT_SECTION = 'fault_lines'
ACTIVE_LEVELS = ('high', 'low')


@dataclass(frozen=True)
class CurrentMonitorChannel:
    """One amplifier's current-monitor output: its AI channel and volts -> amperes scale."""

    name: str
    channel: str
    scale_a_per_v: float
    offset_a: float = 0.0

    def __post_init__(self) -> None:
        where = f'current monitor {self.name}'
        if not self.channel:
            raise CalibrationError(f'{where}.channel: must be a non-empty string')
        nonzero(self.scale_a_per_v, f'{where}.scale_a_per_v')
        finite(self.offset_a, f'{where}.offset_a')


@dataclass(frozen=True)
class CurrentMonitors:
    """The eight current monitors, coil order x1..z4, and the AI range they are read with."""

    channels: tuple[CurrentMonitorChannel, ...]
    voltage_range_v: tuple[float, float] = (-10.0, 10.0)

    def __post_init__(self) -> None:
        names = tuple(c.name for c in self.channels)
        if names != COIL_NAMES:
            raise CalibrationError(
                f'{SECTION}.channels: names must be {COIL_NAMES} in that order (all eight '
                f'coils or no {SECTION} section), got {names}'
            )
        voltage_range(list(self.voltage_range_v), f'{SECTION}.voltage_range_v')

    def volts_to_amps(self, volts: npt.ArrayLike) -> FloatArray:
        """Coil currents [A], shape (8,), from the eight monitor voltages [V]."""
        v = np.asarray(volts, dtype=np.float64)
        scale = np.array([c.scale_a_per_v for c in self.channels])
        offset = np.array([c.offset_a for c in self.channels])
        result: FloatArray = offset + scale * v
        return result

    def amps_to_volts(self, amps: npt.ArrayLike) -> FloatArray:
        """The monitor voltages [V] of coil currents [A] (inverse of :meth:`volts_to_amps`)."""
        a = np.asarray(amps, dtype=np.float64)
        scale = np.array([c.scale_a_per_v for c in self.channels])
        offset = np.array([c.offset_a for c in self.channels])
        result: FloatArray = (a - offset) / scale
        return result

    def to_dict(self) -> dict[str, Any]:
        """The section's YAML content (:func:`current_monitors_from_dict` reads it back)."""
        return {
            'voltage_range_v': list(self.voltage_range_v),
            'channels': [
                {
                    'name': c.name,
                    'channel': c.channel,
                    'scale_a_per_v': float(c.scale_a_per_v),
                    'offset_a': float(c.offset_a),
                }
                for c in self.channels
            ],
        }


def current_monitors_from_dict(
    raw: dict[str, Any], default_range_v: tuple[float, float], source: str
) -> CurrentMonitors | None:
    """The ``current_monitors`` section of a parsed calibration file; None where it is absent.

    Errors name ``source`` and the entry (``current_monitors.channels[3].scale_a_per_v``).
    """
    if raw.get(SECTION) is None:
        return None
    where = f'{source}: {SECTION}'
    section = raw[SECTION]
    if not isinstance(section, dict):
        raise CalibrationError(f'{where}: expected a mapping, got {section!r}')
    known = {'voltage_range_v', 'channels'}
    unknown = set(section) - known
    if unknown:
        raise CalibrationError(f'{where}: unknown keys {sorted(unknown)}; known {sorted(known)}')
    entries = section.get('channels')
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise CalibrationError(f'{where}.channels: expected a list of mappings')
    if len(entries) != len(COIL_NAMES):
        raise CalibrationError(
            f'{where}.channels: expected {len(COIL_NAMES)} channels ({", ".join(COIL_NAMES)}: '
            f'all eight coils or no {SECTION} section), got {len(entries)}'
        )
    range_v = default_range_v
    if 'voltage_range_v' in section:
        range_v = voltage_range(section['voltage_range_v'], f'{where}.voltage_range_v')
    channels = tuple(_channel(e, f'{where}.channels[{k}]') for k, e in enumerate(entries))
    try:
        return CurrentMonitors(channels, range_v)
    except CalibrationError as error:
        raise CalibrationError(f'{source}: {error}') from error


def _channel(entry: dict[str, Any], where: str) -> CurrentMonitorChannel:
    known = {'name', 'channel', 'scale_a_per_v', 'offset_a'}
    unknown = set(entry) - known
    if unknown:
        raise CalibrationError(f'{where}: unknown keys {sorted(unknown)}; known {sorted(known)}')
    if 'scale_a_per_v' not in entry:
        raise CalibrationError(f'{where}: key scale_a_per_v is missing')
    channel = entry.get('channel')
    if not isinstance(channel, str) or not channel:
        raise CalibrationError(f'{where}.channel: expected a non-empty string, got {channel!r}')
    return CurrentMonitorChannel(
        name=str(entry.get('name', '')),
        channel=channel,
        scale_a_per_v=nonzero(entry['scale_a_per_v'], f'{where}.scale_a_per_v'),
        offset_a=finite(entry.get('offset_a', 0.0), f'{where}.offset_a'),
    )


def physical_line(line: str, device: str) -> str:
    """Full DAQ line name: ``line`` as is if it names a device (``Dev2/port0/line3``), else
    ``device/line`` (``port0/line3``)."""
    return f'{device}/{line}' if device and line.startswith('port') else line


@dataclass(frozen=True)
class FaultLine:
    """One amplifier's fault output: the digital input line it is wired to."""

    name: str
    line: str

    def __post_init__(self) -> None:
        if not self.line:
            raise CalibrationError(f'fault line {self.name}.line: must be a non-empty string')


@dataclass(frozen=True)
class FaultLines:
    """The eight amplifiers' fault lines, coil order x1..z4, and the level that asserts one."""

    lines: tuple[FaultLine, ...]
    active_level: str

    def __post_init__(self) -> None:
        names = tuple(c.name for c in self.lines)
        if names != COIL_NAMES:
            raise CalibrationError(
                f'{FAULT_SECTION}.channels: names must be {COIL_NAMES} in that order (all '
                f'eight coils or no {FAULT_SECTION} section), got {names}'
            )
        if self.active_level not in ACTIVE_LEVELS:
            raise CalibrationError(
                f'{FAULT_SECTION}.active_level: must be one of {ACTIVE_LEVELS}, got '
                f'{self.active_level!r}'
            )

    def asserted(self, levels: npt.ArrayLike) -> BoolArray:
        """Per coil: its fault line is at the active level (``levels`` True = high)."""
        high = np.asarray(levels, dtype=np.bool_)
        result: BoolArray = high if self.active_level == 'high' else ~high
        return result

    def to_dict(self) -> dict[str, Any]:
        """The section's YAML content (:func:`fault_lines_from_dict` reads it back)."""
        return {
            'active_level': self.active_level,
            'channels': [{'name': c.name, 'line': c.line} for c in self.lines],
        }


def fault_lines_from_dict(raw: dict[str, Any], source: str) -> FaultLines | None:
    """The ``fault_lines`` section of a parsed calibration file; None where it is absent.

    Errors name ``source`` and the entry (``fault_lines.channels[2].line``).
    """
    if raw.get(FAULT_SECTION) is None:
        return None
    where = f'{source}: {FAULT_SECTION}'
    section = raw[FAULT_SECTION]
    if not isinstance(section, dict):
        raise CalibrationError(f'{where}: expected a mapping, got {section!r}')
    known = {'active_level', 'channels'}
    unknown = set(section) - known
    if unknown:
        raise CalibrationError(f'{where}: unknown keys {sorted(unknown)}; known {sorted(known)}')
    if 'active_level' not in section:
        raise CalibrationError(f'{where}: key active_level is missing (one of {ACTIVE_LEVELS})')
    entries = section.get('channels')
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise CalibrationError(f'{where}.channels: expected a list of mappings')
    if len(entries) != len(COIL_NAMES):
        raise CalibrationError(
            f'{where}.channels: expected {len(COIL_NAMES)} lines ({", ".join(COIL_NAMES)}: all '
            f'eight coils or no {FAULT_SECTION} section), got {len(entries)}'
        )
    lines = []
    for k, entry in enumerate(entries):
        unknown = set(entry) - {'name', 'line'}
        if unknown:
            raise CalibrationError(
                f'{where}.channels[{k}]: unknown keys {sorted(unknown)}; known [line, name]'
            )
        line = entry.get('line')
        if not isinstance(line, str) or not line:
            raise CalibrationError(
                f'{where}.channels[{k}].line: expected a non-empty string, got {line!r}'
            )
        lines.append(FaultLine(str(entry.get('name', '')), line))
    try:
        return FaultLines(tuple(lines), str(section['active_level']))
    except CalibrationError as error:
        raise CalibrationError(f'{source}: {error}') from error


def check_amplifier_channels(
    sensors: Mapping[str, str],
    monitors: CurrentMonitors | None,
    fault_lines: FaultLines | None,
    physical: Callable[[str], str],
    device: str,
) -> None:
    """No monitor's AI channel is a sensor's (``sensors``: physical channel -> sensor name) or
    another monitor's, no fault line another's (``physical`` and ``device`` give full names).

    Raises
    ------
    CalibrationError
        Naming the entry and the other user of its channel or line.
    """
    taken = {channel: f'sensor {name}' for channel, name in sensors.items()}
    for k, monitor in enumerate(() if monitors is None else monitors.channels):
        channel = physical(monitor.channel)
        if channel in taken:
            raise CalibrationError(
                f'{SECTION}.channels[{k}].channel: {channel} is already the channel of '
                f'{taken[channel]}'
            )
        taken[channel] = f'current monitor {monitor.name}'
    lines: dict[str, str] = {}
    for k, fault in enumerate(() if fault_lines is None else fault_lines.lines):
        line = physical_line(fault.line, device)
        if line in lines:
            raise CalibrationError(
                f'{FAULT_SECTION}.channels[{k}].line: {line} is already the line of {lines[line]}'
            )
        lines[line] = fault.name
