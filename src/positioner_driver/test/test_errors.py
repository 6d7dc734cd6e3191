"""Errors of the driver: one base class, config errors are ValueErrors, and a bad calibration
file is named in one line with its key and the reason."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from positioner_description import Stage
from positioner_driver.calibration import default_calibration_path, load_calibration
from positioner_driver.errors import CalibrationError, ConfigError
from positioner_driver.safety import SafetyConfig, SafetySupervisor


def _calibration_file(tmp_path: Path, gain: Any) -> Path:
    raw = yaml.safe_load(default_calibration_path().read_text(encoding='utf-8'))
    raw['coils']['channels'][2]['gain_v_per_a'] = gain
    path = tmp_path / 'calibration.yaml'
    path.write_text(yaml.safe_dump(raw), encoding='utf-8')
    return path


@pytest.mark.parametrize(
    ('gain', 'key', 'reason'),
    [
        ('strong', 'coils.channels[2].gain_v_per_a', "expected a number, got 'strong'"),
        (0.0, 'coil y1.gain_v_per_a', 'must be nonzero'),
    ],
    ids=['gain_in_words', 'zero_gain'],
)
def test_a_bad_coil_gain_names_the_file_the_key_and_the_reason_in_one_line(
    tmp_path: Path, gain: Any, key: str, reason: str
) -> None:
    path = _calibration_file(tmp_path, gain)
    with pytest.raises(CalibrationError) as caught:
        load_calibration(path)
    message = str(caught.value)
    assert message.startswith(f'{path}: {key}: '), message
    assert reason in message
    assert '\n' not in message


def test_a_missing_calibration_file_names_the_file_and_the_reason(tmp_path: Path) -> None:
    path = tmp_path / 'absent.yaml'
    with pytest.raises(CalibrationError) as caught:
        load_calibration(path)
    assert str(caught.value) == f'{path}: cannot read calibration file: No such file or directory'
    assert isinstance(caught.value.__cause__, OSError)


def test_a_malformed_calibration_file_names_the_file_the_line_and_the_reason(
    tmp_path: Path,
) -> None:
    path = tmp_path / 'calibration.yaml'
    path.write_text('schema_version: 1\ncoils: {channels: [\n', encoding='utf-8')
    with pytest.raises(CalibrationError) as caught:
        load_calibration(path)
    message = str(caught.value)
    assert message.startswith(f'{path}: not valid YAML: line '), message
    assert '\n' not in message
    assert isinstance(caught.value.__cause__, yaml.YAMLError)


def test_waiting_zero_periods_to_arm_is_a_driver_config_error(stage: Stage) -> None:
    supervisor = SafetySupervisor(SafetyConfig.from_stage(stage, 1e-3))
    with pytest.raises(ConfigError, match='arm_when_steady'):
        supervisor.arm_when_steady(0)
