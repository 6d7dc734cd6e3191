"""Metrics of synthetic runs with analytic answers."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from positioner_analysis import (
    EXPERIMENT_METRICS,
    MissingDataError,
    RunData,
    Window,
    compute_metrics,
    paper_hover_power_w,
    resolve_window,
)
from positioner_analysis import metrics as m
from positioner_description import coil_power, load_stage

STAGE = load_stage()
DT = 1e-3


def y_sine_run(offset_m: float, amp_m: float, truth_offset_m: float = 0.0) -> RunData:
    """Hold 2 s, then the paper's 2 mm / 0.25 Hz Y sine for 5 periods; error = offset + sine."""
    t = np.arange(0.0, 22.0, DT)
    sp = np.zeros((t.size, 6))
    moving = t >= 2.0
    sp[moving, 1] = 2e-3 * np.sin(2 * np.pi * 0.25 * (t[moving] - 2.0))
    pose = sp.copy()
    pose[:, 1] += offset_m + amp_m * np.sin(2 * np.pi * 1.0 * t)
    truth = sp.copy()
    truth[:, 1] += truth_offset_m
    return RunData.from_arrays(t, pose, sp, truth_pose=truth, experiment='y_sine')


@pytest.mark.parametrize(('offset_m', 'amp_m'), [(5e-6, 0.0), (0.0, 4e-6), (3e-6, 4e-6)])
def test_y_rms_tracking_error_of_offset_plus_sine_is_analytic(
    offset_m: float, amp_m: float
) -> None:
    result = compute_metrics(y_sine_run(offset_m, amp_m, truth_offset_m=2e-6))
    expected = math.sqrt(offset_m**2 + amp_m**2 / 2)
    assert result.value('y_rms_tracking_error') == pytest.approx(expected, rel=2e-3)
    assert result.value('y_rms_tracking_error', 'truth') == pytest.approx(2e-6, rel=1e-9)
    assert result.get('y_rms_tracking_error').paper == pytest.approx(6.1e-6)


def test_y_sine_window_drops_one_period_at_each_end_of_the_sine() -> None:
    run = y_sine_run(1e-6, 0.0)
    win = resolve_window(run, EXPERIMENT_METRICS['y_sine'].main_window)
    assert win.start_s == pytest.approx(2.0 + 4.0, abs=2 * DT)
    assert win.end_s == pytest.approx(run.t_s[-1] - 4.0)


def circle(
    radius_m: float, n: int, z_m: float = 2e-3, turns: float = 1.0
) -> npt.NDArray[np.float64]:
    a = np.linspace(0.0, 2 * np.pi * turns, n)
    return np.column_stack([radius_m * np.cos(a), radius_m * np.sin(a), np.full(n, z_m)])


@pytest.mark.parametrize('offset_m', [10e-6, -7e-6, 24e-6])
@pytest.mark.parametrize('n_path', [400, 5000])
def test_contour_error_of_a_circle_with_a_radial_offset_is_the_offset(
    offset_m: float, n_path: int
) -> None:
    rng = np.random.default_rng(7)
    angles = rng.uniform(0, 2 * np.pi, 300)
    r = 0.5e-3 + offset_m
    points = np.column_stack([r * np.cos(angles), r * np.sin(angles), np.full(300, 2e-3)])
    errors = m.contour_errors(points, circle(0.5e-3, n_path))
    chord_sag = 0.5e-3 * (1 - math.cos(math.pi / (n_path - 1)))  # polygon vs true circle
    assert errors == pytest.approx(np.full(300, abs(offset_m)), abs=chord_sag + 1e-10)


def test_contour_error_counts_the_out_of_plane_offset_too() -> None:
    points = circle(0.5e-3 + 3e-6, 100, z_m=2e-3 + 4e-6)
    assert m.contour_errors(points, circle(0.5e-3, 2000)) == pytest.approx(
        np.full(100, 5e-6), abs=5e-9
    )


def test_spiral_contour_rms_ignores_a_lag_along_the_path() -> None:
    t = np.arange(0.0, 12.0, DT)
    sp = np.zeros((t.size, 6))
    a = 2 * np.pi * 0.1 * (t - 1.0)
    moving = t >= 1.0
    sp[:, 2] = 2e-3
    sp[moving, 0] = 0.5e-3 * np.cos(a[moving]) - 0.5e-3
    sp[moving, 1] = 0.5e-3 * np.sin(a[moving])
    pose = np.roll(sp, 50, axis=0)  # 50 ms behind along the same circle
    pose[:50] = sp[0]
    pose[:, 2] += 6e-6
    result = compute_metrics(RunData.from_arrays(t, pose, sp), 'spiral')
    assert result.value('contour_rms_error') == pytest.approx(6e-6, rel=1e-3)
    chord = 2 * 0.5e-3 * math.sin(np.pi * 0.1 * 0.05)  # 50 ms of the circle: 15.7 um
    along = math.hypot(result.value('x_rms_tracking_error'), result.value('y_rms_tracking_error'))
    assert along == pytest.approx(chord, rel=1e-2)


def z_ramp_run(xy_band_m: float, early_error_m: float) -> RunData:
    """Ramp Z to 2 mm in 4 s, hold 10 s; big XY error before the last 2 s, a known band in them."""
    t = np.arange(0.0, 14.0, DT)
    sp = np.zeros((t.size, 6))
    sp[:, 2] = np.clip(t / 4.0, 0.0, 1.0) * 2e-3
    pose = sp.copy()
    late = t >= 11.99
    pose[~late, 0] = early_error_m
    pose[late, 0] = xy_band_m * np.sin(2 * np.pi * 0.5 * t[late])
    pose[late, 1] = -0.5 * xy_band_m
    hover = STAGE.vertical_hover_current_a
    currents = np.tile([0.0, 0.0, 0.0, 0.0, hover, hover, hover, hover], (t.size, 1))
    return RunData.from_arrays(t, pose, sp, currents=currents)


@pytest.mark.parametrize('band_m', [2e-6, 8e-6, 20e-6])
def test_xy_steady_state_band_is_the_largest_error_in_the_final_two_seconds(band_m: float) -> None:
    result = compute_metrics(z_ramp_run(band_m, early_error_m=1e-3), 'z_ramp')
    assert result.value('xy_steady_state_error_max') == pytest.approx(band_m, rel=1e-6)
    assert result.get('xy_steady_state_error_max').passed is (band_m <= 8e-6)


def test_hover_coil_power_of_four_coils_at_55_ma_is_the_papers_47_7_mw() -> None:
    result = compute_metrics(z_ramp_run(1e-6, 0.0), 'z_ramp')
    assert paper_hover_power_w() == pytest.approx(47.7e-3, rel=1e-3)
    assert result.value('hover_coil_power') == pytest.approx(paper_hover_power_w(), rel=1e-12)
    assert result.get('hover_coil_power').passed is True


@pytest.mark.parametrize('currents', [[0.1, -0.1, 0, 0, 0, 0, 0, 0], [0.2] * 8, [0.0] * 8])
def test_coil_powers_are_sum_of_squares_times_resistance(currents: list[float]) -> None:
    rows = np.array([currents, np.multiply(currents, 2.0)])
    expected = np.sum(rows**2, axis=1) * STAGE.coils.resistance_ohm
    assert m.coil_powers(STAGE, rows) == pytest.approx(expected)
    assert coil_power(STAGE, currents) == pytest.approx(expected[0])


@pytest.mark.parametrize(('e0', 'tau', 'band'), [(1e-3, 0.2, 10e-6), (50e-6, 0.5, 10e-6)])
def test_settling_time_of_an_exponential_decay_is_tau_log_ratio(
    e0: float, tau: float, band: float
) -> None:
    t = np.arange(0.0, 6.0, DT)
    got = m.settling_time(t, e0 * np.exp(-t / tau), band, 0.0)
    assert got == pytest.approx(tau * math.log(e0 / band), abs=1.5 * DT)


def test_settling_time_is_nan_when_the_error_ends_outside_the_band() -> None:
    t = np.arange(0.0, 1.0, DT)
    assert math.isnan(m.settling_time(t, np.full(t.size, 20e-6), 10e-6, 0.0))


@pytest.mark.parametrize(
    ('target', 'start', 'peak', 'expected'),
    [(2e-3, 0.0, 2.05e-3, 0.05e-3), (0.0, 1e-3, -3e-6, 3e-6), (2e-3, 0.0, 1.9e-3, 0.0)],
)
def test_overshoot_is_the_excursion_past_the_target(
    target: float, start: float, peak: float, expected: float
) -> None:
    actual = np.array([start, peak, target])
    assert m.overshoot(actual, target, start) == pytest.approx(expected)


def test_latency_and_jitter_of_known_stamps() -> None:
    rng = np.random.default_rng(3)
    idx = np.arange(1, 1001)
    sensor_t = idx * 1e-3 + rng.normal(0, 5e-6, idx.size)
    answer_t = sensor_t + 0.4e-3
    keep = idx % 10 != 0  # every tenth sample gets no command
    lat = m.latencies(idx, sensor_t, idx[keep], answer_t[keep])
    assert lat == pytest.approx(np.full(keep.sum(), 0.4e-3), abs=1e-12)
    stats = m.period_stats(sensor_t)
    assert stats.mean == pytest.approx(1e-3, rel=1e-3)
    assert stats.jitter_rms == pytest.approx(5e-6 * math.sqrt(2), rel=0.1)
    assert m.lost_samples(np.delete(idx, [5, 6, 500])) == 3


def test_saturation_fraction_from_currents_at_the_limit() -> None:
    limit = STAGE.coils.current_limit_a
    rows = np.zeros((10, 8))
    rows[:3, 4] = limit
    rows[3, 0] = -limit
    assert m.true_fraction(m.saturated_rows(STAGE, rows)) == pytest.approx(0.4)


def test_adaptive_norm_evolution_reports_start_end_and_max() -> None:
    evo = m.evolution([np.nan, 1.0, 5.0, 2.0])
    assert (evo.start, evo.end, evo.max) == (1.0, 2.0, 5.0)


@pytest.mark.parametrize('delay_s', [0.0, 0.05, 0.12])
def test_tracking_lag_of_a_delayed_sine(delay_s: float) -> None:
    t = np.arange(0.0, 8.0, DT)
    desired = np.sin(2 * np.pi * 0.25 * t)
    actual = np.sin(2 * np.pi * 0.25 * (t - delay_s))
    assert m.tracking_lag(t, actual, desired) == pytest.approx(delay_s, abs=DT)


@pytest.mark.parametrize(
    'window', [Window('motion', axes=(0,)), Window('final_hold', last_s=30.0)]
)
def test_windows_that_do_not_exist_in_the_run_raise_missing_data(window: Window) -> None:
    t = np.arange(0.0, 1.0, DT)
    sp = np.zeros((t.size, 6))
    sp[t > 0.9, 0] = 1e-3  # a step 0.1 s before the end: too short a final hold
    run = RunData.from_arrays(t, np.zeros((t.size, 6)), sp)
    if window.kind == 'motion':
        run = RunData.from_arrays(t, np.zeros((t.size, 6)), np.zeros((t.size, 6)))
    with pytest.raises(MissingDataError):
        resolve_window(run, window)


def test_an_unknown_experiment_gets_the_generic_metrics_without_paper_figures() -> None:
    run = y_sine_run(2e-6, 0.0)
    result = compute_metrics(run, 'my_test')
    assert result.value('y_rms_tracking_error') is not None
    assert all(x.paper is None for x in result.metrics)
    assert result.experiment == 'my_test'
