"""The plant schedule (SimConfig.plant_changes): a payload placed, k_u or the damping changing.

Each change is checked on the plant's own motion against what it scales: a payload's extra
weight, the coils' weaker force, the faster decay of a velocity in the fluid; and a schedule
whose changes never act leaves the default lab plant bit for bit as without it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import Stage
from positioner_sim import ConfigError, PlantChange, SimConfig, Simulator
from positioner_sim.schedule import scale_at

from .conftest import HoverFactory

FloatArray = npt.NDArray[np.float64]
GRAVITY_M_S2 = 9.80665


@pytest.mark.parametrize(
    ('fields', 'message'),
    [
        ({'parameter': 'inertia', 'factor': 1.3}, 'parameter'),
        ({'parameter': 'mass', 'factor': 0.0}, 'factor'),
        ({'parameter': 'mass', 'factor': math.nan}, 'factor'),
        ({'parameter': 'k_u', 'factor': 0.8, 'start_s': -1.0}, 'start_s'),
        ({'parameter': 'k_u', 'factor': 0.8, 'ramp_s': -0.1}, 'ramp_s'),
        ({'parameter': 'viscous_damping', 'factor': 2.0, 'ramp_s': math.inf}, 'ramp_s'),
    ],
)
def test_a_plant_change_outside_its_ranges_is_refused_with_the_field_named(
    fields: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        PlantChange(**fields)  # type: ignore[arg-type]


def test_the_simulator_config_takes_only_plant_changes_as_its_schedule() -> None:
    with pytest.raises(ConfigError, match='plant_changes'):
        SimConfig(plant_changes=({'parameter': 'mass'},))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ('time_s', 'expected'),
    [(0.0, 1.0), (0.99, 1.0), (1.0, 1.0), (1.5, 0.9), (2.0, 0.8), (10.0, 0.8)],
)
def test_a_ramp_goes_linearly_from_one_to_its_factor(time_s: float, expected: float) -> None:
    change = PlantChange('k_u', 0.8, start_s=1.0, ramp_s=1.0)
    assert change.factor_at(time_s) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(('time_s', 'expected'), [(0.49, 1.0), (0.5, 1.3), (3.0, 1.3 * 1.1)])
def test_changes_of_one_parameter_multiply(time_s: float, expected: float) -> None:
    changes = (PlantChange('mass', 1.3, 0.5), PlantChange('mass', 1.1, 2.0))
    assert scale_at(changes, 'mass', time_s) == pytest.approx(expected, abs=1e-12)
    assert scale_at(changes, 'k_u', time_s) == 1.0


@pytest.mark.parametrize('parameter', ['mass', 'k_u', 'viscous_damping'])
def test_a_change_after_the_run_leaves_the_default_plant_bit_for_bit(
    stage: Stage, hover_currents: FloatArray, parameter: str
) -> None:
    def run(changes: tuple[PlantChange, ...]) -> FloatArray:
        sim = Simulator(
            stage,
            SimConfig(
                seed=3,
                initial_pose=stage.operating_pose,
                initial_currents=hover_currents,
                plant_changes=changes,
            ),
        )
        result = sim.run(np.tile(hover_currents, (300, 1)))
        return np.hstack([result.true_pose, result.true_velocity, result.distance])

    np.testing.assert_array_equal(run((PlantChange(parameter, 2.0, start_s=1.0),)), run(()))


@pytest.mark.parametrize('factor', [1.1, 1.3])
def test_a_payload_placed_on_the_hovering_platen_falls_with_its_extra_weight(
    hovering: HoverFactory, stage: Stage, factor: float
) -> None:
    sim = hovering(plant_changes=(PlantChange('mass', factor, start_s=0.01),))
    z0 = float(stage.operating_pose[2])
    for _ in range(10):
        sim.step(sim.applied_currents)
    assert sim.true_pose[2] == pytest.approx(z0, abs=1e-12)
    for _ in range(10):  # 10 ms after the payload: z = -a t^2 / 2
        sim.step(sim.applied_currents)
    expected = 0.5 * (factor - 1.0) / factor * GRAVITY_M_S2 * 0.01**2
    assert z0 - sim.true_pose[2] == pytest.approx(expected, rel=0.02)


def test_weaker_coils_pull_as_weaker_currents_would(
    stage: Stage, hovering: HoverFactory, hover_currents: FloatArray
) -> None:
    weaker = hovering(plant_changes=(PlantChange('k_u', 0.8),))
    lower = hovering(initial_currents=0.8 * hover_currents)
    a = weaker.run(np.tile(hover_currents, (50, 1)))
    b = lower.run(np.tile(0.8 * hover_currents, (50, 1)))
    assert np.max(np.abs(a.true_pose[-1] - stage.operating_pose)) > 1e-6  # it does fall
    np.testing.assert_allclose(a.true_pose, b.true_pose, rtol=0.0, atol=1e-13)


@pytest.mark.parametrize('factor', [2.0, 0.5])
def test_a_thicker_fluid_brakes_a_gliding_platen_in_proportion(
    hovering: HoverFactory, factor: float
) -> None:
    def braking(changes: tuple[PlantChange, ...]) -> float:
        velocity = np.zeros(6)
        velocity[0] = 1e-4
        sim = hovering(initial_velocity=velocity, plant_changes=changes)
        sim.step(sim.applied_currents)  # one period: the viscous drag, before the couplings
        return float(1e-4 - sim.true_velocity[0])

    ratio = braking((PlantChange('viscous_damping', factor),)) / braking(())
    assert ratio == pytest.approx(factor, rel=0.01)


def test_a_reset_replays_the_schedule_from_the_start(
    hovering: HoverFactory, hover_currents: FloatArray
) -> None:
    sim = hovering(
        plant_changes=(PlantChange('mass', 1.3, 0.02), PlantChange('viscous_damping', 2.0, 0.03))
    )
    commands = np.tile(hover_currents, (60, 1))
    first = sim.run(commands).true_pose.copy()
    sim.reset()
    np.testing.assert_array_equal(sim.run(commands).true_pose, first)
