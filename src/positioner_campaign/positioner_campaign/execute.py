"""Running campaign runs on Dask (``dask.distributed``): a LocalCluster or an existing one.

Each run is one task (:func:`positioner_campaign.closed_loop.run_row`), submitted with
``retries`` and keyed by the campaign and run id; its result depends only on its
:class:`~positioner_campaign.spec.RunSpec`, so the results are bit-identical whatever the
number of workers. A worker that dies loses only its in-flight tasks, which the scheduler
reschedules on the other workers. Every worker compiles (or loads from numba's on-disk cache)
the kernels once at start (:class:`WarmUp`).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TextIO

from distributed import WorkerPlugin

from positioner_campaign.closed_loop import run_row, warm_up
from positioner_campaign.errors import ClusterError
from positioner_campaign.spec import RunSpec

RETRIES = 2
"""Retries of a task that raised an unexpected error (a worker's death is not counted)."""

SINGLE_THREAD_ENV = {
    'OMP_NUM_THREADS': '1',
    'OPENBLAS_NUM_THREADS': '1',
    'MKL_NUM_THREADS': '1',
    'NUMBA_NUM_THREADS': '1',
}
"""Environment of the local workers: one thread each, one worker per core."""


class WarmUp(WorkerPlugin):
    """Worker plugin: compile the kernels of a run when the worker starts (also a restart)."""

    name = 'positioner-campaign-warm-up'

    def setup(self, worker: Any) -> None:
        """Run a few steps of each control law."""
        warm_up()


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: to ``scheduler`` (``tcp://HOST:PORT``) if given, else to a new
    LocalCluster of ``workers`` processes (default one per core), one thread each."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout='20s')
        except OSError as error:
            raise ClusterError(f'--scheduler {scheduler}: cannot connect ({error})') from error
        with client:
            _register(client)
            yield client
        return
    count = workers if workers is not None else (os.cpu_count() or 1)
    if count < 1:
        raise ClusterError(f'--workers: must be >= 1, got {count}')
    with (
        LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            dashboard_address=':0',
            env=SINGLE_THREAD_ENV,
        ) as cluster,
        Client(cluster) as client,
    ):
        _register(client)
        yield client


def _register(client: Any) -> None:
    client.register_plugin(WarmUp(), name=WarmUp.name)


def task_key(campaign: str, run: RunSpec) -> str:
    """The Dask key of a run: unique per campaign content and run id."""
    digest = hashlib.sha256(repr(run).encode()).hexdigest()[:12]
    return f'{campaign}-run-{run.run_id}-{digest}'


@dataclass
class Progress:
    """Runs done / failed / ETA, printed to ``stream`` at most every ``every_s``."""

    total: int
    stream: TextIO = sys.stderr
    every_s: float = 2.0
    label: str = 'campaign'
    done: int = 0
    failed: int = 0

    def __post_init__(self) -> None:
        self._start = time.monotonic()
        self._last = -math.inf

    def update(self, row: dict[str, Any]) -> None:
        """Count one finished run; print a line when due."""
        self.done += 1
        self.failed += row.get('status') != 'ok'
        now = time.monotonic()
        if now - self._last >= self.every_s or self.done == self.total:
            self._last = now
            self.stream.write(self.line() + '\n')
            self.stream.flush()

    def line(self) -> str:
        """The progress line."""
        elapsed = time.monotonic() - self._start
        eta = elapsed / self.done * (self.total - self.done) if self.done else math.nan
        return (
            f'{self.label}: {self.done}/{self.total} runs done, {self.failed} failed, '
            f'{elapsed:.1f} s elapsed, ETA {eta:.0f} s'
        )


def run_all(
    client: Any,
    runs: Sequence[RunSpec],
    campaign: str,
    on_row: Callable[[dict[str, Any]], None],
    task: Callable[[RunSpec], dict[str, Any]] = run_row,
) -> None:
    """Submit ``task`` (default :func:`run_row`) of every run to ``client`` and call
    ``on_row`` with each row as it finishes.

    On any exception (also one raised by ``on_row``, e.g. KeyboardInterrupt) the runs still
    pending are cancelled and the exception propagates; the rows already passed on stay.
    """
    from distributed import as_completed

    futures = [
        client.submit(task, run, key=task_key(campaign, run), retries=RETRIES, pure=False)
        for run in runs
    ]
    try:
        for future in as_completed(futures):
            on_row(future.result())
    finally:
        client.cancel([f for f in futures if not f.done()])
