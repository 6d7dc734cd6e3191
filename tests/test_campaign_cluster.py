"""Campaigns on real Dask clusters: LocalClusters of 1 and 2 workers, a ``dask scheduler`` with
two ``dask worker`` processes on loopback (one of them killed mid-campaign), resume after an
interruption, and the ``positioner campaign | tune`` commands against a running scheduler."""

from __future__ import annotations

import io
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

from positioner_bringup.cli import main as positioner
from positioner_campaign.campaign import run_campaign
from positioner_campaign.closed_loop import run_row
from positioner_campaign.execute import dask_client
from positioner_campaign.results import RESULTS_PARQUET, read_results
from positioner_campaign.spec import CampaignSpec, parse_spec
from positioner_sim.config import DEFAULT_PLANT_PROFILE

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.timeout(240)  # a lost run would leave a campaign waiting for it

SPEC: dict[str, Any] = {
    'name': 'cluster_test',
    'seed': 4,
    'runs': 5,
    'experiments': {'hold': {'duration_s': 0.3}, 'y_sine': {'duration_s': 0.4}},
    'controllers': ['asmc'],
    'random': {
        'mass_scale': {'distribution': 'uniform', 'low': 0.95, 'high': 1.2},
        'k_u_scale': {'distribution': 'uniform', 'low': 0.8, 'high': 1.2},
        'noise_rms_m': {'distribution': 'uniform', 'low': 0.0, 'high': 1e-6},
    },
    'fixed': {'delay_s': 0.001},
}


@pytest.fixture(scope='module')
def spec() -> CampaignSpec:
    return parse_spec(SPEC)


@pytest.fixture(scope='module')
def reference(spec: CampaignSpec) -> pd.DataFrame:
    """Every run computed in this process, one after the other (no Dask)."""
    return pd.DataFrame([run_row(run) for run in spec.expand()])


@pytest.fixture(scope='module')
def two_workers() -> Iterator[Any]:
    with dask_client(workers=2) as client:
        yield client


def same(results: pd.DataFrame, reference: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(
        results.reset_index(drop=True), reference[results.columns], check_exact=True
    )


def quiet() -> io.StringIO:
    return io.StringIO()


def test_one_and_two_local_workers_give_bit_identical_results_and_a_full_campaign_folder(
    spec: CampaignSpec, reference: pd.DataFrame, two_workers: Any, tmp_path: Path
) -> None:
    progress = quiet()
    outcome = run_campaign(spec, tmp_path / 'two', two_workers, progress)
    assert (outcome.executed, outcome.skipped, outcome.failed) == (10, 0, 0)
    same(read_results(tmp_path / 'two'), reference)
    with dask_client(workers=1) as client:
        run_campaign(spec, tmp_path / 'one', client, quiet(), report=False)
    same(read_results(tmp_path / 'one'), reference)
    assert '10/10 runs done, 0 failed' in progress.getvalue()
    folder = tmp_path / 'two'
    for name in ('results.csv', 'spec.yaml', 'versions.json', 'report.md', 'report.html'):
        assert (folder / name).stat().st_size > 0, name
    # the spec as given, and the plant it ran on (named even when left to the default)
    assert yaml.safe_load((folder / 'spec.yaml').read_text()) == {
        **SPEC,
        'plant_profile': DEFAULT_PLANT_PROFILE,
    }
    assert '"dask": "' in (folder / 'versions.json').read_text()
    assert len(list((folder / 'plots').glob('sensitivity_*.png'))) == 2
    csv = pd.read_csv(folder / 'results.csv', keep_default_na=False)
    assert csv['y_rms_err_m'].tolist() == reference['y_rms_err_m'].tolist()


def test_an_interrupted_campaign_resumes_from_its_results_file(
    spec: CampaignSpec, reference: pd.DataFrame, two_workers: Any, tmp_path: Path
) -> None:
    seen: list[int] = []

    def interrupt(row: dict[str, Any]) -> None:
        seen.append(row['run_id'])
        if len(seen) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, tmp_path, two_workers, quiet(), on_row=interrupt)
    kept = read_results(tmp_path)
    assert sorted(kept['run_id']) == sorted(seen)
    outcome = run_campaign(spec, tmp_path, two_workers, quiet())
    assert (outcome.executed, outcome.skipped) == (10 - len(seen), len(seen))
    same(read_results(tmp_path), reference)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return int(sock.getsockname()[1])


@pytest.fixture
def scheduler() -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """A ``dask scheduler`` and two ``dask worker`` processes (no nanny) on 127.0.0.1."""
    port = free_port()
    address = f'tcp://127.0.0.1:{port}'
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join(
            [str(p.parent) for p in sorted((ROOT / 'src').glob('*/package.xml'))]
            + [os.environ.get('PYTHONPATH', '')]
        ),
    )
    dask = [sys.executable, '-m', 'distributed.cli.dask_scheduler']
    procs = [
        subprocess.Popen(
            [*dask, '--host', '127.0.0.1', '--port', str(port), '--dashboard-address', ':0'],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    for _ in range(2):
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    '-m',
                    'distributed.cli.dask_worker',
                    address,
                    '--nthreads',
                    '1',
                    '--no-nanny',
                    '--host',
                    '127.0.0.1',
                    '--dashboard-address',
                    ':0',
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
    try:
        yield address, procs[1:]
    finally:
        for proc in reversed(procs):  # the workers first, then the scheduler
            if proc.poll() is None:
                proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_a_scheduler_with_two_worker_processes_finishes_a_campaign_despite_a_killed_worker(
    spec: CampaignSpec,
    reference: pd.DataFrame,
    scheduler: tuple[str, list[subprocess.Popen[bytes]]],
    tmp_path: Path,
) -> None:
    address, workers = scheduler
    killed: list[int] = []
    with dask_client(scheduler=address) as client:
        client.wait_for_workers(2, timeout=60)

        def kill_one(row: dict[str, Any]) -> None:
            if not killed:
                workers[0].kill()
                workers[0].wait(timeout=10)
                killed.append(row['run_id'])

        outcome = run_campaign(spec, tmp_path, client, quiet(), on_row=kill_one, report=False)
        deadline = time.monotonic() + 10
        while len(client.scheduler_info()['workers']) != 1 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(client.scheduler_info()['workers']) == 1
    assert killed and outcome.executed == 10 and outcome.failed == 0
    same(read_results(tmp_path), reference)


def test_the_commands_run_a_campaign_and_a_tuning_on_a_running_scheduler(
    two_workers: Any, tmp_path: Path
) -> None:
    address = two_workers.scheduler.address
    spec_path = tmp_path / 'study.yaml'
    spec_path.write_text(yaml.safe_dump({**SPEC, 'runs': 2}))
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = positioner(
            ['campaign', str(spec_path), '--scheduler', address, '--out', str(tmp_path / 'study')]
        )
    assert code == 0, err.getvalue()
    assert out.getvalue().splitlines()[-1] == str(tmp_path / 'study')
    assert len(pd.read_parquet(tmp_path / 'study' / RESULTS_PARQUET)) == 4
    tune_path = tmp_path / 'tune.yaml'
    tune_spec = {
        **SPEC,
        'runs': 2,
        'tune': {
            'objective': {'experiment': 'y_sine', 'metric': 'y_rms_err_m', 'statistic': 'worst'},
            'trials': 2,
            'seed': 0,
            'search': {'gain.k_gain.y': {'low': 10.0, 'high': 40.0}},
        },
    }
    tune_path.write_text(yaml.safe_dump(tune_spec))
    out = io.StringIO()
    with redirect_stdout(out), redirect_stderr(io.StringIO()):
        code = positioner(
            ['tune', str(tune_path), '--scheduler', address, '--out', str(tmp_path / 'tuned')]
        )
    assert code == 0
    params = yaml.safe_load((tmp_path / 'tuned' / 'tuned_params.yaml').read_text())
    k_y = params['controller']['ros__parameters']['k_gain'][1]
    assert 10.0 <= k_y <= 40.0
    table = (tmp_path / 'tuned' / 'tune.md').read_text()
    assert '| y_sine | y_rms_err_m | worst |' in table
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({**SPEC, 'controllers': ['lqr']}))
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        code = positioner(['campaign', str(bad), '--scheduler', address])
    assert code == 2
    assert err.getvalue().count('\n') == 1 and "unknown controller 'lqr'" in err.getvalue()
