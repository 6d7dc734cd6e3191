"""Contour error: distance from actual points to the densely sampled desired curve."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory import (
    contour_error,
    desired_path,
    experiment_presets,
)
from positioner_description import load_stage


@pytest.mark.parametrize('offset_m', [0.0, 5e-6, 24e-6, 1e-4])
def test_points_off_a_circle_are_their_radial_offset_away(offset_m: float) -> None:
    angle = np.linspace(0.0, 2.0 * np.pi, 20001)
    radius = 0.5e-3
    circle = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    rng = np.random.default_rng(3)
    phase = rng.uniform(0.0, 2.0 * np.pi, 500)
    actual = np.column_stack(
        [(radius + offset_m) * np.cos(phase), (radius + offset_m) * np.sin(phase)]
    )
    errors = contour_error(circle, actual)
    # polyline chord sag r (1 - cos(dphi / 2)) ~ 1.2e-11 m
    assert np.allclose(errors, offset_m, atol=2e-11)


def test_a_point_between_vertices_is_measured_to_the_segment_not_the_vertex() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    errors = contour_error(path, np.array([[0.5, 0.1], [2.5, 0.0], [-1.0, 0.0]]))
    assert errors == pytest.approx([0.1, 0.5, 1.0])


def test_a_lagging_but_on_path_spiral_has_no_contour_error() -> None:
    stage = load_stage()
    preset = experiment_presets()['spiral']
    trajectory = preset.factory(stage)
    start, end = preset.metric_window_s
    path = desired_path(trajectory, start, end)
    # the platen following the same curve 0.3 s late: tracking error, but no contour error
    late = trajectory.sample_many(np.arange(start + 1.0, end, 0.01) - 0.3).pose[:, :3]
    assert np.sqrt(np.mean(contour_error(path, late) ** 2)) < 1e-8
    shifted = late + np.array([0.0, 0.0, 24e-6])
    rms = np.sqrt(np.mean(contour_error(path, shifted) ** 2))
    assert 5e-6 < rms <= 24e-6


@pytest.mark.parametrize(
    ('path', 'actual', 'message'),
    [
        (np.zeros((1, 3)), np.zeros((2, 3)), 'M >= 2'),
        (np.zeros((4, 3)), np.zeros((2, 2)), r'actual_points must be \(N, 3\)'),
        (np.zeros((4, 3)), np.full((2, 3), np.nan), 'finite'),
    ],
)
def test_malformed_points_are_rejected(path: np.ndarray, actual: np.ndarray, message: str) -> None:
    with pytest.raises(TrajectoryError, match=message):
        contour_error(path, actual)
