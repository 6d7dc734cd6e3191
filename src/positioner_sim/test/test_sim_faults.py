"""Every fault and disturbance has its effect (and only while it is switched on)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import SensorStatus, Stage
from positioner_sim import (
    CoilFault,
    ConfigError,
    Mismatch,
    SensorFault,
    SimConfig,
    Simulator,
    WrenchDisturbance,
    equilibrium_currents,
    linearize,
)

FloatArray = npt.NDArray[np.float64]
Hover = Callable[..., Simulator]


def _hold(sim: Simulator, currents: FloatArray, steps: int) -> FloatArray:
    return sim.run(np.tile(currents, (steps, 1))).true_pose - sim.stage.operating_pose


def test_constant_vertical_force_shifts_the_hover_height_by_force_over_stiffness(
    stage: Stage, hover_currents: FloatArray, hovering: Hover
) -> None:
    push = WrenchDisturbance('constant', (0, 0, 2e-3, 0, 0, 0))
    z = _hold(hovering(disturbances=(push,)), hover_currents, 4000)[:, 2]
    stiffness = -linearize(stage).stiffness[2, 2]
    assert z[-1] == pytest.approx(2e-3 / stiffness, rel=2e-3)


def test_step_disturbance_acts_only_from_its_start(
    hover_currents: FloatArray, hovering: Hover
) -> None:
    step = WrenchDisturbance('step', (0, 0, 0, 0, 0, 1e-4), start_s=0.3)
    theta = _hold(hovering(disturbances=(step,)), hover_currents, 600)[:, 5]
    assert np.max(np.abs(theta[:299])) < 1e-30
    assert theta[-1] > 1e-4


def test_sine_torque_drives_yaw_rate_with_the_damped_inertia_gain(
    stage: Stage, hover_currents: FloatArray, hovering: Hover
) -> None:
    freq, torque = 2.0, 1e-4
    sine = WrenchDisturbance('sine', (0, 0, 0, 0, 0, torque), frequency_hz=freq)
    sim = hovering(disturbances=(sine,))
    rate = sim.run(np.tile(hover_currents, (3000, 1))).true_velocity[1000:, 5]
    damping = -linearize(stage).damping[5, 5]
    omega = 2 * math.pi * freq
    gain = torque / math.hypot(damping, stage.inertia_kg_m2[2] * omega)
    assert 0.5 * (rate.max() - rate.min()) == pytest.approx(gain, rel=5e-3)


def test_open_coil_carries_no_current_and_the_platen_tips_toward_it(
    hover_currents: FloatArray, hovering: Hover
) -> None:
    sim = hovering(coil_faults=(CoilFault(coil=4, start_s=0.1),))  # z1 at +x
    result = sim.run(np.tile(hover_currents, (200, 1)))
    assert np.all(result.applied_currents[100:, 4] == 0.0)
    assert np.all(result.applied_currents[:99, 4] == pytest.approx(0.055))
    assert np.all(result.true_pose[:100, 4] == 0.0)
    assert result.true_pose[-1, 4] > 1e-4  # +phi lowers the +x side


def test_shorted_coil_carries_its_current_but_the_platen_moves_as_with_an_open_one(
    hover_currents: FloatArray, hovering: Hover
) -> None:
    opened = hovering(coil_faults=(CoilFault(coil=4, start_s=0.1),))
    shorted = hovering(coil_faults=(CoilFault(coil=4, start_s=0.1, kind='short'),))
    commands = np.tile(hover_currents, (200, 1))
    open_run, short_run = opened.run(commands), shorted.run(commands)
    assert np.all(short_run.applied_currents[:, 4] == pytest.approx(0.055))
    assert short_run.true_pose[-1, 4] > 1e-4
    np.testing.assert_allclose(short_run.true_pose, open_run.true_pose, atol=1e-12)


def test_coil_fault_of_an_unknown_kind_is_refused_with_the_kinds() -> None:
    with pytest.raises(ConfigError, match='open, short'):
        CoilFault(coil=0, kind='melted')


@pytest.mark.parametrize(
    ('mismatch', 'vertical_a'),
    [
        (Mismatch(mass_scale=1.1), 0.055 * 3.0),  # 5 % + 10 % of the weight unbuoyed
        (Mismatch(k_u_scale=1.25), 0.055 / 1.25),
    ],
)
def test_mismatch_changes_the_plant_equilibrium(
    stage: Stage,
    hover_currents: FloatArray,
    hovering: Hover,
    mismatch: Mismatch,
    vertical_a: float,
) -> None:
    np.testing.assert_allclose(
        equilibrium_currents(stage, mismatch=mismatch)[4:], vertical_a, rtol=1e-9
    )
    z = _hold(hovering(mismatch=mismatch), hover_currents, 300)[:, 2]
    assert abs(z[-1]) > 1e-5  # the nominal currents no longer hold 2 mm


def test_damping_mismatch_slows_the_yaw_drift(hover_currents: FloatArray, hovering: Hover) -> None:
    torque = WrenchDisturbance('constant', (0, 0, 0, 0, 0, 1e-4))
    nominal = _hold(hovering(disturbances=(torque,)), hover_currents, 1000)[-1, 5]
    doubled = _hold(
        hovering(disturbances=(torque,), mismatch=Mismatch(damping_scale=2.0)),
        hover_currents,
        1000,
    )[-1, 5]
    assert doubled == pytest.approx(nominal / 2.0, rel=0.05)


def _run_sensors(
    stage: Stage, fault: SensorFault, steps: int = 1000
) -> tuple[FloatArray, npt.NDArray[np.uint8], FloatArray]:
    clean = Simulator(stage, SimConfig(seed=7)).run(np.zeros((steps, 8)))
    faulty = Simulator(stage, SimConfig(seed=7, sensor_faults=(fault,))).run(np.zeros((steps, 8)))
    assert not np.any(np.isnan(faulty.distance) & (faulty.status != SensorStatus.DROPOUT))
    return faulty.distance, faulty.status, clean.distance


def test_dropout_gives_nan_with_status_dropout_inside_its_window(stage: Stage) -> None:
    fault = SensorFault('dropout', sensor=2, start_s=0.2, end_s=0.5)
    distance, status, clean = _run_sensors(stage, fault)
    window = slice(199, 499)  # samples 200..499 (t = 0.2 .. 0.499 s)
    assert np.all(np.isnan(distance[window, 2]))
    assert np.all(status[window, 2] == SensorStatus.DROPOUT)
    outside = np.ones(1000, dtype=bool)
    outside[window] = False
    np.testing.assert_array_equal(distance[outside], clean[outside])
    assert np.all(status[outside] == SensorStatus.OK)


def test_random_dropouts_hit_about_their_probability(stage: Stage) -> None:
    fault = SensorFault('dropout', sensor=0, probability=0.3)
    _, status, _ = _run_sensors(stage, fault, steps=5000)
    assert np.mean(status[:, 0] == SensorStatus.DROPOUT) == pytest.approx(0.3, abs=0.03)
    assert np.all(status[:, 1:] == SensorStatus.OK)


def test_stuck_sensor_freezes_with_status_ok(stage: Stage, hover_currents: FloatArray) -> None:
    fault = SensorFault('stuck', sensor=0, start_s=0.1)
    cmds = np.tile(1.6 * hover_currents, (500, 1))
    result = Simulator(stage, SimConfig(seed=1, sensor_faults=(fault,))).run(cmds)
    stuck = result.distance[99:, 0]
    assert np.all(stuck == stuck[0]) and np.all(result.status[:, 0] == SensorStatus.OK)
    assert np.ptp(result.true_pose[99:, 2]) > 1e-4  # the platen moved meanwhile
    assert np.ptp(result.distance[99:, 1]) > 1e-4


def test_spikes_add_their_amplitude_at_about_their_rate(stage: Stage) -> None:
    fault = SensorFault('spikes', sensor=5, probability=0.1, amplitude_m=50e-6)
    distance, status, clean = _run_sensors(stage, fault, steps=5000)
    jumps = np.abs(distance[:, 5] - clean[:, 5])
    hits = jumps > 40e-6
    assert np.mean(hits) == pytest.approx(0.1, abs=0.02)
    np.testing.assert_allclose(jumps[hits], 50e-6, atol=1.01e-6)  # +- one quantum
    assert np.all(status == SensorStatus.OK)
