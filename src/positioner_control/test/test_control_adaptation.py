"""Adaptive laws (eq. 24): projection, sigma-modification, freeze/reset/save/load, anti-windup."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from positioner_control.control import (
    Adaptation,
    ControllerConfig,
    SetpointSample,
    make_controller,
    nominal_estimates,
    nominal_model,
)
from positioner_control.errors import ConfigError
from positioner_description import Stage, load_stage


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


@pytest.mark.parametrize('leak_to_nominal', [True, False])
def test_projection_keeps_bu_hat_invertible_under_adversarial_adaptation(
    stage: Stage, leak_to_nominal: bool
) -> None:
    config = ControllerConfig(leak_to_nominal=leak_to_nominal).replaced(gamma_bu=1e6)
    nominal = nominal_estimates(nominal_model(stage))
    adaptation = Adaptation(nominal, config, 1e-3)
    for sign in (-1.0, 1.0):
        for _ in range(500):
            adaptation.update(np.full(6, sign), np.zeros(6), np.zeros(8), np.full(6, 1.0))
        bu = adaptation.estimates.bu0
        assert np.all(bu >= 0.3 * nominal.bu0 - 1e-12)
        assert np.all(bu <= 3.0 * nominal.bu0 + 1e-12)
        assert np.all(np.abs(bu) > 0.0)


def _long_noisy_adaptation(stage: Stage, sigma: float, steps: int) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(7)
    # the law's own gains, pinned (independent of the tuned defaults)
    config = ControllerConfig().replaced(
        sigma_a=sigma,
        sigma_bd=sigma,
        sigma_bu=sigma,
        sigma_wc=sigma,
        gamma_bu=50.0,
        gamma_wc=400.0,
    )
    adaptation = Adaptation(nominal_estimates(nominal_model(stage)), config, 1e-3)
    norms = []
    for k in range(steps):
        surface = rng.normal(0.0, 1e-3, 6) + 2e-4
        adaptation.update(
            surface,
            rng.normal(0.0, 1e-3, 6) + 1e-4,
            rng.normal(0.0, 1e-4, 8),
            rng.normal(0.0, 0.05, 6),
        )
        if k % 500 == 499:
            norms.append(adaptation.estimates.norms())
    return norms


def test_sigma_modification_keeps_estimates_bounded_on_a_long_noisy_run(stage: Stage) -> None:
    norms = np.array(_long_noisy_adaptation(stage, sigma=0.1, steps=8000))
    assert np.all(np.isfinite(norms))
    late, middle = norms[-4:], norms[6:10]
    assert np.all(late <= 1.1 * middle.max(axis=0) + 1e-9)
    assert late[-1, 3] <= 1.2 * np.sqrt(6) * 2e-4 / 0.1


def test_without_sigma_modification_a_biased_surface_makes_wc_hat_drift(stage: Stage) -> None:
    norms = np.array(_long_noisy_adaptation(stage, sigma=0.0, steps=8000))
    assert norms[-1, 3] > 1.5 * norms[7, 3]


def _excite(controller_kind: str, stage: Stage, steps: int = 50):
    controller = make_controller(controller_kind, stage)
    pose = np.array(stage.operating_pose)
    pose[:3] += 2e-5
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    for _ in range(steps):
        out = controller.step(pose, np.full(6, 1e-4), setpoint)
    return controller, out


def test_asmc_adapts_and_reset_restores_nominal(stage: Stage) -> None:
    controller, out = _excite('asmc', stage)
    nominal = nominal_estimates(nominal_model(stage))
    assert not out.adaptation_frozen
    assert not np.allclose(controller.estimates.wc0, nominal.wc0)
    controller.reset()
    assert np.array_equal(controller.estimates.a0, nominal.a0)
    assert np.array_equal(controller.estimates.wc0, nominal.wc0)


@pytest.mark.parametrize('kind', ['smc', 'pid'])
def test_non_adaptive_controllers_keep_nominal_estimates(stage: Stage, kind: str) -> None:
    controller, out = _excite(kind, stage)
    assert out.adaptation_frozen
    assert np.array_equal(controller.estimates.wc0, np.zeros(6))


def test_freeze_stops_adaptation_and_release_resumes_it(stage: Stage) -> None:
    controller, _ = _excite('asmc', stage, steps=5)
    controller.freeze(True)
    before = controller.estimates.copy()
    pose = np.array(stage.operating_pose) + 1e-5
    out = controller.step(pose, np.zeros(6), SetpointSample.at_rest(stage.operating_pose))
    assert out.adaptation_frozen
    assert np.array_equal(controller.estimates.wc0, before.wc0)
    controller.freeze(False)
    out = controller.step(pose, np.zeros(6), SetpointSample.at_rest(stage.operating_pose))
    assert not out.adaptation_frozen
    assert not np.array_equal(controller.estimates.wc0, before.wc0)


def test_invalid_state_freezes_adaptation_and_outputs_the_bias(stage: Stage) -> None:
    controller, _ = _excite('asmc', stage, steps=5)
    before = controller.estimates.copy()
    out = controller.step(
        np.full(6, 1e-3), np.zeros(6), SetpointSample.at_rest(stage.operating_pose), valid=False
    )
    assert out.adaptation_frozen
    assert np.array_equal(controller.estimates.a0, before.a0)
    assert np.allclose(out.currents, nominal_model(stage).bias_currents)


def test_saturated_output_freezes_adaptation(stage: Stage) -> None:
    controller = make_controller('asmc', stage)
    pose = np.array(stage.operating_pose)
    pose[0] += 1e-2
    out = controller.step(pose, np.zeros(6), SetpointSample.at_rest(stage.operating_pose))
    assert out.saturated and out.adaptation_frozen
    assert np.array_equal(controller.estimates.wc0, np.zeros(6))


def test_estimates_survive_a_save_load_round_trip(stage: Stage, tmp_path: Path) -> None:
    controller, _ = _excite('asmc', stage)
    saved = controller.estimates.copy()
    path = tmp_path / 'estimates.json'
    controller.save(path)
    controller.reset()
    controller.load(path)
    for name in ('a0', 'bd0', 'bu0', 'wc0'):
        assert np.array_equal(getattr(controller.estimates, name), getattr(saved, name))


@pytest.mark.parametrize('content', ['not json', '{"a0": [1, 2]}', '{}'])
def test_loading_a_malformed_estimates_file_is_rejected(
    stage: Stage, tmp_path: Path, content: str
) -> None:
    path = tmp_path / 'bad.json'
    path.write_text(content, encoding='utf-8')
    with pytest.raises(ConfigError):
        make_controller('asmc', stage).load(path)


@pytest.mark.parametrize('kind', ['asmc', 'smc', 'pid'])
def test_commands_not_applied_output_the_bias_and_wind_nothing_up(stage: Stage, kind: str) -> None:
    waiting, fresh = make_controller(kind, stage), make_controller(kind, stage)
    rest = np.array(stage.operating_pose)
    rest[:3] += (3e-4, -2e-4, -1.9e-3)  # on the end stops, off the setpoint
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    for _ in range(2000):  # 2 s at 1 kHz waiting for the driver to arm
        out = waiting.step(rest, np.zeros(6), setpoint, applied=False)
        assert out.adaptation_frozen
        assert np.array_equal(out.currents, nominal_model(stage).bias_currents)
        assert np.allclose(out.tracking_error, rest - stage.operating_pose)
    assert np.array_equal(waiting.estimates.wc0, np.zeros(6))
    assert np.array_equal(waiting._integral, np.zeros(6))
    first, reference = (
        c.step(rest, np.zeros(6), setpoint, applied=True) for c in (waiting, fresh)
    )
    assert np.array_equal(first.currents, reference.currents)
