"""Every metric says its window; the start transient is reported (synthetic runs, exact values)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from positioner_analysis import AnalysisError, RunData, Window, compute_metrics
from positioner_analysis.experiments import START, START_S
from positioner_analysis.outputs import write_run_outputs
from positioner_analysis.plots import metric_windows
from positioner_analysis.report import windows_table
from positioner_analysis.types import MetricsResult

DT = 1e-3
PEAK_Z_M = 130e-6
"""Take-off transient on z: a triangle peaking at t = 0.1 s."""
STEADY = {'x': 3e-6, 'y': 1e-6, 'z': 4e-6}
"""Constant errors after the start [m]."""
PEAK_Y_M = 20e-6
"""A y excursion during the take-off, t in [0.5, 0.6] s."""
TRUTH_SCALE = 0.5
"""The truth's error is this fraction of the estimate's."""


def take_off_error(t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Known pose errors ``(n, 6)``: start transient on z and y, then constant steady errors."""
    err = np.zeros((t.size, 6))
    err[:, 0] = STEADY['x']
    err[:, 1] = np.where((t >= 0.5) & (t <= 0.6), -PEAK_Y_M, STEADY['y'])
    triangle = PEAK_Z_M * np.clip(1.0 - np.abs(t - 0.1) / 0.05, 0.0, None)
    err[:, 2] = np.where(t >= 1.0, STEADY['z'], triangle)
    return err


def take_off_run(experiment: str = 'z_ramp', duration_s: float = 10.0) -> RunData:
    """Z ramp 0 -> 2 mm over [0, 2] s, then a hold to ``duration_s``; errors from above."""
    t = np.round(np.arange(0.0, duration_s + DT / 2, DT), 9)
    sp = np.zeros((t.size, 6))
    sp[:, 2] = 2e-3 * np.clip(t / 2.0, 0.0, 1.0)
    err = take_off_error(t)
    return RunData.from_arrays(
        t,
        sp + err,
        sp,
        truth_pose=sp + TRUTH_SCALE * err,
        currents=np.full((t.size, 8), 0.05),
        experiment=experiment,
        controller='asmc',
    )


START_TEXT = 'start (take-off and settling), first 3 s: t = 0.000 .. 3.000 s'


@pytest.mark.parametrize(
    ('axis', 'peak_m'),
    [('x', STEADY['x']), ('y', PEAK_Y_M), ('z', PEAK_Z_M), ('psi', 0.0)],
)
@pytest.mark.parametrize(('source', 'scale'), [('estimate', 1.0), ('truth', TRUTH_SCALE)])
def test_start_peak_error_is_the_take_off_peak_of_each_axis_and_source(
    axis: str, peak_m: float, source: str, scale: float
) -> None:
    result = compute_metrics(take_off_run())
    metric = result.get(f'{axis}_start_peak_error', source)  # type: ignore[arg-type]
    assert metric is not None
    assert metric.value == pytest.approx(scale * peak_m, rel=1e-9, abs=1e-15)
    assert metric.window == START_TEXT
    assert (metric.window_start_s, metric.window_end_s) == (0.0, START_S)


@pytest.mark.parametrize('experiment', ['z_ramp', 'y_sine', 'spiral', 'hold'])
def test_every_experiment_reports_the_start_transient(experiment: str) -> None:
    result = compute_metrics(take_off_run(experiment))
    assert result.value('z_start_peak_error') == pytest.approx(PEAK_Z_M, rel=1e-9)


@pytest.mark.parametrize(
    ('name', 'value', 'window'),
    [
        (
            'xy_steady_state_error_max',
            max(STEADY['x'], STEADY['y']),
            'steady state (final hold), last 2 s: t = 8.000 .. 10.000 s',
        ),
        (
            'z_steady_state_error_max',
            STEADY['z'],
            'steady state (final hold), last 2 s: t = 8.000 .. 10.000 s',
        ),
        ('z_overshoot', STEADY['z'], 'steady state (final hold): t = 2.000 .. 10.000 s'),
        (
            'x_max_tracking_error',
            STEADY['x'],
            'steady state (final hold), last 2 s: t = 8.000 .. 10.000 s',
        ),
    ],
)
def test_z_ramp_steady_state_metrics_keep_their_values_and_say_their_window(
    name: str, value: float, window: str
) -> None:
    metric = compute_metrics(take_off_run('z_ramp')).get(name)
    assert metric is not None
    assert metric.value == pytest.approx(value, rel=1e-9)
    assert metric.window == window


def test_generic_run_metrics_say_they_cover_the_whole_run_take_off_included() -> None:
    result = compute_metrics(take_off_run('hold'))
    z_max = result.get('z_max_tracking_error')
    assert z_max is not None and z_max.value == pytest.approx(PEAK_Z_M, rel=1e-9)
    assert z_max.window == 'whole run: t = 0.000 .. 10.000 s'
    steady = result.get('steady_state_error_max')
    assert steady is not None and steady.value == pytest.approx(STEADY['z'], rel=1e-9)
    assert steady.window.startswith('steady state (final hold), last 2 s: t = 8.000')


def test_run_level_metrics_say_whole_run_with_the_span() -> None:
    result = compute_metrics(take_off_run())
    power = result.get('max_coil_power', 'recorded')
    assert power is not None
    assert power.window == 'whole run: t = 0.000 .. 10.000 s'
    assert (power.window_start_s, power.window_end_s) == (0.0, 10.0)


def test_a_run_shorter_than_the_start_window_reports_its_own_span() -> None:
    metric = compute_metrics(take_off_run('hold', duration_s=1.5)).get('z_start_peak_error')
    assert metric is not None and metric.value == pytest.approx(PEAK_Z_M, rel=1e-9)
    assert metric.window == 'start (take-off and settling), first 3 s: t = 0.000 .. 1.500 s'


def test_metrics_json_lists_each_window_with_its_span_and_metrics(tmp_path: Path) -> None:
    write_run_outputs(tmp_path, take_off_run(), 'z_ramp', 'asmc')
    data = json.loads((tmp_path / 'metrics.json').read_text('utf8'))
    assert all({'window_start_s', 'window_end_s'} <= set(x) for x in data['metrics'])
    windows = {w['window']: w for w in data['windows']}
    start = windows[START_TEXT]
    assert (start['start_s'], start['end_s']) == (0.0, 3.0)
    assert start['sources'] == ['estimate', 'truth']
    assert 'z_start_peak_error' in start['metrics']
    steady = windows['steady state (final hold), last 2 s: t = 8.000 .. 10.000 s']
    assert (steady['start_s'], steady['end_s']) == (8.0, 10.0)
    assert 'xy_steady_state_error_max' in steady['metrics']
    assert sum(len(w['metrics']) for w in data['windows']) >= len(
        {(x['name'], x['window']) for x in data['metrics']}
    )


@pytest.mark.parametrize(
    'row',
    [
        f'| z | - | 130 um | 65 um | {START_TEXT} |',
        f'| y | - | 20 um | 10 um | {START_TEXT} |',
        f'| {START_TEXT} | 0.000 | 3.000 | 3.000 | estimate, truth | 6 |',
        '| steady state (final hold), last 2 s: t = 8.000 .. 10.000 s | 8.000 | 10.000 | 2.000 |',
        '| whole run: t = 0.000 .. 10.000 s | 0.000 | 10.000 | 10.000 | recorded |',
    ],
)
def test_report_shows_the_start_transient_and_the_windows(tmp_path: Path, row: str) -> None:
    text = write_run_outputs(tmp_path, take_off_run(), 'z_ramp', 'asmc').read_text('utf8')
    assert '## Start transient (take-off)' in text and '## Windows' in text
    assert row in text


@pytest.mark.parametrize(
    'kwargs', [{'first_s': 0.0}, {'first_s': -1.0}, {'last_s': 0.0}, {'skip_s': -1.0}]
)
def test_windows_with_non_positive_lengths_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(AnalysisError, match='Window'):
        Window('run', **kwargs)  # type: ignore[arg-type]


def test_the_start_window_is_the_first_seconds_of_the_run() -> None:
    assert START.describe() == 'start (take-off and settling), first 3 s'


@pytest.mark.parametrize(
    ('experiment', 'main'),
    [
        ('z_ramp', ('steady state (final hold), last 2 s', 8.0, 10.0)),
        ('hold', ('whole run', 0.0, 10.0)),
    ],
)
def test_tracking_error_plot_marks_the_start_and_main_windows(
    experiment: str, main: tuple[str, float, float]
) -> None:
    windows = metric_windows(take_off_run(experiment))
    assert windows == {
        'start': ('start (take-off and settling), first 3 s', 0.0, 3.0),
        'main': main,
    }


def test_an_older_metrics_json_without_window_spans_still_reads_and_reports() -> None:
    old = {
        'experiment': 'z_ramp',
        'controller': 'asmc',
        'metrics': [
            {'name': 'z_steady_state_error_max', 'unit': 'm', 'value': 4e-6, 'window': 'old'}
        ],
    }
    result = MetricsResult.from_dict(old)
    assert result.windows() == [
        {
            'window': 'old',
            'start_s': None,
            'end_s': None,
            'sources': ['estimate'],
            'metrics': ['z_steady_state_error_max'],
        }
    ]
    assert windows_table(result).rows[1] == ('old', '-', '-', '-', 'estimate', '1')
