"""Run every ``bench/bench_*.py`` module's ``run()`` and write ``BENCHMARKS.md``.

Each module returns rows ``{'name', 'value', 'unit', 'target', 'note'}``. Usage::

    python -m bench                 # all benchmarks
    python -m bench sim controller  # only bench_sim.py and bench_controller.py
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


def _table(rows: list[dict[str, Any]]) -> str:
    lines = ['| benchmark | value | unit | target | note |', '|---|---|---|---|---|']
    for row in rows:
        lines.append(
            '| {name} | {value} | {unit} | {target} | {note} |'.format(
                name=row.get('name', ''),
                value=_format_value(row.get('value', '')),
                unit=row.get('unit', ''),
                target=row.get('target', ''),
                note=row.get('note', ''),
            )
        )
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench', description=__doc__)
    parser.add_argument('only', nargs='*', help='benchmark names (sim, estimator, ...)')
    parser.add_argument('--output', default=str(ROOT / 'BENCHMARKS.md'))
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    failed = 0
    for name in _modules(args.only):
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
        for row in module_rows:
            row['name'] = f'{name.removeprefix("bench_")}: {row.get("name", "")}'
        rows.extend(module_rows)
        print(f'{name}: {time.perf_counter() - start:.1f} s', file=sys.stderr)
    header = (
        f'Measured {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC on '
        f'{platform.node() or "?"}: {os.cpu_count()} cores, Python '
        f'{platform.python_version()}, {platform.machine()}.'
    )
    table = _table(rows)
    print(header)
    print(table)
    Path(args.output).write_text(
        '# Benchmarks\n\nReproduce with `make bench` (or `source ros2_ws/activate && '
        'python -m bench [names]`).\nThe machine is shared and noisy: ratios measured side '
        f'by side in one run are the robust figures.\n\n{header}\n\n{table}\n',
        encoding='utf-8',
    )
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
