"""Aligning message streams to the state estimates: by sample_index or by time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class Matched:
    """Values of a source stream picked for each target row.

    Attributes
    ----------
    values
        ``(n, ...)``, NaN where nothing matched.
    unmatched
        Target rows without a match.
    duplicates
        Source rows dropped because their key occurred before (first one kept).
    """

    values: FloatArray
    unmatched: int
    duplicates: int


def time_order(stamps: npt.ArrayLike) -> tuple[IntArray, int]:
    """Stable order that sorts ``stamps``, and how many stamps were out of order.

    Returns
    -------
    order
        Indices sorting the stamps (stable: equal stamps keep their order).
    out_of_order
        Number of stamps smaller than the one before them.
    """
    s = np.asarray(stamps)
    bad = int(np.count_nonzero(np.diff(s) < 0)) if s.size > 1 else 0
    return np.argsort(s, kind='stable').astype(np.int64), bad


def match_by_index(target: npt.ArrayLike, source: npt.ArrayLike, values: npt.ArrayLike) -> Matched:
    """Pick, for each target key, the source row with the same key (e.g. ``sample_index``).

    Parameters
    ----------
    target
        Keys of the rows to fill, ``(n,)``.
    source
        Keys of the source rows, ``(m,)``.
    values
        Source values, ``(m, ...)``.
    """
    tgt = np.asarray(target, dtype=np.int64)
    src = np.asarray(source, dtype=np.int64)
    vals = np.asarray(values, dtype=np.float64)
    uniq, first = np.unique(src, return_index=True)
    out = np.full((tgt.shape[0], *vals.shape[1:]), np.nan)
    if uniq.size:
        pos = np.clip(np.searchsorted(uniq, tgt), 0, uniq.size - 1)
        hit = uniq[pos] == tgt
        out[hit] = vals[first[pos[hit]]]
    else:
        hit = np.zeros(tgt.shape[0], dtype=bool)
    return Matched(out, int(np.count_nonzero(~hit)), int(src.size - uniq.size))


def interpolate_at(t: npt.ArrayLike, source_t: npt.ArrayLike, values: npt.ArrayLike) -> Matched:
    """Linearly interpolate a time-sorted source stream at times ``t``; NaN outside its span.

    Parameters
    ----------
    t
        Query times [s], ``(n,)``.
    source_t
        Non-decreasing source times [s], ``(m,)``.
    values
        Source values, ``(m, k)``.
    """
    tq = np.asarray(t, dtype=np.float64)
    ts = np.asarray(source_t, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64).reshape(ts.shape[0], -1)
    out = np.full((tq.shape[0], vals.shape[1]), np.nan)
    if ts.size == 0:
        return Matched(out, int(tq.size), 0)
    inside = (tq >= ts[0]) & (tq <= ts[-1])
    for col in range(vals.shape[1]):
        out[inside, col] = np.interp(tq[inside], ts, vals[:, col])
    return Matched(out, int(np.count_nonzero(~inside)), 0)


def previous_at(t: npt.ArrayLike, source_t: npt.ArrayLike, values: npt.ArrayLike) -> Matched:
    """Zero-order hold: the latest source row at or before each time; NaN before the first."""
    tq = np.asarray(t, dtype=np.float64)
    ts = np.asarray(source_t, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64).reshape(ts.shape[0], -1)
    pos = np.searchsorted(ts, tq, side='right') - 1
    out = np.full((tq.shape[0], vals.shape[1]), np.nan)
    ok = pos >= 0
    out[ok] = vals[pos[ok]]
    return Matched(out, int(np.count_nonzero(~ok)), 0)
