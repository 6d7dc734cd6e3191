"""``positioner campaign | tune``: thin wrappers of :mod:`positioner_campaign` (docs/campaigns.md).

Each ``run_*`` returns the exit code; a bad spec raises ``SpecError`` (the CLI prints it as one
line and exits 2). Progress goes to stderr; the output folder is the last line on stdout.
"""

from __future__ import annotations

import argparse
from pathlib import Path

CAMPAIGNS_DIR = Path('runs') / 'campaigns'


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f'not a number of workers: {text!r}') from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1: {text!r}')
    return value


def _add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('spec', type=Path, help='campaign spec (YAML)')
    parser.add_argument(
        '--workers',
        type=_workers,
        default=None,
        help='local Dask worker processes, one thread each (default: one per core)',
    )
    parser.add_argument(
        '--scheduler',
        default=None,
        help='address of an existing Dask scheduler, e.g. tcp://HOST:8786 (no local cluster)',
    )


def add_campaign_arguments(parser: argparse.ArgumentParser) -> None:
    _add_cluster_arguments(parser)
    parser.add_argument(
        '--out',
        type=Path,
        default=None,
        help='campaign folder (default runs/campaigns/<spec name>); an existing folder of the '
        'same spec resumes: the runs in its results are skipped',
    )


def run_campaign_command(args: argparse.Namespace) -> int:
    """``positioner campaign SPEC``: run the study, write results and report."""
    from positioner_campaign.campaign import run_campaign
    from positioner_campaign.execute import dask_client
    from positioner_campaign.spec import load_spec

    spec = load_spec(args.spec)
    out = args.out if args.out is not None else CAMPAIGNS_DIR / spec.name
    with dask_client(args.workers, args.scheduler) as client:
        outcome = run_campaign(spec, out, client)
    print(
        f'{len(outcome.results)} runs ({outcome.executed} now, {outcome.skipped} from before), '
        f'{outcome.failed} failed; {outcome.wall_s:.1f} s; report {out / "report.md"}'
    )
    print(out)
    return 0


def add_tune_arguments(parser: argparse.ArgumentParser) -> None:
    _add_cluster_arguments(parser)
    parser.add_argument(
        '--out',
        type=Path,
        default=None,
        help='tuning folder (default runs/campaigns/<spec name>-tune)',
    )


def run_tune_command(args: argparse.Namespace) -> int:
    """``positioner tune SPEC``: search the gains, write the params file and before / after."""
    from positioner_campaign.execute import dask_client
    from positioner_campaign.tune import load_tune_spec, tune

    spec = load_tune_spec(args.spec)
    out = args.out if args.out is not None else CAMPAIGNS_DIR / f'{spec.campaign.name}-tune'
    with dask_client(args.workers, args.scheduler) as client:
        outcome = tune(spec, client, out)
    print(
        f'objective {spec.statistic} {spec.metric}: default {outcome.default_score:.4g}, '
        f'tuned {outcome.best_score:.4g}; params {outcome.params_path}; '
        f'report {outcome.report_path}'
    )
    print(out)
    return 0
