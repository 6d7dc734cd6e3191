"""Contour error (paper Fig. 8): distance from actual points to the desired curve."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_analysis.metrics import contour_errors
from positioner_control.trajectory import experiment_presets
from positioner_description import load_stage


@pytest.mark.parametrize('offset_m', [0.0, 5e-6, 24e-6, 1e-4])
def test_points_off_a_circle_are_their_radial_offset_away(offset_m: float) -> None:
    angle = np.linspace(0.0, 2.0 * np.pi, 20001)
    radius = 0.5e-3
    circle = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    phase = np.random.default_rng(3).uniform(0.0, 2.0 * np.pi, 500)
    actual = np.column_stack(
        [(radius + offset_m) * np.cos(phase), (radius + offset_m) * np.sin(phase)]
    )
    # the densified polyline's chord sag is far below a nanometre
    assert np.allclose(contour_errors(actual, circle), offset_m, atol=1e-10)


def test_a_point_between_vertices_is_measured_to_the_segment_not_the_vertex() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    errors = contour_errors(np.array([[0.5, 0.1], [2.5, 0.0], [-1.0, 0.0]]), path, max_spacing=0.5)
    assert errors == pytest.approx([0.1, 0.5, 1.0])


def test_a_lagging_but_on_path_spiral_has_no_contour_error() -> None:
    preset = experiment_presets()['spiral']
    trajectory = preset.factory(load_stage())
    start, end = preset.metric_window_s
    path = trajectory.sample_many(np.arange(start, end, 1e-3)).pose[:, :3]
    # the platen following the same curve 0.3 s late: tracking error, but no contour error
    late = trajectory.sample_many(np.arange(start + 1.0, end, 0.01) - 0.3).pose[:, :3]
    assert np.sqrt(np.mean(contour_errors(late, path) ** 2)) < 1e-8
    shifted = late + np.array([0.0, 0.0, 24e-6])
    rms = np.sqrt(np.mean(contour_errors(shifted, path) ** 2))
    assert 5e-6 < rms <= 24e-6


def test_non_finite_points_give_nan_not_a_crash() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0]])
    errors = contour_errors(np.array([[np.nan, 0.0], [0.5, 0.2]]), path, max_spacing=0.1)
    assert np.isnan(errors[0])
    assert errors[1] == pytest.approx(0.2)
