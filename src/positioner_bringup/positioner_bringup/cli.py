"""The ``positioner`` command line: one entry point for the user's jobs.

Subcommands are registered in :data:`COMMANDS` (name -> (help, add_arguments, run)); add
yours there. ``run`` returns the process exit code.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from positioner_analysis.errors import AnalysisError
from positioner_bag.cli import add_bag_arguments, run_bag
from positioner_bag.errors import BagError
from positioner_bringup import calibrate_cli, campaign_cli, run_cli
from positioner_bringup.errors import BringupError
from positioner_bringup.processes import NodeProcess
from positioner_campaign.errors import CampaignError
from positioner_control.errors import ControlError
from positioner_description.errors import DescriptionError
from positioner_runtime.errors import PositionerRuntimeError

SMOKE_TOPIC = '/positioner/sensors'
ECHO_TOPIC = '/smoke/echo'


def _add_smoke_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--count', type=int, default=200, help='samples to send [1]')
    parser.add_argument('--rate-hz', type=float, default=200.0, help='publish rate [Hz]')
    parser.add_argument(
        '--log-dir', type=Path, default=Path('runs') / 'smoke', help='node log directory'
    )


def run_smoke(args: argparse.Namespace) -> int:
    """Smoke graph: talker -> echo -> listener, three processes over Fast DDS."""
    count = int(args.count)
    log_dir = Path(args.log_dir)
    t0 = time.monotonic()
    listener = NodeProcess(
        'positioner_bringup',
        'smoke_listener',
        parameters={'topic': ECHO_TOPIC, 'min_count': count, 'timeout_s': 60.0},
        log_dir=log_dir,
    )
    echo = NodeProcess(
        'positioner_bringup',
        'echo_node',
        parameters={
            'type': 'positioner_msgs/msg/SensorReadings',
            'in_topic': SMOKE_TOPIC,
            'out_topic': ECHO_TOPIC,
        },
        log_dir=log_dir,
    )
    talker = NodeProcess(
        'positioner_bringup',
        'smoke_talker',
        parameters={'topic': SMOKE_TOPIC, 'count': count, 'rate_hz': float(args.rate_hz)},
        log_dir=log_dir,
    )
    with listener, echo:
        listener.wait_for_log('ready', timeout_s=30.0)
        echo.wait_for_log('ready', timeout_s=30.0)
        with talker:
            code = listener.wait(timeout_s=90.0)
    summary = [line for line in listener.log_text().splitlines() if 'SMOKE' in line]
    print(summary[-1] if summary else f'listener exited {code}; see {listener.log_path}')
    print(f'smoke graph took {time.monotonic() - t0:.1f} s; logs in {log_dir}')
    return code


Command = tuple[
    str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]
]

COMMANDS: dict[str, Command] = {
    'demo': (
        "the main job: the paper's three experiments (sim, ASMC), one combined report",
        run_cli.add_demo_arguments,
        run_cli.run_demo,
    ),
    'run': (
        'run one experiment or trajectory profile end to end (graph, bag, report)',
        run_cli.add_run_arguments,
        run_cli.run_run,
    ),
    'analyze': (
        'metrics, plots and report of any bag',
        run_cli.add_analyze_arguments,
        run_cli.run_analyze,
    ),
    'compare': (
        'one table of several runs side by side (e.g. asmc vs pid)',
        run_cli.add_compare_arguments,
        run_cli.run_compare,
    ),
    'replay': (
        'drive pose_estimator + controller from a recorded sensor stream (lockstep)',
        run_cli.add_replay_arguments,
        run_cli.run_replay,
    ),
    'campaign': (
        'Monte-Carlo study of the batch closed loop on Dask: results table and robustness report',
        campaign_cli.add_campaign_arguments,
        campaign_cli.run_campaign_command,
    ),
    'tune': (
        "search the controller gains minimising an objective over a campaign's envelope",
        campaign_cli.add_tune_arguments,
        campaign_cli.run_tune_command,
    ),
    'calibrate': (
        'sensor calibration check: fit each sensor gain and offset to the dynamics (sim or bag)',
        calibrate_cli.add_calibrate_arguments,
        calibrate_cli.run_calibrate,
    ),
    'smoke': ('run a 3-process smoke graph over Fast DDS', _add_smoke_args, run_smoke),
    'bag': ('inspect (info) or reindex a rosbag2 MCAP bag', add_bag_arguments, run_bag),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='positioner', description='6-DOF magnetically actuated, fluid-floated positioner.'
    )
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name, (help_text, add_arguments, run) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add_arguments(p)
        p.set_defaults(run=run)
    return parser


USER_ERRORS: tuple[type[Exception], ...] = (
    BringupError,
    AnalysisError,
    BagError,
    DescriptionError,
    ControlError,
    PositionerRuntimeError,
    CampaignError,
)
"""The base errors of the packages the CLI runs in its own process: each is one line on stderr
and exit code 2, never a traceback. (The sim and driver run in node processes of their own.)"""


def one_line(error: BaseException) -> str:
    """The error's message on one line (a multi-line message's breaks folded into spaces)."""
    return ' '.join(str(error).split()) or type(error).__name__


BROKEN_PIPE_STATUS = 141
"""Exit status when stdout is closed early (``positioner bag info BAG | head``): the shell's
128 + SIGPIPE, as a command killed by the signal would give."""


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _run(argv)
    except BrokenPipeError:
        # the reader is gone (``| head``): nothing more to say, and no flush error at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return BROKEN_PIPE_STATUS


def _run(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit:
        sys.stdout.flush()  # --help: a closed pipe shows here, not at exit
        raise
    try:
        code: int = args.run(args)
        sys.stdout.flush()
    except USER_ERRORS as exc:
        print(f'positioner {args.command}: error: {one_line(exc)}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return code


if __name__ == '__main__':
    sys.exit(main())
