"""Compute every metric of a run (:func:`compute_metrics`) and read/write ``metrics.json``.

``metrics.json``::

    {"experiment": "z_ramp", "controller": "asmc",
     "metrics": [{"name": "xy_steady_state_error_max", "unit": "m", "value": 3.1e-06,
                  "paper": 8e-06, "source": "estimate", "window": "steady state (final hold),
                  last 2 s: t = 3.000 .. 5.000 s", "compare": "at_most", "rel_tol": 0.25,
                  "window_start_s": 3.0, "window_end_s": 5.0}, ...],
     "windows": [{"window": "steady state (final hold), last 2 s: t = 3.000 .. 5.000 s",
                  "start_s": 3.0, "end_s": 5.0, "sources": ["raw", "estimate"],
                  "metrics": ["xy_steady_state_error_max", ...]},
                 ...],
     "not_computed": [{"name": ..., "source": ..., "reason": ...}],
     "notes": ["/positioner/sim/true_state is not in the bag: ..."], "run": "<bag path>"}

Every metric says its window: in words (``whole run``, ``steady state (final hold)``, ``motion
of y``, ``start (take-off and settling)``, with what was dropped) and as a span of run time;
``windows`` lists each window once with the metrics computed over it. The start-transient
peaks ``<axis>_start_peak_error`` (largest ``|pose - setpoint|`` in the first 3 s, see
:data:`positioner_analysis.experiments.START`) report the take-off transient that the
steady-state and motion windows leave out.

Pose metrics (every axis, rotations included) come from up to three sources, as the paper
measured: ``'raw'``, the pose solved from each raw sensor sample alone (no filter; what the
paper's sensors measured), ``'estimate'``, the pose estimator's filtered output, and, if the run
has ground truth, ``'truth'``. A run without solved raw samples (no ``/positioner/sensors`` in
the bag, or no solver given to ``load_run``) lists ``raw`` under ``not_computed``. Power,
saturation, timing and adaptive norms come from the recorded commands, status and stamps
(``'recorded'``); the paper's power figure is given with each pose source (same commands).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from positioner_description import Stage, load_stage

from . import metrics as m
from .errors import AnalysisError, MissingDataError
from .experiments import MetricSpec, ResolvedWindow, Window, experiment_spec, resolve_window
from .rundata import AXES, AXIS_UNITS, RunData
from .runlevel import run_level_metrics
from .types import Metric, MetricsResult, NotComputed, Source

__all__ = ['RAW_MISSING', 'compute_metrics', 'read_metrics_json', 'write_metrics_json']
RAW_MISSING = (
    'no pose solved from raw sensor samples in this run (the bag has no /positioner/sensors '
    'readings, e.g. one recorded without them, or they were not solved)'
)
Outcome = tuple[list[Metric], list[NotComputed]]


def _value(
    run: RunData, spec: MetricSpec, win: ResolvedWindow, source: Source, stage: Stage
) -> float:
    mask = win.mask
    if spec.kind in ('rms_error', 'max_error'):
        err = run.error(source)[mask][:, spec.axes]
        return m.rms(err) if spec.kind == 'rms_error' else m.max_abs(err)
    if spec.kind in ('contour_rms', 'contour_max'):
        path_t = run.setpoint_t_s
        near = (path_t >= win.start_s - 1.0) & (path_t <= win.end_s + 1.0)
        path = run.setpoint_path[near][:, spec.axes]
        err = m.contour_errors(run.actual(source)[mask][:, spec.axes], path)
        return m.rms(err) if spec.kind == 'contour_rms' else m.max_abs(err)
    if spec.kind == 'mean_power':
        if not run.has_currents:
            raise MissingDataError('no coil currents recorded')
        power = m.coil_powers(stage, run.currents[mask])
        return float(np.nanmean(power)) if np.isfinite(power).any() else math.nan
    axis = spec.axes[0]
    if spec.kind == 'lag':
        return m.tracking_lag(
            run.t_s[mask], run.actual(source)[mask][:, axis], run.setpoint_pose[mask][:, axis]
        )
    if spec.kind == 'settling_time':
        return m.settling_time(
            run.t_s[mask], run.error(source)[mask][:, axis], spec.band, win.start_s
        )
    sp = run.setpoint_pose[:, axis]
    before = sp[np.isfinite(sp) & (run.t_s < win.start_s)]
    start = float(before[0]) if before.size else float(sp[mask][0])
    return m.overshoot(run.actual(source)[mask][:, axis], float(sp[mask][-1]), start)


def _why_nan(spec: MetricSpec) -> str:
    if spec.kind == 'settling_time':
        return f'the error is still outside the {spec.band:g} band at the end of the window'
    return 'no finite samples in the window'


def _spec_metric(run: RunData, spec: MetricSpec, source: Source, stage: Stage) -> Outcome:
    try:
        win = resolve_window(run, spec.window, source)
        value = _value(run, spec, win, source, stage)
    except MissingDataError as exc:
        return [], [NotComputed(spec.name, source, str(exc))]
    if not math.isfinite(value):
        return [], [NotComputed(spec.name, source, _why_nan(spec))]
    return [
        Metric(
            spec.name,
            spec.unit,
            value,
            spec.paper,
            source,
            win.describe(),
            spec.compare if spec.paper is not None else None,
            spec.rel_tol,
            win.start_s,
            win.end_s,
        )
    ], []


def _axis_metrics(
    run: RunData, win: ResolvedWindow, source: Source, skip: set[str]
) -> list[Metric]:
    err = run.error(source)[win.mask]
    out: list[Metric] = []
    for a, axis in enumerate(AXES):
        for what, fn in (('rms', m.rms), ('max', m.max_abs)):
            name = f'{axis}_{what}_tracking_error'
            value = fn(err[:, a])
            if name not in skip and math.isfinite(value):
                out.append(_windowed(name, AXIS_UNITS[a], value, source, win))
    return out


def _windowed(name: str, unit: str, value: float, source: Source, win: ResolvedWindow) -> Metric:
    """A metric without a paper figure over ``win`` (its words and span)."""
    return Metric(
        name,
        unit,
        value,
        None,
        source,
        win.describe(),
        window_start_s=win.start_s,
        window_end_s=win.end_s,
    )


def _start_metrics(run: RunData, window: Window, source: Source) -> Outcome:
    """Per-axis peak ``|pose - setpoint|`` over the start window: the take-off transient."""
    try:
        win = resolve_window(run, window, source)
    except MissingDataError as exc:
        return [], [NotComputed('*_start_peak_error', source, str(exc))]
    err = run.error(source)[win.mask]
    out: list[Metric] = []
    for a, axis in enumerate(AXES):
        value = m.max_abs(err[:, a])
        if math.isfinite(value):
            out.append(_windowed(f'{axis}_start_peak_error', AXIS_UNITS[a], value, source, win))
    return out, []


def _estimation_metrics(run: RunData, win: ResolvedWindow) -> list[Metric]:
    """RMS of estimate - truth and, with raw samples, raw - truth per axis over ``win``."""
    out = []
    for source, prefix in (('estimate', 'estimation'), ('raw', 'raw_sensor')):
        if source == 'raw' and not run.has_raw:
            continue
        diff = run.actual(source)[win.mask] - run.actual('truth')[win.mask]
        for a, axis in enumerate(AXES):
            value = m.rms(diff[:, a])
            if math.isfinite(value):
                name = f'{axis}_{prefix}_error_rms'
                out.append(_windowed(name, AXIS_UNITS[a], value, 'truth', win))
    return out


def _pose_metrics(run: RunData, experiment: str, source: Source, stage: Stage) -> Outcome:
    spec = experiment_spec(experiment)
    metrics: list[Metric] = []
    missing: list[NotComputed] = []
    for item in spec.metrics:
        got, lost = _spec_metric(run, item, source, stage)
        metrics += got
        missing += lost
    got, lost = _start_metrics(run, spec.start_window, source)
    metrics += got
    missing += lost
    try:
        main = resolve_window(run, spec.main_window, source)
    except MissingDataError as exc:
        missing.append(NotComputed('*_tracking_error', source, str(exc)))
        return metrics, missing
    metrics += _axis_metrics(run, main, source, {s.name for s in spec.metrics})
    if source == 'truth':
        metrics += _estimation_metrics(run, main)
    elif source == 'estimate' and run.has_currents:
        power = m.coil_powers(stage, run.currents[main.mask])
        if np.isfinite(power).any():
            metrics.append(
                _windowed('mean_coil_power', 'W', float(np.nanmean(power)), 'recorded', main)
            )
    return metrics, missing


def compute_metrics(
    run: RunData,
    experiment: str | None = None,
    controller: str | None = None,
    stage: Stage | None = None,
) -> MetricsResult:
    """Every metric of a run, and what could not be computed and why.

    Parameters
    ----------
    run
        The run.
    experiment
        ``z_ramp``, ``y_sine``, ``spiral`` (paper windows and figures) or any other name
        (generic metrics); default ``run.experiment``.
    controller
        ``asmc``, ``pid``, ``smc``...; default ``run.controller``.
    stage
        Stage description; default :func:`positioner_description.load_stage`.
    """
    stage = stage or load_stage()
    name = experiment if experiment is not None else (run.experiment or 'unnamed')
    metrics: list[Metric] = []
    missing: list[NotComputed] = []
    sources: list[Source] = ['raw'] if run.has_raw else []
    sources += ['estimate', 'truth'] if run.has_truth else ['estimate']
    for source in sources:
        got, lost = _pose_metrics(run, name, source, stage)
        metrics += got
        missing += lost
    if not run.has_raw:
        missing.append(NotComputed('*', 'raw', RAW_MISSING))
    if not run.has_truth:
        missing.append(NotComputed('*', 'truth', 'no ground truth in this run'))
    got, lost = run_level_metrics(run, stage)
    metrics += got
    missing += lost
    return MetricsResult(
        name,
        controller if controller is not None else run.controller,
        tuple(metrics),
        tuple(missing),
        run.notes,
        run.source,
    )


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_metrics_json(path: Path | str, result: MetricsResult) -> Path:
    """Write ``metrics.json`` (see the module docstring); returns the path."""
    target = Path(path)
    data = result.to_dict()
    data['metrics'] = [{k: _clean(v) for k, v in item.items()} for item in data['metrics']]
    target.write_text(json.dumps(data, indent=2) + '\n', 'utf8')
    return target


def read_metrics_json(path: Path | str) -> MetricsResult:
    """Read a ``metrics.json`` written by :func:`write_metrics_json` (or by hand).

    Raises
    ------
    AnalysisError
        Not JSON, or not the metrics.json layout.
    """
    try:
        data = json.loads(Path(path).read_text('utf8'))
        return MetricsResult.from_dict(data)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AnalysisError(f'{path} is not a readable metrics.json: {exc}') from exc
