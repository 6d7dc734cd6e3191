"""The simulated sensors: exact forward model, noise, quantization, range, latency, drift."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import SensorStatus, Stage, sensor_readings
from positioner_sim import SimConfig, Simulator
from positioner_sim.sensing import exact_readings

FloatArray = npt.NDArray[np.float64]


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_vectorized_forward_model_equals_the_description(stage: Stage, seed: int) -> None:
    rng = np.random.default_rng(seed)
    poses = rng.uniform(stage.travel_lower, stage.travel_upper, size=(50, 6))
    expected = np.array([sensor_readings(stage, p) for p in poses])
    np.testing.assert_allclose(exact_readings(stage, poses), expected, rtol=0, atol=1e-15)


def test_noise_has_the_stage_rms_by_default(stage: Stage) -> None:
    sim = Simulator(stage, SimConfig(seed=5, quantization_m=0.0))
    result = sim.run(np.zeros((20000, 8)))
    noise = result.distance - exact_readings(stage, result.true_pose)
    assert stage.sensor_noise_rms_m == pytest.approx(2e-6)
    np.testing.assert_allclose(noise.std(axis=0), 2e-6, rtol=0.03)
    np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=3 * 2e-6 / np.sqrt(20000) * 1.5)


def test_readings_are_quantized_to_the_resolution(stage: Stage) -> None:
    sim = Simulator(stage, SimConfig(seed=1))
    distance = sim.run(np.zeros((500, 8))).distance
    quanta = distance / stage.sensor_resolution_m
    assert np.max(np.abs(quanta - np.round(quanta))) < 1e-6
    assert len(np.unique(distance[:, 0])) > 3  # noise spans several quanta


def test_out_of_range_readings_are_flagged_not_clipped(stage: Stage) -> None:
    pose = np.array([7e-3, 0, 0, 0, 0, 0])  # s4, s5 look along x: 17 mm > 16 mm range
    sim = Simulator(stage, SimConfig(initial_pose=pose, noise_rms_m=0.0))
    sample = sim.sample()
    assert list(sample.status) == [
        0,
        0,
        0,
        SensorStatus.OUT_OF_RANGE,
        SensorStatus.OUT_OF_RANGE,
        0,
    ]
    assert sample.distance[3] == pytest.approx(17e-3, abs=1e-9)
    assert stage.sensor_range_m[1] < sample.distance[3]


def test_latency_delays_the_readings_by_whole_samples(
    stage: Stage, hover_currents: FloatArray, hovering: Callable[..., Simulator]
) -> None:
    sim = hovering(latency_samples=3)
    cmds = np.tile(hover_currents, (50, 1))
    cmds[:, 4:] += 5e-3
    result = sim.run(cmds)
    exact = exact_readings(stage, result.true_pose)
    np.testing.assert_allclose(result.distance[3:], exact[:-3], atol=1e-15)
    initial = sensor_readings(stage, stage.operating_pose)
    np.testing.assert_allclose(result.distance[:3], np.tile(initial, (3, 1)), atol=1e-15)


def test_thermal_drift_adds_its_rate_times_time(stage: Stage) -> None:
    drift = np.array([0, 2e-6, 0, 0, -1e-6, 0])
    clean = Simulator(stage, SimConfig(seed=4, quantization_m=0.0)).run(np.zeros((1000, 8)))
    drifting = Simulator(stage, SimConfig(seed=4, quantization_m=0.0, sensor_drift_m_s=drift))
    result = drifting.run(np.zeros((1000, 8)))
    np.testing.assert_allclose(
        result.distance - clean.distance, result.time_s[:, None] * drift, atol=1e-15
    )
    assert result.distance[-1, 1] - clean.distance[-1, 1] == pytest.approx(2e-6)


def test_sample_is_stable_until_the_next_step(stage: Stage) -> None:
    sim = Simulator(stage, SimConfig(seed=2))
    first, again = sim.sample(), sim.sample()
    assert first is again and first.sample_index == 0 and first.time_s == 0.0
    nxt = sim.step(np.zeros(8))
    assert nxt.sample_index == 1 and nxt.time_s == pytest.approx(1e-3)
    assert sim.sample() is nxt
