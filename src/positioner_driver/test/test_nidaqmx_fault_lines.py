"""The amplifiers' fault lines on the NI-DAQmx backend against a fake ``nidaqmx``: one digital
input a line on its own task, read each sample at the configured active level; an asserted line
flags its coil failed as the read-back does (carry-over, landing on a second one of a group);
bad calibration entries refused with the field named."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import fake_nidaqmx
import numpy as np
import pytest
import yaml
from ni_rig import LAB, NiRig, lab_raw, make_backend

from positioner_description import COIL_NAMES, Stage
from positioner_driver.calibration import (
    Calibration,
    calibration_from_dict,
    default_calibration_path,
    load_calibration,
)
from positioner_driver.calibration_update import calibration_to_dict
from positioner_driver.errors import CalibrationError
from positioner_driver.safety import DriverState

TIMINGS = ('software', 'hw_single_point')
FAULTS = 'fault_lines'


@pytest.fixture()
def lab() -> Calibration:
    return load_calibration(default_calibration_path(LAB))


def _levels(asserted: set[int], active_level: str = 'low') -> list[bool]:
    return [(k in asserted) == (active_level == 'high') for k in range(8)]


@pytest.mark.parametrize('device', ['', 'Dev7'])
def test_each_fault_line_is_one_digital_input_channel_of_its_own_started_task(
    stage: Stage, monkeypatch: pytest.MonkeyPatch, device: str
) -> None:
    raw = lab_raw()
    raw[FAULTS]['channels'][7]['line'] = 'Dev3/port1/line0'  # names its device: kept as is
    fake = fake_nidaqmx.install(monkeypatch)
    caps = make_backend(stage, calibration_from_dict(raw, 'mem'), device=device).open()
    assert caps.amplifier_fault_lines
    (di,) = [t for t in fake.tasks if t.di_channels]
    prefix = device or 'Dev1'
    names = [c.name for c in di.di_channels]
    assert names == [*(f'{prefix}/port0/line{k}' for k in range(7)), 'Dev3/port1/line0']
    per_line = fake_nidaqmx.LineGrouping.CHAN_PER_LINE
    assert all(c.kwargs['line_grouping'] == per_line for c in di.di_channels)
    assert di.started and not di.ai_channels and not di.ao_channels


@pytest.mark.parametrize('active_level', ['low', 'high'])
@pytest.mark.parametrize('asserted', [set(), {0}, {3, 6}])
def test_a_line_at_the_active_level_is_read_as_its_amplifier_s_fault(
    stage: Stage, monkeypatch: pytest.MonkeyPatch, active_level: str, asserted: set[int]
) -> None:
    raw = lab_raw()
    raw[FAULTS]['active_level'] = active_level
    fake = fake_nidaqmx.install(monkeypatch)
    fake.di_levels = _levels(asserted, active_level)
    daq = make_backend(stage, calibration_from_dict(raw, 'mem'), timing='software')
    daq.open()
    assert not daq.read_amplifier_faults().any()  # before the first sample
    daq.wait_for_sample()
    daq.read_sensors()
    assert set(np.flatnonzero(daq.read_amplifier_faults())) == asserted


def test_without_fault_lines_there_is_no_digital_input_task(
    stage: Stage, monkeypatch: pytest.MonkeyPatch
) -> None:
    raw = lab_raw()
    del raw[FAULTS]
    fake = fake_nidaqmx.install(monkeypatch)
    daq = make_backend(stage, calibration_from_dict(raw, 'mem'))
    assert not daq.open().amplifier_fault_lines
    assert len(fake.tasks) == 2 and not any(t.di_channels for t in fake.tasks)
    assert not daq.read_amplifier_faults().any()


@pytest.mark.parametrize('timing', TIMINGS)
@pytest.mark.parametrize('coil', [1, 4, 7], ids=[COIL_NAMES[k] for k in (1, 4, 7)])
def test_an_asserted_fault_line_flags_its_coil_failed_and_carries_the_commands_over(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch, timing: str, coil: int
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    rig = NiRig(stage, lab, fake, timing)
    assert not any(any(f) for f in rig.run(30))
    fake.di_levels = _levels({coil})
    flags = rig.run(3)
    assert flags[0] == [k == coil for k in range(8)]
    assert f'coil {COIL_NAMES[coil]} failed' in rig.driver.coil_reason
    assert 'amplifier fault line' in rig.driver.coil_reason
    assert abs(rig.written_amps()[coil]) < 1e-9  # carried over to the other coils
    assert rig.driver.state == DriverState.ARMED
    di = [t for t in fake.tasks if t.di_channels][-1]
    assert di.reads == 1 + 30 + 3  # one read a sample


@pytest.mark.parametrize('timing', TIMINGS)
@pytest.mark.parametrize(('first', 'second', 'axis'), [(4, 5, 'phi'), (0, 1, 'x')])
def test_a_second_fault_line_of_the_group_lands_the_stage_with_the_lost_axis(
    stage: Stage,
    lab: Calibration,
    monkeypatch: pytest.MonkeyPatch,
    timing: str,
    first: int,
    second: int,
    axis: str,
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    rig = NiRig(stage, lab, fake, timing)
    rig.run(10)
    fake.di_levels = _levels({first})
    rig.run(10)
    assert rig.driver.state == DriverState.ARMED
    fake.di_levels = _levels({first, second})
    rig.run(1)
    assert rig.driver.state in (DriverState.LANDING, DriverState.FAULT)
    assert f'{axis} without actuation' in rig.driver.safety.landing_reason
    assert 'amplifier fault line' in rig.driver.coil_reason


def test_a_failed_fault_line_read_zeroes_the_outputs_and_latches_fault(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    rig = NiRig(stage, lab, fake, 'software')
    rig.run(5)
    fake.di_error = True
    rig.run(1)
    assert rig.driver.state == DriverState.FAULT
    assert 'DI read of the fault lines' in rig.driver.last_error
    np.testing.assert_allclose(rig.written_amps(), np.zeros(8), atol=1e-12)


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
        ((FAULTS, 'active_level'), KeyError, f'{FAULTS}: key active_level is missing'),
        ((FAULTS, 'active_level'), 'up', f'{FAULTS}.active_level: must be one of'),
        ((FAULTS, 'channels', 0), KeyError, f'{FAULTS}.channels: expected 8 lines'),
        ((FAULTS, 'channels', 2, 'name'), 'x1', f'{FAULTS}.channels: names must be'),
        ((FAULTS, 'channels', 5, 'line'), 'port0/line0', 'channels[5].line: Dev1/port0/line0 is'),
        ((FAULTS, 'channels', 6, 'line'), 'Dev1/port0/line1', 'already the line of x2'),
        ((FAULTS, 'channels', 3, 'line'), '', f'{FAULTS}.channels[3].line: expected a non-empty'),
        ((FAULTS, 'channels', 3, 'level'), 'low', f'{FAULTS}.channels[3]: unknown keys'),
        ((FAULTS, 'debounce_s'), 1e-3, f'{FAULTS}: unknown keys'),
        ((FAULTS,), 'port0', f'{FAULTS}: expected a mapping'),
    ],
)
def test_a_bad_fault_line_entry_is_refused_naming_the_file_and_the_field(
    tmp_path: Path, path: tuple[Any, ...], value: Any, message: str
) -> None:
    raw = copy.deepcopy(lab_raw())
    _set(raw, path, value)
    file = tmp_path / 'bad.yaml'
    file.write_text(yaml.safe_dump(raw), encoding='utf-8')
    with pytest.raises(CalibrationError) as info:
        load_calibration(file)
    assert str(info.value).startswith(f'{file}: ')
    assert message in str(info.value)


def test_a_calibration_written_back_keeps_its_fault_lines(lab: Calibration) -> None:
    again = calibration_from_dict(calibration_to_dict(lab), 'mem')
    assert lab.fault_lines is not None
    assert again.fault_lines == lab.fault_lines
