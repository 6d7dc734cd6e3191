"""The coil-current read-back of the NI-DAQmx backend against a fake ``nidaqmx``: the current
monitors follow the sensors in the AI task, one read a tick, scale and offset applied, the
driver flags an open coil and lands on a second one, bad calibration entries refused."""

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
from positioner_driver.errors import CalibrationError, DaqError
from positioner_driver.safety import DriverState

TIMINGS = ('software', 'hw_single_point')


@pytest.fixture()
def lab() -> Calibration:
    return load_calibration(default_calibration_path(LAB))


def _monitors(calibration: Calibration) -> Any:
    assert calibration.current_monitors is not None
    return calibration.current_monitors


@pytest.mark.parametrize('device', ['', 'Dev7'])
@pytest.mark.parametrize('monitor_range', [None, [-5.0, 5.0]])
def test_the_current_monitors_follow_the_sensors_in_one_ai_task_with_their_range(
    stage: Stage, monkeypatch: pytest.MonkeyPatch, device: str, monitor_range: list[float] | None
) -> None:
    raw = lab_raw()
    if monitor_range is not None:
        raw['current_monitors']['voltage_range_v'] = monitor_range
    calibration = calibration_from_dict(raw, 'mem')
    fake = fake_nidaqmx.install(monkeypatch)
    make_backend(stage, calibration, device=device).open()
    ai, ao = fake.tasks[:2]
    prefix = device or 'Dev1'
    names = [c.name for c in ai.ai_channels]
    assert names == [f'{prefix}/ai{k}' for k in [*range(6), *range(8, 16)]]
    assert len(ao.ao_channels) == 8
    low, high = monitor_range or (-10.0, 10.0)
    assert all(
        (c.kwargs['min_val'], c.kwargs['max_val']) == (low, high) for c in ai.ai_channels[6:]
    )
    assert all(
        c.kwargs['terminal_config'] == fake_nidaqmx.TerminalConfiguration.DIFF
        for c in ai.ai_channels
    )


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_the_read_back_is_each_monitor_voltage_times_its_scale_plus_its_offset(
    stage: Stage, monkeypatch: pytest.MonkeyPatch, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    raw = lab_raw()
    scale = rng.uniform(0.05, 2.0, 8) * rng.choice([-1.0, 1.0], 8)
    offset = rng.uniform(-0.01, 0.01, 8)
    for k, entry in enumerate(raw['current_monitors']['channels']):
        entry['scale_a_per_v'], entry['offset_a'] = float(scale[k]), float(offset[k])
    calibration = calibration_from_dict(raw, 'mem')
    fake = fake_nidaqmx.install(monkeypatch)
    sensors, monitors = rng.uniform(-9.0, 9.0, 6), rng.uniform(-9.0, 9.0, 8)
    fake.ai_volts = [*sensors, *monitors]
    daq = make_backend(stage, calibration, timing='software')
    daq.open()
    assert np.isnan(daq.read_currents()).all()  # before the first sample
    daq.wait_for_sample()
    np.testing.assert_allclose(daq.read_sensors(), sensors, rtol=0, atol=1e-12)
    np.testing.assert_allclose(daq.read_currents(), offset + scale * monitors, rtol=1e-12)


@pytest.mark.parametrize(
    ('timing', 'refuse', 'monitors', 'lag'),
    [
        ('software', False, True, 0),
        ('hw_single_point', False, True, 1),
        ('auto', True, True, 0),
        ('auto', False, True, 1),
        ('auto', False, False, 0),
    ],
)
def test_the_capabilities_report_the_read_back_and_how_many_ticks_it_trails(
    stage: Stage,
    monkeypatch: pytest.MonkeyPatch,
    timing: str,
    refuse: bool,
    monitors: bool,
    lag: int,
) -> None:
    raw = lab_raw()
    if not monitors:
        del raw['current_monitors']
    fake = fake_nidaqmx.install(monkeypatch)
    fake.refuse_hwtsp = refuse
    daq = make_backend(stage, calibration_from_dict(raw, 'mem'), timing=timing)
    caps = daq.open()
    assert caps.current_readback == monitors and caps.readback_lag_samples == lag
    ai = [t for t in fake.tasks if t.name == 'positioner_sensors'][-1]
    assert len(ai.ai_channels) == (14 if monitors else 6)
    if not monitors:
        with pytest.raises(DaqError, match='no current_monitors'):
            daq.read_currents()


@pytest.mark.parametrize('timing', TIMINGS)
def test_one_ai_read_a_tick_reads_the_sensors_and_the_coil_currents(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch, timing: str
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    rig = NiRig(stage, lab, fake, timing)
    rig.run(20)
    ai = fake.tasks[0]
    assert ai.reads == 21 and len(ai.ai_channels) == 14
    currents = rig.driver.backend.read_currents()  # type: ignore[attr-defined]
    np.testing.assert_allclose(currents, rig.hover, atol=1e-9)


@pytest.mark.parametrize('timing', TIMINGS)
@pytest.mark.parametrize('seed', [0, 1])
def test_healthy_coils_one_sample_behind_a_fast_changing_command_are_never_flagged(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch, timing: str, seed: int
) -> None:
    """Amplifiers one sample late: in hardware-timed single point the read-back trails the
    output by another tick, which the driver's pairing takes off."""
    fake = fake_nidaqmx.install(monkeypatch)
    rig = NiRig(stage, lab, fake, timing, amplifier_lag=1)
    steps = np.random.default_rng(seed).uniform(-0.2, 0.2, (400, 8))
    flags = rig.run(400, lambda k: rig.hover + steps[k] * (k % 7 < 3))
    assert not any(any(f) for f in flags)
    assert rig.driver.state == DriverState.ARMED


@pytest.mark.parametrize('timing', TIMINGS)
@pytest.mark.parametrize('coil', [0, 3, 4, 7], ids=[COIL_NAMES[k] for k in (0, 3, 4, 7)])
def test_the_driver_flags_a_coil_whose_monitor_reads_no_current_and_stays_armed(
    stage: Stage,
    lab: Calibration,
    monkeypatch: pytest.MonkeyPatch,
    timing: str,
    coil: int,
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    rig = NiRig(stage, lab, fake, timing)
    command = rig.hover.copy()
    command[coil] += 0.05  # the horizontal coils carry no hover current
    assert not any(any(f) for f in rig.run(50, lambda k: command))
    rig.opened.add(coil)
    flags = rig.run(10, lambda k: command)
    assert flags[0][coil]  # the first sample after it opened
    assert sum(flags[-1]) == 1
    assert f'coil {COIL_NAMES[coil]} open' in rig.driver.coil_reason
    assert rig.driver.state == DriverState.ARMED


@pytest.mark.parametrize('timing', TIMINGS)
@pytest.mark.parametrize(('first', 'second', 'axis'), [(4, 5, 'phi'), (6, 7, 'psi')])
def test_a_second_open_coil_of_the_group_lands_the_stage_from_the_ni_read_back(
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
    # a tilt torque: after the first failure the pair's other coil carries only that
    command = rig.hover + np.r_[np.zeros(4), 5e-3 * np.array([-1.0, 1.0, -1.0, 1.0])]
    rig.run(20, lambda k: command)
    rig.opened.add(first)
    rig.run(20, lambda k: command)
    assert rig.driver.state == DriverState.ARMED
    rig.opened.add(second)
    rig.run(20, lambda k: command)
    assert rig.driver.state in (DriverState.LANDING, DriverState.FAULT)
    assert f'{axis} without actuation' in rig.driver.safety.landing_reason
    assert 'landing' in rig.driver.coil_reason


def _set(raw: dict[str, Any], path: tuple[Any, ...], value: Any) -> None:
    node = raw
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value


MONITORS = 'current_monitors'


@pytest.mark.parametrize(
    ('path', 'value', 'message'),
    [
        ((MONITORS, 'channels', 7), KeyError, f'{MONITORS}.channels: expected 8 channels'),
        ((MONITORS, 'channels', 1, 'name'), 'y1', f'{MONITORS}.channels: names must be'),
        ((MONITORS, 'channels', 3, 'channel'), 'ai8', 'channels[3].channel: Dev1/ai8 is already '),
        ((MONITORS, 'channels', 0, 'channel'), 'ai2', 'channels[0].channel: Dev1/ai2 is already '),
        ((MONITORS, 'channels', 5, 'channel'), 'Dev1/ai0', 'the channel of sensor s1'),
        ((MONITORS, 'channels', 4, 'channel'), '', 'channels[4].channel: expected a non-empty'),
        ((MONITORS, 'channels', 2, 'scale_a_per_v'), 0.0, 'channels[2].scale_a_per_v: must be '),
        ((MONITORS, 'channels', 2, 'scale_a_per_v'), float('nan'), 'scale_a_per_v: must be fin'),
        ((MONITORS, 'channels', 6, 'scale_a_per_v'), 'abc', 'channels[6].scale_a_per_v: expec'),
        ((MONITORS, 'channels', 6, 'scale_a_per_v'), KeyError, 'key scale_a_per_v is missing'),
        ((MONITORS, 'channels', 1, 'offset_a'), float('inf'), 'channels[1].offset_a: must be fi'),
        ((MONITORS, 'channels', 1, 'gain'), 1.0, 'channels[1]: unknown keys'),
        ((MONITORS, 'voltage_range_v'), [1.0, -1.0], f'{MONITORS}.voltage_range_v: min must'),
        ((MONITORS,), [1, 2], f'{MONITORS}: expected a mapping'),
        ((MONITORS, 'channels'), 'ai8', f'{MONITORS}.channels: expected a list of mappings'),
    ],
)
def test_a_bad_current_monitor_entry_is_refused_naming_the_file_and_the_field(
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


def test_a_current_monitor_channel_used_twice_names_the_other_user() -> None:
    raw = lab_raw()
    raw[MONITORS]['channels'][7]['channel'] = 'ai9'
    expected = r'channels\[7\]\.channel: Dev1/ai9 is already the channel of current monitor x2'
    with pytest.raises(CalibrationError, match=expected):
        calibration_from_dict(raw, 'mem')


def test_a_calibration_written_back_keeps_its_current_monitors(lab: Calibration) -> None:
    again = calibration_from_dict(calibration_to_dict(lab), 'mem')
    assert again.current_monitors == lab.current_monitors
    assert again.monitor_physical_channels == tuple(f'Dev1/ai{k}' for k in range(8, 16))
    raw = lab_raw()
    del raw[MONITORS]
    assert MONITORS not in calibration_to_dict(calibration_from_dict(raw, 'mem'))
