"""The campaign's batch closed loop runs the input-aware ('model') pose estimator."""

from __future__ import annotations

import pytest

from positioner_campaign.closed_loop import closed_loop, estimator_config
from positioner_campaign.spec import Experiment, RunSpec


@pytest.mark.parametrize(('corner_hz', 'plant'), [(5.0, 'lab'), (20.0, 'ideal')])
def test_the_campaign_closed_loop_runs_the_model_filter(corner_hz: float, plant: str) -> None:
    experiment = Experiment('hold', (('duration_s', 1.0), ('settle_s', 0.5)))
    params = (('model_corner_hz', corner_hz),)
    run = RunSpec(0, experiment, 'asmc', 0, 3, params, plant)
    config = estimator_config(run)
    assert config.filter == 'model' and config.model_corner_hz == (corner_hz,) * 6
    assert config.model_delay_periods == (1 if plant == 'lab' else 0)
    metrics = closed_loop(run)
    assert 0.0 < metrics['y_rms_err_m'] < 2e-6
