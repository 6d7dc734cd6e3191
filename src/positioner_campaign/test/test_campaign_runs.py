"""One run of the batch closed loop, its row, the results folder, the report and params file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from positioner_campaign.closed_loop import (
    METRICS,
    controller_config,
    metrics,
    run_row,
    sim_config,
    stage,
)
from positioner_campaign.errors import ResumeError
from positioner_campaign.report import envelope, sensitivity, write_report
from positioner_campaign.results import RESULTS_CSV, RESULTS_PARQUET, ResultsStore
from positioner_campaign.spec import Experiment, RunSpec, parse_spec
from positioner_campaign.tune import params_yaml
from positioner_control.control import ControllerConfig
from positioner_control.parameters import check_value
from positioner_sim import PlantChange

HOLD = Experiment('hold', (('duration_s', 0.3), ('settle_s', 0.0)))
SINE = Experiment(
    'y_sine',
    (
        ('amplitude_m', 1e-3),
        ('duration_s', 0.4),
        ('fade_s', 0.0),
        ('frequency_hz', 0.25),
        ('settle_s', 0.1),
    ),
)


def run(experiment: Experiment = HOLD, controller: str = 'asmc', **params: float) -> RunSpec:
    return RunSpec(0, experiment, controller, 0, 5, tuple(sorted(params.items())))


@pytest.mark.parametrize('controller', ['asmc', 'pid'])
def test_a_nominal_hold_stays_within_micrometres_of_the_operating_pose(controller: str) -> None:
    row = run_row(run(controller=controller))
    assert row['status'] == 'ok', row['error']
    assert set(METRICS) <= set(row)
    assert 0.0 < row['xy_max_err_m'] < 5e-6
    assert row['z_rms_err_m'] < 5e-6


def test_a_run_is_bit_identical_when_repeated_and_differs_with_its_seed() -> None:
    first, again = run_row(run(SINE, noise_rms_m=1e-7)), run_row(run(SINE, noise_rms_m=1e-7))
    assert first == again
    other = run_row(RunSpec(0, SINE, 'asmc', 0, 6, (('noise_rms_m', 1e-7),)))
    assert other['y_rms_err_m'] != first['y_rms_err_m']


def test_the_y_sine_error_grows_with_sensor_noise() -> None:
    quiet = run_row(run(SINE, noise_rms_m=0.0))['y_rms_err_m']
    noisy = run_row(run(SINE, noise_rms_m=5e-6))['y_rms_err_m']
    assert noisy > 1.5 * quiet


@pytest.mark.parametrize(
    ('params', 'field', 'expected'),
    [
        ({'gain.k_gain': 7.0}, 'k_gain', (7.0,) * 6),
        ({'gain.k_gain.y': 7.0}, 'k_gain', (20.0, 7.0, 20.0, 20.0, 20.0, 20.0)),
        ({'gain.k_gain': 3.0, 'gain.k_gain.psi': 9.0}, 'k_gain', (3.0,) * 3 + (9.0, 3.0, 3.0)),
        ({'mass_scale': 1.2}, 'n_gain', ControllerConfig().n_gain),
    ],
)
def test_gain_parameters_set_all_six_axes_or_one(
    params: dict[str, float], field: str, expected: tuple[float, ...]
) -> None:
    assert getattr(controller_config(run(**params)), field) == pytest.approx(expected)


@pytest.mark.parametrize(('delay_s', 'samples'), [(0.0, 0), (0.001, 1), (0.0024, 2), (0.0026, 3)])
def test_the_delay_is_rounded_to_whole_samples(delay_s: float, samples: int) -> None:
    assert sim_config(run(delay_s=delay_s), stage()).latency_samples == samples


def test_mismatch_and_disturbance_reach_the_simulator() -> None:
    config = sim_config(run(mass_scale=1.2, k_u_scale=0.9, disturbance_fy_n=0.5), stage())
    assert (config.mismatch.mass_scale, config.mismatch.k_u_scale) == (1.2, 0.9)
    assert config.disturbances[0].wrench[1] == 0.5


@pytest.mark.parametrize(
    ('params', 'expected'),
    [
        ({}, ()),
        (
            {'change_mass_factor': 1.3, 'change_start_s': 2.0},
            (PlantChange('mass', 1.3, 2.0, 0.0),),
        ),
        (
            {'change_k_u_factor': 0.8, 'change_viscous_damping_factor': 2.0, 'change_ramp_s': 60},
            (PlantChange('k_u', 0.8, 0.0, 60.0), PlantChange('viscous_damping', 2.0, 0.0, 60.0)),
        ),
    ],
)
def test_plant_changes_during_the_run_reach_the_simulator(
    params: dict[str, float], expected: tuple[PlantChange, ...]
) -> None:
    assert sim_config(run(**params), stage()).plant_changes == expected


@pytest.mark.parametrize(
    ('profile', 'delay_s', 'periods'), [('lab', 0.002, 2.0), ('ideal', 0.0, 0.0)]
)
def test_the_plant_profile_and_its_overrides_reach_the_simulator(
    profile: str, delay_s: float, periods: float
) -> None:
    item = RunSpec(0, HOLD, 'asmc', 0, 5, (('actuation_delay_s', delay_s),), profile)
    config = sim_config(item, stage())
    assert config.plant_profile == profile
    assert config.lab.actuation_delay_periods == pytest.approx(periods)


def test_a_gain_the_controller_refuses_fails_only_its_run() -> None:
    row = run_row(run(**{'gain.lambda_gain': 0.0}))
    assert row['status'] == 'failed' and 'lambda_gain' in row['error']
    assert all(math.isnan(row[m]) for m in METRICS)


def test_metrics_are_the_rms_and_max_of_the_errors() -> None:
    errors = np.zeros((4, 6))
    errors[:, 1] = [1e-6, -1e-6, 1e-6, -3e-6]
    values = metrics(errors, np.full(4, 0.5), np.full(4, 0.1))
    assert values['y_rms_err_m'] == pytest.approx(math.sqrt(12e-12 / 4))
    assert values['y_max_err_m'] == pytest.approx(3e-6)
    assert values['xy_max_err_m'] == pytest.approx(3e-6)
    assert values['coil_power_w'] == 0.5


def synthetic(n: int = 20) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    mass = rng.uniform(0.9, 1.3, n)
    noise = rng.uniform(0.0, 1.0, n)
    rows = []
    for k in range(n):
        row = {m: 1e-6 for m in METRICS}
        row.update(
            run_id=k,
            experiment='y_sine',
            controller='asmc',
            status='ok',
            error='',
            y_rms_err_m=1e-6 * mass[k] ** 2,
        )
        row['p.mass_scale'], row['p.noise_rms_m'] = mass[k], noise[k]
        rows.append(row)
    return pd.DataFrame(rows)


def test_the_envelope_gives_worst_case_and_percentiles() -> None:
    frame = synthetic()
    table = envelope(frame, ('y_rms_err_m',))
    values = frame['y_rms_err_m'].to_numpy()
    row = table.iloc[0]
    assert row['worst'] == values.max()
    assert row['p95'] == pytest.approx(np.percentile(values, 95))
    assert row['runs'] == 20


def test_the_sensitivity_ranks_the_parameter_that_drives_the_error_first() -> None:
    table = sensitivity(synthetic(), ('noise_rms_m', 'mass_scale'))
    by_name = table.set_index('parameter')
    assert by_name.loc['mass_scale', 'spearman_rho'] == pytest.approx(1.0)
    assert by_name.loc['mass_scale', 'rank'] == 1
    assert abs(by_name.loc['noise_rms_m', 'spearman_rho']) < 0.6


def test_the_report_names_the_worst_run_and_has_its_plots(tmp_path: Path) -> None:
    spec = parse_spec(
        {
            'experiments': ['y_sine'],
            'controllers': ['asmc'],
            'runs': 20,
            'random': {
                'mass_scale': {'distribution': 'uniform', 'low': 0.9, 'high': 1.3},
                'noise_rms_m': {'distribution': 'uniform', 'low': 0.0, 'high': 1e-6},
            },
        }
    )
    frame = synthetic()
    text = write_report(spec, frame, tmp_path).read_text()
    worst = int(frame['y_rms_err_m'].idxmax())
    assert f'at run {worst}' in text
    assert (tmp_path / 'plots' / 'sensitivity_y_sine_asmc.png').stat().st_size > 1000
    assert (tmp_path / 'report.html').exists()


def test_the_results_store_resumes_and_refuses_another_spec(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path, {'experiments': ['hold']})
    store.add(synthetic(5).to_dict('records'))
    store.flush()
    again = ResultsStore(tmp_path, {'experiments': ['hold']})
    assert again.done_ids() == {0, 1, 2, 3, 4}
    assert pd.read_csv(tmp_path / RESULTS_CSV).shape[0] == 5
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / RESULTS_PARQUET), again.frame())
    with pytest.raises(ResumeError, match='holds the results of another spec'):
        ResultsStore(tmp_path, {'experiments': ['y_sine']})


def test_the_tuned_params_file_is_one_the_controller_node_accepts() -> None:
    text = params_yaml('asmc', {'gain.k_gain.y': 35.0, 'gain.lambda_gain': 12.0})
    params = yaml.safe_load(text)['controller']['ros__parameters']
    assert params['k_gain'] == [20.0, 35.0, 20.0, 20.0, 20.0, 20.0]
    assert params['lambda_gain'] == [12.0] * 6
    for name, value in params.items():
        check_value(name, value)
