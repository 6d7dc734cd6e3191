"""Driver + simulated DAQ + a PD loop, lockstep: levitation, and each fault lands the platen.

Ground truth comes from the sim backend's plant. 'Within limits' is checked on what the DAQ
really holds (AO volts through the inverse amplifier calibration), every period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pd_loop import PdLoop

from positioner_description import SensorStatus, Stage
from positioner_driver.calibration import Calibration
from positioner_driver.daq import DaqConfig, create_backend
from positioner_driver.driver import CycleResult, Driver, DriverConfig
from positioner_driver.safety import DriverState
from positioner_driver.sim_backend import SimDaqBackend

RATE_HZ = 1000.0
LEVITATE_S = 1.0
LANDED_Z_M = 20e-6


class Rig:
    """Lockstep driver + sim backend + PD loop."""

    def __init__(
        self,
        stage: Stage,
        calibration: Calibration,
        faults: tuple[dict[str, object], ...] = (),
        seed: int = 3,
    ) -> None:
        backend = create_backend(
            'sim',
            DaqConfig(
                stage, calibration, RATE_HZ, {'realtime': False, 'seed': seed, 'faults': faults}
            ),
        )
        assert isinstance(backend, SimDaqBackend)
        self.backend = backend
        self.stage = stage
        self.driver = Driver(backend, stage, calibration, DriverConfig(rate_hz=RATE_HZ))
        self.driver.open()
        self.last = self.driver.cycle()
        self.driver.arm()
        self.pd = PdLoop(stage, 1.0 / RATE_HZ)

    def held_amps(self) -> np.ndarray:
        return self.driver.calibration.volts_to_amps(self.backend.held_volts)

    def assert_within_limits(self) -> None:
        amps = self.held_amps()
        coils = self.stage.coils
        assert np.all(np.abs(amps) <= coils.current_limit_a + 1e-3)
        assert coils.resistance_ohm * float(amps @ amps) <= coils.total_power_limit_w * 1.01

    def run(self, seconds: float, command: object = 'pd') -> list[CycleResult]:
        results = []
        for _ in range(round(seconds * RATE_HZ)):
            if isinstance(command, str):
                self.driver.submit_command(self.pd.command(self.last.distance_m))
            elif command is not None:
                self.driver.submit_command(command)  # type: ignore[arg-type]
            self.last = self.driver.cycle()
            self.assert_within_limits()
            results.append(self.last)
        return results

    @property
    def z_m(self) -> float:
        return float(self.backend.true_state()[1][2])


@pytest.fixture()
def levitated(stage: Stage, calibration: Calibration) -> Rig:
    rig = Rig(stage, calibration)
    rig.run(LEVITATE_S)
    return rig


def test_platen_levitates_to_two_millimetres_and_holds_through_the_driver(
    stage: Stage, calibration: Calibration
) -> None:
    rig = Rig(stage, calibration)
    rig.run(LEVITATE_S)
    poses = []
    for _ in range(500):
        rig.run(1e-3)
        poses.append(rig.backend.true_state()[1])
    error = np.array(poses) - stage.operating_pose
    assert np.abs(error[:, :3]).max() < 10e-6
    assert rig.driver.state == DriverState.ARMED
    vertical = rig.last.currents_a[4:]
    assert np.all(np.abs(vertical - stage.vertical_hover_current_a) < 0.02)


def _assert_lands(rig: Rig, seconds: float = 1.5) -> None:
    rig.run(seconds, command=None)
    assert rig.z_m < LANDED_Z_M
    assert abs(float(rig.backend.true_state()[2][2])) < 1e-3
    assert not np.any(rig.held_amps() > 1e-3)


def test_watchdog_lands_the_platen_when_the_command_stream_stops(levitated: Rig) -> None:
    assert levitated.z_m > 1.9e-3
    results = levitated.run(0.03, command=None)
    assert [r.state for r in results].index(DriverState.LANDING) == 19
    _assert_lands(levitated)
    assert levitated.driver.state == DriverState.DISARMED
    assert levitated.driver.safety.watchdog_trips == 1


def test_a_nan_command_is_rejected_within_one_period_and_a_nan_stream_lands(
    levitated: Rig,
) -> None:
    before = levitated.last.currents_a.copy()
    bad = np.full(8, math.nan)
    result = levitated.run(1e-3, command=bad)[0]
    assert np.allclose(result.currents_a, before, rtol=0.0, atol=1e-12)
    assert levitated.driver.safety.rejected_commands == 1
    levitated.run(0.1, command=bad)
    assert levitated.driver.state == DriverState.LANDING
    _assert_lands(levitated)


@pytest.mark.parametrize('value', [5.0, -5.0, 1e9])
def test_an_over_limit_command_is_clamped_in_the_very_next_period(
    levitated: Rig, value: float
) -> None:
    levitated.run(0.02, command=np.full(8, value))  # within limits every period (run checks)
    amps = levitated.held_amps()
    assert levitated.driver.safety.clamped_commands == 20
    coils = levitated.stage.coils
    assert coils.resistance_ohm * float(amps @ amps) == pytest.approx(
        coils.total_power_limit_w, rel=0.02
    )


@pytest.mark.parametrize(
    ('kind', 'status'),
    [('stuck', SensorStatus.STALE), ('out_of_range', SensorStatus.OUT_OF_RANGE)],
)
@pytest.mark.parametrize('sensor', [0, 4])
def test_a_bad_sensor_disarms_and_lands_the_platen(
    stage: Stage, calibration: Calibration, kind: str, status: SensorStatus, sensor: int
) -> None:
    rig = Rig(
        stage, calibration, faults=({'kind': kind, 'sensor': sensor, 'start_s': LEVITATE_S},)
    )
    results = rig.run(LEVITATE_S + 0.1)
    flagged = [r for r in results if r.status[sensor] == status]
    assert flagged, f'{kind} never flagged'
    assert flagged[0].state == DriverState.LANDING
    delay = flagged[0].tick.time_s - LEVITATE_S
    assert delay <= (26 if kind == 'stuck' else 1) * 1e-3 + 1e-9
    _assert_lands(rig)
    assert rig.driver.state == DriverState.FAULT
    assert stage.sensors[sensor].name in rig.driver.safety.fault_reason


@pytest.mark.parametrize('repeat', [False, True])
def test_a_backend_raising_mid_run_zeroes_outputs_in_one_period_and_the_platen_lands(
    stage: Stage, calibration: Calibration, repeat: bool
) -> None:
    rig = Rig(
        stage, calibration, faults=({'kind': 'raise', 'start_s': LEVITATE_S, 'repeat': repeat},)
    )
    results = rig.run(LEVITATE_S + 0.05)
    failed = [k for k, r in enumerate(results) if r.error]
    assert failed
    assert not np.any(results[failed[0]].currents_a)
    assert not np.any(np.abs(rig.held_amps()) > 1e-3)
    assert all(r.state == DriverState.FAULT for r in results[failed[0] :])
    assert 'injected fault' in rig.driver.last_error
    _assert_lands(rig)


def test_sensor_readings_come_back_in_metres_through_the_calibration(
    stage: Stage, calibration: Calibration
) -> None:
    from positioner_description import sensor_readings

    rig = Rig(stage, calibration)
    truth = sensor_readings(stage, rig.backend.true_state()[1])
    assert np.abs(rig.last.distance_m - truth).max() < 12e-6  # noise 2 um rms + 16-bit ADC


def test_command_statistics_report_gaps_lag_and_transport_per_window(
    stage: Stage, calibration: Calibration
) -> None:
    rig = Rig(stage, calibration)
    command = rig.pd.command(rig.last.distance_m)
    index = int(rig.last.tick.index)
    assert rig.driver.submit_command(command, index, transport_s=0.4e-3)
    for _ in range(3):  # three periods without a command: the next one answers a stale sample
        rig.last = rig.driver.cycle()
    assert rig.driver.submit_command(command, index + 1, transport_s=2.5e-3)
    window = rig.driver.take_command_window()
    assert window.count == 2
    assert window.lag_max_periods == int(rig.last.tick.index) - (index + 1) == 2
    assert window.transport_max_s == 2.5e-3
    assert window.gap_max_s > 0.0
    fresh = rig.driver.take_command_window()  # a new window starts empty
    assert (fresh.count, fresh.lag_max_periods, fresh.gap_max_s) == (0, 0, 0.0)


@pytest.mark.parametrize(
    ('sim_fields', 'delay_periods'),
    [
        ({}, 0.0),
        ({'plant_profile': 'lab', 'seed': 2}, 0.0),
        ({'plant_profile': 'lab', 'actuation_delay_s': 1.5e-3}, 1.5),
        ({'plant_profile': 'ideal'}, 0.0),
    ],
)
def test_the_daq_plant_adds_no_actuation_delay_unless_the_sim_config_sets_one(
    stage: Stage, calibration: Calibration, sim_fields: dict[str, object], delay_periods: float
) -> None:
    from positioner_sim import SimConfig
    from positioner_sim.config import PROFILES

    options: dict[str, object] = {'realtime': False}
    if sim_fields:
        options['sim_config'] = SimConfig(rate_hz=RATE_HZ, **sim_fields)  # type: ignore[arg-type]
    backend = create_backend('sim', DaqConfig(stage, calibration, RATE_HZ, options))
    assert isinstance(backend, SimDaqBackend)
    backend.open()
    assert backend.simulator is not None
    config = backend.simulator.config
    lab = config.lab
    assert lab.actuation_delay_periods == delay_periods
    profile = PROFILES[config.plant_profile]  # the profile's other effects stay
    assert lab.floor_velocity_rms_m_s == profile.floor_velocity_rms_m_s
    assert lab.current_noise_rms_a == profile.current_noise_rms_a
    backend.close()
