"""Run-level metrics: peak power, saturation, adaptive-estimate norms, loop timing, latency.

All have ``source: 'recorded'`` (they come from the recorded commands, status and stamps).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from positioner_description import Stage

from . import metrics as m
from .experiments import KIND_WORDS, span_text
from .rundata import RunData, StreamTiming
from .types import Metric, NotComputed

Outcome = tuple[list[Metric], list[NotComputed]]
NORMS: tuple[str, ...] = ('norm_a_hat', 'norm_bd_hat', 'norm_bu_hat', 'norm_wc_hat')
CLOCK_MISMATCH_S = 1.0
"""Receive latencies with a median beyond this [s] (or negative) mean different clocks."""


def _add(
    out: Outcome, name: str, unit: str, value: float, reason: str, window: str = 'run'
) -> None:
    if math.isfinite(value):
        out[0].append(Metric(name, unit, value, None, 'recorded', window))
    else:
        out[1].append(NotComputed(name, 'recorded', reason))


def _power_and_saturation(run: RunData, stage: Stage, out: Outcome) -> None:
    power = m.coil_powers(stage, run.currents)
    _add(
        out,
        'max_coil_power',
        'W',
        float(np.nanmax(power)) if np.isfinite(power).any() else math.nan,
        'no coil currents matched to the states',
    )
    if 'saturated' in run.status and np.isfinite(run.status['saturated']).any():
        _add(
            out,
            'saturation_time_fraction',
            '1',
            m.true_fraction(run.status['saturated']),
            'no controller status',
        )
    elif run.has_currents:
        rows = np.isfinite(run.currents).all(axis=1)
        _add(
            out,
            'saturation_time_fraction',
            '1',
            m.true_fraction(m.saturated_rows(stage, run.currents[rows])),
            'no currents',
            'run (coil at current limit)',
        )
    else:
        out[1].append(
            NotComputed(
                'saturation_time_fraction',
                'recorded',
                'neither controller status nor coil currents recorded',
            )
        )
    for flag in ('setpoint_clamped', 'adaptation_frozen'):
        if flag in run.status:
            _add(
                out,
                f'{flag}_fraction',
                '1',
                m.true_fraction(run.status[flag]),
                'no finite status samples',
            )


def _adaptive(run: RunData, out: Outcome) -> None:
    if not any(name in run.status for name in NORMS):
        out[1].append(NotComputed('norm_*_hat_*', 'recorded', 'no controller status recorded'))
        return
    for name in (n for n in NORMS if n in run.status):
        evo = m.evolution(run.status.get(name, np.zeros(0)))
        for what in ('start', 'end', 'max'):
            _add(
                out,
                f'{name}_{what}',
                '1',
                float(getattr(evo, what)),
                f'{name} has no finite samples',
            )


def _periods(prefix: str, times_s: np.ndarray, out: Outcome, reason: str) -> None:
    stats = m.period_stats(times_s)
    for what in ('mean', 'jitter_rms', 'max'):
        _add(out, f'{prefix}_period_{what}', 's', float(getattr(stats, what)), reason)


def _latency(prefix: str, lat: np.ndarray, out: Outcome, reason: str) -> None:
    ok = lat[np.isfinite(lat)]
    values = (
        (float(ok.mean()), float(np.percentile(ok, 99)), float(ok.max()))
        if ok.size
        else (math.nan,) * 3
    )
    for what, value in zip(('mean', 'p99', 'max'), values, strict=True):
        _add(out, f'{prefix}_{what}', 's', value, reason)


def _timing(sensors: StreamTiming | None, commands: StreamTiming | None, out: Outcome) -> None:
    if sensors is None:
        out[1].append(NotComputed('sensor_period_*', 'recorded', 'no sensor or state stamps'))
    else:
        _periods('sensor', sensors.stamp_s, out, 'fewer than 2 sensor samples')
        if np.any(sensors.sample_index > 0):
            _add(
                out,
                'lost_sensor_samples',
                '1',
                float(m.lost_samples(sensors.sample_index)),
                'no sample_index',
            )
    if commands is None:
        out[1].append(NotComputed('command_*', 'recorded', 'no coil current commands recorded'))
        return
    received = commands.receive_s if np.isfinite(commands.receive_s).all() else commands.stamp_s
    _periods('command', received, out, 'fewer than 2 commands')
    if sensors is None or not np.any(sensors.sample_index > 0):
        out[1].append(
            NotComputed(
                'control_latency_*', 'recorded', 'no sensor sample_index to match commands to'
            )
        )
        return
    _latency(
        'control_latency',
        m.latencies(
            sensors.sample_index, sensors.stamp_s, commands.sample_index, commands.stamp_s
        ),
        out,
        'no command answers a recorded sensor sample (sample_index)',
    )
    answered = np.isin(np.unique(sensors.sample_index), commands.sample_index)
    _add(out, 'unanswered_sample_fraction', '1', 1.0 - float(answered.mean()), 'no samples')
    receive = m.latencies(
        sensors.sample_index, sensors.stamp_s, commands.sample_index, commands.receive_s
    )
    median = float(np.nanmedian(receive)) if np.isfinite(receive).any() else math.nan
    if not 0.0 <= median <= CLOCK_MISMATCH_S:
        out[1].append(
            NotComputed(
                'receive_latency_*',
                'recorded',
                f'median {median:.3g} s: header stamps and bag receive times use different clocks',
            )
        )
        return
    _latency('receive_latency', receive, out, 'no receive times')


def _whole_run(metric: Metric, run: RunData) -> Metric:
    """The metric with its window said in words and span: the whole run."""
    start, end = (float(run.t_s[0]), float(run.t_s[-1])) if run.n else (0.0, 0.0)
    words = KIND_WORDS['run'] + metric.window.removeprefix('run')
    return replace(
        metric,
        window=f'{words}: {span_text(start, end)}',
        window_start_s=start,
        window_end_s=end,
    )


def run_level_metrics(run: RunData, stage: Stage) -> Outcome:
    """Power peak, saturation, adaptive norms (start/end/max), loop timing, latency.

    Every one is taken over the whole run (its window says so, with the span).
    """
    out: Outcome = ([], [])
    _power_and_saturation(run, stage, out)
    _adaptive(run, out)
    _timing(run.sensors_timing, run.commands_timing, out)
    return [_whole_run(x, run) for x in out[0]], out[1]
