"""Metric functions on plain arrays (no RunData): errors, contour, settling, power, timing.

Every function ignores NaN samples and returns NaN when nothing is left to compute from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from positioner_description import Stage, coil_power

from .errors import AnalysisError

FloatArray = npt.NDArray[np.float64]
MAX_PATH_POINTS = 2_000_000
STAMP_RESOLUTION_S = 1e-9
"""Message stamps are whole nanoseconds [s]."""


def _finite(values: npt.ArrayLike) -> FloatArray:
    v = np.asarray(values, dtype=np.float64).ravel()
    return v[np.isfinite(v)]


def rms(values: npt.ArrayLike) -> float:
    """Root mean square of the finite values (NaN if none)."""
    v = _finite(values)
    return float(np.sqrt(np.mean(v * v))) if v.size else float('nan')


def max_abs(values: npt.ArrayLike) -> float:
    """Largest absolute finite value (NaN if none); the steady-state band of a hold window."""
    v = _finite(values)
    return float(np.max(np.abs(v))) if v.size else float('nan')


def densify_path(path: npt.ArrayLike, max_spacing: float) -> FloatArray:
    """Resample a polyline so consecutive points are at most ``max_spacing`` apart.

    Parameters
    ----------
    path
        Points ``(k, d)`` in order; non-finite rows are dropped.
    max_spacing
        Largest distance between consecutive output points [m].
    """
    pts = np.asarray(path, dtype=np.float64)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if pts.shape[0] < 2:
        return pts
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    pieces = np.maximum(1, np.ceil(seg / max_spacing)).astype(np.int64)
    if int(pieces.sum()) > MAX_PATH_POINTS:
        raise AnalysisError(
            f'the path needs {int(pieces.sum())} points at {max_spacing:g} m '
            'spacing; pass a larger max_spacing'
        )
    starts = np.repeat(pts[:-1], pieces, axis=0)
    deltas = np.repeat(np.diff(pts, axis=0) / pieces[:, None], pieces, axis=0)
    steps = np.concatenate([np.arange(p) for p in pieces])
    return np.vstack([starts + deltas * steps[:, None], pts[-1:]])


def _segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    ab = b - a
    length2 = np.einsum('ij,ij->i', ab, ab)
    u = np.einsum('ij,ij->i', points - a, ab) / np.where(length2 > 0, length2, 1.0)
    foot = a + np.clip(u, 0.0, 1.0)[:, None] * ab
    return np.asarray(np.linalg.norm(points - foot, axis=1), dtype=np.float64)


def contour_errors(
    points: npt.ArrayLike, path: npt.ArrayLike, max_spacing: float = 1e-6, neighbours: int = 4
) -> FloatArray:
    """Distance from each actual point to the desired path (nearest point on the polyline).

    Parameters
    ----------
    points
        Actual positions ``(m, d)`` [m]; NaN rows give NaN.
    path
        Desired path ``(k, d)`` [m], in order (the setpoint stream).
    max_spacing
        Path is densified to this spacing [m] before the nearest-segment search.
    neighbours
        Nearest path vertices whose adjacent segments are checked exactly.

    Returns
    -------
    numpy.ndarray
        ``(m,)`` contour errors [m].
    """
    pts = np.asarray(points, dtype=np.float64)
    dense = densify_path(path, max_spacing)
    out = np.full(pts.shape[0], np.nan)
    ok = np.isfinite(pts).all(axis=1)
    if dense.shape[0] == 0 or not ok.any():
        return out
    if dense.shape[0] == 1:
        out[ok] = np.linalg.norm(pts[ok] - dense[0], axis=1)
        return out
    k = min(neighbours, dense.shape[0])
    _, idx = cKDTree(dense).query(pts[ok], k=k)
    idx = np.asarray(idx).reshape(-1, k)
    best = np.full(idx.shape[0], np.inf)
    last = dense.shape[0] - 1
    for col in range(k):
        i = idx[:, col]
        for lo in (np.maximum(i - 1, 0), np.minimum(i, last - 1)):
            best = np.minimum(best, _segment_distance(pts[ok], dense[lo], dense[lo + 1]))
    out[ok] = best
    return out


def settling_time(t_s: npt.ArrayLike, error: npt.ArrayLike, band: float, start_s: float) -> float:
    """Time from ``start_s`` until ``|error|`` stays within ``band`` to the end of the data.

    Returns 0 if it is within the band throughout, NaN if it ends outside the band.
    """
    t = np.asarray(t_s, dtype=np.float64)
    e = np.asarray(error, dtype=np.float64)
    keep = np.isfinite(e) & (t >= start_s)
    t, e = t[keep], e[keep]
    if t.size == 0 or abs(e[-1]) > band:
        return float('nan')
    outside = np.flatnonzero(np.abs(e) > band)
    return 0.0 if outside.size == 0 else float(t[outside[-1] + 1] - start_s)


def overshoot(actual: npt.ArrayLike, target: float, approach_from: float) -> float:
    """Largest excursion past ``target`` away from ``approach_from`` (>= 0, same unit)."""
    a = _finite(actual)
    if a.size == 0:
        return float('nan')
    direction = 1.0 if target >= approach_from else -1.0
    return float(max(0.0, np.max(direction * (a - target))))


def coil_powers(stage: Stage, currents: npt.ArrayLike) -> FloatArray:
    """Resistive power ``sum(i^2 R)`` [W] of each row of currents ``(n, 8)``; NaN rows -> NaN."""
    cur = np.asarray(currents, dtype=np.float64).reshape(-1, 8)
    return np.array([coil_power(stage, row) for row in cur], dtype=np.float64)


def saturated_rows(
    stage: Stage, currents: npt.ArrayLike, rel_tol: float = 1e-6
) -> npt.NDArray[np.bool_]:
    """Rows with any coil at the current limit (used when no controller status exists)."""
    cur = np.abs(np.asarray(currents, dtype=np.float64).reshape(-1, 8))
    limit = stage.coils.current_limit_a * (1.0 - rel_tol)
    return np.asarray(np.nanmax(np.where(np.isfinite(cur), cur, 0.0), axis=1) >= limit)


def true_fraction(flags: npt.ArrayLike) -> float:
    """Fraction of finite entries that are nonzero (NaN if none)."""
    f = _finite(flags)
    return float(np.count_nonzero(f) / f.size) if f.size else float('nan')


@dataclass(frozen=True)
class PeriodStats:
    """Statistics of the intervals between consecutive stamps [s]."""

    mean: float
    jitter_rms: float
    max: float


def period_stats(stamps_s: npt.ArrayLike) -> PeriodStats:
    """Mean, RMS deviation from the mean (jitter) and max of the stamp intervals.

    The intervals are rounded to whole nanoseconds (the stamps' resolution), so an exact
    period (lockstep) has a jitter of exactly 0, not the float rounding of the stamps.
    """
    s = np.sort(_finite(stamps_s))
    ns = np.round(np.diff(s) / STAMP_RESOLUTION_S)
    if ns.size == 0:
        nan = float('nan')
        return PeriodStats(nan, nan, nan)
    res = STAMP_RESOLUTION_S
    return PeriodStats(float(ns.mean()) * res, float(ns.std()) * res, float(ns.max()) * res)


def lost_samples(sample_index: npt.ArrayLike) -> int:
    """Samples missing from a sample_index sequence (sum of gaps)."""
    idx = np.unique(np.asarray(sample_index, dtype=np.int64))
    return int(np.sum(np.diff(idx) - 1)) if idx.size > 1 else 0


def latencies(
    source_index: npt.ArrayLike,
    source_s: npt.ArrayLike,
    answer_index: npt.ArrayLike,
    answer_s: npt.ArrayLike,
) -> FloatArray:
    """Time from each source sample to the first answer carrying its sample_index [s].

    Parameters
    ----------
    source_index, source_s
        Sample indices and stamps [s] of the sensor samples.
    answer_index, answer_s
        Sample indices and stamps [s] of the answers (current commands).

    Returns
    -------
    numpy.ndarray
        One latency per answered source sample.
    """
    src_i = np.asarray(source_index, dtype=np.int64)
    ans_i = np.asarray(answer_index, dtype=np.int64)
    uniq, first = np.unique(src_i, return_index=True)
    order = np.argsort(np.asarray(answer_s, dtype=np.float64), kind='stable')
    a_idx, a_first = np.unique(ans_i[order], return_index=True)
    common, in_src, in_ans = np.intersect1d(uniq, a_idx, return_indices=True)
    del common
    src_t = np.asarray(source_s, dtype=np.float64)[first[in_src]]
    ans_t = np.asarray(answer_s, dtype=np.float64)[order][a_first[in_ans]]
    return np.asarray(ans_t - src_t, dtype=np.float64)


@dataclass(frozen=True)
class Evolution:
    """First, last and largest finite value of a time series."""

    start: float
    end: float
    max: float


def evolution(values: npt.ArrayLike) -> Evolution:
    """Start, end and max of the finite values (NaN if none)."""
    v = _finite(values)
    if v.size == 0:
        nan = float('nan')
        return Evolution(nan, nan, nan)
    return Evolution(float(v[0]), float(v[-1]), float(v.max()))


def _correlation(x: FloatArray, y: FloatArray) -> float:
    xc, yc = x - x.mean(), y - y.mean()
    norm = float(np.sqrt(np.dot(xc, xc) * np.dot(yc, yc)))
    return float(np.dot(xc, yc)) / norm if norm > 0 else 0.0


def tracking_lag(
    t_s: npt.ArrayLike, actual: npt.ArrayLike, desired: npt.ArrayLike, max_lag_s: float = 0.5
) -> float:
    """Delay [s] of ``actual`` behind ``desired`` maximising their cross-correlation.

    Pearson correlation of the overlapping parts at each lag, on a uniform grid at the
    median sample interval (finite samples only).
    """
    t = np.asarray(t_s, dtype=np.float64)
    a = np.asarray(actual, dtype=np.float64)
    d = np.asarray(desired, dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(a) & np.isfinite(d)
    if np.count_nonzero(ok) < 8:
        return float('nan')
    t, a, d = t[ok], a[ok], d[ok]
    dt = float(np.median(np.diff(t)))
    if dt <= 0:
        return float('nan')
    grid = np.arange(t[0], t[-1], dt)
    ag, dg = np.interp(grid, t, a), np.interp(grid, t, d)
    lags = np.arange(0, min(int(max_lag_s / dt), grid.size // 2) + 1)
    scores = [_correlation(ag[lag:], dg[: dg.size - lag]) for lag in lags]
    return float(lags[int(np.argmax(scores))] * dt)
