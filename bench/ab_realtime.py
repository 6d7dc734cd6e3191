"""Before / after of the real-time loop rows, side by side in one run.

``python -m bench.ab_realtime BEFORE [--duration 10] [--repeat N] [ROW ...]`` runs each row
(``MODE:RATE:TOPOLOGY``, e.g. ``lockstep:1000:composed``) with the "before" code and then with
this checkout, alternately, and prints one JSON line per run. ``BEFORE`` is either a tree (a
``git worktree`` of the older commit, whose node packages are put first on ``PYTHONPATH``) or
``env:NAME=VALUE`` (this checkout with that environment variable, e.g.
``env:PYTHONOPTIMIZE=1``). ``composed`` rows run the loop host (its own figures,
:mod:`bench.realtime_loop_host`), ``processes`` rows the instrumented sim beside the
estimator and controller processes. Same machine, same minute: the ratio is meaningful even
while other load comes and goes (compare ``load``). ``cpu_us_per_cycle`` is the sim's or the
loop host's process CPU (every thread, Fast DDS' included), ``thread_cpu_us_per_cycle`` the
sim's loop thread alone (none for the loop host).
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


def run_row(before: str | None, row: str, duration_s: float) -> dict[str, Any]:
    """One ``bench.bench_realtime --one`` measurement: this checkout, or ``before``."""
    mode, rate, topology = row.split(':')
    env = dict(os.environ)
    tree = ROOT
    if before is not None and before.startswith('env:'):
        name, _, value = before[4:].partition('=')
        env[name] = value
    elif before is not None:
        tree = Path(before).resolve()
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
        'code': before or 'this checkout',
        'row': row,
        'missed_pct': round(100 * r['missed'] / max(n - 1, 1), 2),
        'latency_ms_p50': round(r['latency_ms_p50'], 3),
        'latency_ms_p99': round(r['latency_ms_p99'], 3),
        'x_realtime': round(r['sim_s'] / r['loop_s'], 2),
        'cpu_us_per_cycle': round(r['cpu_us_per_cycle'], 1),
        'thread_cpu_us_per_cycle': round(r['thread_cpu_us_per_cycle'])
        if 'thread_cpu_us_per_cycle' in r
        else None,
        'overruns': r['stats'].get('overruns'),
        'lateness_ms_p99': round(r['lateness_ms_p99'], 3) if 'lateness_ms_p99' in r else None,
        'loop_host': bool(r.get('loop_host')),
        'load': round(r['loadavg'], 2),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('before', help='worktree of the older commit, or env:NAME=VALUE')
    parser.add_argument('rows', nargs='*', default=list(ROWS))
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=1, help='pairs per row')
    args = parser.parse_intermixed_args(argv)
    for row in args.rows:
        for _ in range(args.repeat):
            for before in (args.before, None):
                print(json.dumps(run_row(before, row, args.duration)), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
