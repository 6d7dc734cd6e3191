"""Closed loop at 1 kHz with the plant simulator and the pose estimator, default noise.

Paper sec. 5: Z ramp 0 -> 2 mm (X, Y steady-state error +-8 um in the paper), Y sine at
0.25 Hz (RMS 6.1 um in the paper), hover power 47.7 mW. Y sine amplitude is 1 mm (2 mm peak
to peak): the travel is +-1.5 mm in Y, so the paper's "amplitude 2 mm" cannot be amplitude.
"""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.control import SetpointSample, make_controller
from positioner_control.estimation import PoseEstimator
from positioner_description import Stage, load_stage
from positioner_sim.config import Mismatch, SimConfig
from positioner_sim.simulator import Simulator

RAMP_S = 1.0


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def _z_ramp(stage: Stage, t: float) -> SetpointSample:
    pose, velocity = np.zeros(6), np.zeros(6)
    z_final = float(stage.operating_pose[2])
    pose[2] = z_final * min(t / RAMP_S, 1.0)
    velocity[2] = z_final / RAMP_S if t < RAMP_S else 0.0
    return SetpointSample(pose, velocity, np.zeros(6))


def _y_sine(
    stage: Stage, t: float, amplitude: float = 1e-3, freq_hz: float = 0.25
) -> SetpointSample:
    omega = 2.0 * np.pi * freq_hz
    pose, velocity, accel = np.array(stage.operating_pose), np.zeros(6), np.zeros(6)
    pose[1] = amplitude * np.sin(omega * t)
    velocity[1] = amplitude * omega * np.cos(omega * t)
    accel[1] = -amplitude * omega**2 * np.sin(omega * t)
    return SetpointSample(pose, velocity, accel)


def _closed_loop(
    stage: Stage,
    kind: str,
    trajectory: str,
    seconds: float,
    mismatch: Mismatch | None = None,
    answer_every: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Plant at 1 kHz; estimator and controller see every ``answer_every``-th sample only
    (the others are lost, the last currents stay applied), as in a loaded realtime graph."""
    setpoint_at = _z_ramp if trajectory == 'ramp' else _y_sine
    start = np.zeros(6) if trajectory == 'ramp' else np.array(stage.operating_pose)
    sim = Simulator(stage, SimConfig(initial_pose=tuple(start), mismatch=mismatch or Mismatch()))
    estimator = PoseEstimator(stage)
    controller = make_controller(kind, stage)
    steps = int(seconds * 1000)
    errors, power = np.empty((steps, 6)), np.empty(steps)
    sample = sim.sample()
    for k in range(steps):
        if k % answer_every == 0:
            estimate = estimator.update(sample.distance, sample.status, sample.time_s)
            out = controller.step(
                estimate.pose, estimate.velocity, setpoint_at(stage, sample.time_s), estimate.valid
            )
        sample = sim.step(out.currents)
        errors[k] = sim.true_pose - setpoint_at(stage, sample.time_s).pose
        power[k] = out.coil_power_w
    return errors, power


def test_z_ramp_to_two_millimetres_holds_x_and_y_within_four_micrometres(stage: Stage) -> None:
    errors, power = _closed_loop(stage, 'asmc', 'ramp', 3.5)
    settled = errors[-1000:]
    assert np.max(np.abs(settled[:, :2])) <= 4e-6
    assert np.sqrt(np.mean(settled[:, 2] ** 2)) <= 4e-6
    assert np.mean(power[-1000:]) == pytest.approx(47.7e-3, rel=0.03)


def test_z_ramp_holds_x_and_y_within_four_micrometres_when_every_second_sample_is_lost(
    stage: Stage,
) -> None:
    """The 1 kHz realtime driver stage loses samples in the estimator -> controller chain
    (docs/driver.md). With the one-period Kalman gain after a two-period prediction the platen
    was lost (x, y diverge after ~1.5 s); with the gain for the elapsed periods it holds."""
    errors, _ = _closed_loop(stage, 'asmc', 'ramp', 3.5, answer_every=2)
    settled = errors[-1000:]
    assert np.max(np.abs(settled[:, :2])) <= 4e-6
    assert np.sqrt(np.mean(settled[:, 2] ** 2)) <= 4e-6


def test_y_sine_at_a_quarter_hertz_tracks_within_three_micrometres_rms(stage: Stage) -> None:
    errors, _ = _closed_loop(stage, 'asmc', 'sine', 4.0)
    assert np.sqrt(np.mean(errors[1000:, 1] ** 2)) <= 3e-6


@pytest.mark.parametrize(
    'mismatch',
    [
        Mismatch(damping_scale=2.0),
        Mismatch(k_u_scale=0.8),
        Mismatch(damping_scale=2.0, k_u_scale=0.8),
    ],
    ids=['damping_x2', 'k_u_minus_20', 'both'],
)
def test_asmc_stays_within_twice_its_nominal_errors_under_mismatch(
    stage: Stage, mismatch: Mismatch
) -> None:
    nominal, _ = _closed_loop(stage, 'asmc', 'sine', 3.0)
    perturbed, _ = _closed_loop(stage, 'asmc', 'sine', 3.0, mismatch)
    rms_nominal = np.sqrt(np.mean(nominal[1000:, :3] ** 2, axis=0))
    rms_perturbed = np.sqrt(np.mean(perturbed[1000:, :3] ** 2, axis=0))
    assert np.all(rms_perturbed <= 2.0 * np.maximum(rms_nominal, 0.5e-6))
