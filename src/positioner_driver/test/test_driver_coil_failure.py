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


def _run(
    driver: Driver, stage: Stage, seconds: float, torque_a: float = 0.0
) -> list[tuple[float, list[bool]]]:
    """Hover currents (plus ``torque_a`` of psi and phi torque on the vertical coils) each
    cycle; (time, failed flags) after each."""
    hover = equilibrium_currents(stage, np.array(stage.operating_pose))
    hover[4:] += torque_a * np.array([-1.0, 1.0, -1.0, 1.0])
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
    # a tilt torque: after the first failure the pair's other coil carries only that
    _run(driver, stage, 0.1, torque_a=5e-3)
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


def test_the_commands_are_carried_over_to_the_other_coils_from_the_cycle_after_detection(
    stage: Stage, calibration: Calibration
) -> None:
    """The eight-coil hover command after z1 opens: z3 and z4 carry the weight (same wrench,
    least norm), z1 and z2 none; open loop the platen stays within 1 mrad of level and at
    its height within 0.1 mm for 0.1 s, as a healthy open-loop hover (without the carry-over
    it tips onto its stops: 18 mrad, 0.5 mm)."""
    driver = _hovering_driver(stage, calibration, (CoilFault(4, 0.05),))
    _run(driver, stage, 0.052)
    held = driver.calibration.volts_to_amps(driver.backend.held_volts)  # type: ignore[attr-defined]
    np.testing.assert_allclose(held, [0, 0, 0, 0, 0, 0, 0.11, 0.11], atol=2e-3)
    _run(driver, stage, 0.1)
    pose = driver.backend.true_state()[1]  # type: ignore[attr-defined]
    assert abs(pose[4]) < 1e-3 and abs(pose[2] - stage.operating_pose[2]) < 100e-6
