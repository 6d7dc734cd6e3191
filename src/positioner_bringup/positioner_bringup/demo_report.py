"""The demo's combined report: the paper's three experiments, our metrics next to its figures.

``runs/<UTC time>-demo/`` holds one run folder per experiment and ``report.md`` (pure, no
rclpy). Its links (each run's report and plots) are relative to ``report.md``, so they resolve
wherever the folder is and whatever the working directory was.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from positioner_analysis.outputs import make_run_dir
from positioner_analysis.report import relative_link
from positioner_bringup.experiment import ExperimentResult

FIGURES = {
    'z_ramp': 'sec. 5.1, Fig. 6: Z ramp 0 -> 2 mm; X, Y steady-state errors within +-8 um; '
    'hover power 4 x 0.055^2 A^2 x 3.94 Ohm = 47.7 mW',
    'y_sine': 'sec. 5.2, Fig. 7: Y sine at 0.25 Hz; RMS tracking error 6.1 um',
    'spiral': 'sec. 5.2, Fig. 8: 3-D spiral at 0.1 Hz, final amplitude 0.5 mm; RMS contour '
    'error 24 um',
}
EXTRA = {
    'z_ramp': ('z_steady_state_error_max', 'z_settling_time', 'z_overshoot'),
    'y_sine': ('y_max_tracking_error', 'y_tracking_lag'),
    'spiral': ('contour_max_error',),
}
START_PEAKS = ('x_start_peak_error', 'y_start_peak_error', 'z_start_peak_error')
"""The take-off transient, shown for every experiment."""
SCALE = {'m': (1e6, 'um'), 'W': (1e3, 'mW'), 's': (1.0, 's'), 'rad': (1e3, 'mrad')}


def demo_dir(runs_dir: Path) -> Path:
    """A new ``<runs_dir>/<UTC time>-demo/``."""
    return make_run_dir(runs_dir, 'demo')


def _fmt(value: float | None, unit: str) -> str:
    if value is None:
        return '-'
    factor, shown = SCALE.get(unit, (1.0, unit))
    return f'{value * factor:.3g} {shown}'


def _metric(result: ExperimentResult, name: str, source: str) -> dict[str, Any] | None:
    return next(
        (
            m
            for m in result.metrics.get('metrics', [])
            if m['name'] == name and m['source'] == source
        ),
        None,
    )


def _verdict(metric: dict[str, Any] | None) -> str:
    if metric is None or metric.get('paper') in (None, 0):
        return '-'
    ratio = metric['value'] / metric['paper']
    ok = (
        abs(ratio - 1.0) <= metric.get('rel_tol', 0.25)
        if metric.get('compare') == 'close'
        else ratio <= 1.0
    )
    return 'meets' if ok else 'misses'


def _rows(result: ExperimentResult) -> list[str]:
    names = [
        m['name']
        for m in result.metrics.get('metrics', [])
        if m.get('paper') is not None and m['source'] == 'sensors'
    ]
    names += [n for n in (*EXTRA.get(result.request.name, ()), *START_PEAKS) if n not in names]
    lines = [
        '| metric | ours (estimate) | ours (true pose) | paper | vs paper | window |',
        '| --- | --- | --- | --- | --- | --- |',
    ]
    for name in names:
        ours, truth = _metric(result, name, 'sensors'), _metric(result, name, 'truth')
        ref = ours or truth
        if ref is None:
            continue
        unit = ref['unit']
        ours_v = None if ours is None else float(ours['value'])
        truth_v = None if truth is None else float(truth['value'])
        lines.append(
            f'| {name} | {_fmt(ours_v, unit)} | '
            f'{_fmt(truth_v, unit)} | {_fmt(ref.get("paper"), unit)} '
            f'| {_verdict(ours)} | {ref.get("window") or "-"} |'
        )
    return lines


def _completeness(result: ExperimentResult) -> list[str]:
    """The bag completeness line of one experiment (``metrics.json`` ``bag_completeness``)."""
    from positioner_analysis.completeness import completeness_summary, rows_from_dicts

    rows = rows_from_dicts(result.metrics.get('bag_completeness') or [])
    line = completeness_summary(rows)
    return ['', line[0].upper() + line[1:] + '.'] if rows else []


def write_demo_report(folder: Path, results: Sequence[ExperimentResult], wall_s: float) -> Path:
    """Write ``folder/report.md``; returns its path."""
    lines = [
        "# positioner demo: the paper's experiments on the simulated stage",
        '',
        f'Total wall time {wall_s:.1f} s. Each experiment ran closed loop over DDS in '
        'lockstep sim time; "estimate" metrics use the pose estimator\'s output (what the '
        'paper\'s sensors saw), "true pose" the simulator\'s ground truth.',
        '',
        '| experiment | controller | topology | sim time | wall time | loop rate |',
        '| --- | --- | --- | --- | --- | --- |',
    ]
    for r in results:
        rate = f'{r.loop_rate_hz:.0f} samples/s' if r.loop_rate_hz else '-'
        lines.append(
            f'| {r.request.name} | {r.request.controller} | {r.request.topology} | '
            f'{r.sim_s:.2f} s | {r.wall_s:.1f} s | {rate} |'
        )
    for r in results:
        rel = relative_link(r.run_dir, folder)
        lines += [
            '',
            f'## {r.request.name}',
            '',
            f'Paper: {FIGURES.get(r.request.name, "")}.',
            '',
            *_rows(r),
            '',
            f'Run folder: [{rel}]({rel}/report.md) (bag, plots, metrics.json, logs).',
        ]
        lines += _completeness(r)
        for plot in ('pose', 'tracking_error', 'path', 'coil_currents'):
            if (r.run_dir / 'plots' / f'{plot}.png').is_file():
                lines.append(f'![{r.request.name} {plot}]({rel}/plots/{plot}.png)')
        notes = r.metrics.get('notes', [])
        if notes:
            lines += ['', 'Notes: ' + '; '.join(str(n) for n in notes[:5])]
    report = folder / 'report.md'
    report.write_text('\n'.join(lines) + '\n', 'utf8')
    return report
