"""Run every ``bench/bench_*.py`` module's ``run()`` and write ``BENCHMARKS.md``.

Each module returns rows ``{'name', 'value', 'unit', 'target', 'note'}``. Usage::

    python -m bench                 # all benchmarks
    python -m bench sim controller  # only bench_sim.py and bench_controller.py
    python -m bench baselines       # the control laws' trade-off curves (bench_baselines.py)
    python -m bench adaptation      # plant changes: adaptive vs fixed-gain laws

A partial run replaces only its own benchmarks' rows in ``BENCHMARKS.md``; the other rows are
kept as they were, each with the time it was measured (``measured`` column).
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import os
import platform
import sys
import time
import traceback
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def _modules(selected: list[str]) -> list[str]:
    names = sorted(p.stem for p in Path(__file__).parent.glob('bench_*.py'))
    if selected:
        wanted = {f'bench_{s}' if not s.startswith('bench_') else s for s in selected}
        unknown = wanted - set(names)
        if unknown:
            raise SystemExit(f'unknown benchmark(s): {sorted(unknown)}; known: {names}')
        names = [n for n in names if n in wanted]
    return names


def _format_value(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.4g}'
    return str(value)


COLUMNS = ('name', 'value', 'unit', 'target', 'note', 'measured')
TABLE_HEAD = '| benchmark | value | unit | target | note | measured |'


def _table(rows: list[dict[str, Any]]) -> str:
    lines = [TABLE_HEAD, '|' + '---|' * len(COLUMNS)]
    for row in rows:
        cells = [_format_value(row.get(c, '')) for c in COLUMNS]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _previous_rows(path: Path) -> list[dict[str, str]]:
    """The rows of an existing ``BENCHMARKS.md`` table (empty if none / another layout)."""
    if not path.exists():
        return []
    lines = path.read_text(encoding='utf-8').splitlines()
    if TABLE_HEAD not in lines:
        return []
    rows = []
    for line in lines[lines.index(TABLE_HEAD) + 2 :]:
        if not line.startswith('|'):
            break
        cells = [c.strip() for c in line.strip().strip('|').split(' | ')]
        if len(cells) == len(COLUMNS):
            rows.append(dict(zip(COLUMNS, cells, strict=True)))
    return rows


def _merge(
    previous: list[dict[str, str]], new: list[dict[str, Any]], rerun: list[str]
) -> list[dict[str, Any]]:
    """Replace the rows of the benchmarks that ran; keep the others; order by benchmark name."""
    prefixes = tuple(f'{name.removeprefix("bench_")}: ' for name in rerun)
    kept: list[dict[str, Any]] = [r for r in previous if not r['name'].startswith(prefixes)]
    merged = kept + new
    return sorted(merged, key=lambda r: str(r['name']).split(':', 1)[0])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench', description=__doc__)
    parser.add_argument('only', nargs='*', help='benchmark names (sim, estimator, ...)')
    parser.add_argument('--output', default=str(ROOT / 'BENCHMARKS.md'))
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    failed = 0
    names = _modules(args.only)
    for name in names:
        start = time.perf_counter()
        try:
            module = importlib.import_module(f'bench.{name}')
            module_rows = module.run()
        except Exception:  # a broken benchmark is reported, the others still run
            failed += 1
            traceback.print_exc()
            module_rows = [
                {
                    'name': name,
                    'value': 'FAILED',
                    'unit': '',
                    'target': '',
                    'note': 'see the traceback on stderr',
                }
            ]
        stamp = f'{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC'
        for row in module_rows:
            row['name'] = f'{name.removeprefix("bench_")}: {row.get("name", "")}'
            row['measured'] = stamp
        rows.extend(module_rows)
        print(f'{name}: {time.perf_counter() - start:.1f} s', file=sys.stderr)
    header = (
        f'Measured {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC on '
        f'{platform.node() or "?"}: {os.cpu_count()} cores, Python '
        f'{platform.python_version()}, {platform.machine()}.'
    )
    print(header)
    print(_table(rows))
    output = Path(args.output)
    table = _table(_merge(_previous_rows(output), rows, names))
    output.write_text(
        '# Benchmarks\n\nReproduce with `make bench` (or `source ros2_ws/activate && '
        'python -m bench [names]`).\nThe machine is shared and noisy: ratios measured side '
        f'by side in one run are the robust figures.\n\nLast run: {header}\n\n{table}\n',
        encoding='utf-8',
    )
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
