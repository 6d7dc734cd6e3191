"""The sensor calibration check finds, names and corrects one sensor's gain and offset error.

Each case hovers the simulated stage (lab plant, lockstep) with the check's excitation and one
sensor miscalibrated: a 5 % gain error about its operating distance (its hover reading
unchanged) plus a 20 um offset. The check must name that sensor, and no other, and recover its
gain within 0.5 % and its offset within 2 um (docs/calibration.md has each error alone); so
must a 5 % gain error about the sensor's zero (500 um at the operating distance).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from positioner_bringup.calibration_run import (
    ExcitationConfig,
    check_at_hover,
    hover_sim_config,
    input_delay_s,
    linear_plant,
    run_excitation,
)
from positioner_bringup.cli import main
from positioner_description import Stage, load_stage
from positioner_driver.calibration import default_calibration_path, load_calibration
from positioner_driver.calibration_check import CheckConfig, CheckResult, LinearPlant

GAIN_ERROR = 0.05
OFFSET_ERROR_M = 20e-6


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


@pytest.fixture(scope='module')
def plant(stage: Stage) -> LinearPlant:
    return linear_plant(stage)


def _check(
    stage: Stage, plant: LinearPlant, gain: np.ndarray, offset: np.ndarray, seed: int
) -> CheckResult:
    sim_config = hover_sim_config(stage, seed, gain, offset, 'lab')
    record = run_excitation(stage, sim_config, ExcitationConfig(seed=seed))
    config = CheckConfig(input_delay_s=input_delay_s(sim_config))
    names = tuple(s.name for s in stage.sensors)
    return check_at_hover(stage, plant, names, record.distances_m, record.currents_a, config)


@pytest.mark.parametrize('sensor', range(6))
def test_one_miscalibrated_sensor_is_named_and_its_gain_and_offset_recovered(
    stage: Stage, plant: LinearPlant, sensor: int
) -> None:
    gain_error, offset_error_m = GAIN_ERROR, OFFSET_ERROR_M
    gain, offset = np.zeros(6), np.zeros(6)
    gain[sensor] = gain_error
    # the gain about the operating distance d0: the sim reads (1 + e) d + o
    offset[sensor] = offset_error_m - gain_error * plant.readings_m[sensor]
    result = _check(stage, plant, gain, offset, seed=20 + sensor)
    assert result.suspects == (stage.sensors[sensor].name,)
    found = result.sensors[sensor]
    assert abs(found.gain - (1.0 + gain_error)) <= 0.005
    assert abs(found.offset_m - offset_error_m) <= 2e-6


@pytest.mark.parametrize('sensor', [0, 5])
def test_a_gain_error_about_the_sensor_zero_is_recovered_about_where_the_platen_hovers(
    stage: Stage, plant: LinearPlant, sensor: int
) -> None:
    # reads 1.05 d: 500 um off at the operating distance, the platen hovers ~0.48 mm away
    gain = np.zeros(6)
    gain[sensor] = GAIN_ERROR
    result = _check(stage, plant, gain, np.zeros(6), seed=40 + sensor)
    assert result.suspects == (stage.sensors[sensor].name,)
    found = result.sensors[sensor]
    assert abs(found.gain - (1.0 + GAIN_ERROR)) <= 0.005
    assert abs(found.offset_m - GAIN_ERROR * plant.readings_m[sensor]) <= 2e-6


def test_a_healthy_stage_names_no_sensor(stage: Stage, plant: LinearPlant) -> None:
    result = _check(stage, plant, np.zeros(6), np.zeros(6), seed=7)
    assert result.suspects == ()
    for estimate in result.sensors:
        assert abs(estimate.gain - 1.0) <= 0.005
        assert abs(estimate.offset_m) <= 2e-6


def test_the_cli_writes_the_corrected_calibration_and_keeps_the_old_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / 'calibration.yaml'
    original = default_calibration_path().read_text(encoding='utf-8')
    path.write_text(original, encoding='utf-8')
    before = load_calibration(path)
    code = main(
        ['calibrate', '--offset-error', 's3=20e-6', '--seed', '3']
        + ['--calibration', str(path), '--write']
    )
    out = capsys.readouterr().out
    assert code == 0
    assert 'suspect sensors: s3' in out
    backups = list(tmp_path.glob('calibration.yaml.*.bak'))
    assert len(backups) == 1
    assert backups[0].read_text(encoding='utf-8') == original
    after = load_calibration(path)
    volts = before.metres_to_volts(np.full(6, 0.010))
    change = after.volts_to_metres(volts) - before.volts_to_metres(volts)
    assert abs(change[2] + OFFSET_ERROR_M) <= 2e-6
    assert np.array_equal(np.delete(change, 2), np.zeros(5))
    assert yaml.safe_load(path.read_text(encoding='utf-8'))['schema_version'] == 1


@pytest.mark.parametrize(
    ('argv', 'message'),
    [
        (['--write'], '--write needs --calibration'),
        (['--gain-error', 's9=0.05'], "unknown sensor 's9'"),
        (['--offset-error', 's1=big'], 'expected a number'),
        (['--bag', 'no/such/bag'], 'no/such/bag'),
        (['--calibration', 'no/such/calibration.yaml'], 'no/such/calibration.yaml'),
        (['--stage', 'sim', '--bag', 'some/bag'], '--stage runs and records the check'),
        (['--stage', 'driver', '--gain-error', 's6=0.05'], 'the simulated stage only'),
        (['--duration', '0.1'], 'excitation duration_s'),
    ],
)
def test_bad_input_gives_one_error_line_and_exit_code_two(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(['calibrate', *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert message in err


def test_a_recorded_excitation_bag_gives_the_same_verdict_as_the_run_that_recorded_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / 'excitation'
    common = ['calibrate', '--offset-error', 's2=20e-6', '--seed', '4']
    assert main([*common, '--record', str(bag)]) == 0
    from_sim = capsys.readouterr().out.splitlines()
    assert main(['calibrate', '--bag', str(bag)]) == 0
    from_bag = capsys.readouterr().out.splitlines()
    assert from_bag[-1] == from_sim[-1] == 'suspect sensors: s2'
    assert from_bag[1:-1] == from_sim[1:-1]  # the same table
