"""Campaign benchmark: 200 runs of the 5 s hold on 1 vs 2 local Dask workers, and the per-run
overhead of a campaign against the bare batch loop.

The bare loop is :func:`positioner_campaign.closed_loop.run_row` called in this process on the
same runs, one after the other; the campaigns are :func:`run_campaign` on a LocalCluster of 1
and of 2 worker processes (one thread each), timed from the first submission to the last row
written (the cluster start and the workers' kernel warm-up are not counted). Overhead = the
1-worker campaign's wall time per run / the bare loop's - 1.

Environment: ``BENCH_CAMPAIGN_RUNS`` (default 200), ``BENCH_CAMPAIGN_HOLD_S`` (default 5).

``run()`` returns rows {'name', 'value', 'unit', 'target', 'note'}.
"""

from __future__ import annotations

import io
import os
import tempfile
import time
from pathlib import Path
from typing import Any


def _spec(runs: int, hold_s: float) -> Any:
    from positioner_campaign.spec import parse_spec

    return parse_spec(
        {
            'name': 'bench_campaign',
            'seed': 0,
            'runs': runs,
            'experiments': {'hold': {'duration_s': hold_s}},
            'controllers': ['asmc'],
            'random': {
                'mass_scale': {'distribution': 'uniform', 'low': 1.0, 'high': 1.2},
                'k_u_scale': {'distribution': 'uniform', 'low': 0.9, 'high': 1.1},
                'noise_rms_m': {'distribution': 'loguniform', 'low': 1e-8, 'high': 1e-6},
            },
        }
    )


def _campaign_wall_s(spec: Any, workers: int) -> float:
    from positioner_campaign.campaign import run_campaign
    from positioner_campaign.execute import dask_client

    with dask_client(workers=workers) as client, tempfile.TemporaryDirectory() as out:
        client.wait_for_workers(workers)
        start = time.perf_counter()
        outcome = run_campaign(spec, Path(out), client, io.StringIO(), report=False)
        wall = time.perf_counter() - start
    if outcome.failed:
        raise RuntimeError(f'{outcome.failed} runs failed in the benchmark campaign')
    return wall


def run() -> list[dict[str, Any]]:
    """The benchmark rows."""
    from positioner_campaign.closed_loop import run_row, warm_up

    runs = int(os.environ.get('BENCH_CAMPAIGN_RUNS', '200'))
    hold_s = float(os.environ.get('BENCH_CAMPAIGN_HOLD_S', '5'))
    spec = _spec(runs, hold_s)
    warm_up()
    start = time.perf_counter()
    for item in spec.expand():
        run_row(item)
    bare = time.perf_counter() - start
    one = _campaign_wall_s(spec, 1)
    two = _campaign_wall_s(spec, 2)
    label = f'{runs} x {hold_s:g} s hold (ASMC)'
    return [
        {
            'name': f'{label}: bare batch loop, per run',
            'value': bare / runs * 1e3,
            'unit': 'ms',
            'target': '',
            'note': 'run_row in one process, one run after the other',
        },
        {
            'name': f'{label}: campaign on 1 local worker',
            'value': one,
            'unit': 's',
            'target': '',
            'note': 'first submission to last row written (cluster start not counted)',
        },
        {
            'name': f'{label}: campaign on 2 local workers',
            'value': two,
            'unit': 's',
            'target': '',
            'note': 'same runs, bit-identical rows',
        },
        {
            'name': f'{label}: speed-up 2 vs 1 workers',
            'value': one / two,
            'unit': 'x',
            'target': '>= 1.8',
            'note': f'{os.cpu_count()} cores; shared machine',
        },
        {
            'name': f'{label}: per-run overhead vs bare loop (1 worker)',
            'value': (one / bare - 1.0) * 100.0,
            'unit': '%',
            'target': '<= 10',
            'note': 'Dask task, pickling, results store writes',
        },
    ]
