"""The driver's open-coil test on the simulated DAQ's current read-back, lockstep: a failed coil
is reported within two cycles, a second one of the same group lands the stage with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_description import COIL_NAMES, Stage
from positioner_driver.calibration import Calibration
from positioner_driver.daq import DaqConfig, create_backend
from positioner_driver.driver import Driver, DriverConfig
from positioner_driver.safety import DriverState
from positioner_sim import CoilFault, SimConfig, equilibrium_currents

RATE_HZ = 1000.0


def _hovering_driver(
    stage: Stage, calibration: Calibration, faults: tuple[CoilFault, ...]
) -> Driver:
    pose = np.array(stage.operating_pose)
    sim_config = SimConfig(
        initial_pose=tuple(pose),
        initial_currents=tuple(equilibrium_currents(stage, pose)),
        coil_faults=faults,
    )
    options = {'realtime': False, 'seed': 2, 'sim_config': sim_config}
    backend = create_backend('sim', DaqConfig(stage, calibration, RATE_HZ, options))
    driver = Driver(backend, stage, calibration, DriverConfig(rate_hz=RATE_HZ))
    assert driver.open().current_readback
    driver.cycle()
    driver.arm()
    return driver


def _run(driver: Driver, stage: Stage, seconds: float) -> list[tuple[float, list[bool]]]:
    """Hover currents each cycle; (time, failed flags) after each."""
    hover = equilibrium_currents(stage, np.array(stage.operating_pose))
    out = []
    for _ in range(round(seconds * RATE_HZ)):
        driver.submit_command(hover)
        result = driver.cycle()
        out.append((result.tick.time_s, driver.coil_failed.tolist()))
    return out


@pytest.mark.parametrize('coil', [4, 5, 6, 7], ids=COIL_NAMES[4:])
def test_an_open_vertical_coil_is_reported_within_two_cycles_and_the_stage_stays_armed(
    stage: Stage, calibration: Calibration, coil: int
) -> None:
    driver = _hovering_driver(stage, calibration, (CoilFault(coil, 0.05),))
    history = _run(driver, stage, 0.1)
    flagged = [t for t, failed in history if failed[coil]]
    assert flagged and 0.05 < flagged[0] <= 0.05 + 2.0 / RATE_HZ + 1e-9
    assert all(not any(failed) for t, failed in history if t <= 0.05)
    assert sum(history[-1][1]) == 1
    assert f'coil {COIL_NAMES[coil]} open' in driver.coil_reason
    assert driver.state == DriverState.ARMED


@pytest.mark.parametrize(('first', 'second', 'axis'), [(4, 5, 'phi'), (6, 7, 'psi')])
def test_a_second_open_coil_of_the_group_lands_the_stage_with_the_lost_axis(
    stage: Stage, calibration: Calibration, first: int, second: int, axis: str
) -> None:
    faults = (CoilFault(first, 0.05), CoilFault(second, 0.08))
    driver = _hovering_driver(stage, calibration, faults)
    _run(driver, stage, 0.085)
    assert driver.state in (DriverState.LANDING, DriverState.FAULT)
    assert f'{axis} without actuation' in driver.safety.landing_reason
    assert 'landing' in driver.coil_reason
    _run(driver, stage, 1.0)  # the landing ramp, then FAULT latched with the reason
    assert driver.state == DriverState.FAULT
    assert f'{axis} without actuation' in driver.safety.fault_reason


def test_the_coil_fault_option_of_the_simulated_daq_opens_the_coil(
    stage: Stage, calibration: Calibration
) -> None:
    options = {'realtime': False, 'coil_faults': ((6, 0.02),)}
    backend = create_backend('sim', DaqConfig(stage, calibration, RATE_HZ, options))
    backend.open()
    hover = equilibrium_currents(stage, np.array(stage.operating_pose))
    volts = calibration.amps_to_volts(hover)
    read = []
    for _ in range(40):
        backend.write_coils(volts)
        backend.wait_for_sample()
        read.append(backend.read_currents()[6])  # type: ignore[attr-defined]
    assert min(read[:15]) > 0.04 and max(abs(r) for r in read[25:]) < 1e-3
