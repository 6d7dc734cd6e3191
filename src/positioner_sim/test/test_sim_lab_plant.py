"""The lab plant profile: delay, floor vibration, actuator noise, thermal drift, determinism.

Each effect is switched on alone (the others overridden to zero) and measured on the plant's
own outputs against its configured value; the ``ideal`` profile's recorded digests are in
test_sim_reference.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import numpy.typing as npt
import pytest
from scipy.signal import welch

from positioner_description import Stage
from positioner_sim import PROFILES, ConfigError, SimConfig, Simulator
from positioner_sim.lab import FloorVibration, floor_acceleration_psd, third_octave_centres
from positioner_sim.parameters import config_from_parameters
from positioner_sim.plant import actuator_wrench_matrix

FloatArray = npt.NDArray[np.float64]
NOTHING = dict(
    actuation_delay_s=0.0,
    floor_velocity_rms_m_s=0.0,
    current_noise_rms_a=0.0,
    force_ripple_fraction=0.0,
    k_u_drift_fraction=0.0,
    damping_drift_fraction=0.0,
)
"""Overrides that switch every lab effect off."""


def _lab(**fields: object) -> SimConfig:
    values: dict[str, object] = {'plant_profile': 'lab', **NOTHING, 'noise_rms_m': 0.0}
    values.update(fields)
    return SimConfig(**values)  # type: ignore[arg-type]


def _commands(hover: FloatArray, steps: int, seed: int = 0) -> FloatArray:
    return 1.4 * hover + np.random.default_rng(seed).normal(0.0, 5e-3, size=(steps, 8))


def _arrays(sim: Simulator, cmds: FloatArray) -> list[FloatArray]:
    r = sim.run(cmds)
    return [r.distance, r.true_pose, r.true_velocity, r.applied_currents]


def test_the_lab_profile_is_the_default_set_of_effects_documented() -> None:
    lab = SimConfig(plant_profile='lab').lab
    assert lab == PROFILES['lab'] and not lab.is_ideal
    assert lab.actuation_delay_periods == 1.0
    assert SimConfig(plant_profile='ideal').lab.is_ideal


@pytest.mark.parametrize(
    ('values', 'delay_periods', 'noise_a'),
    [
        ({}, None, None),
        ({'plant_profile': 'lab'}, 1.0, PROFILES['lab'].current_noise_rms_a),
        ({'plant_profile': 'lab', 'actuation_delay_s': 2.5e-3}, 2.5, None),
        ({'plant_profile': 'ideal', 'current_noise_rms_a': 1e-3, 'rate_hz': 500.0}, 0.0, 1e-3),
    ],
)
def test_the_node_parameters_select_the_profile_and_override_single_values(
    values: dict[str, object], delay_periods: float | None, noise_a: float | None
) -> None:
    config = config_from_parameters(values)
    default = SimConfig()
    assert config.plant_profile == values.get('plant_profile', default.plant_profile)
    lab = config.lab
    expected = PROFILES[config.plant_profile]
    assert lab.actuation_delay_periods == (
        expected.actuation_delay_periods if delay_periods is None else delay_periods
    )
    assert lab.current_noise_rms_a == (
        expected.current_noise_rms_a if noise_a is None else noise_a
    )
    assert lab.floor_velocity_rms_m_s == expected.floor_velocity_rms_m_s


@pytest.mark.parametrize(
    'fields',
    [
        {'plant_profile': 'moon'},
        {'actuation_delay_s': -1e-3},
        {'force_ripple_fraction': 0.5},
        {'current_noise_rms_a': float('nan')},
        {'drift_time_constant_s': 0.0},
    ],
)
def test_a_bad_plant_profile_value_is_refused_by_name(fields: dict[str, object]) -> None:
    with pytest.raises(ConfigError, match=next(iter(fields))):
        SimConfig(**fields)  # type: ignore[arg-type]


def test_the_lab_profile_with_every_effect_off_is_the_ideal_plant_bit_for_bit(
    stage: Stage, hover_currents: FloatArray
) -> None:
    cmds = _commands(hover_currents, 400)
    start = {'initial_pose': stage.operating_pose, 'initial_currents': hover_currents}
    ideal = Simulator(stage, SimConfig(plant_profile='ideal', seed=4, **start))  # type: ignore[arg-type]
    off = Simulator(stage, _lab(seed=4, noise_rms_m=None, **start))
    for a, b in zip(_arrays(ideal, cmds), _arrays(off, cmds), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('seed', [0, 9])
def test_the_lab_plant_batch_equals_single_steps_and_repeats_with_its_seed(
    stage: Stage, hover_currents: FloatArray, seed: int
) -> None:
    config = SimConfig(
        plant_profile='lab',
        seed=seed,
        actuation_delay_s=1.5e-3,
        k_u_drift_fraction=0.1,
        damping_drift_fraction=0.5,
        drift_time_constant_s=0.2,
        initial_pose=stage.operating_pose,
        initial_currents=hover_currents,
    )
    cmds = _commands(hover_currents, 700)
    batch = Simulator(stage, config)
    parts = batch.run(cmds[:300]), batch.run(cmds[300:])
    poses = np.vstack([p.true_pose for p in parts])
    distance = np.vstack([p.distance for p in parts])
    sim = Simulator(stage, config)
    for k, cmd in enumerate(cmds):
        sample = sim.step(cmd)
        np.testing.assert_array_equal(sample.distance, distance[k])
        np.testing.assert_array_equal(sim.true_pose, poses[k])
    again = Simulator(stage, config).run(cmds)
    np.testing.assert_array_equal(again.true_pose, poses)
    other = Simulator(stage, replace(config, seed=seed + 1)).run(cmds)
    assert not np.array_equal(other.true_pose[-1], again.true_pose[-1])


@pytest.mark.parametrize('periods', [1, 2, 5])
def test_a_whole_period_delay_is_the_ideal_plant_fed_the_commands_that_many_samples_late(
    stage: Stage, hover_currents: FloatArray, periods: int
) -> None:
    cmds = _commands(hover_currents, 300, seed=periods)
    start = {'initial_pose': stage.operating_pose, 'initial_currents': hover_currents}
    late = Simulator(stage, _lab(actuation_delay_s=periods * 1e-3, **start))
    shifted = np.vstack([np.tile(hover_currents, (periods, 1)), cmds[:-periods]])
    ideal = Simulator(stage, _lab(**start))
    for a, b in zip(_arrays(late, cmds), _arrays(ideal, shifted), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('periods', [0.0, 0.25, 0.5, 1.0, 1.75, 3.0])
def test_the_current_step_response_is_shifted_by_exactly_the_delay(
    stage: Stage, periods: float
) -> None:
    rate_hz, onset, step_a = 10_000.0, 4, 0.1
    tau = 1.0 / (2.0 * math.pi * stage.coils.amplifier_bandwidth_hz)
    sim = Simulator(stage, _lab(rate_hz=rate_hz, actuation_delay_s=periods / rate_hz))
    cmds = np.zeros((30, 8))
    cmds[onset:, 0] = step_a
    current = sim.run(cmds).applied_currents[:, 0]
    t = np.arange(1, 31) / rate_hz  # samples 1..30
    since = t - (onset / rate_hz + periods / rate_hz)
    expected = np.where(since > 0.0, step_a * (1.0 - np.exp(-np.maximum(since, 0.0) / tau)), 0.0)
    np.testing.assert_allclose(current, expected, rtol=1e-9, atol=1e-15)


def _band_velocity_rms(acceleration: FloatArray, rate_hz: float, centre: float) -> float:
    f, psd = welch(acceleration, fs=rate_hz, nperseg=2**15)
    inside = (f >= centre * 2 ** (-1 / 6)) & (f < centre * 2 ** (1 / 6))
    velocity_psd = psd[inside] / (2 * np.pi * f[inside]) ** 2
    return float(np.sqrt(np.sum(velocity_psd) * (f[1] - f[0])))


@pytest.mark.parametrize(('seed', 'velocity_rms'), [(0, 12.5e-6), (3, 50e-6)])
def test_the_floor_vibration_has_the_criterion_velocity_in_every_third_octave_band(
    seed: int, velocity_rms: float
) -> None:
    rate_hz = 2000.0
    floor = FloorVibration(seed, velocity_rms, (1.0, 80.0), rate_hz)
    acceleration = floor.samples(-1, int(400 * rate_hz))
    for axis in range(3):
        for centre in third_octave_centres(1.0, 80.0):
            rms = _band_velocity_rms(acceleration[:, axis], rate_hz, centre)
            tolerance = 0.2 if centre < 4.0 else 0.1  # fewer independent lines below 4 Hz
            assert abs(rms / velocity_rms - 1.0) < tolerance, (axis, centre, rms)
    f, psd = welch(acceleration[:, 0], fs=rate_hz, nperseg=2**15)
    outside = (f > 120.0) | (f < 0.8)
    assert np.sum(psd[outside]) < 1e-3 * np.sum(psd)
    total = float(np.sum(floor_acceleration_psd(f, velocity_rms, (1.0, 80.0))) * (f[1] - f[0]))
    assert abs(np.var(acceleration[:, 0]) / total - 1.0) < 0.05


def test_the_floor_vibration_samples_depend_on_the_grid_index_only() -> None:
    one = FloorVibration(2, 12.5e-6, (1.0, 80.0), 2000.0).samples(-1, 150_000)
    other = FloorVibration(2, 12.5e-6, (1.0, 80.0), 2000.0)
    pieces = [other.samples(a, b) for a, b in ((-1, 70_000), (70_000, 150_000))]
    np.testing.assert_array_equal(one, np.vstack(pieces))


@pytest.mark.parametrize(('seed', 'coupling'), [(5, 1.0), (6, 1.0), (5, 0.05)])
def test_the_platen_feels_the_coupled_floor_acceleration_times_its_mass(
    stage: Stage, hover_currents: FloatArray, seed: int, coupling: float
) -> None:
    """Over one period the fluid's damping takes < 0.3 % of the velocity the floor gives."""
    start = {'initial_pose': stage.operating_pose, 'initial_currents': hover_currents}
    shaken = Simulator(
        stage,
        _lab(seed=seed, floor_velocity_rms_m_s=50e-6, floor_coupling=coupling, **start),
    )
    still = Simulator(stage, _lab(seed=seed, **start))
    cmds = hover_currents[None, :]
    dv = shaken.run(cmds).true_velocity[-1, :3] - still.run(cmds).true_velocity[-1, :3]
    floor = FloorVibration(seed, 50e-6, (1.0, 80.0), 2000.0).samples(0, 3)
    base_dv = np.trapezoid(floor, dx=0.5e-3, axis=0)  # the floor's velocity change
    np.testing.assert_allclose(dv, -coupling * base_dv, rtol=0.01)


@pytest.mark.parametrize('noise_a', [0.2e-3, 2e-3])
def test_the_coil_current_noise_has_the_configured_rms_and_is_white(
    stage: Stage, noise_a: float
) -> None:
    sim = Simulator(stage, _lab(seed=2, current_noise_rms_a=noise_a))
    cmds = np.tile(np.linspace(-0.2, 0.2, 8), (6000, 1))
    error = sim.run(cmds).applied_currents[1:] - cmds[1:]
    rms = np.sqrt(np.mean(error**2, axis=0))
    np.testing.assert_allclose(rms, noise_a, rtol=0.05)
    assert np.all(np.abs(np.mean(error, axis=0)) < 0.1 * noise_a)
    lag1 = np.mean(error[1:] * error[:-1], axis=0) / rms**2
    assert np.all(np.abs(lag1) < 0.1)


@pytest.mark.parametrize('fraction', [0.005, 0.02])
def test_the_force_ripple_has_the_configured_fraction_of_the_coil_forces(
    stage: Stage, hover_currents: FloatArray, fraction: float
) -> None:
    start = {'initial_pose': stage.operating_pose, 'initial_currents': hover_currents}
    still = Simulator(stage, _lab(**start)).run(hover_currents[None, :]).true_velocity[0]
    kicks = np.array(
        [
            Simulator(stage, _lab(seed=seed, force_ripple_fraction=fraction, **start))
            .run(hover_currents[None, :])
            .true_velocity[0]
            - still
            for seed in range(300)
        ]
    )
    forces = kicks[:, 2] * stage.mass_kg / 1e-3  # fz of the ripple over the period
    per_coil = actuator_wrench_matrix(Simulator(stage).params, stage.operating_pose)[2]
    expected = fraction * np.linalg.norm(per_coil * hover_currents)
    assert abs(np.sqrt(np.mean(forces**2)) / expected - 1.0) < 0.08
    assert np.all(
        Simulator(stage, _lab(force_ripple_fraction=fraction))
        .run(np.tile(hover_currents, (50, 1)))
        .applied_currents[-1]
        == Simulator(stage, _lab()).run(np.tile(hover_currents, (50, 1))).applied_currents[-1]
    )


def _impulse(stage: Stage, config: SimConfig, at: int) -> float:
    """x velocity change one period after an extra 10 mA on coil x1 during period ``at``."""
    cmds = np.zeros((at + 1, 8))
    base = Simulator(stage, config).run(cmds).true_velocity[-1, 0]
    cmds[at, 0] = 0.01
    return float(Simulator(stage, config).run(cmds).true_velocity[-1, 0] - base)


@pytest.mark.parametrize(('amplitude', 'tau_s'), [(0.2, 0.05), (-0.3, 0.02)])
def test_the_coil_gain_drift_reaches_its_configured_amplitude(
    stage: Stage, amplitude: float, tau_s: float
) -> None:
    for at in (round(tau_s * 1e3), 400):
        drifted = _lab(k_u_drift_fraction=amplitude, drift_time_constant_s=tau_s)
        factor = 1.0 + amplitude * (1.0 - math.exp(-(at + 0.5) * 1e-3 / tau_s))
        assert _impulse(stage, drifted, at) / _impulse(stage, _lab(), at) == pytest.approx(
            factor, rel=1e-6
        )


@pytest.mark.parametrize('amplitude', [1.0, -0.4])
def test_the_fluid_damping_drift_reaches_its_configured_amplitude(
    stage: Stage, hover_currents: FloatArray, amplitude: float
) -> None:
    """The decay rate of a lateral velocity kick, the platen resting on its stops."""
    settled, steps = 300, 60

    def decay(config: SimConfig) -> float:
        cmds = np.zeros((settled + steps, 8))
        plain = Simulator(stage, config).run(cmds).true_velocity[settled:, 0]
        cmds[settled, 0] = 0.05
        kicked = Simulator(stage, config).run(cmds).true_velocity[settled:, 0]
        dv = kicked - plain
        return float(np.log(dv[5] / dv[-1]) / (steps - 6))

    drifted = _lab(damping_drift_fraction=amplitude, drift_time_constant_s=0.01)
    ratio = decay(drifted) / decay(_lab())
    assert ratio == pytest.approx(1.0 + amplitude, rel=0.01)
