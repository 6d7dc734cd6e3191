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
from positioner_analysis.report import SOURCES_TEXT, relative_link
from positioner_analysis.types import LEGACY_SOURCES, SOURCES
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
ROTATIONS = ('psi_rms_tracking_error', 'phi_rms_tracking_error', 'theta_rms_tracking_error')
"""The rotations' RMS tracking error over the experiment's main window, for every experiment."""
SCALE = {'m': (1e6, 'um'), 'W': (1e3, 'mW'), 's': (1.0, 's'), 'rad': (1e6, 'urad')}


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
            if m['name'] == name and LEGACY_SOURCES.get(m['source'], m['source']) == source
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
    """The experiment's table: each metric from the raw sensors, the estimate and the truth.

    The verdict against the paper is taken from the raw sensors (as the paper measured), or
    from the estimate (marked so) when the run has no raw samples.
    """
    names: list[str] = []
    for m in result.metrics.get('metrics', []):
        if m.get('paper') is not None and m['name'] not in names:
            names.append(m['name'])
    extra = (*EXTRA.get(result.request.name, ()), *ROTATIONS, *START_PEAKS)
    names += [n for n in extra if n not in names]
    lines = [
        '| metric | ours (raw sensors) | ours (estimate) | ours (truth) | paper | vs paper '
        '| window |',
        '| --- | --- | --- | --- | --- | --- | --- |',
    ]
    for name in names:
        found = [_metric(result, name, source) for source in SOURCES]
        ref = next((m for m in found if m is not None), None)
        if ref is None:
            continue
        unit = ref['unit']
        raw, estimate = found[0], found[1]
        verdict = _verdict(raw) if raw is not None else _verdict(estimate)
        if raw is None and verdict != '-':
            verdict += ' (estimate)'
        values = ' | '.join(_fmt(None if m is None else float(m['value']), unit) for m in found)
        lines.append(
            f'| {name} | {values} | {_fmt(ref.get("paper"), unit)} | {verdict} '
            f'| {ref.get("window") or "-"} |'
        )
    return lines


def _raw_missing(result: ExperimentResult) -> list[str]:
    """A sentence when the run has no raw sensor metrics (its reason from metrics.json)."""
    for item in result.metrics.get('not_computed', []):
        if item.get('name') == '*' and item.get('source') == 'raw':
            return ['', f'No raw-sensor column: {item.get("reason", "")}.']
    return []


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
        f'Total wall time {wall_s:.1f} s. Each experiment ran closed loop in lockstep sim '
        f'time. Metrics from three sources: {SOURCES_TEXT}',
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
            *_raw_missing(r),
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
