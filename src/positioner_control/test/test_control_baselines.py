"""The baselines 'pid_aw' and 'lqg': LQR / Kalman design, anti-windup, closed-loop hold."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.control import SetpointSample, make_controller, nominal_model
from positioner_control.control.lqg import (
    lqg_design,
    lqr_gain,
    steady_state_kalman_gain,
    zero_order_hold,
)
from positioner_control.control.pid import PidLaw, model_stiffness, pole_placement_gains
from positioner_control.estimation import PoseEstimator
from positioner_description import load_stage
from positioner_sim import SimConfig, Simulator, WrenchDisturbance

DT_S = 1e-3


@pytest.fixture(scope='module')
def stage():  # type: ignore[no-untyped-def]
    return load_stage()


@pytest.mark.parametrize('delay_samples', [0, 1, 2])
@pytest.mark.parametrize('bandwidth', [5.0, 30.0, 150.0])
def test_lqr_gain_puts_every_closed_loop_eigenvalue_of_the_nominal_model_inside_the_unit_circle(
    stage, delay_samples: int, bandwidth: float
) -> None:
    model = nominal_model(stage)
    design = lqg_design(
        model,
        DT_S,
        np.full(6, bandwidth),
        np.full(6, 2 * bandwidth),
        np.full(6, 1e-6),
        delay_samples,
    )
    keep = design.closed_loop_matrix.shape[0]
    open_loop = np.abs(np.linalg.eigvals(design.phi[:keep, :keep])).max()
    assert open_loop >= 1.0 - 1e-9  # the free translations: not stable without feedback
    assert np.abs(np.linalg.eigvals(design.closed_loop_matrix)).max() < 1.0 - 1e-4


@pytest.mark.parametrize(('q', 'r'), [(1e-4, 1.0), (1.0, 1.0), (3.0, 0.2)])
def test_steady_state_kalman_gain_of_a_random_walk_is_the_closed_form_one(
    q: float, r: float
) -> None:
    gain, prior = steady_state_kalman_gain(np.eye(1), np.eye(1), np.array([[q]]), np.array([[r]]))
    expected_prior = (q + np.sqrt(q * q + 4 * q * r)) / 2
    assert prior[0, 0] == pytest.approx(expected_prior, rel=1e-9)
    assert gain[0, 0] == pytest.approx(expected_prior / (expected_prior + r), rel=1e-9)


def _butterworth(order: int, omega: float) -> np.ndarray:
    k = np.arange(order)
    return omega * np.exp(1j * np.pi * (2 * k + order + 1) / (2 * order))


@pytest.mark.parametrize('omega', [10.0, 40.0])
def test_design_rules_give_butterworth_poles_on_the_pure_integrator_chains(omega: float) -> None:
    # LQR: double integrator, cost omega^4 e^2 + w^2 -> 2nd-order Butterworth at omega
    f = np.array([[0.0, 1.0], [0.0, 0.0]])
    phi, gamma = zero_order_hold(f, np.array([[0.0], [1.0]]), DT_S)
    q = np.diag([DT_S * omega**4, 0.0])
    gain = lqr_gain(phi, gamma, q, np.array([[DT_S]]))
    poles = np.log(np.linalg.eigvals(phi - gamma @ gain)) / DT_S
    assert np.sort_complex(poles) == pytest.approx(
        np.sort_complex(_butterworth(2, omega)), rel=0.02
    )
    # Kalman: triple integrator from the disturbance to the pose -> 3rd-order Butterworth
    f3 = np.diag([1.0, 1.0], 1)
    phi3, _ = zero_order_hold(f3, np.zeros((3, 1)), DT_S)
    c = np.array([[1.0, 0.0, 0.0]])
    noise = np.diag([0.0, 0.0, omega**6 * DT_S**2])
    kalman, _ = steady_state_kalman_gain(phi3, c, noise, np.eye(1))
    poles3 = np.log(np.linalg.eigvals(phi3 - phi3 @ kalman @ c)) / DT_S
    assert np.sort_complex(poles3) == pytest.approx(
        np.sort_complex(_butterworth(3, omega)), rel=0.03
    )


def _setpoint_step(stage, bandwidth: float, step_m: float, limit: float, anti_windup: bool):  # type: ignore[no-untyped-def]
    """A setpoint step on every translation of the per-axis nominal plant (Euler, 1 kHz) whose
    commanded acceleration saturates at ``limit`` [m/s^2] (inf: linear); returns
    (overshoot / step, max |integral| [m/s^2])."""
    model = nominal_model(stage)
    gains = pole_placement_gains(model, np.full(6, bandwidth))
    if not anti_windup:
        gains = type(gains)(gains.kp, gains.ki, gains.kd, np.full(6, 1e12))
    law = PidLaw(model, gains, DT_S)
    a = np.diag(model.normalised()[0])
    k = np.diag(model_stiffness(model))
    limits = np.array([limit, limit, limit, np.inf, np.inf, np.inf])
    x0 = model.operating_pose
    target = x0 + np.array([step_m, step_m, step_m, 0.0, 0.0, 0.0])
    pose, velocity = x0.copy(), np.zeros(6)
    overshoot, integral = 0.0, 0.0
    for _ in range(4000):
        demand = law.demand(pose, velocity, target, np.zeros(6), np.zeros(6))
        applied = np.clip(demand, -limits, limits)
        law.update(applied)
        velocity = velocity + DT_S * (a * velocity + k * (pose - x0) + applied)
        pose = pose + DT_S * velocity
        overshoot = max(overshoot, float(np.max(pose[:3] - target[:3])) / step_m)
        integral = max(integral, float(np.max(np.abs(law.integral[:3]))))
    assert np.abs(pose[:3] - target[:3]).max() < 1e-3 * step_m  # settled
    return overshoot, integral


@pytest.mark.parametrize(('bandwidth', 'step_m'), [(10.0, 300e-6), (20.0, 100e-6), (20.0, 300e-6)])
def test_anti_windup_stops_the_integrator_at_saturation_and_recovers_without_extra_overshoot(
    stage, bandwidth: float, step_m: float
) -> None:
    linear = _setpoint_step(stage, bandwidth, step_m, np.inf, anti_windup=True)
    saturated = _setpoint_step(stage, bandwidth, step_m, 0.02, anti_windup=True)
    wound_up = _setpoint_step(stage, bandwidth, step_m, 0.02, anti_windup=False)
    # the integrator grows no further than in the unsaturated loop ...
    assert saturated[1] <= linear[1]
    # ... and the saturated step overshoots no more than the linear one (its PI zero: ~25 %)
    assert saturated[0] <= linear[0] + 0.02
    # without back-calculation the same law winds up and overshoots far more
    assert wound_up[1] > linear[1]
    assert wound_up[0] > saturated[0] + 0.15


def _hold(stage, kind: str, delay_samples: int):  # type: ignore[no-untyped-def]
    """1.5 s holding the operating pose, a 20 mN y force step at 1 s; truth errors [m]."""
    config = make_controller('asmc', stage).config.replaced(lqg_delay_samples=delay_samples)
    controller = make_controller(kind, stage, config)
    step = WrenchDisturbance('step', (0.0, 0.02, 0.0, 0.0, 0.0, 0.0), start_s=1.0)
    sim = Simulator(
        stage, SimConfig(seed=3, initial_pose=tuple(stage.operating_pose), disturbances=(step,))
    )
    estimator = PoseEstimator(stage)
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    sample = sim.sample()
    errors = np.empty((2000, 6))
    for k in range(2000):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, setpoint, est.valid)
        sample = sim.step(out.currents)
        errors[k] = sim.true_pose - setpoint.pose
    return errors


@pytest.mark.parametrize(('kind', 'delay_samples'), [('lqg', 0), ('lqg', 1), ('pid_aw', 0)])
def test_baselines_hold_the_operating_pose_and_reject_a_force_step(
    stage, kind: str, delay_samples: int
) -> None:
    errors = _hold(stage, kind, delay_samples)
    hold = errors[200:1000, :3]
    assert np.sqrt(np.mean(hold**2)) < 2e-6
    assert np.abs(errors[1000:, 1]).max() < 100e-6
    assert abs(float(np.mean(errors[1700:, 1]))) < 3e-6  # the integral action removes it


@pytest.mark.parametrize('kind', ['lqg', 'pid_aw'])
def test_baselines_output_the_bias_currents_until_the_commands_are_applied(
    stage, kind: str
) -> None:
    controller = make_controller(kind, stage)
    pose = np.array(stage.operating_pose) + 50e-6
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    bias = controller.model.bias_currents
    held = controller.step(pose, np.zeros(6), setpoint, applied=False)
    invalid = controller.step(np.full(6, np.nan), np.zeros(6), setpoint)
    active = controller.step(pose, np.zeros(6), setpoint)
    assert held.currents == pytest.approx(bias, abs=1e-15)
    assert invalid.currents == pytest.approx(bias, abs=1e-15)
    assert np.abs(active.currents - bias).max() > 1e-4
    assert active.tracking_error == pytest.approx(pose - controller.shaper.pose, abs=1e-15)


@pytest.mark.parametrize('dt_s', [1e-5, 1e-3, 0.1])
@pytest.mark.parametrize(
    'changes',
    [
        {'pid_bandwidth': 1e-3},
        {'pid_bandwidth': 1e4},
        {'lqg_bandwidth': 1.0, 'lqg_observer_bandwidth': 1.0, 'lqg_delay_samples': 3},
        {'lqg_bandwidth': 1e4, 'lqg_observer_bandwidth': 1.0},
        {'lqg_bandwidth': 1.0, 'lqg_observer_bandwidth': 1e4},
        {'lqg_bandwidth': 1e4, 'lqg_observer_bandwidth': 1e4, 'lqg_delay_samples': 3},
    ],
)
def test_every_baseline_gain_at_the_ends_of_its_parameter_range_builds_a_controller(
    stage, dt_s: float, changes: dict[str, float]
) -> None:
    # a live gain change the node accepts must never fail in configure()
    from positioner_control.parameters import CONTROLLER_PARAMETERS

    ranges = {spec.name: spec for spec in CONTROLLER_PARAMETERS}
    for name, value in changes.items():
        spec = ranges[name]
        assert spec.low is not None and spec.high is not None
        assert spec.low <= value <= spec.high
    config = make_controller('asmc', stage).config.replaced(**changes)
    kind = 'pid_aw' if 'pid_bandwidth' in changes else 'lqg'
    controller = make_controller(kind, stage, config, dt_s)
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    out = controller.step(np.array(stage.operating_pose), np.zeros(6), setpoint)
    assert np.all(np.isfinite(out.currents))


@pytest.mark.parametrize('name', ['lqg_bandwidth', 'lqg_observer_bandwidth'])
def test_an_lqg_bandwidth_below_its_minimum_is_refused(stage, name: str) -> None:
    from positioner_control.errors import ConfigError

    with pytest.raises(ConfigError, match=name):
        make_controller('asmc', stage).config.replaced(**{name: 0.5})
