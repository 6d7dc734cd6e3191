"""Real-time loop: rate, missed cycles and sample -> command latency, loop host and 3 processes.

``run()`` returns rows ``{'name', 'value', 'unit', 'target', 'note'}`` (``python -m bench
realtime``). Every measurement runs in fresh child processes on Fast DDS with a private
``ROS_DOMAIN_ID``:

* loop host (``topology='composed'``): the ``loop`` executable with the plan's params files
  (:mod:`bench.realtime_loop_host`; its own figures). Its real-time rows at normal and
  SCHED_FIFO scheduling are those of ``python -m bench loop_host`` (from the bag, beside the 3
  processes); this bench keeps the sim ``spin_wait`` and the lockstep rows;
* processes: the instrumented sim (``python -m bench.bench_realtime --child ...``) in one child,
  ``pose_estimator`` and ``controller`` as the installed executables.

The sim is instrumented by subclassing (``TimedSim``): the monotonic time just before sample
``k`` is published and the time the first command answering ``k`` arrives in the sim, both on
the sim's clock, matched by ``sample_index``. A cycle is *missed* when its command arrived
after the next sample was taken (or never): that sample then applied an older command.

Environment: ``BENCH_REALTIME_S`` (wall seconds per realtime measurement, default 10),
``BENCH_LOCKSTEP_S`` (simulated seconds per lockstep measurement, default 10).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.machine import measure_vcpu_gaps, steal_ms, steal_since
from bench.realtime_loop_host import measure_loop_host
from bench.realtime_rows import (
    compute_rows,
    lockstep_row,
    loop_host_lockstep_row,
    loop_host_rows,
    realtime_rows,
    vcpu_gaps_row,
)

ROOT = Path(__file__).resolve().parent.parent
REALTIME_S = float(os.environ.get('BENCH_REALTIME_S', '10'))
LOCKSTEP_S = float(os.environ.get('BENCH_LOCKSTEP_S', '10'))
FIFO_PRIORITY = 50
"""``realtime_priority`` of every node in the SCHED_FIFO rows."""
ONE_CPU = str(max(os.sched_getaffinity(0)))
"""``cpu_affinity`` of every loop process in the one-CPU rows: the last CPU this may use."""


# --------------------------------------------------------------------------- child side
def _sim_params(
    mode: str,
    rate_hz: float,
    duration_s: float,
    priority: int,
    spin_wait: bool = False,
    cpus: str = '',
    dds_priority: int = 0,
) -> dict[str, Any]:
    """The sim's parameters; with ``spin_wait`` its loop thread keeps normal scheduling (a
    spinning SCHED_FIFO thread would starve its CPU; the sim refuses the two together)."""
    from positioner_description import load_stage
    from positioner_sim import equilibrium_currents

    stage = load_stage()
    return {
        'clock_mode': mode,
        'rate_hz': float(rate_hz),
        'duration_s': float(duration_s),
        'initial_pose': [float(v) for v in stage.operating_pose],
        'initial_currents': [float(c) for c in equilibrium_currents(stage)],
        'seed': 1,
        'realtime_priority': 0 if spin_wait else priority,
        'spin_wait': spin_wait,
        'cpu_affinity': cpus,
        'dds_priority': dds_priority,
    }


def _node_params(
    mode: str, rate_hz: float, priority: int, cpus: str = '', dds_priority: int = 0
) -> dict[str, Any]:
    """Estimator and controller parameters of a measurement (loop host or processes)."""
    return {
        'dt_s': 1.0 / rate_hz,
        'use_sim_time': mode == 'lockstep',
        'realtime_priority': priority,
        'cpu_affinity': cpus,
        'dds_priority': dds_priority,
    }


def _timed_sim_class() -> Any:
    from positioner_sim.sim_node import SimNode

    class TimedSim(SimNode):  # type: ignore[misc]
        """SimNode recording publish / answer times per ``sample_index``."""

        def __init__(self, capacity: int, **kwargs: Any) -> None:
            self.published_at = np.full(capacity, np.nan)
            self.answered_at = np.full(capacity, np.nan)
            super().__init__(**kwargs)

        def publish(self, sample: Any) -> None:
            k = sample.sample_index
            if k < self.published_at.size:
                self.published_at[k] = time.monotonic()
            super().publish(sample)

        def _on_command(self, msg: Any) -> None:
            now = time.monotonic()
            k = int(msg.sample_index)
            if 0 <= k < self.answered_at.size and math.isnan(self.answered_at[k]):
                self.answered_at[k] = now
            super()._on_command(msg)

    return TimedSim


def _summary(sim: Any, loop_s: float) -> dict[str, Any]:
    n = int(sim.sim.sample_index) + 1  # samples published: 0..sample_index
    pub = sim.published_at[:n]
    ans = sim.answered_at[:n]
    latency = ans - pub
    answered = np.isfinite(latency)
    start = pub[0]
    lateness = pub - (start + np.arange(n) * sim.period_s)
    # cycle k is missed if its command was not there when sample k+1 was taken, or if sample
    # k+1 was taken more than one period after its deadline (the loop did not run on time)
    late_command = ~(ans[:-1] <= pub[1:])
    late_sample = lateness[1:] > sim.period_s
    late = late_command | late_sample
    lat = latency[answered] * 1e3
    return {
        'samples': n,
        'loop_s': loop_s,
        'rate_hz': (n - 1) / (pub[-1] - pub[0]) if n > 1 else 0.0,
        'sim_s': float(sim.sim.time_s),
        'missed': int(np.count_nonzero(late)),
        'late_commands': int(np.count_nonzero(late_command)),
        'late_samples': int(np.count_nonzero(late_sample)),
        'unanswered': int(n - np.count_nonzero(answered)),
        'latency_ms_p50': float(np.percentile(lat, 50)) if lat.size else math.nan,
        'latency_ms_p99': float(np.percentile(lat, 99)) if lat.size else math.nan,
        'latency_ms_max': float(np.max(lat)) if lat.size else math.nan,
        'lateness_ms_p99': float(np.percentile(lateness, 99) * 1e3),
        'lateness_ms_max': float(np.max(lateness) * 1e3),
        'stats': dict(sim.stats),
    }


def child_sim(
    mode: str,
    rate_hz: float,
    duration_s: float,
    out: Path,
    profile: Path | None = None,
    priority: int = 0,
    spin_wait: bool = False,
    cpus: str = '',
    dds_priority: int = 0,
) -> None:
    """Run the instrumented sim; write its summary as JSON.

    The process is pinned to the sim's ``cpu_affinity`` (``affinity_of_nodes``), the loop
    thread takes its ``realtime_priority`` (``apply_highest_priority``), its Fast DDS threads
    its ``dds_priority``.
    """
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from positioner_runtime.affinity import apply_process_affinity
    from positioner_runtime.executor_node import (
        affinity_of_nodes,
        apply_highest_priority,
        highest,
    )
    from positioner_runtime.scheduling import apply_dds_priority
    from positioner_sim.sim_node import run_lockstep, run_realtime

    rclpy.init(args=[])
    executor = EventsExecutor()
    nodes: list[Any] = []
    try:
        capacity = int(duration_s * rate_hz) + 100
        params = _sim_params(mode, rate_hz, duration_s, priority, spin_wait, cpus, dds_priority)
        sim = _timed_sim_class()(
            capacity, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
        )
        nodes.append(sim)
        for node in nodes:
            executor.add_node(node)
        loop = run_lockstep if mode == 'lockstep' else run_realtime
        unpinned = apply_process_affinity(affinity_of_nodes(nodes))
        logger = sim.get_logger()
        refused = apply_dds_priority(highest(nodes, 'dds_priority'), logger.info, logger.warning)
        refused = apply_highest_priority(nodes) or refused
        cpu0, thread0 = time.process_time(), time.thread_time()
        steal0 = steal_ms()
        if profile is not None:
            import cProfile

            cProfile.runctx('loop(sim, executor)', globals(), locals(), str(profile))
        else:
            loop(sim, executor)
        loop_s = time.monotonic() - sim.loop_started
        summary = _summary(sim, loop_s)
        summary['steal_ms'] = steal_since(steal0)
        summary['cpu_us_per_cycle'] = (time.process_time() - cpu0) / summary['samples'] * 1e6
        summary['thread_cpu_us_per_cycle'] = (
            (time.thread_time() - thread0) / summary['samples'] * 1e6
        )
        summary['loadavg'] = os.getloadavg()[0]
        summary['priority'] = priority
        summary['dds_priority'] = dds_priority
        summary['priority_refused'] = refused
        summary['spin_wait'] = spin_wait
        summary['cpus'] = cpus
        summary['cpus_refused'] = unpinned
        out.write_text(json.dumps(summary), encoding='utf8')
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


# --------------------------------------------------------------------------- parent side
def _env() -> dict[str, str]:
    domain = 1 + (os.getpid() * 7 + int(time.monotonic() * 1000)) % 101
    return {
        'ROS_DOMAIN_ID': str(domain),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'PYTHONPATH': os.pathsep.join(filter(None, [str(ROOT), os.environ.get('PYTHONPATH', '')])),
    }


def _refused(pid: int, fifo: bool, cpus: str) -> str:
    """What /proc shows process ``pid`` was not given: SCHED_FIFO threads (``fifo``), every
    thread on ``cpus`` alone; '' when it has all it asked for."""
    from positioner_runtime.affinity import parse_cpu_list, thread_affinities
    from positioner_runtime.scheduling import fifo_threads

    if fifo and not fifo_threads(pid):
        return 'not under SCHED_FIFO: loop'
    if cpus and set(thread_affinities(pid).values()) != {parse_cpu_list(cpus)}:
        return f'not on CPU {cpus} alone: loop'
    return ''


def measure(
    mode: str,
    rate_hz: float,
    duration_s: float,
    topology: str,
    priority: int = 0,
    spin_wait: bool = False,
    cpus: str = '',
    dds_priority: int = 0,
) -> dict[str, Any]:
    """One measurement in child processes; the sim's summary dict (see ``_summary``), or with
    ``topology='composed'`` the loop host's (:func:`bench.realtime_loop_host.measure_loop_host`).

    ``priority``: the ``realtime_priority`` (SCHED_FIFO) of every node of the measurement; a
    refusal by the OS (of the sim or of another process) is in ``priority_refused``.
    ``cpus``: the ``cpu_affinity`` of every loop process; a process found running anywhere else
    (checked from /proc) is in ``cpus_refused``. ``dds_priority``: that of every loop process
    (the Fast DDS threads under SCHED_FIFO; a process without is in ``priority_refused``).
    """
    from positioner_bringup.processes import NodeProcess
    from positioner_runtime.affinity import parse_cpu_list, thread_affinities
    from positioner_runtime.scheduling import fifo_threads

    env = _env()
    params = _node_params(mode, rate_hz, priority, cpus, dds_priority)
    if topology == 'composed':
        sim = _sim_params(mode, rate_hz, duration_s, priority, spin_wait, cpus, dds_priority)

        def check(pid: int) -> str:
            return _refused(pid, priority > 0 or dds_priority > 0, cpus)

        result = measure_loop_host(mode, rate_hz, duration_s, env, sim, params, check)
        options = {'priority': priority, 'spin_wait': spin_wait, 'cpus': cpus}
        return {**result, **options, 'dds_priority': dds_priority}
    log_dir = Path(tempfile.mkdtemp(prefix='bench_realtime_'))
    out = log_dir / 'summary.json'
    command = [
        sys.executable,
        '-m',
        'bench.bench_realtime',
        '--child',
        mode,
        '--rate',
        str(rate_hz),
        '--duration',
        str(duration_s),
        '--out',
        str(out),
        '--priority',
        str(priority),
    ]
    if spin_wait:
        command.append('--spin-wait')
    if cpus:
        command += ['--cpus', cpus]
    if dds_priority:
        command += ['--dds-priority', str(dds_priority)]
    others = [
        NodeProcess('positioner_control', name, parameters=params, log_dir=log_dir, env=env)
        for name in ('controller', 'pose_estimator')
    ]
    sim = NodeProcess('bench', 'timed_sim', command=command, log_dir=log_dir, env=env)
    timeout = 60.0 + (duration_s * 5 if mode == 'lockstep' else duration_s * 2)
    unprioritized: list[str] = []
    unpinned: list[str] = []
    try:
        for proc in others:
            proc.start()
        sim.start()
        deadline = time.monotonic() + timeout
        while sim.is_running() and time.monotonic() < deadline:
            time.sleep(0.1)
        if priority > 0 or dds_priority > 0:  # SCHED_FIFO threads in every other process
            unprioritized = [p.label for p in others if not fifo_threads(p.pid)]
        if cpus:  # every thread of every other process on those CPUs (checked from /proc)
            wanted = parse_cpu_list(cpus)
            unpinned = [
                p.label for p in others if set(thread_affinities(p.pid).values()) != {wanted}
            ]
    finally:
        sim.stop()
        for proc in others:
            proc.stop()
    if not out.is_file():
        raise RuntimeError(
            f'{topology} {mode} {rate_hz} Hz: no summary; sim log:\n{sim.log_text()[-2000:]}'
        )
    result: dict[str, Any] = json.loads(out.read_text('utf8'))
    result['log_dir'] = str(log_dir)
    if unprioritized and not result['priority_refused']:
        result['priority_refused'] = 'not under SCHED_FIFO: ' + ', '.join(unprioritized)
    if unpinned and not result['cpus_refused']:
        result['cpus_refused'] = f'not on CPU {cpus} alone: ' + ', '.join(unpinned)
    return result


def _tuned(mode: str, rate_hz: float) -> dict[str, Any]:
    """3 processes on one CPU, the sim's loop spinning there, everything else SCHED_FIFO."""
    return measure(
        mode,
        rate_hz,
        REALTIME_S,
        'processes',
        FIFO_PRIORITY,
        spin_wait=True,
        cpus=ONE_CPU,
        dds_priority=FIFO_PRIORITY,
    )


def run() -> list[dict[str, Any]]:
    """Benchmark rows of the real-time loop (about 2 min wall)."""
    rows = compute_rows()
    rows.append(vcpu_gaps_row(measure_vcpu_gaps([int(ONE_CPU)], REALTIME_S)))
    rows.append(vcpu_gaps_row(measure_vcpu_gaps(sorted(os.sched_getaffinity(0)), REALTIME_S)))
    # the loop host at normal and SCHED_FIFO scheduling: python -m bench loop_host
    spin = ', sim spin_wait'
    r = measure('realtime', 1000.0, REALTIME_S, 'composed', spin_wait=True)
    rows += loop_host_rows('loop host', r, 1000.0, '<= 0.1 %', 'p99 <= 0.5', spin)
    fifo = f', SCHED_FIFO {FIFO_PRIORITY}'
    r = measure('realtime', 500.0, REALTIME_S, 'processes')
    rows += realtime_rows('3 processes', r, 500.0, '0', 'p99 < 2 (one period)')
    one_cpu = f', one CPU ({ONE_CPU})'
    r = measure('realtime', 500.0, REALTIME_S, 'processes', cpus=ONE_CPU)
    rows += realtime_rows('3 processes', r, 500.0, '0', 'p99 < 2 (one period)', one_cpu)
    tuned = f', one CPU ({ONE_CPU}) + sim spin_wait + FIFO {FIFO_PRIORITY}'
    r = _tuned('realtime', 500.0)
    rows += realtime_rows('3 processes', r, 500.0, '0', 'p99 < 2 (one period)', tuned)
    r = measure('realtime', 500.0, REALTIME_S, 'processes', spin_wait=True)
    rows += realtime_rows('3 processes', r, 500.0, '0', 'p99 < 2 (one period)', spin)
    r = measure('realtime', 500.0, REALTIME_S, 'processes', FIFO_PRIORITY)
    rows += realtime_rows('3 processes', r, 500.0, '0', 'p99 < 2 (one period)', fifo)
    r = measure('realtime', 1000.0, REALTIME_S, 'processes')
    rows += realtime_rows('3 processes', r, 1000.0, 'best effort', 'best effort')
    r = measure('realtime', 1000.0, REALTIME_S, 'processes', cpus=ONE_CPU)
    rows += realtime_rows('3 processes', r, 1000.0, 'best effort', 'best effort', one_cpu)
    r = _tuned('realtime', 1000.0)
    rows += realtime_rows('3 processes', r, 1000.0, 'best effort', 'best effort', tuned)
    r = measure('lockstep', 1000.0, LOCKSTEP_S, 'composed')
    rows.append(loop_host_lockstep_row('loop host', r, '>= 10'))
    rows.append(
        lockstep_row('3 processes', measure('lockstep', 1000.0, LOCKSTEP_S, 'processes'), '>= 1')
    )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--child', choices=('realtime', 'lockstep'))
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--duration', type=float, default=REALTIME_S)
    parser.add_argument('--out', type=Path)
    parser.add_argument('--priority', type=int, default=0, help='realtime_priority of all nodes')
    parser.add_argument('--spin-wait', action='store_true', help='the sim busy-waits (spin_wait)')
    parser.add_argument('--cpus', default='', help='cpu_affinity of every loop process')
    parser.add_argument('--dds-priority', type=int, default=0, help='dds_priority of all nodes')
    parser.add_argument('--profile', type=Path, help='child: cProfile the loop into this file')
    parser.add_argument(
        '--one',
        nargs=3,
        metavar=('MODE', 'RATE', 'TOPOLOGY'),
        help='one measurement, e.g. --one realtime 1000 composed',
    )
    args = parser.parse_args(argv)
    if args.child:
        child_sim(
            args.child,
            args.rate,
            args.duration,
            args.out,
            args.profile,
            args.priority,
            args.spin_wait,
            args.cpus,
            args.dds_priority,
        )
        return 0
    if args.one:
        mode, rate, topology = args.one
        result = measure(
            mode,
            float(rate),
            args.duration,
            topology,
            args.priority,
            args.spin_wait,
            args.cpus,
            args.dds_priority,
        )
        print(json.dumps(result, indent=1))
        return 0
    for row in run():
        print(row)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
