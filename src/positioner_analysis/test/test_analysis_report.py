"""metrics.json schema and round trip, reports with plots, CSV / DataFrame export, comparisons."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from positioner_analysis import (
    OptionalDependencyError,
    RunData,
    compute_metrics,
    read_metrics_json,
    write_metrics_json,
)
from positioner_analysis.export import to_dataframe, write_timeseries_csv
from positioner_analysis.outputs import make_run_dir, write_run_outputs
from positioner_analysis.report import compare_runs, format_value

PNG = b'\x89PNG\r\n\x1a\n'


def spiral_run(contour_offset_m: float, seed: int = 5, rise_m: float = 0.0) -> RunData:
    """A spiral (0.1 Hz, growing to 0.5 mm, Z rising by ``rise_m``), the pose offset in Z.

    With ``rise_m = 0`` the path lies in a plane and the contour error is the offset exactly.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 22.0, 2e-3)
    s = np.clip((t - 1.0) / 20.0, 0.0, 1.0)
    a = 2 * np.pi * 0.1 * np.maximum(t - 1.0, 0.0)
    sp = np.zeros((t.size, 6))
    sp[:, 0] = 0.5e-3 * s * np.cos(a)
    sp[:, 1] = 0.5e-3 * s * np.sin(a)
    sp[:, 2] = 2e-3 + rise_m * s
    pose = sp.copy()
    pose[:, 2] += contour_offset_m
    currents = np.abs(rng.normal(0.05, 0.005, (t.size, 8)))
    return RunData.from_arrays(
        t,
        pose,
        sp,
        currents=currents,
        truth_pose=sp.copy(),
        status={'norm_a_hat': np.linspace(0, 2, t.size)},
        experiment='spiral',
        controller='asmc',
    )


@pytest.mark.parametrize('offset_m', [10e-6, 30e-6])
def test_spiral_run_folder_has_report_plots_csv_and_metrics(
    tmp_path: Path, offset_m: float
) -> None:
    folder = make_run_dir(tmp_path / 'runs', 'spiral')
    report = write_run_outputs(folder, spiral_run(offset_m), 'spiral', 'asmc')
    assert report == folder / 'report.md'
    assert folder.name.endswith('Z-spiral')
    for name in ('pose', 'tracking_error', 'path', 'coil_currents', 'adaptive_norms'):
        data = (folder / 'plots' / f'{name}.png').read_bytes()
        assert data[:8] == PNG and len(data) > 5000
    text = report.read_text('utf8')
    assert '| contour_rms_error |' in text and '24 um' in text
    assert ('pass' if offset_m <= 24e-6 else 'FAIL') in text.split('All metrics')[0]
    result = read_metrics_json(folder / 'metrics.json')
    assert result.value('contour_rms_error') == pytest.approx(offset_m, rel=1e-3)
    assert result.value('contour_rms_error', 'truth') == pytest.approx(0.0, abs=1e-9)
    assert '<table>' in (folder / 'report.html').read_text('utf8')


def test_metrics_json_round_trips_and_has_the_contract_keys(tmp_path: Path) -> None:
    result = compute_metrics(spiral_run(12e-6, rise_m=0.5e-3))
    path = write_metrics_json(tmp_path / 'metrics.json', result)
    data = json.loads(path.read_text('utf8'))
    assert data['experiment'] == 'spiral' and data['controller'] == 'asmc'
    assert all(set(x) >= {'name', 'unit', 'value', 'paper', 'source'} for x in data['metrics'])
    contour = [x for x in data['metrics'] if x['name'] == 'contour_rms_error']
    assert {x['source'] for x in contour} == {'estimate', 'truth'}
    assert all(x['paper'] == pytest.approx(24e-6) for x in contour)
    assert read_metrics_json(path).metrics == result.metrics


def test_contour_error_of_a_rising_spiral_is_below_the_vertical_offset() -> None:
    result = compute_metrics(spiral_run(20e-6, rise_m=0.5e-3))
    assert 0.5 * 20e-6 < result.value('contour_rms_error') < 20e-6
    assert result.value('z_rms_tracking_error') == pytest.approx(20e-6)


def test_compare_runs_puts_controllers_side_by_side(tmp_path: Path) -> None:
    asmc = compute_metrics(spiral_run(10e-6), controller='asmc')
    pid = compute_metrics(spiral_run(40e-6), controller='pid')
    path = write_metrics_json(tmp_path / 'pid.json', pid)
    table = compare_runs([asmc, path])
    lines = table.splitlines()
    assert lines[0].startswith('| metric | source | spiral/asmc | spiral/pid | paper |')
    row = next(x for x in lines if x.startswith('| contour_rms_error | estimate |'))
    assert row.split('|')[3:6] == [' 10 um ', ' 40 um ', ' 24 um ']


def test_timeseries_csv_and_dataframe_have_the_same_columns(tmp_path: Path) -> None:
    run = spiral_run(10e-6)
    csv = write_timeseries_csv(run, tmp_path / 'timeseries.csv')
    header = csv.read_text('utf8').splitlines()[0].split(',')
    assert header[:4] == ['t_s', 'valid', 'sample_index', 'x'] and 'coil_power_w' in header
    rows = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert rows.shape == (run.n, len(header))
    assert rows[:, header.index('err_z')] == pytest.approx(np.full(run.n, 10e-6))
    if importlib.util.find_spec('pandas') is None:  # pandas is optional: then say so clearly
        with pytest.raises(OptionalDependencyError, match='pip install pandas'):
            to_dataframe(run)
        return
    frame = to_dataframe(run)
    assert list(frame.columns) == header[1:] and frame.index.name == 't_s'
    assert frame['err_z'].to_numpy() == pytest.approx(rows[:, header.index('err_z')])


def test_dataframe_export_without_pandas_says_how_to_get_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, 'pandas', None)
    with pytest.raises(OptionalDependencyError, match='pip install pandas'):
        to_dataframe(spiral_run(1e-6))


@pytest.mark.parametrize(
    ('value', 'unit', 'text'),
    [
        (6.1e-6, 'm', '6.1 um'),
        (0.0477, 'W', '47.7 mW'),
        (2e-3, 'm', '2 mm'),
        (0.5e-3, 's', '500 us'),
        (0.25, '1', '0.25'),
        (None, 'm', '-'),
    ],
)
def test_values_are_shown_in_readable_units(value: float | None, unit: str, text: str) -> None:
    assert format_value(value, unit) == text


@pytest.mark.parametrize(
    ('written', 'read'),
    [('sensors', 'estimate'), ('raw', 'raw'), ('truth', 'truth'), ('recorded', 'recorded')],
)
def test_an_older_metrics_json_sensors_source_reads_as_the_estimate(
    tmp_path: Path, written: str, read: str
) -> None:
    item = {'name': 'y_rms_tracking_error', 'unit': 'm', 'value': 1e-6, 'source': written}
    data = {'experiment': 'y_sine', 'controller': 'asmc', 'metrics': [item]}
    (tmp_path / 'metrics.json').write_text(json.dumps(data), 'utf8')
    result = read_metrics_json(tmp_path / 'metrics.json')
    assert [x.source for x in result.metrics] == [read]
