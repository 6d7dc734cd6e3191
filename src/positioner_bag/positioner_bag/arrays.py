"""Load a topic of a bag into numpy arrays."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import BagError, UndecodableTopicError, UnknownTopicError
from .reader import Bag, open_bag

STAMP_KEY = 'stamp_ns'


def _get(msg: Any, dotted: str) -> Any:
    value = msg
    for part in dotted.split('.'):
        value = getattr(value, part)
    return value


def _numeric_fields(msg: Any) -> tuple[str, ...]:
    names: list[str] = []
    for name in getattr(msg, '__dataclass_fields__', {}):
        if name.startswith('__') or name.isupper():
            continue
        value = getattr(msg, name)
        if isinstance(value, (bool, int, float, np.ndarray, np.generic)):
            names.append(name)
    return tuple(names)


def topic_to_arrays(
    bag: Bag | Path | str,
    topic: str,
    fields: tuple[str, ...] | None = None,
) -> dict[str, npt.NDArray[Any]]:
    """Stack fields of every message of ``topic`` into arrays.

    Parameters
    ----------
    bag
        An open :class:`Bag` or a path to open.
    topic
        Topic name, e.g. ``/positioner/state``.
    fields
        Field names, dotted for nested ones (``'header.stamp.sec'``). Default: every
        numeric top-level field.

    Returns
    -------
    dict[str, numpy.ndarray]
        One array per field, shape ``(n_messages, *field_shape)``, plus ``'stamp_ns'``
        (int64 receive stamps [ns], shape ``(n_messages,)``).

    Raises
    ------
    UnknownTopicError
        The topic is not in the bag.
    UndecodableTopicError
        Its messages cannot be decoded.
    BagError
        A field does not exist.
    """
    bag = bag if isinstance(bag, Bag) else open_bag(bag)
    if topic not in bag.topics:
        raise UnknownTopicError(bag.path, topic, list(bag.topics))
    stamps: list[int] = []
    columns: dict[str, list[Any]] = {}
    chosen = fields
    for item in bag.messages([topic]):
        if isinstance(item.data, (bytes, memoryview)):
            reason = next((p.what for p in bag.problems if p.topic == topic), 'no decoder')
            raise UndecodableTopicError(bag.path, topic, item.msgtype, reason)
        if chosen is None:
            chosen = _numeric_fields(item.data)
        for name in chosen:
            try:
                columns.setdefault(name, []).append(np.asarray(_get(item.data, name)))
            except AttributeError as exc:
                raise BagError(
                    f'topic {topic} ({item.msgtype}) in {bag.path} has no field '
                    f'{name!r}; pick fields of that message type'
                ) from exc
        stamps.append(item.stamp_ns)
    out: dict[str, npt.NDArray[Any]] = {
        name: np.stack(values) if values else np.empty((0,)) for name, values in columns.items()
    }
    for name in chosen or ():
        out.setdefault(name, np.empty((0,)))
    out[STAMP_KEY] = np.asarray(stamps, dtype=np.int64)
    return out
