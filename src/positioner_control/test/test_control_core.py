"""Analytic tests of the controller core: eq. 9, 12, 17, 19, 20, 24 and the limits."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.control import (
    ControllerConfig,
    SetpointSample,
    clamp_setpoint,
    make_controller,
    nominal_model,
)
from positioner_control.errors import ConfigError
from positioner_control.reference import (
    allocate_currents,
    boundary_layer_saturation,
    limit_currents,
    sliding_surface,
    tracking_error,
)
from positioner_description import (
    Stage,
    allocation_matrix,
    coil_power,
    current_gains,
    force_kinematics_matrix,
    gain_gap_slopes,
    input_matrix,
    load_stage,
    net_gravity_wrench,
)


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def test_sliding_surface_is_error_rate_plus_lambda_times_error() -> None:
    error = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.3]) * 1e-6
    rate = np.array([4.0, 5.0, -6.0, 0.7, 0.8, -0.9]) * 1e-5
    lam = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    expected = [rate[i] + lam[i] * error[i] for i in range(6)]
    assert np.allclose(sliding_surface(error, rate, lam), expected, rtol=0, atol=1e-18)


def test_tracking_error_is_pose_minus_setpoint() -> None:
    assert np.array_equal(tracking_error(np.full(6, 3.0), np.full(6, 1.0)), np.full(6, 2.0))


@pytest.mark.parametrize(
    ('surface', 'expected'),
    [
        (0.5e-3, 0.5),
        (-0.25e-3, -0.25),
        (1e-3, 1.0),
        (5e-3, 1.0),
        (-7e-3, -1.0),
        (0.0, 0.0),
    ],
)
def test_boundary_layer_saturation_is_linear_inside_and_sign_outside(
    surface: float, expected: float
) -> None:
    result = boundary_layer_saturation(np.full(6, surface), np.full(6, 1e-3))
    assert np.allclose(result, expected)


def test_bias_currents_are_55_milliamps_in_each_vertical_coil(stage: Stage) -> None:
    model = nominal_model(stage)
    assert np.allclose(model.bias_currents[4:], 0.055, rtol=1e-9)
    assert np.allclose(model.bias_currents[:4], 0.0, atol=1e-15)
    assert coil_power(stage, model.bias_currents) == pytest.approx(47.674e-3, rel=1e-3)


def test_bias_currents_carry_the_weight_the_buoyancy_leaves(stage: Stage) -> None:
    model = nominal_model(stage)
    assert np.allclose(model.input_matrix @ model.bias_control, net_gravity_wrench(stage))
    assert model.gravity_wrench[2] == pytest.approx(0.05 * stage.weight_n)


def test_nominal_model_matches_the_description(stage: Stage) -> None:
    model = nominal_model(stage)
    count = len(stage.buoyancy.cylinder_positions_m)
    b = stage.damping.linear_per_cylinder_n_s_m
    assert np.allclose(np.diag(model.damping_matrix)[:3], -count * b)
    assert np.all(np.diag(model.damping_matrix)[3:] <= -stage.damping.rotational_n_m_s_rad)
    depth = stage.damping.couple_depth_m
    assert model.damping_matrix[3, 1] == pytest.approx(-count * b[1] * depth)  # not eq. 7's +
    assert model.damping_matrix[4, 0] == pytest.approx(count * b[0] * depth)
    assert np.allclose(model.damping_matrix, model.damping_matrix.T)
    assert np.allclose(model.input_matrix, input_matrix(stage))
    k_d = gain_gap_slopes(stage, np.full(8, stage.air_gap_m)) * model.bias_currents
    pose = stage.operating_pose
    assert np.allclose(model.gap_matrix, force_kinematics_matrix(stage, pose) @ np.diag(k_d))
    assert np.allclose(model.gap_jacobian[4:, 2], 1.0)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_allocation_is_eq_9_and_eq_6_gives_back_the_wrench(stage: Stage, seed: int) -> None:
    rng = np.random.default_rng(seed)
    control = rng.normal(0.0, 0.05, 6)
    currents = allocate_currents(control)
    assert np.allclose(currents, allocation_matrix() @ control)
    u = control
    assert currents[0] == pytest.approx(0.5 * u[0] + 0.25 * u[5])
    assert currents[4] == pytest.approx(0.25 * u[2] - 0.5 * u[4])
    assert currents[7] == pytest.approx(0.25 * u[2] + 0.5 * u[3])
    gains = current_gains(stage, np.full(8, stage.air_gap_m))
    wrench = force_kinematics_matrix(stage, stage.operating_pose) @ (gains * currents)
    assert np.allclose(wrench, input_matrix(stage) @ control)


@pytest.mark.parametrize('magnitude', [0.3, 1.0, 5.0])
def test_current_limits_preserve_the_control_direction(stage: Stage, magnitude: float) -> None:
    bias = nominal_model(stage).bias_currents
    control = allocate_currents(np.array([0.4, -0.2, 0.3, 0.01, -0.02, 0.03]) * magnitude)
    result = limit_currents(stage, bias, control)
    applied = result.currents - bias
    assert np.max(np.abs(result.currents)) <= stage.coils.current_limit_a + 1e-12
    assert coil_power(stage, result.currents) <= stage.coils.total_power_limit_w + 1e-9
    assert np.allclose(applied, result.scale * control)
    if result.saturated:
        assert result.scale < 1.0
    else:
        assert np.allclose(result.currents, bias + control)


def test_a_demand_beyond_the_current_limit_is_flagged_per_coil(stage: Stage) -> None:
    bias = nominal_model(stage).bias_currents
    control = np.zeros(8)
    control[0] = 2.0 * stage.coils.current_limit_a
    result = limit_currents(stage, bias, control)
    assert result.coil_saturated.tolist() == [True] + [False] * 7
    assert result.scale == pytest.approx(0.5)
    assert result.currents[0] == pytest.approx(stage.coils.current_limit_a)


def test_the_power_limit_scales_a_demand_within_every_current_limit(stage: Stage) -> None:
    bias = nominal_model(stage).bias_currents
    control = np.full(8, 0.9 * stage.coils.current_limit_a) - bias
    result = limit_currents(stage, bias, control)
    assert result.power_limited
    assert not np.any(result.coil_saturated)
    assert coil_power(stage, result.currents) == pytest.approx(stage.coils.total_power_limit_w)


def test_setpoint_outside_the_travel_is_clamped_and_reported(stage: Stage) -> None:
    pose = np.array(stage.operating_pose)
    pose[0] = 2.0 * stage.travel_upper[0]
    setpoint = SetpointSample(pose, np.full(6, 1e-3), np.full(6, 1e-2))
    clamped, was_clamped = clamp_setpoint(stage, setpoint)
    assert was_clamped
    assert clamped.pose[0] == stage.travel_upper[0]
    assert clamped.velocity[0] == 0.0 and clamped.velocity[1] == 1e-3
    same, flag = clamp_setpoint(stage, SetpointSample.at_rest(stage.operating_pose))
    assert not flag and np.array_equal(same.pose, stage.operating_pose)


@pytest.mark.parametrize('kind', ['asmc', 'smc', 'pid'])
def test_at_rest_on_the_operating_point_every_controller_outputs_the_bias(
    stage: Stage, kind: str
) -> None:
    controller = make_controller(kind, stage)
    out = controller.step(
        stage.operating_pose, np.zeros(6), SetpointSample.at_rest(stage.operating_pose)
    )
    assert np.allclose(out.currents, nominal_model(stage).bias_currents, atol=1e-15)
    assert out.coil_power_w == pytest.approx(47.674e-3, rel=1e-3)
    assert not out.saturated and out.saturation_scale == 1.0


@pytest.mark.parametrize('axis', range(6))
def test_a_positive_error_commands_a_restoring_wrench(stage: Stage, axis: int) -> None:
    controller = make_controller('asmc', stage)
    pose = np.array(stage.operating_pose)
    pose[axis] += 1e-5
    out = controller.step(pose, np.zeros(6), SetpointSample.at_rest(stage.operating_pose))
    restoring = out.wrench_command - net_gravity_wrench(stage)
    assert restoring[axis] < 0.0


@pytest.mark.parametrize(
    'change',
    [
        {'lambda_gain': -1.0},
        {'epsilon': 0.0},
        {'gamma_a': -1.0},
        {'bu_lower_fraction': 1.5},
        {'k_gain': float('nan')},
        {'no_such_gain': 1.0},
    ],
)
def test_invalid_gains_are_rejected(change: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        ControllerConfig().replaced(**change)


def test_an_unknown_controller_kind_is_rejected(stage: Stage) -> None:
    with pytest.raises(ConfigError):
        make_controller('lqr', stage)
