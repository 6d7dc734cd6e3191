"""Profiles by name: ``build_profile('sine', stage, amplitude_m=1e-3, ...)``.

Parameters arrive from YAML/JSON or ROS parameters, so every builder coerces and validates
its own (numbers may be given as strings such as ``'1e-3'``, which YAML reads as text; poses
as six numbers or ``'operating'`` / ``'rest'``; axes as a name ``'x'`` .. ``'theta'`` or an
index 0..5). Defaults come from the stage description (operating pose, rest height).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory.profiles import (
    Harmonic,
    Hold,
    Move,
    Quintic,
    SpiralGrowth,
    chain,
    rest_pose,
)
from positioner_control.trajectory.sample import AXES, FloatArray, SetpointSample, Trajectory
from positioner_control.trajectory.waypoints import read_waypoints, waypoint_trajectory
from positioner_description import Stage

Builder = Callable[..., Trajectory]


def number(value: object, what: str) -> float:
    """``value`` as a finite float (numbers or numeric strings; not booleans)."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise TrajectoryError(f'{what}: expected a number, got {value!r}')
    try:
        result = float(value)
    except ValueError as error:
        raise TrajectoryError(f'{what}: expected a number, got {value!r}') from error
    if math.isnan(result):
        raise TrajectoryError(f'{what}: expected a number, got {value!r}')
    return result


def positive(value: object, what: str) -> float:
    """``value`` as a positive finite float."""
    result = number(value, what)
    if not (result > 0.0 and math.isfinite(result)):
        raise TrajectoryError(f'{what}: must be positive and finite, got {value!r}')
    return result


def axis_index(value: object, what: str = 'axis') -> int:
    """An axis given by name (``'x'`` .. ``'theta'``) or index 0..5."""
    if isinstance(value, str) and value.strip().lower() in AXES:
        return AXES.index(value.strip().lower())
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(AXES):
        return value
    raise TrajectoryError(f'{what}: expected one of {AXES} or 0..5, got {value!r}')


def pose_value(stage: Stage, value: object, what: str) -> FloatArray:
    """A pose: six numbers, ``'operating'`` / ``None`` (operating pose) or ``'rest'``."""
    if value is None or value == 'operating':
        return np.array(stage.operating_pose)
    if value == 'rest':
        return stage_rest_pose(stage)
    if isinstance(value, str) or not isinstance(value, list | tuple | np.ndarray):
        raise TrajectoryError(
            f'{what}: expected six numbers, "operating" or "rest", got {value!r}'
        )
    if len(value) != len(AXES):
        raise TrajectoryError(
            f'{what}: expected six numbers (x, y, z, psi, phi, theta), got {len(value)}'
        )
    return np.array([number(v, f'{what}[{AXES[i]}]') for i, v in enumerate(value)])


def stage_rest_pose(stage: Stage) -> FloatArray:
    """The platen at rest on its end stops: the operating pose at the lowest z of the travel."""
    return rest_pose(stage.operating_pose, float(stage.travel_lower[2]))


def _unit(axis: int, size: float) -> FloatArray:
    vector = np.zeros(len(AXES))
    vector[axis] = size
    return vector


def hold(stage: Stage, pose: object = None, duration_s: object = math.inf) -> Trajectory:
    """Hold ``pose`` (default: operating pose) for ``duration_s`` (default forever)."""
    duration = number(duration_s, 'hold duration_s')
    return Hold(pose_value(stage, pose, 'hold pose'), duration)


def takeoff(stage: Stage, duration_s: object = 2.0, height_m: object = None) -> Trajectory:
    """Minimum-jerk lift from rest (z = travel lower bound) to the operating pose.

    ``height_m`` replaces the operating height. Peak speed 1.875 h / T, peak acceleration
    5.77 h / T^2 (2 mm in 2 s: 1.9 mm/s, 2.9 mm/s^2).
    """
    end = pose_value(stage, None, 'takeoff end')
    if height_m is not None:
        end[2] = number(height_m, 'takeoff height_m')
    return Move(stage_rest_pose(stage), end, positive(duration_s, 'takeoff duration_s'))


def landing(stage: Stage, duration_s: object = 2.0, start: object = None) -> Trajectory:
    """Minimum-jerk descent from ``start`` (default operating pose) to the rest pose."""
    return Move(
        pose_value(stage, start, 'landing start'),
        stage_rest_pose(stage),
        positive(duration_s, 'landing duration_s'),
    )


def _target(
    stage: Stage, start: FloatArray, end: object, axis: object, distance_m: object, what: str
) -> FloatArray:
    if end is not None and (axis is not None or distance_m is not None):
        raise TrajectoryError(f'{what}: give either end or axis + distance_m, not both')
    if end is not None:
        return pose_value(stage, end, f'{what} end')
    if axis is None or distance_m is None:
        raise TrajectoryError(f'{what}: needs end, or axis and distance_m')
    return start + _unit(
        axis_index(axis, f'{what} axis'), number(distance_m, f'{what} distance_m')
    )


def step(
    stage: Stage,
    axis: object = 'z',
    distance_m: object = 0.5e-3,
    start: object = None,
    delay_s: object = 0.5,
    transition_s: object = 0.5,
    settle_s: object = 2.0,
) -> Trajectory:
    """A smoothed step: hold ``delay_s``, minimum-jerk move over ``transition_s``, hold."""
    origin = pose_value(stage, start, 'step start')
    target = _target(stage, origin, None, axis, distance_m, 'step')
    return chain(
        Hold(origin, positive(delay_s, 'step delay_s')),
        Move(origin, target, positive(transition_s, 'step transition_s')),
        Hold(target, positive(settle_s, 'step settle_s')),
    )


def ramp(
    stage: Stage,
    start: object = None,
    end: object = None,
    axis: object = None,
    distance_m: object = None,
    duration_s: object = 2.0,
    blend_s: object = 0.25,
) -> Trajectory:
    """Constant-speed ramp from ``start`` to ``end`` (or ``start + distance_m`` on ``axis``).

    The corners are blended over ``blend_s`` (minimum-jerk speed change), so the
    acceleration stays finite and continuous.
    """
    origin = pose_value(stage, start, 'ramp start')
    target = _target(stage, origin, end, axis, distance_m, 'ramp')
    return Move(
        origin,
        target,
        positive(duration_s, 'ramp duration_s'),
        'blended_ramp',
        positive(blend_s, 'ramp blend_s'),
    )


def sine(
    stage: Stage,
    axis: object = 'y',
    amplitude_m: object = 1.0e-3,
    frequency_hz: object = 0.25,
    cycles: object = 3.0,
    fade_s: object = None,
    center: object = None,
    phase_rad: object = 0.0,
) -> Trajectory:
    """``center + e(t) A sin(2 pi f t + phase)`` on one axis.

    ``cycles`` periods at full amplitude between a fade-in and a fade-out of ``fade_s``
    each (default one period): starts and ends at rest at ``center``.
    """
    frequency = positive(frequency_hz, 'sine frequency_hz')
    index = axis_index(axis, 'sine axis')
    return Harmonic(
        pose_value(stage, center, 'sine center'),
        _unit(index, number(amplitude_m, 'amplitude_m')),
        _unit(index, frequency),
        _unit(index, number(phase_rad, 'sine phase_rad')),
        positive(cycles, 'sine cycles') / frequency,
        1.0 / frequency if fade_s is None else positive(fade_s, 'sine fade_s'),
    )


def lissajous(
    stage: Stage,
    amplitude_x_m: object = 0.5e-3,
    amplitude_y_m: object = 0.5e-3,
    frequency_x_hz: object = 0.1,
    frequency_y_hz: object = 0.2,
    phase_rad: object = math.pi / 2.0,
    cycles: object = 2.0,
    fade_s: object = None,
    center: object = None,
) -> Trajectory:
    """A Lissajous figure in x-y: ``x = Ax sin(wx t + phase)``, ``y = Ay sin(wy t)``.

    ``cycles`` periods of the lower frequency at full amplitude, faded in and out over
    ``fade_s`` (default one such period).
    """
    fx, fy = positive(frequency_x_hz, 'frequency_x_hz'), positive(frequency_y_hz, 'frequency_y_hz')
    period = 1.0 / min(fx, fy)
    return Harmonic(
        pose_value(stage, center, 'lissajous center'),
        _unit(0, number(amplitude_x_m, 'amplitude_x_m'))
        + _unit(1, number(amplitude_y_m, 'amplitude_y_m')),
        _unit(0, fx) + _unit(1, fy),
        _unit(0, number(phase_rad, 'lissajous phase_rad')),
        positive(cycles, 'lissajous cycles') * period,
        period if fade_s is None else positive(fade_s, 'lissajous fade_s'),
    )


def spiral(
    stage: Stage,
    frequency_hz: object = 0.1,
    final_amplitude_m: object = 0.5e-3,
    turns: object = 3.0,
    z_rise_m: object = 1.0e-3,
    brake_s: object = 2.0,
    center: object = None,
) -> Trajectory:
    """The paper's 3-D spiral (sec. 5.2) around ``center``, then a brake to rest.

    Radius 0 -> ``final_amplitude_m`` and z from ``center_z - z_rise_m / 2`` to
    ``center_z + z_rise_m / 2`` over ``turns`` revolutions at ``frequency_hz`` (both with
    the minimum-jerk blend, so the path is a conical spiral starting at rest), then a
    minimum-jerk quintic of ``brake_s`` from the final circling state to rest at the point
    the tangential speed carries it to (``p + v brake_s / 2``).
    """
    frequency = positive(frequency_hz, 'spiral frequency_hz')
    growth = SpiralGrowth(
        pose_value(stage, center, 'spiral center'),
        positive(final_amplitude_m, 'spiral final_amplitude_m'),
        frequency,
        positive(turns, 'spiral turns') / frequency,
        number(z_rise_m, 'spiral z_rise_m'),
    )
    brake = positive(brake_s, 'spiral brake_s')
    last = growth.sample(growth.duration_s)
    stop = SetpointSample.at_rest(last.pose + 0.5 * brake * last.velocity)
    return chain(growth, Quintic(last, stop, brake))


def waypoints(stage: Stage, file: object = None) -> Trajectory:
    """Minimum-jerk moves through the waypoints of a CSV ``file`` (see ``waypoints.py``)."""
    if not isinstance(file, str) or not file:
        raise TrajectoryError(f'waypoints: needs file (a CSV path), got {file!r}')
    return waypoint_trajectory(*read_waypoints(file))


PROFILES: Mapping[str, Builder] = {
    'hold': hold,
    'takeoff': takeoff,
    'landing': landing,
    'step': step,
    'ramp': ramp,
    'sine': sine,
    'spiral': spiral,
    'lissajous': lissajous,
    'waypoints': waypoints,
}


def profile_names() -> tuple[str, ...]:
    """Names :func:`build_profile` knows."""
    return tuple(PROFILES)


def profile_parameters(name: str) -> dict[str, object]:
    """The parameters of profile ``name`` and their defaults."""
    builder = _builder(name)
    return {p.name: p.default for p in list(inspect.signature(builder).parameters.values())[1:]}


def _builder(name: str) -> Builder:
    try:
        return PROFILES[name]
    except (KeyError, TypeError):
        raise TrajectoryError(
            f'unknown profile {name!r}; known profiles: {", ".join(PROFILES)}'
        ) from None


def build_profile(name: str, stage: Stage, **params: Any) -> Trajectory:
    """Build the profile ``name`` with ``params`` (see each builder for its parameters).

    Raises
    ------
    TrajectoryError
        For an unknown profile (listing the known ones), an unknown parameter (listing the
        accepted ones) or an invalid value. Travel and motion limits are checked separately by
        :func:`~positioner_control.trajectory.validate_trajectory`.
    """
    accepted = profile_parameters(name)
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise TrajectoryError(
            f'profile {name!r} has no parameter {", ".join(unknown)}; '
            f'accepted: {", ".join(accepted)}'
        )
    return _builder(name)(stage, **params)
