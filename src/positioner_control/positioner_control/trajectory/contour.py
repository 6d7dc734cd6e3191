"""Contour error: how far actual points lie from a desired curve (the spiral of sec. 5.2)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory.sample import FloatArray, Trajectory


def desired_path(
    trajectory: Trajectory,
    start_s: float,
    end_s: float,
    step_s: float = 1e-3,
    axes: slice = slice(0, 3),
) -> FloatArray:
    """The desired curve: poses (M, k) of ``trajectory`` every ``step_s`` in [start, end]."""
    if not (end_s > start_s and step_s > 0.0):
        raise TrajectoryError(
            f'desired_path: need end_s > start_s and step_s > 0, got {start_s}, {end_s}, {step_s}'
        )
    times = np.append(np.arange(start_s, end_s, step_s), end_s)
    return trajectory.sample_many(times).pose[:, axes]


def contour_error(path_points: npt.ArrayLike, actual_points: npt.ArrayLike) -> FloatArray:
    """Distance from each actual point to the polyline through ``path_points``.

    Parameters
    ----------
    path_points
        (M, k) densely sampled desired curve (M >= 2), e.g. from :func:`desired_path`.
    actual_points
        (N, k) measured points, same units.

    Returns
    -------
    numpy.ndarray
        (N,) distance of each actual point to the nearest point of the polyline. The nearest
        vertex is found with a k-d tree, then the two segments meeting there are projected
        on, so the result is exact for a polyline whose segments are short compared with the
        curve's radius of curvature; the RMS of it is the contour error of the paper's Fig. 8.
    """
    path = np.asarray(path_points, dtype=np.float64)
    actual = np.asarray(actual_points, dtype=np.float64)
    if path.ndim != 2 or path.shape[0] < 2:
        raise TrajectoryError(f'contour_error: path_points must be (M >= 2, k), got {path.shape}')
    if actual.ndim != 2 or actual.shape[1] != path.shape[1]:
        raise TrajectoryError(
            f'contour_error: actual_points must be (N, {path.shape[1]}), got {actual.shape}'
        )
    if not (np.all(np.isfinite(path)) and np.all(np.isfinite(actual))):
        raise TrajectoryError('contour_error: points must be finite')
    _, nearest = cKDTree(path).query(actual)
    last = path.shape[0] - 1
    best = np.full(actual.shape[0], np.inf)
    for first in (np.clip(nearest - 1, 0, last - 1), np.clip(nearest, 0, last - 1)):
        best = np.minimum(best, _segment_distance(actual, path[first], path[first + 1]))
    return best


def _segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance of each point to the segment from ``a`` to ``b`` (row-wise)."""
    ab = b - a
    length2 = np.einsum('ij,ij->i', ab, ab)
    t = np.einsum('ij,ij->i', points - a, ab) / np.where(length2 > 0.0, length2, 1.0)
    closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    result: FloatArray = np.linalg.norm(points - closest, axis=1)
    return result
