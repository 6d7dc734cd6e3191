"""One measurement of the loop host (``positioner_bringup.loop_node``) for ``python -m bench
realtime``: the one-process rows.

The ``loop`` executable runs with the plan's params files, as
``positioner_bringup.graph_run.ProcessGraph`` starts it for ``topology='composed'`` (sim stage,
no trajectory, no recorder), on Fast DDS with a private ``ROS_DOMAIN_ID``. The figures are the
host's own (:class:`positioner_bringup.loop.LoopStats`, its ``loop done:`` line): a sample is
*late* when its command was written more than one period after the sample was due, the latency
is read -> write in the loop thread (the command goes to the stage without a topic), and the
rate is samples per wall second of the loop. The host's CPU per cycle is read from /proc each
time a new ``PROGRESS`` line appears, over the first 80 % of the run (its sim time counts the
cycles).
"""

from __future__ import annotations

import ast
import os
import re
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

_NUMBER = r'([-+0-9.eE]+|nan|inf)'
LOOP_DONE = re.compile(
    r'loop done: sim, (\d+) samples, (\d+) late \(command after the period\), '
    + _NUMBER
    + r' % answered, read -> write latency p50 '
    + _NUMBER
    + r' ms, p99 '
    + _NUMBER
    + r' ms, max '
    + _NUMBER
    + r' ms \('
    + _NUMBER
    + r' samples/s\)'
)
"""The host's summary line (``LoopHost.summary``)."""
SIM_STATS = re.compile(r'^sim stats (\{.*\})$', re.MULTILINE)
PROGRESS = re.compile(r'^PROGRESS t=([0-9.]+)', re.MULTILINE)
"""The host's progress line: sim time of the last sample [s]."""


def parse_log(text: str, rate_hz: float) -> dict[str, Any]:
    """The figures of a finished loop host's log: samples, late, latency [ms], rate, sim s."""
    done = LOOP_DONE.search(text)
    if done is None:
        raise RuntimeError(f'loop host: no "loop done:" line; log:\n{text[-2000:]}')
    samples, late = int(done[1]), int(done[2])
    rate = float(done[7])
    stats = SIM_STATS.search(text)
    return {
        'samples': samples,
        'missed': late,
        'answered_pct': float(done[3]),
        'latency_ms_p50': float(done[4]),
        'latency_ms_p99': float(done[5]),
        'latency_ms_max': float(done[6]),
        'rate_hz': rate,
        'loop_s': samples / rate if rate > 0 else float('nan'),
        'sim_s': samples / rate_hz,
        'stats': ast.literal_eval(stats[1]) if stats else {},
    }


def process_cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far [s] (Linux ``/proc/<pid>/stat``)."""
    text = Path(f'/proc/{pid}/stat').read_text(encoding='utf8')
    fields = text[text.rindex(')') + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def measure_loop_host(
    mode: str,
    rate_hz: float,
    duration_s: float,
    env: dict[str, str],
    sim_params: dict[str, Any],
    node_params: dict[str, Any],
    check: Callable[[int], str],
) -> dict[str, Any]:
    """Run the loop host for ``duration_s`` of sim time; its figures (:func:`parse_log`).

    ``sim_params``, ``node_params``: the sim's and the estimator's / controller's overrides.
    ``check(pid)``, called once at 80 % of a real-time loop: what /proc shows the host was not
    given that it asked for ('' for nothing), in ``refused``.
    """
    from positioner_bringup.graph import plan_graph
    from positioner_bringup.processes import NodeProcess

    log_dir = Path(tempfile.mkdtemp(prefix='bench_realtime_loop_'))
    sim = {k: v for k, v in sim_params.items() if k != 'duration_s'}
    plan = plan_graph(
        trajectory={},
        duration_s=duration_s,
        bag_dir=log_dir / 'bag',
        log_dir=log_dir,
        topology='composed',
        clock=mode,
        record=False,
        overrides={'sim': sim, 'pose_estimator': node_params, 'controller': node_params},
    )
    plan.write_overrides()
    proc = NodeProcess(
        'positioner_bringup',
        'loop',
        params_files=plan.params_files('loop'),
        log_dir=log_dir,
        env=env,
        label='loop',
    )
    timeout = 60.0 + (duration_s * 5 if mode == 'lockstep' else duration_s * 2)
    refused = ''
    marks: list[tuple[float, float]] = []  # (sim s of a new PROGRESS line, process CPU s then)
    try:
        proc.start()
        proc.wait_for_log('loop ready', 60.0)
        started = time.monotonic()
        deadline = started + timeout
        probe_at = started + 0.8 * duration_s
        probed, seen = False, 0
        while proc.is_running() and time.monotonic() < deadline:
            progress = PROGRESS.findall(proc.log_text())
            if len(progress) > seen and time.monotonic() < probe_at:
                seen = len(progress)
                try:
                    marks.append((float(progress[-1]), process_cpu_s(proc.pid)))
                except OSError:  # it has just ended
                    break
            elif not probed and time.monotonic() >= probe_at:
                refused, probed = check(proc.pid), True
            time.sleep(0.02)
    finally:
        proc.stop(sigint_timeout_s=10.0)
    result = parse_log(proc.log_text(), rate_hz)
    cycles = (marks[-1][0] - marks[0][0]) * rate_hz if marks else 0.0
    result['cpu_us_per_cycle'] = (
        (marks[-1][1] - marks[0][1]) / cycles * 1e6 if cycles > 0 else float('nan')
    )
    result['loadavg'] = os.getloadavg()[0]
    result['log_dir'] = str(log_dir)
    result['loop_host'] = True
    result['refused'] = refused
    return result
