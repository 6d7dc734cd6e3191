"""Run analysis (pure core, no rclpy): metrics, paper comparison, reports of recorded runs.

Typical use::

    run = load_run('runs/20250101T120000Z-z_ramp/bag')
    report = write_run_outputs('runs/20250101T120000Z-z_ramp', run, 'z_ramp', 'asmc')
"""

from .errors import AnalysisError, MissingDataError, OptionalDependencyError
from .evaluate import compute_metrics, read_metrics_json, write_metrics_json
from .experiments import (
    EXPERIMENT_METRICS,
    GENERIC,
    ExperimentSpec,
    MetricSpec,
    ResolvedWindow,
    Window,
    experiment_spec,
    paper_hover_power_w,
    resolve_window,
)
from .loading import load_run
from .rundata import AXES, COILS, RunData, StreamTiming
from .types import Metric, MetricsResult, NotComputed

__all__ = [
    'AXES',
    'COILS',
    'EXPERIMENT_METRICS',
    'GENERIC',
    'AnalysisError',
    'ExperimentSpec',
    'Metric',
    'MetricSpec',
    'MetricsResult',
    'MissingDataError',
    'NotComputed',
    'OptionalDependencyError',
    'ResolvedWindow',
    'RunData',
    'StreamTiming',
    'Window',
    'compute_metrics',
    'experiment_spec',
    'load_run',
    'paper_hover_power_w',
    'read_metrics_json',
    'resolve_window',
    'write_metrics_json',
]
