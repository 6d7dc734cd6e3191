"""Calibration files: shipped ones load and fit the stage; inverses round-trip; bad files fail
with the file, the key and the reason."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from positioner_description import Stage
from positioner_driver.calibration import (
    Calibration,
    calibration_from_dict,
    default_calibration_path,
    load_calibration,
)
from positioner_driver.errors import CalibrationError


@pytest.mark.parametrize('name', ['calibration_sim.yaml', 'calibration_lab_example.yaml'])
def test_shipped_calibration_files_load_and_fit_the_stage(stage: Stage, name: str) -> None:
    calibration = load_calibration(default_calibration_path(name))
    calibration.validate_for_stage(stage)
    assert len(calibration.sensor_physical_channels) == 6


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_metres_to_volts_inverts_volts_to_metres_to_a_nanometre(
    stage: Stage, calibration: Calibration, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    low, high = stage.sensor_range_m
    distances = rng.uniform(low, high, 6)
    volts = calibration.metres_to_volts(distances)
    assert np.abs(calibration.volts_to_metres(volts) - distances).max() < 1e-9


@pytest.mark.parametrize('seed', [0, 1])
def test_amps_to_volts_and_back_is_the_identity(calibration: Calibration, seed: int) -> None:
    amps = np.random.default_rng(seed).uniform(-0.5, 0.5, 8)
    assert np.allclose(calibration.volts_to_amps(calibration.amps_to_volts(amps)), amps)


def test_channels_without_a_slash_get_the_device_prefix() -> None:
    calibration = load_calibration(default_calibration_path('calibration_lab_example.yaml'))
    assert calibration.sensor_physical_channels[0] == 'Dev1/ai0'
    assert calibration.coil_physical_channels[4] == 'Dev2/ao0'


def _raw() -> dict[str, Any]:
    text = default_calibration_path().read_text(encoding='utf-8')
    raw: dict[str, Any] = yaml.safe_load(text)
    return raw


def _set(raw: dict[str, Any], path: tuple[Any, ...], value: Any) -> None:
    node = raw
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value


@pytest.mark.parametrize(
    ('path', 'value', 'message'),
    [
        (('sensors', 'channels', 0, 'gain_m_per_v'), 0.0, 's1.gain_m_per_v: must be nonzero'),
        (('sensors', 'channels', 1, 'gain_m_per_v'), KeyError, 'sensors.channels[1]: needs'),
        (('sensors', 'channels', 2, 'gain_m_per_v'), 'abc', 'expected a number'),
        (('sensors', 'channels', 3, 'polynomial_m'), [0.0, 1e-3, -1e-3], 'monotonic'),
        (('sensors', 'channels', 0, 'colour'), 'red', 'unknown keys'),
        (('sensors', 'channels', 5, 'channel'), 'ai0', 'distinct'),
        (('sensors', 'voltage_range_v'), [5.0, -5.0], 'min must be below max'),
        (('sensors', 'terminal_config'), 'single', 'terminal_config'),
        (('coils', 'channels', 0, 'name'), 'z1', 'coils: names must be'),
        (('coils', 'channels', 2, 'gain_v_per_a'), KeyError, 'gain_v_per_a is missing'),
        (('coils',), KeyError, "key 'coils'"),
        (('schema_version',), 2, 'schema_version'),
    ],
)
def test_a_malformed_calibration_names_file_key_and_reason(
    tmp_path: Path, path: tuple[Any, ...], value: Any, message: str
) -> None:
    raw = copy.deepcopy(_raw())
    _set(raw, path, value)
    file = tmp_path / 'bad.yaml'
    file.write_text(yaml.safe_dump(raw), encoding='utf-8')
    with pytest.raises(CalibrationError) as info:
        load_calibration(file)
    assert str(file) in str(info.value)
    assert message in str(info.value)


@pytest.mark.parametrize(
    ('key', 'value', 'message'),
    [
        ('gain_v_per_a', 30.0, 'current limit'),
    ],
)
def test_a_calibration_that_cannot_command_the_current_limit_is_refused(
    stage: Stage, key: str, value: float, message: str
) -> None:
    raw = _raw()
    raw['coils']['channels'][0][key] = value
    with pytest.raises(CalibrationError, match=message):
        calibration_from_dict(raw, 'mem').validate_for_stage(stage)


def test_a_sensor_span_that_misses_the_stage_range_is_refused(stage: Stage) -> None:
    raw = _raw()
    raw['sensors']['channels'][0]['gain_m_per_v'] = 1e-4
    with pytest.raises(CalibrationError, match='sensor s1'):
        calibration_from_dict(raw, 'mem').validate_for_stage(stage)


def test_an_unreadable_file_is_reported_with_its_path(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match='cannot read calibration file'):
        load_calibration(tmp_path / 'missing.yaml')
