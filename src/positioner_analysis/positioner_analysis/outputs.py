"""One folder per run: ``runs/<UTC time>-<experiment>/`` with the bag and every analysis output.

Layout::

    runs/20250101T120000Z-z_ramp/
        bag/            the rosbag2 recording (written by the recorder)
        metrics.json    see positioner_analysis.evaluate; ``bag_completeness``: the missing
                        sample_index per loop topic (positioner_analysis.completeness)
        timeseries.csv  the aligned series
        report.md, report.html
        plots/*.png
"""

from __future__ import annotations

import json
import re
from datetime import UTC, datetime
from pathlib import Path

from positioner_bag.errors import BagError
from positioner_bag.reader import open_bag
from positioner_description import Stage, load_stage

from .completeness import (
    TopicCompleteness,
    bag_completeness,
    completeness_dicts,
    completeness_rows,
    total_missing,
)
from .errors import AnalysisError
from .evaluate import compute_metrics, write_metrics_json
from .export import write_timeseries_csv
from .plots import write_plots
from .report import Block, render_html, render_markdown, report_blocks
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
    completeness = _bag_completeness(run_data.source)
    if completeness is not None:
        _add_to_metrics_json(folder / METRICS_FILE, completeness)
    write_timeseries_csv(run_data, folder / TIMESERIES_FILE, stage)
    plots, skipped = write_plots(run_data, folder / PLOTS_DIR, experiment, stage)
    blocks = report_blocks(result, plots, folder, skipped)
    if completeness is not None:
        blocks[2:2] = completeness_blocks(completeness)  # right after the title and run path
    (folder / REPORT_HTML).write_text(render_html(blocks, f'{experiment} ({controller})'), 'utf8')
    report = folder / REPORT_MD
    report.write_text(render_markdown(blocks), 'utf8')
    return report


COMPLETENESS_KEY = 'bag_completeness'
"""``metrics.json`` key of the per-topic completeness rows (list of dicts)."""


def _bag_completeness(source: str) -> tuple[TopicCompleteness, ...] | None:
    """The loop topics' completeness of the bag at ``source`` (None: not a readable bag)."""
    try:
        return bag_completeness(open_bag(source))
    except (BagError, AnalysisError, OSError):
        return None


def _add_to_metrics_json(path: Path, rows: tuple[TopicCompleteness, ...]) -> None:
    data = json.loads(path.read_text('utf8'))
    data[COMPLETENESS_KEY] = completeness_dicts(rows)
    path.write_text(json.dumps(data, indent=2) + '\n', 'utf8')


def completeness_blocks(rows: tuple[TopicCompleteness, ...]) -> list[Block]:
    """The report's "Bag completeness" section: heading, one sentence, the table."""
    missing = total_missing(rows)
    summary = (
        'Every sample is in the bag: no sample_index is missing on any loop topic.'
        if missing == 0
        else f'{missing} sample_index values are missing over the loop topics (gaps: between '
        "a topic's first and last index; head / tail: sensor samples before / after them)."
    )
    return [
        Block('heading', 'Bag completeness'),
        Block('text', summary),
        Block('table', rows=completeness_rows(rows)),
    ]
