"""Equilibrium currents (eq. 12), hovering at the operating point, resting, landing, take-off."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import Stage, coil_power
from positioner_sim import SimConfig, Simulator, equilibrium_currents
from positioner_sim.errors import SimError

FloatArray = npt.NDArray[np.float64]


def test_hover_currents_are_55_milliamps_per_vertical_coil_and_47_7_milliwatts(
    stage: Stage, hover_currents: FloatArray
) -> None:
    np.testing.assert_allclose(hover_currents[4:], 0.055, rtol=1e-12)
    np.testing.assert_allclose(hover_currents[:4], 0.0, atol=1e-15)
    assert coil_power(stage, hover_currents) == pytest.approx(4 * 0.055**2 * 3.94, rel=1e-12)
    assert coil_power(stage, hover_currents) == pytest.approx(0.0477, abs=5e-5)


def test_platen_holds_two_millimetres_with_equilibrium_currents(
    stage: Stage, hover_currents: FloatArray, hovering: Callable[..., Simulator]
) -> None:
    sim = hovering()
    result = sim.run(np.tile(hover_currents, (1000, 1)))
    deviation = result.true_pose - stage.operating_pose
    assert np.max(np.abs(deviation[:, 2])) < 1e-7  # < 0.1 um in 1 s
    assert np.max(np.abs(deviation)) < 1e-7
    assert result.time_s[-1] == pytest.approx(1.0)


def test_equilibrium_currents_hold_a_tilted_offset_pose(stage: Stage) -> None:
    pose = np.array([0.5e-3, -0.3e-3, 2.5e-3, 1e-3, -1e-3, 2e-3])
    currents = equilibrium_currents(stage, pose)
    config = SimConfig(  # the exact physics of the noise-free plant
        initial_pose=pose, initial_currents=currents, noise_rms_m=0.0, plant_profile='ideal'
    )
    sim = Simulator(stage, config)
    result = sim.run(np.tile(currents, (100, 1)))
    # tilt is open-loop unstable: only a true equilibrium stays put for 0.1 s
    assert np.max(np.abs(result.true_pose - pose)) < 1e-9


def test_equilibrium_on_the_stops_is_refused(stage: Stage) -> None:
    with pytest.raises(SimError, match='end stops'):
        equilibrium_currents(stage, np.zeros(6))


def test_unpowered_platen_resting_on_its_stops_stays_at_rest(stage: Stage) -> None:
    sim = Simulator(stage, SimConfig(seed=3, plant_profile='ideal'))  # exact noise-free physics
    result = sim.run(np.zeros((2000, 8)))
    net_load = (1.0 - stage.buoyancy.offload_fraction) * stage.weight_n - (
        stage.hydrostatic_stiffness_n_m * float(stage.operating_pose[2])
    )
    sag = net_load / (4 * sim.config.stop_stiffness_n_m)
    assert result.true_pose[-1, 2] == pytest.approx(-sag, rel=1e-3)
    assert np.max(np.abs(result.true_pose[:, 2])) <= sag * 1.01  # settles without a bounce
    assert np.max(np.abs(np.delete(result.true_pose, 2, axis=1))) < 1e-15
    assert np.max(np.abs(result.true_velocity[-500:])) < 1e-9


def test_platen_lands_on_its_stops_when_the_currents_stop(
    hovering: Callable[..., Simulator],
) -> None:
    sim = hovering()
    result = sim.run(np.zeros((1500, 8)))
    z = result.true_pose[:, 2]
    assert z[-1] == pytest.approx(-1.27e-6, abs=0.05e-6)  # resting, sagging into the stops
    assert np.min(z) > -50e-6  # the stops hold: ~30 um deep at the 31 mm/s impact
    assert np.max(np.abs(result.true_velocity[-100:])) < 1e-6


def test_platen_takes_off_and_rises_with_more_than_hover_current(
    stage: Stage, hover_currents: FloatArray
) -> None:
    sim = Simulator(stage, SimConfig(noise_rms_m=0.0, plant_profile='ideal'))  # exact physics
    result = sim.run(np.tile(1.6 * hover_currents, (2000, 1)))
    z = result.true_pose[:, 2]
    assert np.max(z) > 3e-3
    assert np.min(z[300:]) > 1e-3  # off the stops for good (z is stable: it settles)
    assert abs(z[-1] - z[-2]) < 1e-6


def test_default_sub_steps_match_a_fine_reference_through_landing_and_take_off(
    stage: Stage, hover_currents: FloatArray
) -> None:
    cmds = np.zeros((3000, 8))
    cmds[1500:] = 1.6 * hover_currents

    def trajectory(substeps: int, contact_substeps: int) -> FloatArray:
        config = SimConfig(
            initial_pose=stage.operating_pose,
            initial_currents=hover_currents,
            noise_rms_m=0.0,
            substeps=substeps,
            contact_substeps=contact_substeps,
            plant_profile='ideal',  # the exact physics of the noise-free plant
        )
        return Simulator(stage, config).run(cmds).true_pose

    default, reference = SimConfig(), trajectory(128, 128)
    error = np.abs(trajectory(default.substeps, default.contact_substeps) - reference)
    assert np.max(error[:, 2]) < 0.5e-6
    coarse = np.abs(trajectory(default.substeps, default.substeps) - reference)
    assert np.max(coarse[:, 2]) > 1e-6  # without contact refinement the impact is off
