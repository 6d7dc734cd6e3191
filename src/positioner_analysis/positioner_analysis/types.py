"""Result records: :class:`Metric`, :class:`NotComputed`, :class:`MetricsResult`."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

Source = Literal['raw', 'estimate', 'truth', 'recorded']
SOURCES: tuple[Source, ...] = ('raw', 'estimate', 'truth')
"""The pose sources, as the paper measured: ``'raw'`` the pose solved from each raw sensor
sample alone (no filter), ``'estimate'`` the pose estimator's (filtered) output, ``'truth'`` the
simulator's ground truth. ``'recorded'`` marks metrics of the recorded commands, controller
status and stamps (power, saturation, timing), which have no pose source."""
LEGACY_SOURCES: dict[str, Source] = {'sensors': 'estimate'}
"""Source names of older metrics.json files: their ``'sensors'`` was the filtered estimate."""


@dataclass(frozen=True)
class Metric:
    """One number of a run, in SI units.

    Attributes
    ----------
    name, unit, value
        E.g. ``('y_rms_tracking_error', 'm', 6.3e-6)``.
    paper
        The paper's figure (same unit), or None.
    source
        One of :data:`SOURCES` (``'raw'``, ``'estimate'``, ``'truth'``) for pose metrics,
        ``'recorded'`` for those of the recorded commands, status and stamps.
    window
        The time window used in words, with its span, e.g. ``steady state (final hold), last
        2 s: t = 3.000 .. 5.000 s`` or ``whole run: t = 0.000 .. 5.000 s``.
    compare, rel_tol
        How ours is judged against ``paper``: ``'at_most'`` or ``'close'`` (within rel_tol).
    window_start_s, window_end_s
        The window's span [s] in run time (None if unknown, e.g. an older metrics.json).
    """

    name: str
    unit: str
    value: float
    paper: float | None = None
    source: Source = 'estimate'
    window: str = ''
    compare: str | None = None
    rel_tol: float = 0.25
    window_start_s: float | None = None
    window_end_s: float | None = None

    @property
    def ratio(self) -> float | None:
        """``value / paper`` (None without a paper figure)."""
        if self.paper is None or self.paper == 0:
            return None
        return self.value / self.paper

    @property
    def passed(self) -> bool | None:
        """Whether ours meets the paper's figure by :attr:`compare` (None if no figure)."""
        ratio = self.ratio
        if ratio is None:
            return None
        if self.compare == 'close':
            return abs(ratio - 1.0) <= self.rel_tol
        return ratio <= 1.0


@dataclass(frozen=True)
class NotComputed:
    """A metric (or group, ``*``) that could not be computed, and why."""

    name: str
    source: str
    reason: str

    def __str__(self) -> str:
        return f'{self.name} ({self.source}): {self.reason}'


@dataclass(frozen=True)
class MetricsResult:
    """Everything :func:`compute_metrics` found for one run (the content of metrics.json)."""

    experiment: str
    controller: str
    metrics: tuple[Metric, ...]
    not_computed: tuple[NotComputed, ...] = ()
    notes: tuple[str, ...] = ()
    run: str = ''

    def get(self, name: str, source: Source = 'estimate') -> Metric | None:
        """The metric of that name and source, or None."""
        return next((x for x in self.metrics if x.name == name and x.source == source), None)

    def value(self, name: str, source: Source = 'estimate') -> float | None:
        """The value of that metric, or None."""
        found = self.get(name, source)
        return None if found is None else found.value

    def windows(self) -> list[dict[str, Any]]:
        """Each distinct window once: its text, span [s], sources and metric names taken on it."""
        found: dict[str, dict[str, Any]] = {}
        for x in self.metrics:
            entry = found.setdefault(
                x.window,
                {
                    'window': x.window,
                    'start_s': x.window_start_s,
                    'end_s': x.window_end_s,
                    'sources': [],
                    'metrics': [],
                },
            )
            for key, item in (('sources', x.source), ('metrics', x.name)):
                if item not in entry[key]:
                    entry[key].append(item)
        return list(found.values())

    def to_dict(self) -> dict[str, Any]:
        """The metrics.json layout."""
        return {
            'experiment': self.experiment,
            'controller': self.controller,
            'metrics': [asdict(x) for x in self.metrics],
            'windows': self.windows(),
            'not_computed': [asdict(x) for x in self.not_computed],
            'notes': list(self.notes),
            'run': self.run,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MetricsResult:
        """Inverse of :meth:`to_dict`; unknown keys are ignored, optional ones may be absent."""
        known = set(Metric.__dataclass_fields__)
        metrics = tuple(
            Metric(**{k: _source(k, v) for k, v in item.items() if k in known})
            for item in data['metrics']
            if item.get('value') is not None
        )
        return cls(
            str(data['experiment']),
            str(data['controller']),
            metrics,
            tuple(
                NotComputed(str(x['name']), _source('source', x['source']), str(x['reason']))
                for x in data.get('not_computed', [])
            ),
            tuple(str(x) for x in data.get('notes', [])),
            str(data.get('run', '')),
        )


def _source(key: str, value: Any) -> Any:
    """``value``, with a legacy source name (:data:`LEGACY_SOURCES`) renamed."""
    return LEGACY_SOURCES.get(value, value) if key == 'source' else value
