"""Bag completeness: how many samples a run's bag misses, and what the recorder costs.

``run()`` returns rows ``{'name', 'value', 'unit', 'target', 'note'}`` (``python -m bench
bags``). Each run is ``positioner run`` (y_sine, the sim stage, one process per node, a private
``ROS_DOMAIN_ID``); its ``metrics.json`` ``bag_completeness`` gives the missing ``sample_index``
over the loop topics (sensors, state, coil_currents, controller/status, sim/true_state):
lockstep (every count, ends included) and real time (``lost``: samples a downstream topic
answered that the bag lacks; a real-time loop that skips to the newest sample leaves gaps,
reported in the note). The
recorder row records 5 topics x 1 kHz from one publisher process for 10 s and reads the
recorder's CPU time from ``/proc``.

Environment: ``BENCH_BAGS_S`` (run duration [s], default 10).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

DURATION_S = float(os.environ.get('BENCH_BAGS_S', '10'))
TOPICS = (
    '/positioner/sensors',
    '/positioner/state',
    '/positioner/coil_currents',
    '/positioner/controller/status',
    '/positioner/sim/true_state',
)
FLOOD = """
import sys, time, rclpy
from positioner_description.topics import topic_by_name
from positioner_bag.ros_types import message_class
from positioner_runtime.qos_node import qos_from_spec
rclpy.init()
node = rclpy.create_node('bench_flood')
pubs = []
for name in sys.argv[3:]:
    spec = topic_by_name(name)
    cls = message_class(spec.msg_type)
    pubs.append((node.create_publisher(cls, name, qos_from_spec(spec, 'publisher')), cls()))
while any(p.get_subscription_count() < 1 for p, _ in pubs):
    time.sleep(0.05)
time.sleep(1.0)
n, rate, t0 = int(sys.argv[1]), float(sys.argv[2]), time.monotonic()
for k in range(n):
    for p, m in pubs:
        m.sample_index = k
        p.publish(m)
    time.sleep(max(0.0, t0 + (k + 1) / rate - time.monotonic()))
print('published', flush=True)
time.sleep(60)
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(150 + os.getpid() % 50)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def _run(clock: str, runs: Path) -> list[dict[str, Any]]:
    args = ['positioner', 'run', 'y_sine', '--clock', clock, '--topology', 'processes']
    args += ['--duration', f'{DURATION_S:g}', '--runs-dir', str(runs)]
    done = subprocess.run(args, capture_output=True, text=True, timeout=900, env=_env())
    if done.returncode != 0:
        raise RuntimeError(f'exit {done.returncode}: {done.stderr.strip()[-300:]}')
    folder = Path(done.stdout.strip().splitlines()[-1])
    rows: list[dict[str, Any]] = json.loads((folder / 'metrics.json').read_text())[
        'bag_completeness'
    ]
    return rows


def _rows(clock: str, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    key = 'missing' if clock == 'lockstep' else 'lost'
    by_topic = ', '.join(
        f'{r["topic"].rsplit("/", 1)[-1]} {r[key]} (head {r["head"]}, tail {r["tail"]})'
        for r in rows
    )
    gaps = ', '.join(f'{r["topic"].rsplit("/", 1)[-1]} {r["gaps"]}' for r in rows)
    samples = max((r['messages'] for r in rows), default=0)
    return [
        {
            'name': f'{clock} y_sine {DURATION_S:g} s, processes: sample_index {key}',
            'value': sum(int(r[key]) for r in rows),
            'unit': 'samples',
            'target': '0',
            'note': f'{samples} sensor samples; per topic: {by_topic}'
            + (
                ''
                if clock == 'lockstep'
                else f'; gaps (samples the loop skipped or the stage never sampled): {gaps}'
            ),
        }
    ]


def _cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def recorder_cost(seconds: float = 10.0, rate_hz: float = 1000.0) -> dict[str, float]:
    """CPU [s] per recorded message and missing messages: 5 topics at ``rate_hz``."""
    env = _env()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'bag'
        topics = '[' + ','.join(TOPICS) + ']'
        recorder = subprocess.Popen(
            [sys.executable, '-m', 'positioner_bringup.recorder_node', '--ros-args']
            + ['-p', f'topics:={topics}', '-p', f'output:={out}', '-p', 'discovery_period_s:=0.1'],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        count = int(seconds * rate_hz)
        flood = subprocess.Popen(
            [sys.executable, '-c', FLOOD, str(count), str(rate_hz), *TOPICS],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert flood.stdout is not None
            start = _cpu_s(recorder.pid)
            flood.stdout.readline()  # 'published'
            time.sleep(1.0)
            cpu = _cpu_s(recorder.pid) - start
        finally:
            recorder.send_signal(signal.SIGINT)
            recorder.wait(30)
            flood.kill()
            flood.wait(10)
        from positioner_analysis.completeness import bag_completeness, total_missing
        from positioner_bag import open_bag

        rows = bag_completeness(open_bag(out))
    return {'cpu_per_message_s': cpu / (count * len(TOPICS)), 'missing': total_missing(rows)}


def run() -> list[dict[str, Any]]:
    """Lockstep and real-time completeness of a y_sine run, and the recorder's cost."""
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for clock in ('lockstep', 'realtime'):
            try:
                rows += _rows(clock, _run(clock, Path(tmp)))
            except Exception as error:  # noqa: BLE001 - one case failing leaves the others
                name = f'{clock} y_sine {DURATION_S:g} s, processes'
                note = f'{type(error).__name__}: {error}'[:200]
                rows.append(
                    {'name': name, 'value': 'FAILED', 'unit': '', 'target': '0', 'note': note}
                )
    cost = recorder_cost()
    rows.append(
        {
            'name': 'recorder CPU per message, 5 topics x 1 kHz for 10 s',
            'value': round(cost['cpu_per_message_s'] * 1e6, 1),
            'unit': 'us',
            'target': '< 200 (5 kHz in one core)',
            'note': f'{cost["missing"]} sample_index missing; EventsExecutor, raw subscriptions',
        }
    )
    return rows


if __name__ == '__main__':
    for row in run():
        print(row, flush=True)
