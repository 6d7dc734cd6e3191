"""Bag completeness: how many loop samples a bag misses, per topic (pure, no rclpy).

Every loop topic (``positioner_description.topics.SAMPLE_INDEXED``: sensors, state, coil
currents, controller status, simulator truth) carries the ``sample_index`` of the sensor sample
it answers, so a bag that holds every sample has, on each of them, every index from the first
sensor sample to the last. Per topic:

* ``gaps``: indices missing between the topic's own first and last index (samples lost on the
  way: a publisher's history overrun by a stalled reader, a reader queue overflow);
* ``head`` / ``tail``: indices of the sensors stream before the topic's first / after its last
  (a recorder subscribed late, a node started after the stage or stopped before it);
* ``lost``: indices between the topic's first and last that a topic computed from it has
  (:data:`DOWNSTREAM`: a state answers a sensor sample, a command a state) while it has not:
  samples that were published and did not reach the bag. A real-time loop acting on the
  newest sample skips samples (gaps in the states and commands of both), but never loses one.

In a lockstep run every count is 0. In a driver run the loop's nodes start after the driver
samples and stop before its landing, so ``head`` and ``tail`` of the states and commands count
samples no node computed, and a loop that skips to the newest sample leaves gaps; ``lost``
counts what the recording missed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_bag.arrays import topic_to_arrays
from positioner_bag.errors import BagError
from positioner_bag.reader import Bag
from positioner_description.topics import SAMPLE_INDEXED, SENSORS

from .errors import AnalysisError

INDEX_FIELD = 'sample_index'
REFERENCE_TOPIC = SENSORS.name
"""The stream the ends are counted against: the stage's sensor samples."""
LOOP_TOPICS: tuple[str, ...] = tuple(spec.name for spec in SAMPLE_INDEXED)
DOWNSTREAM: dict[str, tuple[str, ...]] = {
    SENSORS.name: (
        '/positioner/state',
        '/positioner/coil_currents',
        '/positioner/controller/status',
    ),
    '/positioner/state': ('/positioner/coil_currents', '/positioner/controller/status'),
    '/positioner/coil_currents': ('/positioner/controller/status',),
    '/positioner/controller/status': ('/positioner/coil_currents',),
}
"""Topics whose messages exist only for a sample the topic also had (the controller publishes
its commands and its status in the same step)."""


@dataclass(frozen=True)
class TopicCompleteness:
    """The ``sample_index`` record of one topic of a bag.

    Attributes
    ----------
    topic
        Topic name.
    messages
        Messages in the bag [1].
    first, last
        Lowest and highest ``sample_index`` (-1 when the topic has no messages).
    gaps
        Indices missing between ``first`` and ``last`` [1].
    head, tail
        Indices of the reference (sensors) stream before ``first`` / after ``last`` [1]; a topic
        without messages misses the whole reference stream (counted in ``head``).
    duplicates
        Messages repeating an index already seen [1].
    lost
        Indices in ``first .. last`` that a :data:`DOWNSTREAM` topic has and this one lacks [1].
    """

    topic: str
    messages: int
    first: int
    last: int
    gaps: int
    head: int
    tail: int
    duplicates: int
    lost: int = 0

    def __post_init__(self) -> None:
        counts = (self.messages, self.gaps, self.head, self.tail, self.duplicates, self.lost)
        if min(counts) < 0:
            raise AnalysisError(f'{self.topic}: completeness counts must be >= 0, got {counts}')

    @property
    def missing(self) -> int:
        """Every index of the reference span this topic lacks: ``gaps + head + tail`` [1]."""
        return self.gaps + self.head + self.tail


def topic_completeness(
    topic: str, indices: npt.ArrayLike, reference: tuple[int, int] | None = None
) -> TopicCompleteness:
    """Completeness of one topic from its ``sample_index`` values (any order).

    Parameters
    ----------
    topic
        Topic name (for the result and errors).
    indices
        The ``sample_index`` of every message, shape ``(n,)``, non-negative integers.
    reference
        ``(first, last)`` index of the reference stream (sensors), or None: no ends counted.
    """
    values = np.asarray(indices)
    if values.ndim != 1:
        raise AnalysisError(f'{topic}: sample_index values must be 1-D, got shape {values.shape}')
    if values.size and (not np.issubdtype(values.dtype, np.integer) or values.min() < 0):
        raise AnalysisError(f'{topic}: sample_index values must be non-negative integers')
    if reference is not None and not 0 <= reference[0] <= reference[1]:
        raise AnalysisError(f'{topic}: reference span must be 0 <= first <= last, got {reference}')
    unique = np.unique(values.astype(np.int64))
    if unique.size == 0:
        whole = 0 if reference is None else reference[1] - reference[0] + 1
        return TopicCompleteness(topic, 0, -1, -1, 0, whole, 0, 0)
    first, last = int(unique[0]), int(unique[-1])
    head = tail = 0
    if reference is not None:
        inside = unique[(unique >= reference[0]) & (unique <= reference[1])]
        if inside.size == 0:  # nothing in the reference span: all of it is missing
            return TopicCompleteness(
                topic, int(values.size), first, last, 0, reference[1] - reference[0] + 1, 0, 0
            )
        head = max(0, int(inside[0]) - reference[0])
        tail = max(0, reference[1] - int(inside[-1]))
    return TopicCompleteness(
        topic,
        int(values.size),
        first,
        last,
        last - first + 1 - int(unique.size),
        head,
        tail,
        int(values.size - unique.size),
    )


def sample_completeness(
    indices: Mapping[str, npt.ArrayLike], reference_topic: str = REFERENCE_TOPIC
) -> tuple[TopicCompleteness, ...]:
    """Completeness of every topic in ``indices`` (topic -> its ``sample_index`` values).

    The ends are counted against ``reference_topic`` when it is among them and has messages
    (the reference itself then has ``head == tail == 0``). Rows follow the order of ``indices``.
    """
    reference = None
    if reference_topic in indices:
        ref = np.asarray(indices[reference_topic])
        if ref.size:
            reference = (int(ref.min()), int(ref.max()))
    rows = [topic_completeness(t, v, reference) for t, v in indices.items()]
    return tuple(replace(r, lost=_lost(r, indices)) for r in rows)


def _lost(row: TopicCompleteness, indices: Mapping[str, npt.ArrayLike]) -> int:
    """Indices in ``row``'s span that its downstream topics have and it lacks."""
    if not row.messages:
        return 0
    below = [np.asarray(indices[t]) for t in DOWNSTREAM.get(row.topic, ()) if t in indices]
    if not below:
        return 0
    answered = np.unique(np.concatenate([b.astype(np.int64) for b in below]))
    answered = answered[(answered >= row.first) & (answered <= row.last)]
    own = np.asarray(indices[row.topic]).astype(np.int64)
    return int(np.setdiff1d(answered, own).size)


def bag_completeness(
    bag: Bag, topics: Sequence[str] = LOOP_TOPICS
) -> tuple[TopicCompleteness, ...]:
    """Completeness of the loop topics a bag records (those of ``topics`` it lists).

    A topic listed in the bag but without messages counts the whole sensors stream as missing.

    Raises
    ------
    AnalysisError
        A listed topic cannot be read, or its messages have no ``sample_index``.
    """
    indices: dict[str, npt.NDArray[Any]] = {}
    for topic in topics:
        if topic not in bag.topics:
            continue
        try:
            data = topic_to_arrays(bag, topic, (INDEX_FIELD,))
        except BagError as exc:
            raise AnalysisError(f'{topic}: cannot read {INDEX_FIELD} ({exc})') from exc
        indices[topic] = np.asarray(data[INDEX_FIELD], dtype=np.int64)
    return sample_completeness(indices)


def total_missing(rows: Sequence[TopicCompleteness]) -> int:
    """Indices missing over every row [1]."""
    return sum(r.missing for r in rows)


def completeness_dicts(rows: Sequence[TopicCompleteness]) -> list[dict[str, Any]]:
    """The rows as JSON-ready dicts (``metrics.json`` ``bag_completeness``), with ``missing``."""
    return [{**asdict(r), 'missing': r.missing} for r in rows]


COLUMNS = ('topic', 'messages', 'first', 'last', 'gaps', 'head', 'tail', 'missing', 'lost')


def completeness_rows(rows: Sequence[TopicCompleteness]) -> tuple[tuple[str, ...], ...]:
    """The table (header first) the report and ``positioner analyze`` print."""
    body = [
        (
            r.topic,
            str(r.messages),
            str(r.first) if r.messages else '-',
            str(r.last) if r.messages else '-',
            str(r.gaps),
            str(r.head),
            str(r.tail),
            str(r.missing),
            str(r.lost),
        )
        for r in rows
    ]
    return (COLUMNS, *body)


def completeness_text(rows: Sequence[TopicCompleteness]) -> str:
    """Plain-text table of the rows (aligned columns), one line per topic."""
    table = completeness_rows(rows)
    widths = [max(len(line[i]) for line in table) for i in range(len(COLUMNS))]
    lines = [
        '  '.join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip()
        for line in table
    ]
    return '\n'.join(lines)


def rows_from_dicts(items: Sequence[Mapping[str, Any]]) -> tuple[TopicCompleteness, ...]:
    """Rows back from their ``metrics.json`` form (:func:`completeness_dicts`)."""
    try:
        return tuple(
            TopicCompleteness(
                topic=str(d['topic']),
                messages=int(d['messages']),
                first=int(d['first']),
                last=int(d['last']),
                gaps=int(d['gaps']),
                head=int(d['head']),
                tail=int(d['tail']),
                duplicates=int(d.get('duplicates', 0)),
                lost=int(d.get('lost', 0)),
            )
            for d in items
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise AnalysisError(f'not a bag completeness row: {exc}') from exc


def completeness_summary(rows: Sequence[TopicCompleteness]) -> str:
    """One line: ``bag completeness: ...`` with the missing count of each topic that misses."""
    missing = [r for r in rows if r.missing]
    if not missing:
        return f'bag completeness: every sample recorded ({len(rows)} loop topics, 0 missing)'
    parts = ', '.join(
        f'{r.topic} {r.missing} (gaps {r.gaps}, head {r.head}, tail {r.tail})' for r in missing
    )
    lost = sum(r.lost for r in rows)
    return (
        f'bag completeness: {total_missing(rows)} sample_index missing: {parts}; '
        f'{lost} lost in recording'
    )
