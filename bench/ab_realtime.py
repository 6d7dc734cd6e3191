"""Before / after of the real-time loop rows, side by side in one session.

``python -m bench.ab_realtime BEFORE_TREE [--duration 10] [ROW ...]`` runs each row
(``MODE:RATE:TOPOLOGY``, e.g. ``lockstep:1000:composed``) with the node code of
``BEFORE_TREE`` (a ``git worktree`` of the older commit, put first on ``PYTHONPATH``) and then
with this checkout, alternately, and prints one JSON line per run. Same machine, same minute:
the ratio is meaningful even while other load comes and goes (compare ``load``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ('positioner_sim', 'positioner_control', 'positioner_bringup')
ROWS = (
    'realtime:1000:composed',
    'realtime:500:processes',
    'realtime:1000:processes',
    'lockstep:1000:composed',
    'lockstep:1000:processes',
)


def run_row(tree: Path, row: str, duration_s: float) -> dict[str, Any]:
    """One ``bench.bench_realtime --one`` measurement with the node code of ``tree``."""
    mode, rate, topology = row.split(':')
    env = dict(os.environ)
    if tree != ROOT:
        env['PYTHONPATH'] = os.pathsep.join(
            [str(tree / 'src' / p) for p in PACKAGES] + [env.get('PYTHONPATH', '')]
        )
    command = [sys.executable, '-m', 'bench.bench_realtime', '--one', mode, rate, topology]
    out = subprocess.run(
        [*command, '--duration', str(duration_s)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    r = json.loads(out.stdout)
    n = r['samples']
    return {
        'tree': str(tree),
        'row': row,
        'missed_pct': round(100 * r['missed'] / max(n - 1, 1), 2),
        'latency_ms_p50': round(r['latency_ms_p50'], 3),
        'latency_ms_p99': round(r['latency_ms_p99'], 3),
        'x_realtime': round(r['sim_s'] / r['loop_s'], 2),
        'cpu_us_per_cycle': round(r['cpu_us_per_cycle']),
        'overruns': r['stats']['overruns'],
        'load': round(r['loadavg'], 2),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('before', type=Path, help='worktree of the older commit')
    parser.add_argument('rows', nargs='*', default=list(ROWS))
    parser.add_argument('--duration', type=float, default=10.0)
    args = parser.parse_intermixed_args(argv)
    for row in args.rows:
        for tree in (args.before.resolve(), ROOT):
            print(json.dumps(run_row(tree, row, args.duration)), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
