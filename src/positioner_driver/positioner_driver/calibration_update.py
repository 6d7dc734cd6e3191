"""The driver's calibration corrected by a calibration check, and written back as YAML.

:func:`corrected_calibration` removes the fitted gain and offset of chosen sensors from their
volts -> metres transfer functions; :func:`write_calibration` writes the file and keeps the
old one beside it (``<name>.<UTC time>.bak``).
"""

from __future__ import annotations

import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from positioner_driver.calibration import Calibration, SensorChannel, load_calibration
from positioner_driver.calibration_check import CheckResult
from positioner_driver.errors import CalibrationCheckError, CalibrationError


def corrected_calibration(
    calibration: Calibration,
    result: CheckResult,
    readings_m: npt.ArrayLike,
    sensors: tuple[str, ...] | None = None,
) -> Calibration:
    """``calibration`` with the fitted error of ``sensors`` (default: the suspects) removed.

    A sensor that reads ``g d + o`` (``o = o0 - (g - 1) d0``, ``d0`` its reading at the
    operating pose, ``readings_m``) is corrected by ``d = (d_m - o) / g``: every polynomial
    coefficient (or the gain) divided by ``g``, the constant term first reduced by ``o``. A
    gain or offset the check did not find off (within its tolerance) is left as it is
    (``g = 1``, ``o0 = 0``): its estimate is noise.
    """
    chosen = result.suspects if sensors is None else sensors
    d0 = np.asarray(readings_m, dtype=np.float64)
    estimates = {s.name: (k, s) for k, s in enumerate(result.sensors)}
    channels = []
    for channel in calibration.sensors:
        if channel.name not in chosen:
            channels.append(channel)
            continue
        if channel.name not in estimates:
            raise CalibrationCheckError(f'sensor {channel.name}: not in the check result')
        k, estimate = estimates[channel.name]
        # only what the check found off: a gain or offset within its tolerance stays
        gain = estimate.gain if estimate.gain_off else 1.0
        offset = estimate.offset_m if estimate.offset_off else 0.0
        offset -= (gain - 1.0) * float(d0[k])
        coefficients = [c / gain for c in channel.coefficients]
        coefficients[0] = (channel.coefficients[0] - offset) / gain
        if channel.polynomial_m:
            channels.append(replace(channel, polynomial_m=tuple(coefficients)))
        else:
            channels.append(
                replace(channel, offset_m=coefficients[0], gain_m_per_v=coefficients[1])
            )
    return replace(calibration, sensors=tuple(channels))


def calibration_to_dict(calibration: Calibration) -> dict[str, Any]:
    """The calibration file's YAML content (``load_calibration`` reads it back the same)."""

    def sensor(channel: SensorChannel) -> dict[str, Any]:
        entry: dict[str, Any] = {'name': channel.name, 'channel': channel.channel}
        if channel.polynomial_m:
            entry['polynomial_m'] = [float(c) for c in channel.polynomial_m]
        else:
            entry['gain_m_per_v'] = float(channel.gain_m_per_v)
            entry['offset_m'] = float(channel.offset_m)
        return entry

    content: dict[str, Any] = {
        'schema_version': 1,
        'device': calibration.device,
        'sensors': {
            'voltage_range_v': list(calibration.sensor_voltage_range_v),
            'terminal_config': calibration.terminal_config,
            'channels': [sensor(s) for s in calibration.sensors],
        },
        'coils': {
            'voltage_range_v': list(calibration.coil_voltage_range_v),
            'channels': [
                {
                    'name': c.name,
                    'channel': c.channel,
                    'gain_v_per_a': float(c.gain_v_per_a),
                    'offset_v': float(c.offset_v),
                }
                for c in calibration.coils
            ],
        },
    }
    if calibration.current_monitors is not None:
        content['current_monitors'] = calibration.current_monitors.to_dict()
    if calibration.fault_lines is not None:
        content['fault_lines'] = calibration.fault_lines.to_dict()
    return content


def write_calibration(
    path: str | Path, calibration: Calibration, header: str = '', now_s: float | None = None
) -> Path:
    """Write ``calibration`` to ``path``, the old file kept as ``<path>.<UTC time>.bak``.

    Returns the backup's path. The written file is read back and validated before the old
    one is replaced (a file that would not load is never left in place).

    Raises
    ------
    CalibrationError
        The file cannot be written, or what was written does not load back.
    """
    target = Path(path)
    stamp = time.strftime('%Y%m%dT%H%M%SZ', time.gmtime(time.time() if now_s is None else now_s))
    backup = target.with_name(f'{target.name}.{stamp}.bak')
    fresh = target.with_name(f'{target.name}.{stamp}.new')
    comment = ''.join(f'# {line}\n' for line in header.splitlines())
    text = comment + yaml.safe_dump(calibration_to_dict(calibration), sort_keys=False)
    try:
        fresh.write_text(text, encoding='utf-8')
        load_calibration(fresh)
        shutil.copy2(target, backup)
        fresh.replace(target)
    except OSError as error:
        raise CalibrationError(f'{target}: cannot write the calibration: {error}') from error
    finally:
        fresh.unlink(missing_ok=True)
    return backup
