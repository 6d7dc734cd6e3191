"""The driver's read-back test of the coils: open coils flagged in time, healthy ones never."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_driver.coil_monitor import CoilMonitor, CoilMonitorConfig
from positioner_driver.errors import ConfigError


def _only(coil: int) -> list[bool]:
    return [k == coil for k in range(8)]


@pytest.mark.parametrize('lag', [0, 1])
def test_healthy_coils_with_a_noisy_lagging_read_back_are_never_flagged(lag: int) -> None:
    monitor = CoilMonitor()
    rng = np.random.default_rng(7 + lag)
    commands = np.zeros((20000, 8))
    commands[:, 4:] = 0.055 + rng.normal(0.0, 2e-3, (20000, 4))
    commands[:, :4] = rng.normal(0.0, 3e-3, (20000, 4))  # control currents only: sensor noise
    commands[5000:5003, :4] = np.array([[0.03], [0.067], [0.07]])  # a fast ramp the read-back lags
    measured = np.roll(commands, lag, axis=0) + rng.normal(0.0, 0.2e-3, (20000, 8))
    for k in range(20000):
        monitor.update(commands[k], measured[k])
    assert not monitor.failed.any()


@pytest.mark.parametrize(('current_a', 'limit_s'), [(0.055, 2e-3), (5e-3, 10e-3)])
def test_an_open_coil_is_flagged_within_the_stated_detection_time(
    current_a: float, limit_s: float
) -> None:
    config = CoilMonitorConfig()
    assert config.detection_time_s(current_a) <= limit_s
    monitor = CoilMonitor(config)
    rng = np.random.default_rng(3)
    commanded = np.full(8, current_a)
    flagged_at = None
    for k in range(400):
        measured = commanded + rng.normal(0.0, 0.2e-3, 8)
        if k >= 200:
            measured[3] = rng.normal(0.0, 0.2e-3)  # open from sample 200 on
        new = monitor.update(commanded, measured)
        if new.any():
            assert new.tolist() == _only(3)
            flagged_at = k
            break
    assert flagged_at is not None
    assert (flagged_at - 200 + 1) * config.dt_s <= config.detection_time_s(current_a)


@pytest.mark.parametrize(
    'changes', [{'gain_threshold': 1.0}, {'confirm_samples': 0}, {'windows': ((0.0, 1e-3),)}]
)
def test_a_bad_monitor_setting_is_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ConfigError, match='coil monitor'):
        CoilMonitorConfig(**changes)  # type: ignore[arg-type]
