"""Waypoint trajectories read from CSV files, interpolated with minimum-jerk moves.

File format: a header row naming exactly the columns ``time_s, x, y, z, psi, phi, theta``
(any order; SI units, m and rad, in the stator frame), then one waypoint per row, times
strictly increasing and >= 0. Blank lines and lines starting with ``#`` are ignored.
Between consecutive waypoints the platen moves rest-to-rest with the minimum-jerk blend
(it stops at every waypoint); before the first waypoint's time it holds the first pose.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory.profiles import Chain, Hold, Move, chain
from positioner_control.trajectory.sample import AXES, FloatArray, Trajectory

WAYPOINT_COLUMNS = ('time_s', *AXES)


def read_waypoints(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Times (N,) [s] and poses (N, 6) of a waypoint CSV file, validated.

    Raises
    ------
    TrajectoryError
        If the file is unreadable, the columns are not exactly :data:`WAYPOINT_COLUMNS`, a
        value is not a finite number, there are fewer than two waypoints, or the times are
        negative or not strictly increasing.
    """
    file = Path(path)
    try:
        lines = file.read_text(encoding='utf-8').splitlines()
    except OSError as error:
        raise TrajectoryError(f'cannot read waypoint file {file}: {error}') from error
    rows = list(
        csv.reader(line for line in lines if line.strip() and not line.lstrip().startswith('#'))
    )
    if not rows:
        raise TrajectoryError(f'waypoint file {file} is empty')
    header = [name.strip() for name in rows[0]]
    if sorted(header) != sorted(WAYPOINT_COLUMNS):
        raise TrajectoryError(
            f'waypoint file {file}: columns must be exactly {", ".join(WAYPOINT_COLUMNS)} '
            f'(any order), got {", ".join(header)}'
        )
    order = [header.index(name) for name in WAYPOINT_COLUMNS]
    values = np.array(
        [_parse_row(file, number, row, order) for number, row in enumerate(rows[1:], start=2)]
    ).reshape(-1, 7)
    if values.shape[0] < 2:
        raise TrajectoryError(
            f'waypoint file {file}: needs at least two waypoints, got {values.shape[0]}'
        )
    times = values[:, 0]
    if times[0] < 0.0:
        raise TrajectoryError(f'waypoint file {file}: times must be >= 0, first is {times[0]}')
    steps = np.diff(times)
    if np.any(steps <= 0.0):
        bad = int(np.argmax(steps <= 0.0)) + 1
        raise TrajectoryError(
            f'waypoint file {file}: times must increase strictly, waypoint {bad + 1} at '
            f'{times[bad]} s follows {times[bad - 1]} s'
        )
    return times, values[:, 1:]


def _parse_row(file: Path, number: int, row: list[str], order: list[int]) -> list[float]:
    if len(row) != len(WAYPOINT_COLUMNS):
        raise TrajectoryError(
            f'waypoint file {file} line {number}: expected '
            f'{len(WAYPOINT_COLUMNS)} values, got {len(row)}'
        )
    try:
        numbers = [float(row[i]) for i in order]
    except ValueError as error:
        raise TrajectoryError(f'waypoint file {file} line {number}: {error}') from error
    if not all(math.isfinite(v) for v in numbers):
        raise TrajectoryError(f'waypoint file {file} line {number}: values must be finite')
    return numbers


def waypoint_trajectory(times_s: FloatArray, poses: FloatArray) -> Chain:
    """Minimum-jerk rest-to-rest moves through ``poses`` (N, 6) reached at ``times_s`` (N,)."""
    segments: list[Trajectory] = []
    if times_s[0] > 0.0:
        segments.append(Hold(poses[0], float(times_s[0])))
    for k in range(1, len(times_s)):
        segments.append(Move(poses[k - 1], poses[k], float(times_s[k] - times_s[k - 1])))
    return chain(*segments)
