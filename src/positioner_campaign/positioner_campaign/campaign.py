"""A campaign end to end: expand the spec, skip the runs already in the folder, run the rest on
Dask, write the results as they come, then the report."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import pandas as pd

from positioner_campaign.execute import Progress, run_all
from positioner_campaign.report import write_report
from positioner_campaign.results import ResultsStore
from positioner_campaign.spec import CampaignSpec

FLUSH_EVERY_S = 1.0
"""The results files are rewritten at most this often while runs finish (and at the end)."""


@dataclass(frozen=True)
class CampaignOutcome:
    """What a campaign did: the folder, its table, and how many runs ran now / were skipped."""

    out: Path
    results: pd.DataFrame
    executed: int
    skipped: int
    failed: int
    wall_s: float


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    client: Any,
    stream: TextIO = sys.stderr,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    report: bool = True,
) -> CampaignOutcome:
    """Run ``spec`` on ``client`` into folder ``out`` (resuming it), then write its report.

    ``on_row`` is called with each new row after it is stored (a hook for progress displays);
    an exception it raises stops the campaign with the finished rows written.
    """
    start = time.monotonic()
    store = ResultsStore(out, dict(spec.raw))
    done = store.done_ids()
    todo = [run for run in spec.expand() if run.run_id not in done]
    progress = Progress(len(todo), stream)
    if done:
        stream.write(f'campaign: resuming {out}: {len(done)} runs done, {len(todo)} to run\n')
    last_flush = time.monotonic()

    def keep(row: dict[str, Any]) -> None:
        nonlocal last_flush
        store.add([row])
        progress.update(row)
        if time.monotonic() - last_flush >= FLUSH_EVERY_S:
            store.flush()
            last_flush = time.monotonic()
        if on_row is not None:
            on_row(row)

    try:
        if todo:
            run_all(client, todo, spec.name, keep)
    finally:
        store.flush()
    frame = store.frame()
    if report:
        write_report(spec, frame, Path(out))
    return CampaignOutcome(
        Path(out),
        frame,
        len(todo),
        len(done),
        progress.failed,
        time.monotonic() - start,
    )
