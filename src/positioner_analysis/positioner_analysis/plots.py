"""PNG plots of a run (matplotlib's Agg canvas; no pyplot, no display needed).

Positions are drawn in mm / um, angles in mrad / urad; the data stay SI.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from positioner_description import Stage, load_stage

from .errors import MissingDataError
from .experiments import KIND_WORDS, experiment_spec, resolve_window
from .metrics import STAMP_RESOLUTION_S as NS
from .metrics import coil_powers
from .report import format_value
from .rundata import AXES, COILS, RunData

MAX_POINTS = 20_000
"""Longer series are decimated to about this many points for drawing."""
DPI = 100


def _stride(run: RunData) -> slice:
    return slice(None, None, max(1, run.n // MAX_POINTS))


def _axis_scale(axis: int, small: bool) -> tuple[float, str]:
    if axis < 3:
        return (1e6, 'um') if small else (1e3, 'mm')
    return (1e6, 'urad') if small else (1e3, 'mrad')


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, format='png')
    return path


def _six(title: str) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(10, 11))
    axes = [fig.add_subplot(6, 1, i + 1) for i in range(6)]
    fig.suptitle(title)
    return fig, axes


def plot_pose(run: RunData, path: Path) -> Path:
    """Per-axis pose (estimate, truth) against the setpoint."""
    s = _stride(run)
    fig, axes = _six(f'{run.experiment or "run"}: pose vs setpoint')
    for a, ax in enumerate(axes):
        k, unit = _axis_scale(a, small=False)
        ax.plot(run.t_s[s], run.setpoint_pose[s, a] * k, 'k--', lw=1, label='setpoint')
        ax.plot(run.t_s[s], run.actual('estimate')[s, a] * k, lw=1, label='estimate')
        if run.has_truth and run.truth_pose is not None:
            ax.plot(run.t_s[s], run.truth_pose[s, a] * k, lw=0.8, alpha=0.7, label='truth')
        ax.set_ylabel(f'{AXES[a]} [{unit}]')
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='upper right', fontsize='small')
    axes[-1].set_xlabel('t [s]')
    return _save(fig, path)


def metric_windows(run: RunData) -> dict[str, tuple[str, float, float]]:
    """``start`` and ``main`` (the experiment's main window) as (words, start [s], end [s]).

    Marked on the tracking-error plot, so the plot shows which span the metrics cover.
    """
    spec = experiment_spec(run.experiment)
    found: dict[str, tuple[str, float, float]] = {}
    for key, window in (('start', spec.start_window), ('main', spec.main_window)):
        try:
            win = resolve_window(run, window)
        except MissingDataError:
            continue
        found[key] = (window.describe(), win.start_s, win.end_s)
    return found


def _mark_windows(ax: Axes, windows: dict[str, tuple[str, float, float]]) -> None:
    """The main window shaded (unless it is the whole run), the end of the start window."""
    if 'main' in windows and windows['main'][0] != KIND_WORDS['run']:
        words, start, end = windows['main']
        ax.axvspan(start, end, color='tab:green', alpha=0.12, lw=0, label=words)
    if 'start' in windows:
        words, _, end = windows['start']
        ax.axvline(end, color='tab:orange', ls=':', lw=1.2, label=f'end of {words}')


def plot_tracking_error(run: RunData, path: Path) -> Path:
    """Per-axis tracking error (pose - setpoint) from the estimate and the truth.

    The metric windows (:func:`metric_windows`) are marked.
    """
    s = _stride(run)
    fig, axes = _six(f'{run.experiment or "run"}: tracking error')
    windows = metric_windows(run)
    for a, ax in enumerate(axes):
        _mark_windows(ax, windows)
        k, unit = _axis_scale(a, small=True)
        ax.plot(run.t_s[s], run.error('estimate')[s, a] * k, lw=0.8, label='estimate')
        if run.has_truth:
            ax.plot(run.t_s[s], run.error('truth')[s, a] * k, lw=0.8, alpha=0.7, label='truth')
        ax.set_ylabel(f'e_{AXES[a]} [{unit}]')
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='upper right', fontsize='small')
    axes[-1].set_xlabel('t [s]')
    return _save(fig, path)


def plot_path(run: RunData, path: Path) -> Path:
    """Desired and actual path: XY plane and 3-D (positions in mm)."""
    s = _stride(run)
    fig = Figure(figsize=(12, 6))
    ax2 = fig.add_subplot(1, 2, 1)
    ax3 = fig.add_subplot(1, 2, 2, projection='3d')
    desired = run.setpoint_path[:, :3] * 1e3
    actual = run.actual('estimate')[s, :3] * 1e3
    ax2.plot(desired[:, 0], desired[:, 1], 'k--', lw=1, label='setpoint')
    ax2.plot(actual[:, 0], actual[:, 1], lw=0.8, label='estimate')
    ax3.plot(desired[:, 0], desired[:, 1], desired[:, 2], 'k--', lw=1)
    ax3.plot(actual[:, 0], actual[:, 1], actual[:, 2], lw=0.8)
    if run.has_truth and run.truth_pose is not None:
        truth = run.truth_pose[s, :3] * 1e3
        ax2.plot(truth[:, 0], truth[:, 1], lw=0.8, alpha=0.7, label='truth')
        ax3.plot(truth[:, 0], truth[:, 1], truth[:, 2], lw=0.8, alpha=0.7)
    ax2.set_xlabel('x [mm]')
    ax2.set_ylabel('y [mm]')
    ax2.set_aspect('equal', adjustable='datalim')
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize='small')
    ax3.set_xlabel('x [mm]')
    ax3.set_ylabel('y [mm]')
    ax3.set_zlabel('z [mm]')
    fig.suptitle(f'{run.experiment or "run"}: path')
    return _save(fig, path)


def plot_currents(run: RunData, path: Path, stage: Stage | None = None) -> Path:
    """Coil currents (mA) and the total resistive coil power (mW)."""
    s = _stride(run)
    stage = stage or load_stage()
    fig = Figure(figsize=(10, 7))
    top = fig.add_subplot(2, 1, 1)
    for c, name in enumerate(COILS):
        top.plot(run.t_s[s], run.currents[s, c] * 1e3, lw=0.8, label=name)
    top.set_ylabel('current [mA]')
    top.legend(ncol=4, fontsize='small')
    top.grid(True, alpha=0.3)
    bottom = fig.add_subplot(2, 1, 2, sharex=top)
    bottom.plot(run.t_s[s], coil_powers(stage, run.currents[s]) * 1e3, 'k', lw=0.8)
    bottom.set_ylabel('coil power [mW]')
    bottom.set_xlabel('t [s]')
    bottom.grid(True, alpha=0.3)
    fig.suptitle(f'{run.experiment or "run"}: coil currents and power')
    return _save(fig, path)


def plot_adaptive(run: RunData, path: Path) -> Path:
    """Norms of the adaptive estimates A_hat, Bd_hat, Bu_hat, Wc_hat (paper eq. 24) over time."""
    s = _stride(run)
    fig = Figure(figsize=(10, 5))
    ax = fig.add_subplot(1, 1, 1)
    for name in ('norm_a_hat', 'norm_bd_hat', 'norm_bu_hat', 'norm_wc_hat'):
        if name in run.status:
            ax.plot(run.t_s[s], run.status[name][s], lw=1, label=name)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('Frobenius norm [1]')
    ax.set_yscale('symlog', linthresh=1e-3)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize='small')
    fig.suptitle(f'{run.experiment or "run"}: adaptive estimates')
    return _save(fig, path)


@dataclass(frozen=True, eq=False)
class PeriodDeviation:
    """Sensor sample periods as deviations from their median, in whole nanoseconds.

    Attributes
    ----------
    nominal_s
        Median period [s], rounded to 1 ns.
    deviation_s
        Each period minus ``nominal_s`` [s], rounded to 1 ns: the float rounding of stamps
        relative to the run start (well below 1 ns) is shown as zero, not as jitter.
    """

    nominal_s: float
    deviation_s: npt.NDArray[np.float64]

    @property
    def exact(self) -> bool:
        """True if every period equals the nominal one (lockstep: exact by construction)."""
        return not bool(np.any(self.deviation_s))


def period_deviation(stamps_s: npt.ArrayLike) -> PeriodDeviation:
    """The periods between sorted stamps [s] as :class:`PeriodDeviation` (needs 2+ stamps)."""
    stamps = np.sort(np.asarray(stamps_s, dtype=np.float64))
    periods = np.diff(stamps[np.isfinite(stamps)])
    if periods.size == 0:
        raise MissingDataError('fewer than 2 sensor stamps to plot the loop timing from')
    nominal = float(np.round(np.median(periods) / NS) * NS)
    deviation = np.round((periods - nominal) / NS) * NS
    return PeriodDeviation(nominal, np.asarray(deviation + 0.0, dtype=np.float64))


def _plain_axis(ax: Axes) -> None:
    """Tick labels as plain numbers: no offset (``1e-10+1e3``) that magnifies tiny spreads."""
    formatter = ScalarFormatter(useOffset=False)
    formatter.set_scientific(False)
    ax.xaxis.set_major_formatter(formatter)


def timing_figure(run: RunData) -> Figure:
    """Histogram of the sensor sample period's deviation from its median (us).

    An exact period (every deviation below 1 ns, as lockstep gives by construction) is drawn
    as one bar at zero and said in words, not as jitter.
    """
    if run.sensors_timing is None:
        raise MissingDataError('no sensor stamps to plot the loop timing from')
    dev = period_deviation(run.sensors_timing.stamp_s)
    nominal = format_value(dev.nominal_s, 's')
    fig = Figure(figsize=(8, 4))
    ax = fig.add_subplot(1, 1, 1)
    if dev.exact:
        ax.bar([0.0], [dev.deviation_s.size], width=0.1)
        ax.set_xlim(-1.0, 1.0)
        clock = 'lockstep: ' if run.clock == 'lockstep' else ''
        ax.set_title(
            f'{clock}exact period: all {dev.deviation_s.size} intervals are {nominal} (to 1 ns)',
            fontsize='medium',
        )
    else:
        ax.hist(dev.deviation_s * 1e6, bins=100)
        ax.set_yscale('log')
        ax.set_title(f'{run.clock or "clock unknown"}: median period {nominal}', fontsize='medium')
    _plain_axis(ax)
    ax.set_xlabel(f'sensor sample period - {nominal} [us]')
    ax.set_ylabel('count')
    fig.suptitle(f'{run.experiment or "run"}: loop timing')
    return fig


def plot_timing(run: RunData, path: Path) -> Path:
    """Write :func:`timing_figure` to ``path``."""
    return _save(timing_figure(run), path)


def _wants_path(run: RunData, experiment: str) -> bool:
    spec = experiment_spec(experiment)
    return run.setpoint_path.shape[0] > 1 and any(
        x.kind.startswith('contour') for x in spec.metrics
    )


def write_plots(
    run: RunData, plots_dir: Path | str, experiment: str = '', stage: Stage | None = None
) -> tuple[dict[str, Path], list[str]]:
    """Draw every plot the run's data allow.

    Returns
    -------
    plots
        Plot name -> PNG path.
    skipped
        One sentence per plot that could not be drawn.
    """
    target = Path(plots_dir)
    target.mkdir(parents=True, exist_ok=True)
    name = experiment or run.experiment
    if name != run.experiment:
        run = replace(run, experiment=name)
    todo: list[tuple[str, bool, str, Callable[[RunData, Path], Path]]] = [
        ('pose', run.n > 0, 'no states', plot_pose),
        (
            'tracking_error',
            run.n > 0 and bool(np.isfinite(run.setpoint_pose).any()),
            'no setpoint',
            plot_tracking_error,
        ),
        ('path', _wants_path(run, name), 'not a contour experiment', plot_path),
        (
            'coil_currents',
            run.has_currents,
            'no coil currents',
            lambda r, p: plot_currents(r, p, stage),
        ),
        ('adaptive_norms', 'norm_a_hat' in run.status, 'no controller status', plot_adaptive),
        (
            'timing',
            run.sensors_timing is not None and run.sensors_timing.stamp_s.size > 2,
            'no sensor stamps',
            plot_timing,
        ),
    ]
    plots: dict[str, Path] = {}
    skipped: list[str] = []
    for plot, possible, why, draw in todo:
        if possible:
            plots[plot] = draw(run, target / f'{plot}.png')
        else:
            skipped.append(f'plot {plot} not drawn: {why}')
    return plots, skipped
