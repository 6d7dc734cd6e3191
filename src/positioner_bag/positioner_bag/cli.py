"""``positioner bag info`` / ``positioner bag reindex``: functions the main CLI calls.

Each returns a process exit code (0 ok, 1 bad input) and prints a one-line error to stderr on
bad input instead of a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from .errors import BagError
from .reader import Bag, open_bag
from .reindex import reindex_bag


def _fmt_time(ns: int | None) -> str:
    return 'n/a' if ns is None else f'{ns // 10**9}.{ns % 10**9:09d} s'


def info_text(bag: Bag) -> str:
    """Return a ``ros2 bag info``-like report of ``bag``."""
    lines = [
        f'Files:        {", ".join(f.name for f in bag.files)}',
        f'Duration:     {bag.duration_ns / 1e9:.6f} s',
        f'Start:        {_fmt_time(bag.start_ns)}',
        f'End:          {_fmt_time(bag.end_ns)}',
        f'Messages:     {bag.message_count}',
    ]
    if bag.description:
        lines.append(f'Description:  {bag.description}')
    params = {k: v for k, v in bag.custom_data.items() if k != 'description'}
    lines.extend(f'Parameter:    {k} = {v}' for k, v in sorted(params.items()))
    width = max((len(t) for t in bag.topics), default=0)
    lines.append(f'Topics:       {len(bag.topics)}')
    for topic in sorted(bag.topics.values(), key=lambda t: t.name):
        lines.append(f'  {topic.name:<{width}}  {topic.msgtype}  count: {topic.message_count}')
    problems = bag.problems
    lines.append(f'Problems:     {len(problems) or "none"}')
    lines.extend(f'  - {p}' for p in problems)
    return '\n'.join(lines)


def info(path: str | Path, *, out: TextIO | None = None, err: TextIO | None = None) -> int:
    """Print what a bag holds: duration, topics, types, counts, problems.

    Parameters
    ----------
    path
        Bag directory or ``.mcap`` file.
    out, err
        Streams (default stdout/stderr).

    Returns
    -------
    int
        0 if the bag opened, 1 otherwise.
    """
    out, err = out or sys.stdout, err or sys.stderr
    try:
        bag = open_bag(path)
        bag.check_decoding()
        text = info_text(bag)
    except BagError as exc:
        print(f'error: {exc}', file=err)
        return 1
    print(text, file=out)
    return 0


def reindex(
    path: str | Path, *, repair: bool = False, out: TextIO | None = None, err: TextIO | None = None
) -> int:
    """Rebuild ``metadata.yaml`` of a bag directory (optionally repairing cut-off files).

    Returns
    -------
    int
        0 on success, 1 on bad input.
    """
    out, err = out or sys.stdout, err or sys.stderr
    try:
        result = reindex_bag(path, repair=repair)
    except BagError as exc:
        print(f'error: {exc}', file=err)
        return 1
    print(
        f'reindexed {result.path}: {len(result.files)} files, {result.message_count} '
        f'messages on {len(result.topics)} topics',
        file=out,
    )
    for note in result.notes:
        print(f'  note: {note}', file=out)
    for repaired in result.repaired:
        print(
            f'  repaired: {repaired.name} (original kept as {repaired.name}.truncated)', file=out
        )
    return 0


def add_bag_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``info PATH`` and ``reindex PATH [--repair]`` under a ``bag`` command."""
    sub = parser.add_subparsers(dest='bag_command', required=True, metavar='BAG_COMMAND')
    p_info = sub.add_parser('info', help='duration, topics, types, counts, problems of a bag')
    p_info.add_argument('path', type=Path, help='bag directory or .mcap file')
    p_re = sub.add_parser('reindex', help='rebuild metadata.yaml from the .mcap files')
    p_re.add_argument('path', type=Path, help='bag directory')
    p_re.add_argument(
        '--repair',
        action='store_true',
        help='rewrite files cut off by a crash (original kept as *.truncated)',
    )


def run_bag(args: argparse.Namespace) -> int:
    """Run ``positioner bag info|reindex``; return the exit code."""
    if args.bag_command == 'info':
        return info(args.path)
    return reindex(args.path, repair=bool(args.repair))
