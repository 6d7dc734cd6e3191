"""The demo's combined report: links relative to report.md, every metric with its window."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from positioner_bringup.demo_report import write_demo_report
from positioner_bringup.experiment import ExperimentRequest, ExperimentResult

MD_LINK = re.compile(r'\]\(([^)]+)\)')
START = 'start (take-off and settling), first 3 s: t = 0.000 .. 3.000 s'
STEADY = 'steady state (final hold), last 2 s: t = 3.000 .. 5.000 s'


def metric(
    name: str,
    value: float,
    window: str,
    paper: float | None = None,
    source: str = 'estimate',
    unit: str = 'm',
) -> dict[str, Any]:
    return {
        'name': name,
        'unit': unit,
        'value': value,
        'paper': paper,
        'source': source,
        'window': window,
        'compare': 'at_most' if paper is not None else None,
    }


def finished(run_dir: Path) -> ExperimentResult:
    """A finished z_ramp run folder with its report and two plots."""
    (run_dir / 'plots').mkdir(parents=True)
    for name in ('report.md', 'plots/pose.png', 'plots/tracking_error.png'):
        (run_dir / name).write_bytes(b'x')
    metrics = {
        'metrics': [
            metric('xy_steady_state_error_max', 2.5e-6, STEADY, 8e-6, 'raw'),
            metric('xy_steady_state_error_max', 3e-6, STEADY, 8e-6),
            metric('z_start_peak_error', 130e-6, START, source='sensors'),  # older metrics.json
            metric('psi_rms_tracking_error', 4e-6, STEADY, source='raw', unit='rad'),
            metric('psi_rms_tracking_error', 1e-6, STEADY, source='truth', unit='rad'),
        ]
    }
    return ExperimentResult(
        run_dir, run_dir / 'report.md', metrics, 1.0, 1.0, 5.0, 1000.0, ExperimentRequest('z_ramp')
    )


@pytest.mark.parametrize('absolute', [False, True])
def test_demo_report_links_resolve_from_the_report_wherever_the_shell_is(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, absolute: bool
) -> None:
    shell = tmp_path / 'shell'
    shell.mkdir()
    monkeypatch.chdir(shell)
    folder = (tmp_path if absolute else Path('..')) / 'lab' / 'runs' / '20250101T000000Z-demo'
    run = finished(folder / '20250101T000001Z-z_ramp')
    report = write_demo_report(folder, [run], 10.0)
    links = MD_LINK.findall(report.read_text('utf8'))
    assert len(links) == 3
    for link in links:
        assert not Path(link).is_absolute()
        assert (report.parent / link).is_file(), f'{link} does not resolve from {report.parent}'


@pytest.mark.parametrize(
    'row',
    [
        f'| xy_steady_state_error_max | 2.5 um | 3 um | - | 8 um | meets | {STEADY} |',
        f'| z_start_peak_error | - | 130 um | - | - | - | {START} |',
        f'| psi_rms_tracking_error | 4 urad | - | 1 urad | - | - | {STEADY} |',
    ],
)
def test_demo_report_rows_say_their_window_and_show_the_start_transient(
    tmp_path: Path, row: str
) -> None:
    report = write_demo_report(tmp_path, [finished(tmp_path / 'run')], 10.0)
    assert row in report.read_text('utf8')


@pytest.mark.parametrize(
    ('gaps', 'line'),
    [
        (0, 'Bag completeness: every sample recorded (1 loop topics, 0 missing).'),
        (3, 'Bag completeness: 3 sample_index missing: /positioner/state 3 (gaps 3, head 0'),
    ],
)
def test_demo_report_says_how_many_samples_each_bag_missed(
    tmp_path: Path, gaps: int, line: str
) -> None:
    run = finished(tmp_path / 'demo' / '20250101T000001Z-z_ramp')
    row = {'topic': '/positioner/state', 'messages': 100 - gaps, 'first': 0, 'last': 99}
    row |= {'gaps': gaps, 'head': 0, 'tail': 0, 'duplicates': 0, 'missing': gaps}
    run.metrics['bag_completeness'] = [row]
    text = write_demo_report(tmp_path / 'demo', [run], 10.0).read_text('utf8')
    assert line in text


@pytest.mark.parametrize(
    ('not_computed', 'expected'),
    [
        ([{'name': '*', 'source': 'raw', 'reason': 'no raw samples'}], True),
        ([{'name': '*', 'source': 'truth', 'reason': 'no ground truth'}], False),
    ],
)
def test_demo_report_says_when_a_run_has_no_raw_sensor_column(
    tmp_path: Path, not_computed: list[dict[str, str]], expected: bool
) -> None:
    run = finished(tmp_path / 'run')
    run.metrics['not_computed'] = not_computed
    text = write_demo_report(tmp_path, [run], 10.0).read_text('utf8')
    assert ('No raw-sensor column: no raw samples.' in text) is expected
