"""Markdown and HTML reports of a run, the paper comparison table, and multi-run comparison.

Both formats are rendered from one list of blocks (heading, text, list, table, image), so they
always say the same thing.
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import AnalysisError
from .experiments import experiment_spec
from .rundata import AXES
from .types import SOURCES, Metric, MetricsResult, Source

_PREFIXES = {
    'm': ((1e-3, 1e6, 'um'), (1.0, 1e3, 'mm')),
    'rad': ((1e-3, 1e6, 'urad'), (1.0, 1e3, 'mrad')),
    'W': ((1.0, 1e3, 'mW'),),
    's': ((1e-3, 1e6, 'us'), (1.0, 1e3, 'ms')),
}


def relative_link(target: Path | str, report_dir: Path | str) -> str:
    """Link to ``target`` from a report in ``report_dir``: relative to the report, POSIX.

    Both paths may be relative (to the working directory) or absolute; the link resolves from
    the report's folder wherever the report is opened from.
    """
    rel = os.path.relpath(Path(target).resolve(), Path(report_dir).resolve())
    return Path(rel).as_posix()


def format_value(value: float | None, unit: str) -> str:
    """Human text of an SI value, e.g. ``6.1e-06, 'm'`` -> ``6.1 um``."""
    if value is None:
        return '-'
    for limit, scale, shown in _PREFIXES.get(unit, ()):
        if abs(value) < limit:
            return f'{value * scale:.4g} {shown}'
    return f'{value:.4g} {unit}' if unit != '1' else f'{value:.4g}'


SOURCES_TEXT = (
    'raw: the pose solved from each raw sensor sample alone (no filter), as the paper measured; '
    "estimate: the pose estimator's filtered output; truth: the simulator's ground truth."
)


@dataclass(frozen=True)
class Block:
    """One piece of a report: ``kind`` is heading | text | list | table | image."""

    kind: str
    text: str = ''
    rows: tuple[tuple[str, ...], ...] = ()
    level: int = 2


def _value_of(metric: Metric | None) -> float | None:
    return None if metric is None else metric.value


def _pass_text(metric: Metric | None) -> str:
    if metric is None or metric.passed is None:
        return '-'
    return 'pass' if metric.passed else 'FAIL'


def _paper_rows(result: MetricsResult) -> dict[str, tuple[str, float | None]]:
    """Metric name -> (unit, paper figure): the experiment's table, then any other figures."""
    spec = experiment_spec(result.experiment)
    rows: dict[str, tuple[str, float | None]] = {
        x.name: (x.unit, x.paper) for x in spec.metrics if x.paper is not None
    }
    for x in result.metrics:
        if x.paper is not None:
            rows.setdefault(x.name, (x.unit, x.paper))
    return rows


def _found(result: MetricsResult, name: str) -> dict[Source, Metric | None]:
    """The metric ``name`` from each pose source (:data:`SOURCES`), None where absent."""
    return {s: result.get(name, s) for s in SOURCES}


def _first(found: Mapping[Source, Metric | None]) -> Metric | None:
    return next((x for x in found.values() if x is not None), None)


def paper_table(result: MetricsResult) -> Block:
    """Table of the metrics with a paper figure: ours (raw, estimate, truth), paper, pass.

    ``raw`` is the pose solved from each raw sensor sample, as the paper measured; the ratio
    to the paper is taken from it (``-`` when the run has no raw samples).
    """
    rows: list[tuple[str, ...]] = [
        (
            'metric',
            *(f'ours ({s})' for s in SOURCES),
            'paper',
            'ratio (raw)',
            *(f'pass ({s})' for s in SOURCES),
            'window',
        )
    ]
    for name, (unit, paper) in _paper_rows(result).items():
        found = _found(result, name)
        raw, ref = found['raw'], _first(found)
        ratio = raw.ratio if raw is not None else None
        rows.append(
            (
                name,
                *(format_value(_value_of(x), unit) for x in found.values()),
                format_value(paper, unit),
                '-' if ratio is None else f'{ratio:.3g}',
                *(_pass_text(x) for x in found.values()),
                ref.window if ref is not None else '-',
            )
        )
    return Block('table', rows=tuple(rows))


def _axis_table(result: MetricsResult, suffix: str, what: str) -> Block | None:
    """Per axis (translations in um, rotations in urad), the metric ``<axis>_<suffix>``."""
    rows: list[tuple[str, ...]] = [('axis', *(f'{what} ({s})' for s in SOURCES), 'window')]
    for axis in AXES:
        found = _found(result, f'{axis}_{suffix}')
        ref = _first(found)
        if ref is not None:
            rows.append(
                (
                    axis,
                    *(format_value(_value_of(x), ref.unit) for x in found.values()),
                    ref.window,
                )
            )
    return Block('table', rows=tuple(rows)) if len(rows) > 1 else None


def start_table(result: MetricsResult) -> Block | None:
    """Per-axis peak error at the start (take-off transient), from each source, or None."""
    return _axis_table(result, 'start_peak_error', 'peak')


def axis_rms_table(result: MetricsResult) -> Block | None:
    """Per-axis RMS tracking error (x, y, z and the rotations psi, phi, theta), each source."""
    return _axis_table(result, 'rms_tracking_error', 'RMS')


def windows_table(result: MetricsResult) -> Block:
    """Every window the metrics use: words, span [s], length [s], sources, how many metrics."""
    rows: list[tuple[str, ...]] = [
        ('window', 'from [s]', 'to [s]', 'length [s]', 'sources', 'metrics')
    ]
    for w in result.windows():
        start, end = w['start_s'], w['end_s']
        known = start is not None and end is not None
        rows.append(
            (
                w['window'],
                f'{start:.3f}' if start is not None else '-',
                f'{end:.3f}' if end is not None else '-',
                f'{end - start:.3f}' if known else '-',
                ', '.join(w['sources']),
                str(len(w['metrics'])),
            )
        )
    return Block('table', rows=tuple(rows))


def metrics_table(result: MetricsResult) -> Block:
    """Table of every metric: name, unit, raw, estimate, truth, recorded, window."""
    sources: tuple[Source, ...] = (*SOURCES, 'recorded')
    rows: list[tuple[str, ...]] = [('metric', 'unit', *sources, 'window')]
    for name in dict.fromkeys(x.name for x in result.metrics):
        found = {s: result.get(name, s) for s in sources}
        ref = _first(found)
        if ref is None:
            continue
        rows.append(
            (
                name,
                ref.unit,
                *(format_value(_value_of(x), ref.unit) for x in found.values()),
                ref.window,
            )
        )
    return Block('table', rows=tuple(rows))


def report_blocks(
    result: MetricsResult, plots: Mapping[str, Path], base: Path, skipped: Sequence[str] = ()
) -> list[Block]:
    """The report of one run as blocks; image links are relative to ``base`` (its folder)."""
    blocks = [
        Block('heading', f'Run report: {result.experiment} ({result.controller or "?"})', level=1),
        Block('text', f'Run: {result.run or "-"}'),
    ]
    if _paper_rows(result):
        blocks += [Block('heading', 'Against the paper'), paper_table(result)]
    axes = axis_rms_table(result)
    if axes is not None:
        blocks += [
            Block('heading', 'Tracking error per axis'),
            Block('text', SOURCES_TEXT),
            axes,
        ]
    start = start_table(result)
    if start is not None:
        blocks += [
            Block('heading', 'Start transient (take-off)'),
            Block('text', 'Largest |pose - setpoint| per axis at the start of the run.'),
            start,
        ]
    blocks += [
        Block('heading', 'Windows'),
        Block('text', 'Each metric is taken over one of these spans of run time.'),
        windows_table(result),
        Block('heading', 'All metrics (SI values, shown scaled)'),
        metrics_table(result),
    ]
    if result.not_computed:
        blocks += [
            Block('heading', 'Not computed'),
            Block('list', rows=tuple((str(x),) for x in result.not_computed)),
        ]
    if result.notes or skipped:
        blocks += [
            Block('heading', 'Data notes'),
            Block('list', rows=tuple((x,) for x in (*result.notes, *skipped))),
        ]
    if plots:
        blocks.append(Block('heading', 'Plots'))
        for name, path in plots.items():
            blocks.append(Block('image', name, rows=((relative_link(path, base),),)))
    return blocks


def _md_row(cells: Sequence[str]) -> str:
    return '| ' + ' | '.join(c.replace('|', '\\|') for c in cells) + ' |'


def render_markdown(blocks: Sequence[Block]) -> str:
    """Markdown text of the blocks."""
    out: list[str] = []
    for b in blocks:
        if b.kind == 'heading':
            out.append('#' * b.level + ' ' + b.text)
        elif b.kind == 'text':
            out.append(b.text)
        elif b.kind == 'list':
            out.append('\n'.join(f'- {r[0]}' for r in b.rows))
        elif b.kind == 'table':
            head, *body = b.rows
            out.append(
                '\n'.join(
                    [_md_row(head), _md_row(['---'] * len(head)), *(_md_row(r) for r in body)]
                )
            )
        elif b.kind == 'image':
            out.append(f'![{b.text}]({b.rows[0][0]})')
    return '\n\n'.join(out) + '\n'


def render_html(blocks: Sequence[Block], title: str) -> str:
    """A standalone HTML page of the blocks (images referenced by relative path)."""
    e = html.escape
    out = [
        f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{e(title)}</title>',
        '<style>body{font-family:sans-serif;max-width:1100px;margin:auto}'
        'table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px}'
        'img{max-width:100%}</style></head><body>',
    ]
    for b in blocks:
        if b.kind == 'heading':
            out.append(f'<h{b.level}>{e(b.text)}</h{b.level}>')
        elif b.kind == 'text':
            out.append(f'<p>{e(b.text)}</p>')
        elif b.kind == 'list':
            out.append('<ul>' + ''.join(f'<li>{e(r[0])}</li>' for r in b.rows) + '</ul>')
        elif b.kind == 'table':
            head, *body = b.rows
            out.append(
                '<table><tr>'
                + ''.join(f'<th>{e(c)}</th>' for c in head)
                + '</tr>'
                + ''.join('<tr>' + ''.join(f'<td>{e(c)}</td>' for c in r) + '</tr>' for r in body)
                + '</table>'
            )
        elif b.kind == 'image':
            out.append(f'<h3>{e(b.text)}</h3><img src="{e(b.rows[0][0])}" alt="{e(b.text)}">')
    return '\n'.join([*out, '</body></html>']) + '\n'


def _as_result(item: MetricsResult | Mapping[str, Any] | Path | str) -> MetricsResult:
    if isinstance(item, MetricsResult):
        return item
    if isinstance(item, Mapping):
        return MetricsResult.from_dict(dict(item))
    try:
        return MetricsResult.from_dict(json.loads(Path(item).read_text('utf8')))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AnalysisError(f'{item} is not a readable metrics.json: {exc}') from exc


def compare_runs(
    results: Sequence[MetricsResult | Mapping[str, Any] | Path | str],
    labels: Sequence[str] | None = None,
    names: Sequence[str] | None = None,
) -> str:
    """Markdown table of several runs side by side (e.g. ASMC vs PID vs SMC).

    Parameters
    ----------
    results
        MetricsResult objects, metrics.json dicts or metrics.json paths.
    labels
        Column titles; default ``<experiment>/<controller>``.
    names
        Only these metric names (default: all, in order of first appearance).

    Returns
    -------
    str
        Rows: (metric, source); columns: each run, then the paper figure.
    """
    runs = [_as_result(r) for r in results]
    titles = (
        list(labels) if labels is not None else [f'{r.experiment}/{r.controller}' for r in runs]
    )
    if len(titles) != len(runs):
        raise AnalysisError(f'compare_runs got {len(runs)} runs but {len(titles)} labels')
    keys = dict.fromkeys(
        (x.name, x.source) for r in runs for x in r.metrics if names is None or x.name in names
    )
    rows: list[tuple[str, ...]] = [('metric', 'source', *titles, 'paper')]
    for name, source in keys:
        found = [r.get(name, source) for r in runs]
        ref = next(x for x in found if x is not None)
        rows.append(
            (
                name,
                source,
                *(format_value(_value_of(x), ref.unit) for x in found),
                format_value(ref.paper, ref.unit),
            )
        )
    return render_markdown([Block('table', rows=tuple(rows))])
