"""ASMC robustness to plant mismatch: closed loop at 1 kHz, simulator + pose estimator.

Mass +30 %, damping x2, k_u -20 %, each and all together, on the Z ramp (0 -> 2 mm; X, Y
steady-state max error, Z steady-state RMS, hover power) and the Y sine (1 mm amplitude at
0.25 Hz; y RMS error). Requirement: every error within 2x of the ASMC's nominal error.

The combined case is the hardest for the coils: the 30 % heavier platen's extra weight falls
on coils 20 % weaker, 2.33 W / 0.8^2 = 3.6 W of hover power, which the stage's 4 W total
power limit and 0.5 A per-coil limit still admit (a separate test checks that).
"""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.control import SetpointSample, make_controller
from positioner_control.estimation import PoseEstimator
from positioner_description import Stage, coil_power, load_stage
from positioner_sim import Mismatch, SimConfig, Simulator, equilibrium_currents

RAMP_S = 1.0
RAMP_RUN_S = 3.0
SINE_RUN_S = 3.0
FLOOR_M = 0.5e-6
"""Errors below this are at the sensor-noise floor; 2x is taken of max(nominal, floor)."""

CASES = {
    'mass_plus_30': Mismatch(mass_scale=1.3),
    'damping_x2': Mismatch(damping_scale=2.0),
    'k_u_minus_20': Mismatch(k_u_scale=0.8),
    'all_together': Mismatch(mass_scale=1.3, damping_scale=2.0, k_u_scale=0.8),
}


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def _setpoint(stage: Stage, trajectory: str, t: float) -> SetpointSample:
    pose, velocity, accel = np.zeros(6), np.zeros(6), np.zeros(6)
    if trajectory == 'ramp':
        z_final = float(stage.operating_pose[2])
        pose[2] = z_final * min(t / RAMP_S, 1.0)
        velocity[2] = z_final / RAMP_S if t < RAMP_S else 0.0
        return SetpointSample(pose, velocity, accel)
    omega = 2.0 * np.pi * 0.25
    pose[:] = stage.operating_pose
    pose[1] = 1e-3 * np.sin(omega * t)
    velocity[1] = 1e-3 * omega * np.cos(omega * t)
    accel[1] = -1e-3 * omega**2 * np.sin(omega * t)
    return SetpointSample(pose, velocity, accel)


def _metrics(stage: Stage, trajectory: str, mismatch: Mismatch) -> dict[str, float]:
    """Run the ASMC loop; return the errors [m] and the hover power [W] of the trajectory."""
    start = np.zeros(6) if trajectory == 'ramp' else np.array(stage.operating_pose)
    # ideal: the test is about plant-parameter mismatch, the noise-free plant isolates it
    config = SimConfig(initial_pose=tuple(start), mismatch=mismatch, plant_profile='ideal')
    sim = Simulator(stage, config)
    estimator = PoseEstimator(stage)
    controller = make_controller('asmc', stage)
    steps = int((RAMP_RUN_S if trajectory == 'ramp' else SINE_RUN_S) * 1000)
    errors, power = np.empty((steps, 6)), np.empty(steps)
    sample = sim.sample()
    for k in range(steps):
        estimate = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(
            estimate.pose,
            estimate.velocity,
            _setpoint(stage, trajectory, sample.time_s),
            estimate.valid,
        )
        sample = sim.step(out.currents)
        errors[k] = sim.true_pose - _setpoint(stage, trajectory, sample.time_s).pose
        power[k] = out.coil_power_w
    if trajectory == 'ramp':
        settled = errors[-1000:]
        return {
            'xy_max': float(np.max(np.abs(settled[:, :2]))),
            'z_rms': float(np.sqrt(np.mean(settled[:, 2] ** 2))),
            'power_w': float(np.mean(power[-1000:])),
        }
    return {'y_rms': float(np.sqrt(np.mean(errors[1000:, 1] ** 2)))}


@pytest.fixture(scope='module')
def nominal(stage: Stage) -> dict[str, dict[str, float]]:
    return {trajectory: _metrics(stage, trajectory, Mismatch()) for trajectory in ('ramp', 'sine')}


@pytest.mark.parametrize('case', list(CASES))
def test_asmc_z_ramp_errors_stay_within_twice_nominal_under_mismatch(
    stage: Stage, nominal: dict[str, dict[str, float]], case: str
) -> None:
    perturbed = _metrics(stage, 'ramp', CASES[case])
    for name in ('xy_max', 'z_rms'):
        assert perturbed[name] <= 2.0 * max(nominal['ramp'][name], FLOOR_M), name
    hover = coil_power(stage, equilibrium_currents(stage, mismatch=CASES[case]))
    assert perturbed['power_w'] == pytest.approx(hover, rel=0.05)


@pytest.mark.parametrize('case', list(CASES))
def test_asmc_y_sine_rms_error_stays_within_twice_nominal_under_mismatch(
    stage: Stage, nominal: dict[str, dict[str, float]], case: str
) -> None:
    perturbed = _metrics(stage, 'sine', CASES[case])
    assert perturbed['y_rms'] <= 2.0 * max(nominal['sine']['y_rms'], FLOOR_M)


def test_every_mismatch_case_can_hover_within_the_stage_limits(stage: Stage) -> None:
    for case, mismatch in CASES.items():
        currents = equilibrium_currents(stage, mismatch=mismatch)
        assert coil_power(stage, currents) < stage.coils.total_power_limit_w, case
        assert np.abs(currents).max() < stage.coils.current_limit_a, case
