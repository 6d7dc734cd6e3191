"""The paper's experiments (sec. 5) as named setpoint presets.

Each starts with the platen at rest on its end stops (z = 0) and is checked against the travel
and motion limits by the tests. Durations (all setpoints at rest at the end, then held):

* ``z_ramp`` (sec. 5.1, Fig. 6): the takeoff *is* the experiment: a constant-speed ramp of z
  from 0 to the operating height (2 mm) in 2 s with 0.25 s blended corners, then a 3 s hold
  at the operating pose. 5 s. Metric window: the hold, [2, 5] s.
* ``y_sine`` (sec. 5.2, Fig. 7): 2 s minimum-jerk takeoff, 1 s hold, then y = 1 mm sin(2 pi
  0.25 Hz t): 4 s (one period) fade-in, 3 periods (12 s) at full amplitude, 4 s fade-out,
  1 s hold. 24 s. Metric window: the full-amplitude periods, [7, 19] s. The paper's
  "amplitude 2 mm" is read as 2 mm *peak-to-peak*: a 2 mm peak about y = 0 would leave
  the +-1.5 mm travel.
* ``spiral`` (sec. 5.2, Fig. 8): 2 s takeoff, 1 s minimum-jerk descent to z = 1.5 mm, then a
  conical spiral at 0.1 Hz over 3 turns (30 s): radius 0 -> 0.5 mm (the final amplitude)
  while z climbs 1 mm (1.5 -> 2.5 mm, centred on the operating height), 2 s brake to rest,
  1 s hold. 36 s. Metric window: the spiral, [3, 33] s.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

from positioner_control.trajectory.profiles import Hold, Move, chain
from positioner_control.trajectory.registry import ramp, sine, spiral, stage_rest_pose, takeoff
from positioner_control.trajectory.sample import Trajectory
from positioner_description import Stage

PAPER_METRICS: Mapping[str, Mapping[str, float]] = {
    'z_ramp': {'xy_steady_state_band_m': 8e-6, 'hover_power_w': 0.0477},
    'y_sine': {'y_rms_tracking_error_m': 6.1e-6},
    'spiral': {'contour_rms_error_m': 24e-6},
}
"""The figures the paper reports (Fig. 6, sec. 5.1; Fig. 7; Fig. 8), for comparison."""

TAKEOFF_S = 2.0


class ExperimentPreset(NamedTuple):
    """One experiment of the paper as a setpoint preset."""

    factory: Callable[[Stage], Trajectory]
    description: str
    duration_s: float
    paper_metrics: Mapping[str, float]
    metric_window_s: tuple[float, float]
    """Profile-time window [s] over which the paper's metric is to be evaluated."""


def z_ramp(stage: Stage) -> Trajectory:
    """Sec. 5.1: ramp z 0 -> 2 mm in 2 s (0.25 s blends), hold 3 s."""
    lift = ramp(stage, start='rest', end='operating', duration_s=TAKEOFF_S, blend_s=0.25)
    return chain(lift, Hold(stage.operating_pose, 3.0))


def y_sine(stage: Stage) -> Trajectory:
    """Sec. 5.2: takeoff, hold 1 s, 1 mm (2 mm peak-to-peak) 0.25 Hz sine on y, hold 1 s."""
    wave = sine(stage, axis='y', amplitude_m=1.0e-3, frequency_hz=0.25, cycles=3.0, fade_s=4.0)
    return chain(
        takeoff(stage, duration_s=TAKEOFF_S),
        Hold(stage.operating_pose, 1.0),
        wave,
        Hold(stage.operating_pose, 1.0),
    )


def spiral_experiment(stage: Stage) -> Trajectory:
    """Sec. 5.2: takeoff, descend to 1.5 mm, 0.1 Hz spiral to 0.5 mm radius, brake, hold."""
    path = spiral(
        stage, frequency_hz=0.1, final_amplitude_m=0.5e-3, turns=3.0, z_rise_m=1.0e-3, brake_s=2.0
    )
    start = path.sample(0.0).pose
    end = path.sample(path.duration_s).pose
    return chain(
        takeoff(stage, duration_s=TAKEOFF_S),
        Move(stage.operating_pose, start, 1.0),
        path,
        Hold(end, 1.0),
    )


def experiment_presets() -> dict[str, ExperimentPreset]:
    """The paper's experiments by name: ``z_ramp``, ``y_sine``, ``spiral``."""
    return {
        'z_ramp': ExperimentPreset(
            z_ramp,
            'Z ramp 0 -> 2 mm in 2 s from rest, hold 3 s (paper sec. 5.1, Fig. 6)',
            5.0,
            PAPER_METRICS['z_ramp'],
            (2.0, 5.0),
        ),
        'y_sine': ExperimentPreset(
            y_sine,
            'takeoff, Y sine 1 mm amplitude (2 mm peak-to-peak) at 0.25 Hz, 3 periods '
            'at full amplitude between 4 s fades (paper sec. 5.2, Fig. 7)',
            24.0,
            PAPER_METRICS['y_sine'],
            (7.0, 19.0),
        ),
        'spiral': ExperimentPreset(
            spiral_experiment,
            'takeoff, 3-D conical spiral at 0.1 Hz: radius 0 -> 0.5 mm, '
            'z 1.5 -> 2.5 mm over 3 turns, brake (paper sec. 5.2, Fig. 8)',
            36.0,
            PAPER_METRICS['spiral'],
            (3.0, 33.0),
        ),
    }


def rest_start(stage: Stage) -> Trajectory:
    """Hold at rest (the state every preset starts from)."""
    return Hold(stage_rest_pose(stage))
