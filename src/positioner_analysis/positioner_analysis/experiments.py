"""The experiments of the paper (sec. 5), the time windows their metrics use, the paper's figures.

Windows are found from the setpoint, not from fixed times, so they fit any trajectory timing:

- ``run``: every state with a valid estimate and a setpoint;
- ``final_hold``: the final stretch over which the setpoint no longer changes;
- ``motion``: from the first to the last change of the setpoint on the given axes (a takeoff
  on other axes is excluded);

then ``skip_s`` seconds are dropped at the start, ``trim_end_s`` at the end and, if ``last_s``
is set, only the final ``last_s`` seconds are kept (``first_s``: only the first ones).

Every metric names its window in words and gives its span (e.g. ``steady state (final hold),
last 2 s: t = 13.000 .. 15.000 s``); :data:`START` is the start of the run (take-off and the
settling after it), where the per-axis start-transient peaks are taken.

The paper's windows match the presets of ``positioner_control.trajectory.presets`` (found from
the setpoint, so they also fit other timings): z_ramp steady state = the last 2 s of the 3 s
hold; y_sine = the full-amplitude periods (after the 4 s fade-in, before the 4 s fade-out);
spiral = the spiral itself (x, y moving, without the 2 s brake).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from positioner_description import coil_power, load_stage

from .errors import AnalysisError, MissingDataError
from .rundata import AXES, AXIS_UNITS, RunData

WindowKind = Literal['run', 'final_hold', 'motion']
MetricKind = Literal[
    'rms_error',
    'max_error',
    'contour_rms',
    'contour_max',
    'mean_power',
    'settling_time',
    'overshoot',
    'lag',
]
Compare = Literal['at_most', 'close']
SETPOINT_TOL = 1e-13
"""Setpoint changes below this [m, rad] count as "not changing"."""
ALL_AXES: tuple[int, ...] = tuple(range(6))
XYZ: tuple[int, ...] = (0, 1, 2)
KIND_WORDS: dict[str, str] = {
    'run': 'whole run',
    'final_hold': 'steady state (final hold)',
    'motion': 'motion of',
}
"""How each window kind is named in reports and metrics.json."""
START_S = 3.0
"""Length of the start window [s]: the 2 s take-off of every preset and 1 s of settling."""


@dataclass(frozen=True)
class Window:
    """A time window of a run, found from its setpoint (see the module docstring)."""

    kind: WindowKind
    axes: tuple[int, ...] = ALL_AXES
    skip_s: float = 0.0
    last_s: float | None = None
    trim_end_s: float = 0.0
    min_s: float = 0.2
    first_s: float | None = None
    label: str = ''
    """Words for the segment in :meth:`describe` (default: from ``kind``)."""

    def __post_init__(self) -> None:
        if self.kind not in ('run', 'final_hold', 'motion'):
            raise AnalysisError(f'unknown window kind {self.kind!r}')
        if (
            self.skip_s < 0
            or self.trim_end_s < 0
            or any(x is not None and x <= 0 for x in (self.last_s, self.first_s))
        ):
            raise AnalysisError(
                'Window.skip_s and trim_end_s must be >= 0, last_s and first_s > 0'
            )
        if not self.axes or any(a not in ALL_AXES for a in self.axes):
            raise AnalysisError(f'Window.axes must be indices 0..5, got {self.axes}')

    def describe(self) -> str:
        """Short text, e.g. ``steady state (final hold), last 2 s``."""
        text = self.label or KIND_WORDS[self.kind]
        if self.kind == 'motion' and not self.label:
            text += ' ' + ','.join(AXES[a] for a in self.axes)
        if self.skip_s:
            text += f', skip first {self.skip_s:g} s'
        if self.trim_end_s:
            text += f', drop last {self.trim_end_s:g} s'
        if self.first_s is not None:
            text += f', first {self.first_s:g} s'
        if self.last_s is not None:
            text += f', last {self.last_s:g} s'
        return text


START = Window('run', first_s=START_S, label='start (take-off and settling)')
"""The start of the run: its first :data:`START_S` seconds."""


@dataclass(frozen=True)
class ResolvedWindow:
    """A window applied to one run: its time span and a mask over the states."""

    window: Window
    start_s: float
    end_s: float
    mask: npt.NDArray[np.bool_]

    def describe(self) -> str:
        """Text with the span, e.g. ``whole run: t = 0.000 .. 17.000 s``."""
        return f'{self.window.describe()}: {span_text(self.start_s, self.end_s)}'


def span_text(start_s: float, end_s: float) -> str:
    """``t = 12.000 .. 17.000 s``: a window's span in run time."""
    return f't = {start_s:.3f} .. {end_s:.3f} s'


@dataclass(frozen=True)
class MetricSpec:
    """One experiment-specific metric: what, on which axes, over which window, the paper's value.

    Attributes
    ----------
    name, kind, window
        Metric name in metrics.json, what is computed, where.
    axes
        Axes of the pose involved (max over them for errors).
    paper
        The paper's figure in SI units, or None.
    compare
        ``'at_most'``: passes if ours <= paper; ``'close'``: passes if within ``rel_tol``.
    rel_tol
        Relative tolerance of ``'close'``.
    reference
        Where the paper gives it.
    band
        Settling band [m, rad] of ``settling_time``.
    """

    name: str
    kind: MetricKind
    window: Window
    axes: tuple[int, ...] = XYZ
    paper: float | None = None
    compare: Compare = 'at_most'
    rel_tol: float = 0.25
    reference: str = ''
    band: float = 10e-6

    @property
    def unit(self) -> str:
        """SI unit of the value."""
        if self.kind in ('contour_rms', 'contour_max'):
            return 'm'
        if self.kind == 'mean_power':
            return 'W'
        if self.kind in ('settling_time', 'lag'):
            return 's'
        return AXIS_UNITS[self.axes[0]]


@dataclass(frozen=True)
class ExperimentSpec:
    """An experiment: its main window (per-axis errors, mean power) and its own metrics."""

    name: str
    description: str
    main_window: Window
    metrics: tuple[MetricSpec, ...]
    start_window: Window = START
    """Where the per-axis start-transient peaks (``<axis>_start_peak_error``) are taken."""


def paper_hover_power_w() -> float:
    """Hover coil power of the paper, sec. 5.1: 4 vertical coils at 55 mA, 3.94 Ohm [W].

    Computed from the stage description's paper values (``vertical_hover_current_a``,
    ``coils.resistance_ohm``): ``4 * 0.055**2 * 3.94 = 47.7 mW``.
    """
    stage = load_stage()
    hover = stage.vertical_hover_current_a
    return coil_power(stage, [0.0, 0.0, 0.0, 0.0, hover, hover, hover, hover])


def _z_ramp() -> ExperimentSpec:
    steady = Window('final_hold', last_s=2.0)
    hold = Window('final_hold')
    return ExperimentSpec(
        'z_ramp',
        'Z ramp from 0 to 2 mm, hold; X, Y and angles held at 0 (paper sec. 5.1)',
        steady,
        (
            MetricSpec(
                'xy_steady_state_error_max',
                'max_error',
                steady,
                (0, 1),
                8e-6,
                reference='sec. 5.1, Fig. 6: X, Y steady-state errors within +-8 um',
            ),
            MetricSpec(
                'hover_coil_power',
                'mean_power',
                steady,
                paper=paper_hover_power_w(),
                compare='close',
                reference='sec. 5.1: 4 x 0.055^2 x 3.94 = 47.7 mW',
            ),
            MetricSpec('z_steady_state_error_max', 'max_error', steady, (2,)),
            MetricSpec(
                'z_settling_time',
                'settling_time',
                hold,
                (2,),
                band=10e-6,
                reference='band 10 um: abstract, errors kept within 10 um',
            ),
            MetricSpec('z_overshoot', 'overshoot', hold, (2,)),
        ),
    )


def _y_sine() -> ExperimentSpec:
    sine = Window('motion', axes=(1,), skip_s=4.0, trim_end_s=4.0)
    return ExperimentSpec(
        'y_sine',
        'Y sine at 0.25 Hz (paper sec. 5.2); the 4 s fade-in and fade-out dropped',
        sine,
        (
            MetricSpec(
                'y_rms_tracking_error',
                'rms_error',
                sine,
                (1,),
                6.1e-6,
                reference='sec. 5.2, Fig. 7: RMS tracking error 6.1 um',
            ),
            MetricSpec('y_max_tracking_error', 'max_error', sine, (1,)),
            MetricSpec(
                'y_tracking_lag',
                'lag',
                sine,
                (1,),
                reference='sec. 5.2: "little time delay" (not quantified)',
            ),
        ),
    )


def _spiral() -> ExperimentSpec:
    spiral = Window('motion', axes=(0, 1), trim_end_s=2.0)
    return ExperimentSpec(
        'spiral',
        '3-D spiral at 0.1 Hz, final amplitude 0.5 mm (paper sec. 5.2)',
        spiral,
        (
            MetricSpec(
                'contour_rms_error',
                'contour_rms',
                spiral,
                XYZ,
                24e-6,
                reference='sec. 5.2, Fig. 8: RMS contour error 24 um',
            ),
            MetricSpec('contour_max_error', 'contour_max', spiral, XYZ),
        ),
    )


EXPERIMENT_METRICS: dict[str, ExperimentSpec] = {
    spec.name: spec for spec in (_z_ramp(), _y_sine(), _spiral())
}
"""The paper's experiments by name; any other name gets :data:`GENERIC`."""

GENERIC = ExperimentSpec(
    'generic',
    'any run: whole run, steady state over the final 2 s hold',
    Window('run'),
    (MetricSpec('steady_state_error_max', 'max_error', Window('final_hold', last_s=2.0), XYZ),),
)


def experiment_spec(name: str) -> ExperimentSpec:
    """The spec of a paper experiment, else :data:`GENERIC`."""
    return EXPERIMENT_METRICS.get(name, GENERIC)


def _usable(run: RunData, source: str) -> npt.NDArray[np.bool_]:
    actual = run.actual(source)
    both = np.isfinite(actual[:, :3]).all(axis=1) & np.isfinite(run.setpoint_pose).all(axis=1)
    return np.asarray(both, dtype=np.bool_)


def _segment(
    run: RunData, window: Window, usable: npt.NDArray[np.bool_], source: str
) -> tuple[int, int]:
    """First and last state index of the window's segment, before skip/last."""
    rows = np.flatnonzero(usable)
    if rows.size < 2:
        raise MissingDataError(f'fewer than 2 states with both a {source} pose and a setpoint')
    sp = run.setpoint_pose[rows][:, window.axes]
    if window.kind == 'run':
        return int(rows[0]), int(rows[-1])
    if window.kind == 'final_hold':
        differs = np.flatnonzero(np.abs(sp - sp[-1]).max(axis=1) > SETPOINT_TOL)
        first = int(differs[-1]) + 1 if differs.size else 0
        return int(rows[first]), int(rows[-1])
    steps = np.flatnonzero(np.abs(np.diff(sp, axis=0)).max(axis=1) > SETPOINT_TOL)
    if steps.size == 0:
        names = ','.join(AXES[a] for a in window.axes)
        raise MissingDataError(f'the setpoint never moves on {names}')
    return int(rows[steps[0]]), int(rows[steps[-1] + 1])


def resolve_window(run: RunData, window: Window, source: str = 'estimate') -> ResolvedWindow:
    """Apply a window to a run.

    Raises
    ------
    MissingDataError
        No such segment, or it is shorter than ``window.min_s`` after skip/last.
    """
    usable = _usable(run, source)
    first, last = _segment(run, window, usable, source)
    start, end = float(run.t_s[first]), float(run.t_s[last])
    start += window.skip_s
    end -= window.trim_end_s
    if window.last_s is not None:
        start = max(start, end - window.last_s)
    if window.first_s is not None:
        end = min(end, start + window.first_s)
    if end - start < window.min_s:
        raise MissingDataError(
            f'window "{window.describe()}" lasts {max(end - start, 0):.3f} s '
            f'(< {window.min_s:g} s) in this run'
        )
    mask = usable & (run.t_s >= start) & (run.t_s <= end)
    return ResolvedWindow(window, start, end, mask)
