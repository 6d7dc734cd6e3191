"""The simulated sensors' calibration error: ``(1 + gain_error) d + offset_error`` per sensor."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_description import Stage, load_stage
from positioner_sim import SimConfig, Simulator
from positioner_sim.errors import ConfigError


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def _readings(stage: Stage, **errors: tuple[float, ...]) -> np.ndarray:
    config = SimConfig(
        initial_pose=tuple(stage.operating_pose),
        noise_rms_m=0.0,
        quantization_m=0.0,
        plant_profile='ideal',
        **errors,  # type: ignore[arg-type]
    )
    return np.array(Simulator(stage, config).sample().distance)


@pytest.mark.parametrize('sensor', range(6))
@pytest.mark.parametrize(('gain', 'offset_m'), [(0.05, 0.0), (0.0, 20e-6), (-0.1, -5e-6)])
def test_a_sensor_with_a_calibration_error_reads_its_gain_times_distance_plus_offset(
    stage: Stage, sensor: int, gain: float, offset_m: float
) -> None:
    healthy = _readings(stage)
    gains, offsets = np.zeros(6), np.zeros(6)
    gains[sensor], offsets[sensor] = gain, offset_m
    wrong = _readings(stage, sensor_gain_error=tuple(gains), sensor_offset_error_m=tuple(offsets))
    np.testing.assert_allclose(wrong, (1.0 + gains) * healthy + offsets, rtol=0, atol=1e-15)
    assert np.array_equal(np.delete(wrong, sensor), np.delete(healthy, sensor))


@pytest.mark.parametrize(
    ('name', 'values'),
    [
        ('sensor_gain_error', (0.0, 0.0, 0.0, 0.0, 0.0, 0.5001)),
        ('sensor_gain_error', (0.0,) * 5),
        ('sensor_offset_error_m', (0.0, -2e-3, 0.0, 0.0, 0.0, 0.0)),
        ('sensor_offset_error_m', (0.0, float('nan'), 0.0, 0.0, 0.0, 0.0)),
    ],
)
def test_a_calibration_error_out_of_its_range_is_refused_with_its_name(
    name: str, values: tuple[float, ...]
) -> None:
    with pytest.raises(ConfigError, match=name):
        SimConfig(**{name: values})  # type: ignore[arg-type]
