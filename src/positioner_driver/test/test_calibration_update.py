"""The calibration check's correction of the driver calibration, and its refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from positioner_driver.calibration import default_calibration_path, load_calibration
from positioner_driver.calibration_check import (
    CheckConfig,
    CheckResult,
    LinearPlant,
    SensorEstimate,
    check_calibration,
)
from positioner_driver.calibration_update import corrected_calibration, write_calibration
from positioner_driver.errors import CalibrationCheckError, ConfigError

NAMES = ('s1', 's2', 's3', 's4', 's5', 's6')
D0_M = np.full(6, 0.010)


def _result(sensor: int, gain: float, offset_m: float) -> CheckResult:
    estimates = tuple(
        SensorEstimate(
            name,
            gain if k == sensor else 1.0,
            1e-3,
            offset_m if k == sensor else 0.0,
            1e-7,
            0.5 if k == sensor else 1.0,
            gain_off=k == sensor and gain != 1.0,
            offset_off=k == sensor and offset_m != 0.0,
            suspect=k == sensor,
        )
        for k, name in enumerate(NAMES)
    )
    return CheckResult(estimates, 1000)


@pytest.mark.parametrize('sensor', [0, 3, 5])  # s4 has a polynomial transfer function
@pytest.mark.parametrize(('gain', 'offset_m'), [(1.05, 0.0), (1.0, 20e-6), (0.97, -8e-6)])
def test_the_corrected_calibration_undoes_the_fitted_gain_and_offset(
    sensor: int, gain: float, offset_m: float
) -> None:
    calibration = load_calibration(default_calibration_path())
    fixed = corrected_calibration(calibration, _result(sensor, gain, offset_m), D0_M)
    true_m = np.linspace(0.0095, 0.0105, 11)
    # the sensor reads g d + o with o = o0 - (g - 1) d0 (o0: the error at d0)
    read_m = gain * true_m + offset_m - (gain - 1.0) * D0_M[sensor]
    for d, m in zip(true_m, read_m, strict=True):
        distances = np.full(6, 0.010)
        distances[sensor] = m
        volts = calibration.metres_to_volts(distances)
        corrected = fixed.volts_to_metres(volts)
        assert abs(corrected[sensor] - d) <= 1e-10
        others = np.delete(corrected, sensor) - np.delete(
            calibration.volts_to_metres(volts), sensor
        )
        assert np.all(others == 0.0)


def test_writing_keeps_the_old_file_as_a_timestamped_backup(tmp_path: Path) -> None:
    path = tmp_path / 'calibration.yaml'
    old = default_calibration_path().read_text(encoding='utf-8')
    path.write_text(old, encoding='utf-8')
    fixed = corrected_calibration(load_calibration(path), _result(2, 1.0, 20e-6), D0_M)
    backup = write_calibration(path, fixed, 'a header', now_s=0.0)
    assert backup.name == 'calibration.yaml.19700101T000000Z.bak'
    assert backup.read_text(encoding='utf-8') == old
    assert load_calibration(path).sensors[2].offset_m == pytest.approx(
        load_calibration(backup).sensors[2].offset_m - 20e-6, abs=1e-12
    )
    assert path.read_text(encoding='utf-8').startswith('# a header\n')


def _plant() -> LinearPlant:
    return LinearPlant(
        mass_matrix=np.eye(6),
        damping=-np.eye(6),
        stiffness=np.zeros((6, 6)),
        stiffness_per_ampere=np.zeros((8, 6, 6)),
        current_matrix=np.hstack([np.eye(6), np.zeros((6, 2))]),
        currents_a=np.zeros(8),
        readings_m=D0_M,
        sensor_jacobian=np.eye(6),
    )


@pytest.mark.parametrize(
    ('distances', 'currents', 'message'),
    [
        (np.zeros((100, 6)), np.zeros((100, 8)), 'too short'),
        (np.zeros((2000, 5)), np.zeros((2000, 8)), 'expected \\(n, 6\\)'),
        (np.zeros((2000, 6)), np.zeros((1999, 8)), 'to match the readings'),
        (np.full((2000, 6), np.nan), np.zeros((2000, 8)), 'non-finite'),
        (np.full((2000, 6), 0.010), np.zeros((2000, 8)), 'does not excite'),
    ],
)
def test_a_record_the_check_cannot_use_is_refused_with_the_reason(
    distances: np.ndarray, currents: np.ndarray, message: str
) -> None:
    with pytest.raises(CalibrationCheckError, match=message):
        check_calibration(_plant(), NAMES, distances, currents)


@pytest.mark.parametrize(
    'field', [{'filter_hz': 0.0}, {'blocks': 1}, {'gain_tolerance': -1.0}, {'discard_s': 20.0}]
)
def test_a_check_setting_out_of_range_is_refused(field: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match=next(iter(field))):
        CheckConfig(**field)  # type: ignore[arg-type]
