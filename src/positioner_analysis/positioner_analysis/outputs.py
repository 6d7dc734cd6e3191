"""One folder per run: ``runs/<UTC time>-<experiment>/`` with the bag and every analysis output.

Layout::

    runs/20250101T120000Z-z_ramp/
        bag/            the rosbag2 recording (written by the recorder)
        metrics.json    see positioner_analysis.evaluate
        timeseries.csv  the aligned series
        report.md, report.html
        plots/*.png
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from pathlib import Path

from positioner_description import Stage, load_stage

from .errors import AnalysisError
from .evaluate import compute_metrics, write_metrics_json
from .export import write_timeseries_csv
from .plots import write_plots
from .report import render_html, render_markdown, report_blocks
from .rundata import RunData

BAG_DIR = 'bag'
METRICS_FILE = 'metrics.json'
TIMESERIES_FILE = 'timeseries.csv'
REPORT_MD = 'report.md'
REPORT_HTML = 'report.html'
PLOTS_DIR = 'plots'


def run_dir_name(experiment: str, now: datetime | None = None) -> str:
    """``<UTC time>-<experiment>``, e.g. ``20250101T120000Z-z_ramp``."""
    if not re.fullmatch(r'[A-Za-z0-9_.-]+', experiment):
        raise AnalysisError(f'experiment name {experiment!r} must be letters, digits, _ . -')
    when = (now or datetime.now(UTC)).astimezone(UTC)
    return f'{when:%Y%m%dT%H%M%SZ}-{experiment}'


def make_run_dir(root: Path | str, experiment: str, now: datetime | None = None) -> Path:
    """Create ``<root>/<UTC time>-<experiment>/``; the bag goes to its ``bag/`` (not created).

    Raises
    ------
    AnalysisError
        The folder exists already.
    """
    path = Path(root) / run_dir_name(experiment, now)
    try:
        path.mkdir(parents=True)
    except FileExistsError as exc:
        raise AnalysisError(
            f'run folder {path} exists already; wait a second or pass now='
        ) from exc
    return path


def write_run_outputs(
    run_dir: Path | str,
    run_data: RunData,
    experiment: str,
    controller: str,
    stage: Stage | None = None,
) -> Path:
    """Compute the metrics and write metrics.json, timeseries.csv, plots, report.md/.html.

    Parameters
    ----------
    run_dir
        The run folder (created if missing).
    run_data
        The run, e.g. ``load_run(run_dir / 'bag')``.
    experiment, controller
        Names written to metrics.json (``z_ramp`` / ``y_sine`` / ``spiral`` use the paper's
        windows and figures).
    stage
        Stage description; default :func:`positioner_description.load_stage`.

    Returns
    -------
    Path
        ``run_dir/report.md``.
    """
    folder = Path(run_dir)
    folder.mkdir(parents=True, exist_ok=True)
    stage = stage or load_stage()
    result = compute_metrics(run_data, experiment, controller, stage)
    write_metrics_json(folder / METRICS_FILE, result)
    write_timeseries_csv(run_data, folder / TIMESERIES_FILE, stage)
    plots, skipped = write_plots(run_data, folder / PLOTS_DIR, experiment, stage)
    blocks = report_blocks(result, plots, folder, skipped)
    (folder / REPORT_HTML).write_text(render_html(blocks, f'{experiment} ({controller})'), 'utf8')
    report = folder / REPORT_MD
    report.write_text(render_markdown(blocks), 'utf8')
    return report
