"""Waypoint CSV files: read, validated, interpolated with minimum-jerk moves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory import build_profile, read_waypoints, validate_trajectory
from positioner_description import load_stage

STAGE = load_stage()

GOOD = """# a square in x-y at the operating height
time_s,x,y,z,psi,phi,theta
1.0,0,0,0.002,0,0,0
2.0,0.0005,0,0.002,0,0,0
3.5,0.0005,0.0005,0.002,0,0,0.001
5.0,0,0,0.002,0,0,0
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'waypoints.csv'
    path.write_text(text)
    return path


def test_a_good_file_passes_through_every_waypoint_at_its_time(tmp_path: Path) -> None:
    trajectory = build_profile('waypoints', STAGE, file=str(_write(tmp_path, GOOD)))
    times, poses = read_waypoints(tmp_path / 'waypoints.csv')
    assert trajectory.duration_s == pytest.approx(5.0)
    for t_s, pose in zip(times, poses, strict=True):
        sample = trajectory.sample(float(t_s))
        assert np.allclose(sample.pose, pose, atol=1e-15)
        assert np.allclose(sample.velocity, 0.0, atol=1e-15)
    # before the first waypoint: hold its pose
    assert np.allclose(trajectory.sample(0.5).pose, poses[0])
    # minimum jerk: half way in time is half way in space
    assert trajectory.sample(2.75).pose[1] == pytest.approx(0.25e-3)
    validate_trajectory(STAGE, trajectory, 1e-3, name='waypoints')


def test_columns_may_come_in_any_order(tmp_path: Path) -> None:
    text = 'x,time_s,y,z,psi,phi,theta\n0,0,0,0.002,0,0,0\n0.001,2,0,0.002,0,0,0\n'
    times, poses = read_waypoints(_write(tmp_path, text))
    assert list(times) == [0.0, 2.0] and poses[1, 0] == 0.001


@pytest.mark.parametrize(
    ('text', 'message'),
    [
        (
            'time_s,x,y,z,psi,phi\n0,0,0,0,0,0\n1,0,0,0,0,0\n',
            'columns must be exactly time_s, x, y, z, psi, phi, theta',
        ),
        ('t,x,y,z,psi,phi,theta\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0\n', 'got t, x, y'),
        ('time_s,x,y,z,psi,phi,theta,extra\n0,0,0,0,0,0,0,0\n', 'columns must be exactly'),
        (
            'time_s,x,y,z,psi,phi,theta\n0,0,0,0,0,0,0\n2,0,0,0,0,0,0\n1,0,0,0,0,0,0\n',
            'times must increase strictly, waypoint 3 at 1.0 s follows 2.0 s',
        ),
        ('time_s,x,y,z,psi,phi,theta\n0,0,0,0,0,0,0\n0,0,0,0,0,0,0\n', 'increase strictly'),
        ('time_s,x,y,z,psi,phi,theta\n-1,0,0,0,0,0,0\n1,0,0,0,0,0,0\n', 'times must be >= 0'),
        ('time_s,x,y,z,psi,phi,theta\n0,0,0,0,0,0,0\n', 'at least two waypoints'),
        ('time_s,x,y,z,psi,phi,theta\n0,0,0,0,0,0,0\n1,0,zero,0,0,0,0\n', 'line 3: could not'),
        ('time_s,x,y,z,psi,phi,theta\n0,0,0,0,0,0,0\n1,0,nan,0,0,0,0\n', 'must be finite'),
        ('time_s,x,y,z,psi,phi,theta\n0,0,0,0,0,0,0\n1,0,0,0,0,0\n', 'expected 7 values, got 6'),
        ('', 'is empty'),
    ],
)
def test_a_bad_file_is_rejected_with_the_reason(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(TrajectoryError, match=message):
        build_profile('waypoints', STAGE, file=str(_write(tmp_path, text)))


def test_a_missing_file_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryError, match='cannot read waypoint file'):
        read_waypoints(tmp_path / 'absent.csv')


def test_waypoints_outside_the_travel_are_rejected_before_moving(tmp_path: Path) -> None:
    text = 'time_s,x,y,z,psi,phi,theta\n0,0,0,0.002,0,0,0\n2,0.002,0,0.002,0,0,0\n'
    trajectory = build_profile('waypoints', STAGE, file=str(_write(tmp_path, text)))
    with pytest.raises(TrajectoryError, match='above the travel upper bound: x = '):
        validate_trajectory(STAGE, trajectory, 1e-3, name='waypoints')
