"""The NI-DAQmx backend against a fake ``nidaqmx`` module: channel map, ranges, terminal
configuration, timing modes, calibration path, error messages."""

from __future__ import annotations

import sys

import fake_nidaqmx
import numpy as np
import pytest

from positioner_description import Stage
from positioner_driver.calibration import Calibration, default_calibration_path, load_calibration
from positioner_driver.daq import DaqConfig, create_backend
from positioner_driver.driver import Driver
from positioner_driver.errors import BackendUnavailableError, DaqError
from positioner_driver.nidaqmx_backend import NidaqmxBackend


@pytest.fixture()
def lab() -> Calibration:
    return load_calibration(default_calibration_path('calibration_lab_example.yaml'))


def backend(stage: Stage, calibration: Calibration, **options: object) -> NidaqmxBackend:
    made = create_backend('nidaqmx', DaqConfig(stage, calibration, 1000.0, options))
    assert isinstance(made, NidaqmxBackend)
    return made


def test_without_the_package_configure_fails_naming_what_to_install(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, 'nidaqmx', None)
    with pytest.raises(BackendUnavailableError) as info:
        backend(stage, lab).open()
    text = str(info.value)
    assert 'pip install nidaqmx' in text and 'python -m nidaqmx installdriver' in text


def test_without_the_ni_driver_open_fails_naming_the_driver(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    fake.driver_missing = True
    with pytest.raises(BackendUnavailableError, match='NI-DAQmx driver'):
        backend(stage, lab).open()


@pytest.mark.parametrize('device', ['', 'Dev7'])
def test_channels_ranges_and_terminal_configuration_follow_the_calibration(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch, device: str
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    backend(stage, lab, device=device).open()
    ai, ao = fake.tasks[:2]
    prefix = device or 'Dev1'
    assert [c.name for c in ai.ai_channels][:6] == [f'{prefix}/ai{k}' for k in range(6)]
    assert [c.name for c in ai.ai_channels][6:] == [f'{prefix}/ai{k}' for k in range(8, 16)]
    assert [c.name for c in ao.ao_channels][:4] == [f'{prefix}/ao{k}' for k in range(4)]
    assert [c.name for c in ao.ao_channels][4:] == [f'Dev2/ao{k}' for k in range(4)]
    assert all(
        c.kwargs['terminal_config'] == fake_nidaqmx.TerminalConfiguration.DIFF
        for c in ai.ai_channels
    )
    assert all((c.kwargs['min_val'], c.kwargs['max_val']) == (-10.0, 10.0) for c in ao.ao_channels)


def test_hardware_timed_single_point_clocks_ao_from_the_ai_sample_clock(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    fake.late_on = {3}
    daq = backend(stage, lab)
    caps = daq.open()
    ai, ao = fake.tasks[:2]
    assert caps.hardware_timed and caps.ai_resolution_bits == 16
    hwtsp = fake_nidaqmx.AcquisitionType.HW_TIMED_SINGLE_POINT
    assert ai.timing.calls[0][1]['sample_mode'] == hwtsp
    assert ao.timing.calls[0][1]['source'] == '/Dev1/ai/SampleClock'
    ticks = [daq.wait_for_sample() for _ in range(4)]
    assert [t.late for t in ticks] == [False, False, True, False]
    assert [t.index for t in ticks] == [0, 1, 2, 3]


@pytest.mark.parametrize(
    ('timing', 'refuse', 'hardware'),
    [('auto', True, False), ('software', False, False), ('auto', False, True)],
)
def test_timing_mode_falls_back_to_software_only_when_allowed(
    stage: Stage,
    lab: Calibration,
    monkeypatch: pytest.MonkeyPatch,
    timing: str,
    refuse: bool,
    hardware: bool,
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    fake.refuse_hwtsp = refuse
    assert backend(stage, lab, timing=timing).open().hardware_timed == hardware


def test_forced_hardware_timing_on_a_refusing_device_is_a_clear_error(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    fake.refuse_hwtsp = True
    with pytest.raises(DaqError, match='hardware-timed single point refused'):
        backend(stage, lab, timing='hw_single_point').open()
    assert all(t.closed for t in fake.tasks)


@pytest.mark.parametrize('seed', [0, 1])
def test_the_driver_path_converts_ai_volts_to_metres_and_amps_to_ao_volts(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch, seed: int
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    assert lab.current_monitors is not None
    fake.monitor = fake_nidaqmx.amplifiers(lab.volts_to_amps, lab.current_monitors.amps_to_volts)
    rng = np.random.default_rng(seed)
    distances = rng.uniform(5e-3, 15e-3, 6)
    fake.ai_volts = list(lab.metres_to_volts(distances))
    driver = Driver(backend(stage, lab, timing='software'), stage, lab)
    driver.open()
    result = driver.cycle()
    assert np.allclose(result.distance_m, distances, atol=1e-12)
    driver.arm()
    command = rng.uniform(-0.05, 0.05, 8)
    for _ in range(3):
        driver.submit_command(command)
        driver.cycle()
    ao = fake.tasks[1]
    assert np.allclose(ao.writes[-1][0], lab.amps_to_volts(command))
    assert not driver.coil_failed.any()
    driver.close()
    assert np.allclose(ao.writes[-1][0], lab.amps_to_volts(np.zeros(8)))
    assert all(t.closed for t in fake.tasks)


def test_a_read_error_mid_run_zeroes_the_ao_and_latches_fault(
    stage: Stage, lab: Calibration, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = fake_nidaqmx.install(monkeypatch)
    fake.ai_volts = list(lab.metres_to_volts(np.full(6, 10e-3)))
    driver = Driver(backend(stage, lab, timing='software'), stage, lab)
    driver.open()
    driver.cycle()
    driver.arm()
    driver.submit_command(np.full(8, 0.05))
    driver.cycle()
    fake.read_error = True
    result = driver.cycle()
    assert 'AI read' in result.error and driver.state.name == 'FAULT'
    assert np.allclose(fake.tasks[1].writes[-1][0], lab.amps_to_volts(np.zeros(8)))
