"""The campaign report: robustness envelope, sensitivity table and scatter plots (Markdown, HTML).

Per experiment and controller: for each error metric the worst case (max), p50 / p95 / p99 and
the mean over the runs that finished (``status == 'ok'``); the Spearman rank correlation of
each varied parameter with the experiment's primary error (``PRIMARY_METRIC``) and one scatter
plot per varied parameter (matplotlib, Agg). All values SI.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np
import pandas as pd

from positioner_campaign.closed_loop import PRIMARY_METRIC
from positioner_campaign.spec import CampaignSpec

ENVELOPE_METRICS = (
    'x_rms_err_m',
    'y_rms_err_m',
    'z_rms_err_m',
    'xy_max_err_m',
    'psi_rms_err_rad',
    'phi_rms_err_rad',
    'theta_rms_err_rad',
    'coil_power_w',
)
STATISTICS = ('worst', 'p50', 'p95', 'p99', 'mean')


def envelope(frame: pd.DataFrame, metrics: tuple[str, ...] = ENVELOPE_METRICS) -> pd.DataFrame:
    """Rows (experiment, controller, metric) with :data:`STATISTICS` over the ok runs."""
    rows = []
    ok = frame[frame['status'] == 'ok']
    for (experiment, controller), group in ok.groupby(['experiment', 'controller'], sort=True):
        for metric in metrics:
            values = group[metric].to_numpy(dtype=float)
            rows.append(
                {
                    'experiment': experiment,
                    'controller': controller,
                    'metric': metric,
                    'runs': len(values),
                    'worst': float(np.max(values)),
                    'p50': float(np.percentile(values, 50)),
                    'p95': float(np.percentile(values, 95)),
                    'p99': float(np.percentile(values, 99)),
                    'mean': float(np.mean(values)),
                }
            )
    return pd.DataFrame(rows)


def statistic(values: np.ndarray, name: str) -> float:
    """One of :data:`STATISTICS` of ``values`` (NaN when empty)."""
    if values.size == 0:
        return math.nan
    if name == 'worst':
        return float(np.max(values))
    if name == 'mean':
        return float(np.mean(values))
    return float(np.percentile(values, float(name[1:])))


def sensitivity(frame: pd.DataFrame, varied: tuple[str, ...]) -> pd.DataFrame:
    """Spearman rank correlation of each varied parameter with the primary error, per group."""
    from scipy.stats import spearmanr

    rows = []
    ok = frame[frame['status'] == 'ok']
    for (experiment, controller), group in ok.groupby(['experiment', 'controller'], sort=True):
        metric = PRIMARY_METRIC[str(experiment)]
        for name in varied:
            x = group[f'p.{name}'].to_numpy(dtype=float)
            y = group[metric].to_numpy(dtype=float)
            constant = len(x) < 3 or np.ptp(x) == 0.0 or np.ptp(y) == 0.0
            rho = math.nan if constant else float(spearmanr(x, y).statistic)
            rows.append(
                {
                    'experiment': experiment,
                    'controller': controller,
                    'metric': metric,
                    'parameter': name,
                    'spearman_rho': rho,
                }
            )
    table = pd.DataFrame(rows)
    if not table.empty:
        table['rank'] = (
            table.assign(strength=table['spearman_rho'].abs())
            .groupby(['experiment', 'controller'])['strength']
            .rank(ascending=False, method='min')
        )
    return table


def scatter_plots(frame: pd.DataFrame, varied: tuple[str, ...], out: Path) -> list[Path]:
    """One PNG per experiment and controller: primary error against each varied parameter."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    paths = []
    out.mkdir(parents=True, exist_ok=True)
    ok = frame[frame['status'] == 'ok']
    for (experiment, controller), group in ok.groupby(['experiment', 'controller'], sort=True):
        if not varied:
            continue
        metric = PRIMARY_METRIC[str(experiment)]
        fig, axes = plt.subplots(1, len(varied), figsize=(3.2 * len(varied), 3.0), squeeze=False)
        for ax, name in zip(axes[0], varied, strict=True):
            ax.scatter(group[f'p.{name}'], group[metric], s=8)
            ax.set_xlabel(name)
            ax.set_ylabel(metric)
            ax.grid(True, alpha=0.3)
        fig.suptitle(f'{experiment}, {controller}: {metric} against each varied parameter')
        fig.tight_layout()
        path = out / f'sensitivity_{experiment}_{controller}.png'
        fig.savefig(path, dpi=80)
        plt.close(fig)
        paths.append(path)
    return paths


def _g4(value: float) -> str:
    return f'{value:.4g}'


def markdown_table(table: pd.DataFrame) -> str:
    """``table`` as a Markdown table (floats to 4 significant digits)."""
    if table.empty:
        return '(none)'
    head = '| ' + ' | '.join(table.columns) + ' |'
    lines = [head, '|' + '---|' * len(table.columns)]
    for row in table.itertuples(index=False):
        cells = [f'{v:.4g}' if isinstance(v, float) else str(v) for v in row]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def write_report(spec: CampaignSpec, frame: pd.DataFrame, out: Path) -> Path:
    """Write ``report.md``, ``report.html`` and ``plots/`` into ``out``; the Markdown path."""
    failed = frame[frame['status'] != 'ok']
    env = envelope(frame)
    sens = sensitivity(frame, spec.varied)
    plots = scatter_plots(frame, spec.varied, out / 'plots')
    worst = []
    ok = frame[frame['status'] == 'ok']
    for (experiment, controller), group in ok.groupby(['experiment', 'controller'], sort=True):
        metric = PRIMARY_METRIC[str(experiment)]
        row = group.iloc[int(np.argmax(group[metric].to_numpy(dtype=float)))]
        params = ', '.join(f'{n} = {row[f"p.{n}"]:.4g}' for n in spec.varied)
        worst.append(
            f'* {experiment}, {controller}: {metric} = {row[metric]:.4g} at run '
            f'{int(row["run_id"])} ({params or "no varied parameter"})'
        )
    parts = [
        f'# Campaign {spec.name}',
        '',
        f'{len(frame)} runs of {spec.run_count}: {len(frame) - len(failed)} ok, '
        f'{len(failed)} failed or diverged. Seed {spec.seed}; varied: '
        f'{", ".join(spec.varied) or "nothing"}; fixed: '
        f'{", ".join(f"{n} = {v}" for n, v in spec.fixed) or "nothing"}. '
        'Errors are true pose - setpoint (m, rad), SI throughout.',
        '',
        '## Worst case',
        '',
        *(worst or ['(no run finished)']),
        '',
        '## Robustness envelope',
        '',
        markdown_table(env),
        '',
        '## Sensitivity (Spearman rank correlation with the primary error)',
        '',
        markdown_table(sens),
        '',
        *(f'![{p.stem}](plots/{p.name})' for p in plots),
    ]
    if len(failed):
        parts += ['', '## Failed runs', '', markdown_table(failed[['run_id', 'status', 'error']])]
    text = '\n'.join(parts) + '\n'
    path = out / 'report.md'
    path.write_text(text, encoding='utf-8')
    body = ''.join(
        [
            f'<h1>Campaign {html.escape(spec.name)}</h1>',
            f'<p>{html.escape(parts[2])}</p><h2>Worst case</h2><ul>',
            *(f'<li>{html.escape(w[2:])}</li>' for w in worst),
            '</ul><h2>Robustness envelope</h2>',
            env.to_html(index=False, float_format=_g4),
            '<h2>Sensitivity</h2>',
            sens.to_html(index=False, float_format=_g4),
            *(f'<p><img src="plots/{p.name}"></p>' for p in plots),
        ]
    )
    (out / 'report.html').write_text(
        f'<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(spec.name)}'
        f'</title></head><body>{body}</body></html>\n',
        encoding='utf-8',
    )
    return path
