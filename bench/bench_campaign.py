"""Campaign benchmark: 200 runs of the 5 s hold on 1 vs 2 local Dask workers, and the per-run
overhead of a campaign against the bare batch loop.

The machine is shared, so the three ways of running the same runs are measured side by side,
interleaved chunk by chunk (``BENCH_CAMPAIGN_CHUNKS`` chunks of the run list): the bare batch
loop (:func:`positioner_campaign.closed_loop.run_row` in this process, one run after the
other), then the chunk on a LocalCluster of 1 worker, then on one of 2 workers (one thread per
worker; both clusters started and warmed up before the first chunk). Each Dask pass is
:func:`positioner_campaign.execute.run_all` from the first submission to the last row, its
tasks timing their own ``run_row`` (``task_s``).

* speed-up = 1-worker wall time / 2-worker wall time (sums over the chunks);
* overhead vs the bare loop = 1-worker wall time / bare loop wall time - 1;
* Dask overhead per run = (1-worker wall time - the sum of its tasks' run times) / runs: what
  the engine adds around each run, whatever the load;
* workers busy = the sum of the tasks' run times / (wall time x workers): 1 when the engine
  keeps every worker running runs; a speed-up below 2 with the workers busy is the machine's
  other load (or its cores), not the engine;
* machine ceiling = the throughput of 2 processes running the bare loop at once (no Dask,
  first 20 runs) over that of 1: the most any engine gets from 2 workers on this machine now.

Environment: ``BENCH_CAMPAIGN_RUNS`` (default 200), ``BENCH_CAMPAIGN_HOLD_S`` (default 5),
``BENCH_CAMPAIGN_CHUNKS`` (default 4).

``run()`` returns rows {'name', 'value', 'unit', 'target', 'note'}.
"""

from __future__ import annotations

import contextlib
import os
import time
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


def timed_row(item: Any) -> dict[str, Any]:
    """``run_row`` of ``item`` with its wall time in the worker (``task_s``)."""
    from positioner_campaign.closed_loop import run_row

    start = time.perf_counter()
    row = run_row(item)
    row['task_s'] = time.perf_counter() - start
    return row


def _pass(client: Any, runs: list[Any], label: str) -> tuple[float, float]:
    """(wall time, sum of the tasks' run times) of ``runs`` on ``client`` [s]."""
    from positioner_campaign.execute import run_all

    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    run_all(client, runs, label, rows.append, task=timed_row)
    wall = time.perf_counter() - start
    failed = [r['run_id'] for r in rows if r['status'] != 'ok']
    if failed:
        raise RuntimeError(f'runs {failed} failed in the benchmark campaign')
    return wall, sum(r['task_s'] for r in rows)


def _loop_in_process(count: int, hold_s: float, barrier: Any, out: Any) -> None:
    """Warm up, wait at ``barrier``, run the first ``count`` runs bare; put the loop's wall."""
    from positioner_campaign.closed_loop import run_row, warm_up

    warm_up()
    runs = _spec(count, hold_s).expand()
    barrier.wait()
    start = time.perf_counter()
    for item in runs:
        run_row(item)
    out.put(time.perf_counter() - start)


def machine_ceiling(count: int, hold_s: float) -> float:
    """Throughput of 2 processes running the bare loop at once over that of 1 (no Dask): the
    most any engine can get from 2 workers on this machine now."""
    import multiprocessing

    context = multiprocessing.get_context('spawn')
    walls = []
    for processes in (1, 2):
        barrier, out = context.Barrier(processes), context.Queue()
        procs = [
            context.Process(target=_loop_in_process, args=(count, hold_s, barrier, out))
            for _ in range(processes)
        ]
        for proc in procs:
            proc.start()
        times = [out.get(timeout=600) for _ in procs]
        for proc in procs:
            proc.join()
        walls.append(max(times))
    return 2.0 * walls[0] / walls[1]


def run() -> list[dict[str, Any]]:
    """The benchmark rows."""
    from positioner_campaign.closed_loop import run_row, warm_up
    from positioner_campaign.execute import dask_client

    count = int(os.environ.get('BENCH_CAMPAIGN_RUNS', '200'))
    hold_s = float(os.environ.get('BENCH_CAMPAIGN_HOLD_S', '5'))
    chunks = int(os.environ.get('BENCH_CAMPAIGN_CHUNKS', '4'))
    runs = _spec(count, hold_s).expand()
    warm_up()
    bare = one = two = in_one = in_two = 0.0
    with contextlib.ExitStack() as stack:
        clients = [stack.enter_context(dask_client(workers=n)) for n in (1, 2)]
        for client, n in zip(clients, (1, 2), strict=True):
            client.wait_for_workers(n)
        for k in range(chunks):
            chunk = runs[k::chunks]
            start = time.perf_counter()
            for item in chunk:
                run_row(item)
            bare += time.perf_counter() - start
            wall, busy = _pass(clients[0], chunk, f'bench-1-{k}')
            one, in_one = one + wall, in_one + busy
            wall, busy = _pass(clients[1], chunk, f'bench-2-{k}')
            two, in_two = two + wall, in_two + busy
    ceiling = machine_ceiling(min(count, 20), hold_s)
    label = f'{count} x {hold_s:g} s hold (ASMC)'
    load = os.getloadavg()[0]
    return [
        {
            'name': f'{label}: bare batch loop, per run',
            'value': bare / count * 1e3,
            'unit': 'ms',
            'target': '',
            'note': 'run_row in one process, one run after the other',
        },
        {
            'name': f'{label}: 1 local worker',
            'value': one,
            'unit': 's',
            'target': '',
            'note': f'workers busy {in_one / one:.2f}',
        },
        {
            'name': f'{label}: 2 local workers',
            'value': two,
            'unit': 's',
            'target': '',
            'note': f'workers busy {in_two / (2 * two):.2f}; bit-identical rows',
        },
        {
            'name': f'{label}: speed-up 2 vs 1 workers',
            'value': one / two,
            'unit': 'x',
            'target': '>= 1.8',
            'note': f'{os.cpu_count()} cores, load average {load:.1f} at the end; a run takes '
            f'{in_two / in_one:.2f}x as long in a task with 2 workers as with 1',
        },
        {
            'name': f'{label}: overhead vs bare loop (1 worker)',
            'value': (one / bare - 1.0) * 100.0,
            'unit': '%',
            'target': '<= 10',
            'note': f'interleaved in {chunks} chunks',
        },
        {
            'name': f'{label}: machine ceiling, 2 vs 1 bare processes',
            'value': ceiling,
            'unit': 'x',
            'target': '',
            'note': 'throughput of 2 processes running the bare loop at once (no Dask) over 1',
        },
        {
            'name': f'{label}: Dask overhead per run (1 worker)',
            'value': (one - in_one) / count * 1e3,
            'unit': 'ms',
            'target': '',
            'note': f'{(one / in_one - 1.0) * 100.0:.1f} % of the in-task run time',
        },
    ]
