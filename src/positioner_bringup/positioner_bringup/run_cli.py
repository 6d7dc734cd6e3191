"""``positioner run | demo | analyze | compare | replay``: the experiment subcommands.

Each ``run_*`` returns the exit code; bad input raises :class:`BringupError` (the CLI prints
it as one line and exits 2). The run folder's path is always the last line on stdout.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path
from typing import Any

from positioner_bringup.errors import BringupError
from positioner_bringup.experiment import (
    PAPER_EXPERIMENTS,
    ExperimentRequest,
    ExperimentResult,
    analyse,
    check,
    describe_plan,
    progress_printer,
    run_experiment,
)
from positioner_bringup.graph import (
    CLOCKS,
    CONTROLLERS,
    DRIVER_RATE_HZ,
    STAGES,
    TOPOLOGIES,
    default_topology,
    parse_overrides,
)

DEMO_TOPOLOGY = 'composed'
"""The demo's topology: the loop host (the stage, pose_estimator and controller in one loop),
several times faster in lockstep than a process per node (docs/development.md)."""


def _sigterm_as_interrupt() -> None:
    def handler(*_: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f'not a number of seconds: {text!r}') from exc
    if not value > 0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'must be a positive number of seconds: {text!r}')
    return value


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f'not a rate in Hz: {text!r}') from exc
    if not 1.0 <= value <= 20000.0:
        raise argparse.ArgumentTypeError(f'must be in [1, 20000] Hz: {text!r}')
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from exc
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f'must be in [0, 2^31): {text!r}')
    return value


def _add_graph_args(parser: argparse.ArgumentParser, topology: str | None = None) -> None:
    parser.add_argument(
        '--controller', choices=CONTROLLERS, default='asmc', help='control law (default asmc)'
    )
    parser.add_argument(
        '--topology',
        choices=TOPOLOGIES,
        default=topology,
        help='composed: the loop host (stage, pose_estimator, controller in one loop) with the '
        'trajectory and recorder; processes: one process per node over DDS (slower; splits '
        'across processes or hosts) (default '
        + (topology or 'composed with --clock realtime, else processes')
        + ')',
    )
    parser.add_argument(
        '--clock',
        choices=CLOCKS,
        default='lockstep',
        help='lockstep sim time (default) or realtime',
    )
    parser.add_argument('--seed', type=_seed, default=0, help='simulator seed [1]')
    parser.add_argument(
        '--cpus',
        default='',
        metavar='LIST',
        help="pin the stage, pose_estimator and controller processes to these CPUs, e.g. '1' "
        "or '2-3' (their cpu_affinity; default: unpinned; docs/realtime.md)",
    )
    parser.add_argument(
        '--param',
        action='append',
        default=[],
        metavar='NODE.NAME=VALUE',
        help='parameter override, repeatable (YAML value), e.g. '
        'controller.k_gain=[20,20,20,20,20,20] or trajectory.param.axis=y',
    )
    parser.add_argument(
        '--runs-dir',
        type=Path,
        default=Path('runs'),
        help='where run folders are created (default runs/)',
    )
    parser.add_argument(
        '--check',
        action='store_true',
        help='check everything (names, parameters against the nodes, files, trajectory), '
        'print the plan and exit: nothing is started or created',
    )


RUN_EXAMPLES: tuple[str, ...] = (
    'positioner run y_sine --param controller.k_gain=[20,20,20,20,20,20]',
    'positioner run y_sine --controller pid --param sim.mass_scale=1.2',
    "positioner run sine --param 'trajectory.params={axis: y, amplitude_m: 0.5e-3}' --duration 8",
    'positioner run step --param trajectory.param.axis=y --check',
)
"""The examples of ``positioner run --help`` (a test runs each with ``--check``)."""


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = 'examples:\n' + '\n'.join(f'  {line}' for line in RUN_EXAMPLES)
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument(
        'experiment',
        metavar='EXPERIMENT_OR_PROFILE',
        help=f'paper experiment ({", ".join(PAPER_EXPERIMENTS)}) or a '
        'trajectory profile (hold, step, ramp, sine, spiral, ...)',
    )
    parser.add_argument(
        '--stage',
        choices=STAGES,
        default='sim',
        help='simulated stage (default) or the driver (realtime only)',
    )
    parser.add_argument(
        '--duration',
        type=_seconds,
        default=None,
        help='run length [s] (default: the trajectory duration)',
    )
    parser.add_argument(
        '--rate',
        type=_rate,
        default=None,
        metavar='HZ',
        help=f'driver stage loop rate [Hz] (default {DRIVER_RATE_HZ:g}, the rate Python nodes '
        'keep up with on a small machine, docs/driver.md; the paper runs 1000)',
    )
    _add_graph_args(parser)


def _request(args: argparse.Namespace, name: str, **extra: Any) -> ExperimentRequest:
    extra.setdefault('runs_dir', args.runs_dir)
    return ExperimentRequest(
        name=name,
        controller=args.controller,
        topology=args.topology or default_topology(args.clock, args.stage),
        clock=args.clock,
        seed=args.seed,
        cpus=args.cpus,
        overrides=parse_overrides(args.param),
        **extra,
    )


def _summary(result: ExperimentResult) -> str:
    rows = [m for m in result.metrics.get('metrics', []) if m.get('paper') is not None]
    parts = [
        f'{m["name"]} ({m["source"]}) {m["value"]:.4g} vs paper {m["paper"]:.4g}' for m in rows
    ]
    rate = f', loop {result.loop_rate_hz:.0f} samples/s' if result.loop_rate_hz else ''
    return (
        f'{result.request.name}: {result.sim_s:.2f} s sim in {result.wall_s:.1f} s wall'
        f'{rate}; ' + ('; '.join(parts) or 'no paper figure')
    )


def run_run(args: argparse.Namespace) -> int:
    """``positioner run``: one experiment end to end; prints the run folder last."""
    _sigterm_as_interrupt()
    request = _request(
        args, args.experiment, stage=args.stage, duration_s=args.duration, rate_hz=args.rate
    )
    if args.check:
        print(describe_plan(*check(request)))
        return 0
    try:
        clock = 'sim time' if args.clock == 'lockstep' else 'wall time'
        result = run_experiment(request, progress_printer(args.experiment, clock=clock))
    except KeyboardInterrupt:
        print('positioner run: interrupted; every node stopped, bag closed', file=sys.stderr)
        return 130
    print(_summary(result))
    print(result.run_dir)
    return 0


def add_demo_arguments(parser: argparse.ArgumentParser) -> None:
    _add_graph_args(parser, topology=DEMO_TOPOLOGY)
    parser.add_argument(
        '--experiments',
        nargs='+',
        choices=PAPER_EXPERIMENTS,
        default=list(PAPER_EXPERIMENTS),
        help='which experiments (default all)',
    )


def _private_domain() -> None:
    """The demo is self-contained: without ROS_DOMAIN_ID it uses a domain of its own."""
    if 'ROS_DOMAIN_ID' not in os.environ:
        os.environ['ROS_DOMAIN_ID'] = str(102 + os.getpid() % 120)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def run_demo(args: argparse.Namespace) -> int:
    """``positioner demo``: the paper's three experiments, then one combined report."""
    from positioner_bringup.demo_report import demo_dir, write_demo_report

    _sigterm_as_interrupt()
    _private_domain()
    t0 = time.monotonic()
    plans = [check(_request(args, name)) for name in args.experiments]  # before any folder
    if args.check:
        print('\n'.join(describe_plan(*plan) for plan in plans))
        return 0
    folder = demo_dir(args.runs_dir)
    results: list[ExperimentResult] = []
    try:
        for name in args.experiments:
            request = _request(args, name, runs_dir=folder)
            print(
                f'positioner demo: {name} ({args.controller}, {args.topology}, {args.clock})',
                file=sys.stderr,
                flush=True,
            )
            results.append(run_experiment(request, progress_printer(name)))
            print(_summary(results[-1]), flush=True)
    except KeyboardInterrupt:
        print('positioner demo: interrupted; every node stopped, bags closed', file=sys.stderr)
        return 130
    report = write_demo_report(folder, results, time.monotonic() - t0)
    print(f'demo took {time.monotonic() - t0:.1f} s wall')
    print(report)
    return 0


def add_analyze_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', type=Path, help='rosbag2 directory, metadata.yaml or .mcap')
    parser.add_argument(
        '--experiment',
        default='',
        help='experiment whose windows / paper figures apply (default: '
        "the bag's custom_data, else generic)",
    )
    parser.add_argument('--controller', default='', help='controller name for the report')
    parser.add_argument(
        '--out',
        type=Path,
        default=None,
        help="output folder (default: the run folder if the bag is its 'bag/', "
        'else runs/<UTC time>-analyze-<bag name>)',
    )


def run_analyze(args: argparse.Namespace) -> int:
    """``positioner analyze BAG``: metrics, plots and report for any bag."""
    from positioner_analysis.outputs import make_run_dir

    bag: Path = args.bag
    if not bag.exists():
        raise BringupError(f'no such bag: {bag}')
    _check_experiment_name(args.experiment)
    if args.out is not None:
        out, created = args.out, not args.out.exists()
    elif bag.is_dir() and bag.name == 'bag':
        out, created = bag.parent, False
    else:
        stem = bag.stem if bag.is_file() else bag.name
        safe = ''.join(c if c.isalnum() or c in '_.-' else '_' for c in stem)
        out, created = make_run_dir(Path('runs'), f'analyze-{safe}'), True
    try:
        report, metrics = analyse(bag, out, args.experiment, args.controller)
    except Exception:
        if created:
            shutil.rmtree(out, ignore_errors=True)  # a failed analysis leaves no folder
        raise
    _print_completeness(metrics)
    print(f'{len(metrics.get("metrics", []))} metrics; report {report}')
    print(out)
    return 0


def _print_completeness(metrics: dict[str, Any]) -> None:
    """The bag's missing sample_index per loop topic (metrics.json ``bag_completeness``)."""
    from positioner_analysis.completeness import (
        completeness_summary,
        completeness_text,
        rows_from_dicts,
    )

    rows = rows_from_dicts(metrics.get('bag_completeness') or [])
    if rows:
        print(completeness_summary(rows))
        print(completeness_text(rows))


def analysis_names() -> tuple[str, ...]:
    """What ``analyze --experiment`` takes: the paper's experiments (their windows and
    figures), ``generic``, and the trajectory profiles (analysed as generic runs)."""
    from positioner_analysis.experiments import EXPERIMENT_METRICS, GENERIC
    from positioner_control.trajectory import profile_names

    return tuple(dict.fromkeys((*EXPERIMENT_METRICS, GENERIC.name, *profile_names())))


def _check_experiment_name(name: str) -> None:
    known = analysis_names()
    if name and name not in known:
        raise BringupError(f'--experiment {name!r} is not known; known: {", ".join(known)}')


def _check_metric_names(names: list[str] | None, files: list[Path]) -> None:
    """``compare --metrics``: every name must be a metric of at least one of the runs."""
    if not names:
        return
    known: dict[str, None] = {}
    for path in files:
        try:
            data = json.loads(path.read_text('utf8'))
            known.update(dict.fromkeys(str(m['name']) for m in data.get('metrics', [])))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
            raise BringupError(f'{path}: not a readable metrics.json: {error}') from error
    for name in names:
        if name not in known:
            closest = difflib.get_close_matches(name, list(known), n=1, cutoff=0.0)
            hint = f"the closest is '{closest[0]}'; " if closest else ''
            raise BringupError(
                f'--metrics {name!r} is not a metric of these runs; {hint}'
                f'known: {", ".join(known) or "none"}'
            )


def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        'run_dirs',
        nargs='+',
        type=Path,
        metavar='RUN_DIR',
        help='run folders (with metrics.json), e.g. an asmc and a pid run',
    )
    parser.add_argument('--metrics', nargs='*', default=None, help='only these metric names')


def run_compare(args: argparse.Namespace) -> int:
    """``positioner compare RUN_DIR ...``: one Markdown table of the runs side by side."""
    from positioner_analysis.report import compare_runs

    files = []
    for folder in args.run_dirs:
        path = folder / 'metrics.json' if folder.is_dir() else folder
        if not path.is_file():
            raise BringupError(f'{folder}: no metrics.json (not a run folder?)')
        files.append(path)
    _check_metric_names(args.metrics, files)
    labels = [f'{p.parent.name}' for p in files]
    print(compare_runs(files, labels=labels, names=args.metrics))
    return 0


def add_replay_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', type=Path, help='a recorded run (its sensors and setpoints)')
    parser.add_argument(
        '--controller',
        choices=CONTROLLERS,
        default=None,
        help="control law (default: the recorded run's)",
    )
    parser.add_argument(
        '--param',
        action='append',
        default=[],
        metavar='NODE.NAME=VALUE',
        help='parameter override for pose_estimator / controller',
    )
    parser.add_argument('--runs-dir', type=Path, default=Path('runs'))


def run_replay(args: argparse.Namespace) -> int:
    """``positioner replay BAG``: recorded sensors -> pose_estimator + controller, lockstep."""
    from positioner_bringup.replay import replay

    _sigterm_as_interrupt()
    try:
        run_dir = replay(
            args.bag,
            args.controller,
            parse_overrides(args.param),
            args.runs_dir,
            progress_printer('replay', clock='samples'),
        )
    except KeyboardInterrupt:
        print('positioner replay: interrupted; every node stopped', file=sys.stderr)
        return 130
    print(run_dir)
    return 0
