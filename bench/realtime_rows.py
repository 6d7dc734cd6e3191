"""Rows of ``python -m bench realtime``: the measurements of :mod:`bench.bench_realtime` and
:mod:`bench.realtime_loop_host` as table rows (``{'name', 'value', 'unit', 'target', 'note'}``),
and the in-process compute row."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

COMPUTE_SAMPLES = 5000


def _loop_options(r: dict[str, Any]) -> str:
    options = []
    if r.get('spin_wait'):
        options.append('sim spin_wait (its loop thread busy-waits: one whole core)')
    if r.get('priority'):
        which = 'every node but the spinning sim' if r.get('spin_wait') else 'every node'
        options.append(f'{which} realtime_priority {r["priority"]} (SCHED_FIFO)')
    if r.get('dds_priority'):
        options.append(f'every Fast DDS thread dds_priority {r["dds_priority"]} (SCHED_FIFO)')
    if r.get('cpus'):
        options.append(f'every loop process on CPU {r["cpus"]} (cpu_affinity), checked')
    return ''.join(f'; {option}' for option in options)


def _steal(r: dict[str, Any]) -> str:
    steal = r.get('steal_ms') or []
    if not steal:
        return ''
    return '; host steal during it ' + ' / '.join(f'{v:.0f}' for v in steal) + ' ms (per vCPU)'


def vcpu_gaps_row(r: dict[str, Any]) -> dict[str, Any]:
    """The machine's floor (``measure_vcpu_gaps``): gaps of busy loops, one per vCPU given."""
    per_cpu = r['gaps_ms']
    where = ', '.join(str(c) for c in r['cpus'])
    alone = 'alone on CPU' if len(r['cpus']) == 1 else 'at once on CPUs'
    counts = ', '.join(  # no '|': the value goes into a markdown table
        f'CPU {cpu}: {len(gaps)} / {sum(1 for g in gaps if g > 1.0)}'
        for cpu, gaps in per_cpu.items()
    )
    longest = '; '.join(
        f'CPU {cpu}: ' + (', '.join(f'{g:.2f}' for g in gaps[:4]) or '-')
        for cpu, gaps in per_cpu.items()
    )
    return {
        'name': f'machine: gaps of busy loops {alone} {where} (> 0.5 / > 1 ms)',
        'value': counts,
        'unit': f'per {r["seconds"]:.0f} s',
        'target': '(the floor)',
        'note': f'longest [ms] {longest}: the vCPU was not running although the loop never '
        f'waits, so a cycle on that CPU can be that late whatever the software does'
        f'{_steal(r)}, load avg {r["loadavg"]:.1f}',
    }


def _refusal(r: dict[str, Any]) -> str:
    """Why the measurement did not run as asked ('' when it did)."""
    if r.get('cpus_refused'):
        return f'cpu_affinity {r["cpus"]} not applied: {r["cpus_refused"]}'
    if r.get('priority_refused'):
        return f'the OS refused realtime_priority {r["priority"]}: {r["priority_refused"]}'
    return ''


def realtime_rows(
    label: str,
    r: dict[str, Any],
    rate_hz: float,
    lost_target: str,
    latency_target: str,
    suffix: str = '',
) -> list[dict[str, Any]]:
    """Rate, missed cycles and latency rows of ``label RATE Hz{suffix}``; one row saying so
    when the OS refused the measurement's real-time priority or CPU affinity."""
    label = f'{label} {rate_hz:.0f} Hz{suffix}'
    refused = _refusal(r)
    if refused:
        return [
            {
                'name': f'{label}: missed cycles',
                'value': 'refused',
                'unit': '',
                'target': lost_target,
                'note': f'not measured, {refused}',
            }
        ]
    missed_pct = 100.0 * r['missed'] / max(r['samples'] - 1, 1)
    late_pct = 100.0 * r['late_samples'] / max(r['samples'] - 1, 1)
    return [
        {
            'name': f'{label}: achieved sample rate',
            'value': r['rate_hz'],
            'unit': 'Hz',
            'target': f'>= {rate_hz - 1:.0f}',
            'note': f'{r["samples"]} samples in {r["loop_s"]:.1f} s; absolute schedule, '
            f'lateness p99 {r["lateness_ms_p99"]:.3f} ms, max '
            f'{r["lateness_ms_max"]:.2f} ms, overruns {r["stats"]["overruns"]}; sim '
            f'process CPU {r["cpu_us_per_cycle"]:.0f} us/cycle (loop thread '
            f'{r["thread_cpu_us_per_cycle"]:.0f}), load avg '
            f'{r["loadavg"]:.1f}{_loop_options(r)}{_steal(r)}',
        },
        {
            'name': f'{label}: missed cycles',
            'value': missed_pct,
            'unit': '%',
            'target': lost_target,
            'note': f'a cycle is missed when its command came after the next sample or the '
            f'next sample was taken > 1 period late: {r["late_commands"]} commands late '
            f'({r["unanswered"]} never arrived), {r["late_samples"]} '
            f'samples late ({late_pct:.2f} %); sim stats {r["stats"]}',
        },
        {
            'name': f'{label}: sample -> command latency p50 / p99',
            'value': f'{r["latency_ms_p50"]:.3f} / {r["latency_ms_p99"]:.3f}',
            'unit': 'ms',
            'target': latency_target,
            'note': f'sensor publish -> CoilCurrents arrival in the sim, by sample_index; max '
            f'{r["latency_ms_max"]:.2f} ms',
        },
    ]


def lockstep_row(label: str, r: dict[str, Any], target: str) -> dict[str, Any]:
    return {
        'name': f'lockstep {label}: sim s per wall s',
        'value': r['sim_s'] / r['loop_s'],
        'unit': 'x realtime',
        'target': target,
        'note': f'{r["sim_s"]:.1f} sim s in {r["loop_s"]:.2f} s wall; round trip p50 '
        f'{r["latency_ms_p50"]:.3f} ms, p99 {r["latency_ms_p99"]:.3f} ms; '
        f'timeouts {r["stats"]["timeouts"]}; sim process CPU '
        f'{r["cpu_us_per_cycle"]:.0f} us/cycle (loop thread {r["thread_cpu_us_per_cycle"]:.0f})'
        f', load avg {r["loadavg"]:.1f}',
    }


def loop_host_rows(
    label: str,
    r: dict[str, Any],
    rate_hz: float,
    lost_target: str,
    latency_target: str,
    suffix: str = '',
) -> list[dict[str, Any]]:
    """Rate, late samples and read -> write latency of the loop host (its own figures); one
    row saying so when /proc showed it without the priority or CPUs it asked for."""
    label = f'{label} {rate_hz:.0f} Hz{suffix}'
    if r.get('refused'):
        return [
            {
                'name': f'{label}: missed cycles',
                'value': 'refused',
                'unit': '',
                'target': lost_target,
                'note': f'not measured as asked: {r["refused"]}',
            }
        ]
    missed_pct = 100.0 * r['missed'] / max(r['samples'], 1)
    return [
        {
            'name': f'{label}: achieved sample rate',
            'value': r['rate_hz'],
            'unit': 'Hz',
            'target': f'>= {rate_hz - 1:.0f}',
            'note': f'{r["samples"]} samples in {r["loop_s"]:.1f} s (the loop done line '
            f'of the host); absolute schedule; sim stats {r["stats"]}; host process CPU '
            f'{r["cpu_us_per_cycle"]:.0f} us/cycle, load avg {r["loadavg"]:.1f}'
            f'{_loop_options(r)}',
        },
        {
            'name': f'{label}: missed cycles',
            'value': missed_pct,
            'unit': '%',
            'target': lost_target,
            'note': f'a cycle is missed when its command was written more than one period '
            f'after the sample was due (LoopStats of the host): {r["missed"]} of '
            f'{r["samples"]}',
        },
        {
            'name': f'{label}: sample -> command latency p50 / p99',
            'value': f'{r["latency_ms_p50"]:.3f} / {r["latency_ms_p99"]:.3f}',
            'unit': 'ms',
            'target': latency_target,
            'note': f'read -> write in the loop thread (no topic between the cores); max '
            f'{r["latency_ms_max"]:.2f} ms',
        },
    ]


def loop_host_lockstep_row(label: str, r: dict[str, Any], target: str) -> dict[str, Any]:
    """Sim seconds per wall second of the loop host in lockstep (no setpoint awaited)."""
    return {
        'name': f'lockstep {label}: sim s per wall s',
        'value': r['sim_s'] / r['loop_s'],
        'unit': 'x realtime',
        'target': target,
        'note': f'{r["sim_s"]:.1f} sim s in {r["loop_s"]:.2f} s wall ({r["rate_hz"]:.0f} '
        f'samples/s, loop done line of the host); read -> write p50 '
        f'{r["latency_ms_p50"]:.3f} ms, p99 {r["latency_ms_p99"]:.3f} ms; load avg '
        f'{r["loadavg"]:.1f}',
    }


def compute_rows(samples: int = COMPUTE_SAMPLES) -> list[dict[str, Any]]:
    """Estimator update + controller step per cycle, in-process, no DDS, on a sim stream."""
    from positioner_control.control import SetpointSample, make_controller
    from positioner_control.estimation import PoseEstimator
    from positioner_description import load_stage
    from positioner_sim import SimConfig, Simulator, equilibrium_currents

    stage = load_stage()
    hover = equilibrium_currents(stage)
    sim = Simulator(
        stage,
        SimConfig(initial_pose=tuple(stage.operating_pose), initial_currents=tuple(hover), seed=1),
    )
    estimator = PoseEstimator(stage)
    controller = make_controller('asmc', stage)
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    est_t, ctl_t = np.empty(samples), np.empty(samples)
    sample = sim.sample()
    currents = hover
    for k in range(samples + 500):
        t0 = time.perf_counter()
        estimate = estimator.update(sample.distance, sample.status, sample.time_s)
        t1 = time.perf_counter()
        out = controller.step(estimate.pose, estimate.velocity, setpoint, estimate.valid)
        t2 = time.perf_counter()
        if k >= 500:  # after warm-up
            est_t[k - 500], ctl_t[k - 500] = t1 - t0, t2 - t1
        currents = out.currents
        sample = sim.step(currents)
    total = (est_t + ctl_t) * 1e6
    return [
        {
            'name': 'estimator + controller compute per cycle p50 / p99',
            'value': f'{np.median(total):.1f} / {np.percentile(total, 99):.1f}',
            'unit': 'us',
            'target': '< 50 (p50)',
            'note': f'estimator {np.median(est_t) * 1e6:.1f} us + ASMC controller '
            f'{np.median(ctl_t) * 1e6:.1f} us (p50), {samples} closed-loop samples, '
            'core only (no messages, no DDS)',
        }
    ]
