"""The profile classes: hold, point-to-point moves, harmonic motion, the spiral and chains.

All are frozen dataclasses validated in ``__post_init__`` (raising :class:`TrajectoryError`)
and implement :class:`~positioner_control.trajectory.sample.Trajectory`. Build them by name
with :func:`positioner_control.trajectory.build_profile`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from positioner_control.errors import TrajectoryError
from positioner_control.trajectory.sample import (
    AXES,
    FloatArray,
    ProfileBase,
    SetpointSample,
    Trajectory,
    _vector6,
)
from positioner_control.trajectory.shapes import (
    blended_ramp,
    envelope,
    evaluate_quintic,
    minimum_jerk,
    quintic_coefficients,
)

MOVE_SHAPES = ('minimum_jerk', 'blended_ramp')


def _check_duration(value: float, what: str, *, allow_inf: bool = False) -> None:
    if not (value > 0.0 and (math.isfinite(value) or (allow_inf and value == math.inf))):
        raise TrajectoryError(f'{what} must be positive and finite, got {value!r}')


@dataclass(frozen=True)
class Hold(ProfileBase):
    """Hold ``pose`` at rest for ``hold_s`` (``inf``: forever)."""

    pose: FloatArray
    hold_s: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, 'pose', _vector6(self.pose, 'hold pose'))
        _check_duration(self.hold_s, 'hold duration_s', allow_inf=True)

    @property
    def duration_s(self) -> float:
        """Length of the hold [s]."""
        return self.hold_s

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Constant pose, zero velocity and acceleration."""
        zeros = np.zeros((t_s.shape[0], 6))
        return zeros + self.pose, zeros, zeros.copy()


@dataclass(frozen=True)
class Move(ProfileBase):
    """Rest-to-rest move from ``start`` to ``end`` over ``move_s``, all axes in step.

    ``shape='minimum_jerk'``: the minimum-jerk blend (takeoff, landing, step).
    ``shape='blended_ramp'``: constant velocity with minimum-jerk corners of ``blend_s`` (ramp).
    """

    start: FloatArray
    end: FloatArray
    move_s: float
    shape: str = 'minimum_jerk'
    blend_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'start', _vector6(self.start, 'move start'))
        object.__setattr__(self, 'end', _vector6(self.end, 'move end'))
        _check_duration(self.move_s, 'move duration_s')
        if self.shape not in MOVE_SHAPES:
            raise TrajectoryError(f'move shape must be one of {MOVE_SHAPES}, got {self.shape!r}')
        if self.shape == 'blended_ramp' and not 0.0 < self.blend_s <= 0.5 * self.move_s:
            raise TrajectoryError(
                f'ramp blend_s must lie in (0, duration_s / 2 = {0.5 * self.move_s}], '
                f'got {self.blend_s!r}'
            )

    @property
    def duration_s(self) -> float:
        """Length of the move [s]."""
        return self.move_s

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``start + (end - start) s(t)`` and its derivatives."""
        if self.shape == 'minimum_jerk':
            s, ds, dds = minimum_jerk(t_s, self.move_s)
        else:
            s, ds, dds = blended_ramp(t_s, self.move_s, self.blend_s)
        delta = self.end - self.start
        return (self.start + s[:, None] * delta, ds[:, None] * delta, dds[:, None] * delta)


@dataclass(frozen=True)
class Harmonic(ProfileBase):
    """``center + e(t) A sin(2 pi f t + phase)`` per axis, faded in and out by ``e(t)``.

    ``e`` rises 0 -> 1 with a minimum-jerk shape over ``fade_s``, stays 1 for ``full_s`` and
    falls back over the last ``fade_s``; since ``e, de/dt, d2e/dt2`` vanish at both ends the
    motion starts and ends at rest at ``center`` (a sine, or a Lissajous figure on x-y).
    """

    center: FloatArray
    amplitude: FloatArray
    frequency_hz: FloatArray
    phase_rad: FloatArray
    full_s: float
    fade_s: float

    def __post_init__(self) -> None:
        for name in ('center', 'amplitude', 'frequency_hz', 'phase_rad'):
            object.__setattr__(self, name, _vector6(getattr(self, name), f'harmonic {name}'))
        if np.any(self.frequency_hz < 0.0):
            raise TrajectoryError(f'frequencies must be >= 0, got {self.frequency_hz}')
        if self.full_s < 0.0 or not math.isfinite(self.full_s):
            raise TrajectoryError(f'full-amplitude time must be >= 0, got {self.full_s!r}')
        _check_duration(self.fade_s, 'fade_s')

    @property
    def duration_s(self) -> float:
        """Fade-in + full amplitude + fade-out [s]."""
        return 2.0 * self.fade_s + self.full_s

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Product rule on ``e(t) A sin(w t + phase)``."""
        e, de, dde = (x[:, None] for x in envelope(t_s, self.duration_s, self.fade_s))
        omega = 2.0 * math.pi * self.frequency_hz
        angle = omega * t_s[:, None] + self.phase_rad
        sin, cos = self.amplitude * np.sin(angle), self.amplitude * np.cos(angle)
        pose = self.center + e * sin
        velocity = de * sin + e * omega * cos
        acceleration = dde * sin + 2.0 * de * omega * cos - e * omega**2 * sin
        return pose, velocity, acceleration


@dataclass(frozen=True)
class SpiralGrowth(ProfileBase):
    """The paper's 3-D spiral (sec. 5.2): a conical spiral around ``center``.

    ``x = cx + r(t) cos(w t)``, ``y = cy + r(t) sin(w t)``, ``z = z0 + rise s(t)`` with
    ``r = R s(t)``, ``s`` the minimum-jerk blend over ``growth_s``, ``z0 = cz - rise / 2``:
    the radius grows from 0 to the final amplitude R while z climbs ``rise`` through the
    centre height. It starts at rest; it ends on the circle of radius R still turning.
    """

    center: FloatArray
    final_amplitude_m: float
    frequency_hz: float
    growth_s: float
    z_rise_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, 'center', _vector6(self.center, 'spiral center'))
        _check_duration(self.final_amplitude_m, 'spiral final_amplitude_m')
        _check_duration(self.frequency_hz, 'spiral frequency_hz')
        _check_duration(self.growth_s, 'spiral growth time')
        if not math.isfinite(self.z_rise_m):
            raise TrajectoryError(f'spiral z_rise_m must be finite, got {self.z_rise_m!r}')

    @property
    def duration_s(self) -> float:
        """Time of the growth [s]."""
        return self.growth_s

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Product rule on ``R s(t) (cos w t, sin w t)``; z follows ``s(t)``."""
        s, ds, dds = minimum_jerk(t_s, self.growth_s)
        omega = 2.0 * math.pi * self.frequency_hz
        cos, sin = np.cos(omega * t_s), np.sin(omega * t_s)
        r, dr, ddr = (self.final_amplitude_m * x for x in (s, ds, dds))
        n = t_s.shape[0]
        pose = np.zeros((n, 6)) + self.center
        velocity, acceleration = np.zeros((n, 6)), np.zeros((n, 6))
        pose[:, 0] += r * cos
        pose[:, 1] += r * sin
        pose[:, 2] += self.z_rise_m * (s - 0.5)
        velocity[:, 0] = dr * cos - r * omega * sin
        velocity[:, 1] = dr * sin + r * omega * cos
        velocity[:, 2] = self.z_rise_m * ds
        acceleration[:, 0] = (ddr - r * omega**2) * cos - 2.0 * dr * omega * sin
        acceleration[:, 1] = (ddr - r * omega**2) * sin + 2.0 * dr * omega * cos
        acceleration[:, 2] = self.z_rise_m * dds
        return pose, velocity, acceleration


@dataclass(frozen=True)
class Quintic(ProfileBase):
    """The minimum-jerk quintic from the setpoint ``start`` to ``end`` over ``segment_s``."""

    start: SetpointSample
    end: SetpointSample
    segment_s: float
    coefficients: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_duration(self.segment_s, 'quintic duration_s')
        s, e = self.start, self.end
        object.__setattr__(
            self,
            'coefficients',
            quintic_coefficients(
                (s.pose, s.velocity, s.acceleration),
                (e.pose, e.velocity, e.acceleration),
                self.segment_s,
            ),
        )

    @property
    def duration_s(self) -> float:
        """Length of the segment [s]."""
        return self.segment_s

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The quintic and its time derivatives."""
        return evaluate_quintic(self.coefficients, t_s, self.segment_s)


CONTINUITY_TOLERANCE = (1e-9, 1e-8, 1e-6)
"""Largest jump of pose [m, rad], velocity [/s] and acceleration [/s^2] allowed at a junction."""


@dataclass(frozen=True)
class Chain(ProfileBase):
    """Segments played one after the other; only the last may be endless.

    Raises :class:`TrajectoryError` when a segment does not start where (pose, velocity and
    acceleration, within :data:`CONTINUITY_TOLERANCE`) the previous one ended.
    """

    segments: tuple[Trajectory, ...]
    starts_s: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.segments:
            raise TrajectoryError('a chain needs at least one segment')
        durations = [seg.duration_s for seg in self.segments]
        if any(not math.isfinite(d) for d in durations[:-1]):
            raise TrajectoryError('only the last segment of a chain may be endless')
        for index in range(1, len(self.segments)):
            _check_junction(self.segments[index - 1], self.segments[index], index)
        object.__setattr__(self, 'starts_s', np.concatenate([[0.0], np.cumsum(durations[:-1])]))

    @property
    def duration_s(self) -> float:
        """Sum of the segments' durations [s]."""
        return float(self.starts_s[-1] + self.segments[-1].duration_s)

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Each time is evaluated by the segment it falls into."""
        index = np.clip(np.searchsorted(self.starts_s, t_s, side='right') - 1, 0, None)
        out = [np.zeros((t_s.shape[0], 6)) for _ in range(3)]
        for k in np.unique(index):
            mask = index == k
            series = self.segments[k].sample_many(t_s[mask] - self.starts_s[k])
            for target, values in zip(
                out, (series.pose, series.velocity, series.acceleration), strict=True
            ):
                target[mask] = values
        return out[0], out[1], out[2]


def _check_junction(before: Trajectory, after: Trajectory, index: int) -> None:
    end, start = before.sample(before.duration_s), after.sample(0.0)
    names = ('pose', 'velocity', 'acceleration')
    for name, tolerance in zip(names, CONTINUITY_TOLERANCE, strict=True):
        jump = np.abs(getattr(start, name) - getattr(end, name))
        if np.any(jump > tolerance):
            axis = int(np.argmax(jump))
            raise TrajectoryError(
                f'segment {index} ({type(after).__name__}) does not continue segment '
                f'{index - 1} ({type(before).__name__}): {name} of {AXES[axis]} jumps by '
                f'{jump[axis]:.3e} (tolerance {tolerance:.0e})'
            )


def chain(*segments: Trajectory) -> Chain:
    """A :class:`Chain` of ``segments``, flattening nested chains."""
    flat: list[Trajectory] = []
    for segment in segments:
        flat.extend(segment.segments if isinstance(segment, Chain) else (segment,))
    return Chain(tuple(flat))


def rest_pose(operating_pose: npt.ArrayLike, rest_height_m: float) -> FloatArray:
    """The operating pose lowered to ``rest_height_m`` (the platen on its end stops)."""
    pose = np.array(operating_pose, dtype=np.float64)
    pose[2] = rest_height_m
    return pose


def steady_sine(
    center: npt.ArrayLike, axis: int, amplitude_m: float, frequency_hz: float, t_s: float
) -> SetpointSample:
    """``center + A sin(2 pi f t)`` on one axis, with its rates, at time ``t_s`` [s].

    The steady wave without :class:`Harmonic`'s fades: it starts at full speed, so it is for
    batch closed loops that start on it (a run begins in motion), not for a profile sent to a
    stage at rest.
    """
    omega = 2.0 * math.pi * frequency_hz
    pose, velocity, acceleration = np.array(center, dtype=np.float64), np.zeros(6), np.zeros(6)
    pose[axis] += amplitude_m * math.sin(omega * t_s)
    velocity[axis] = amplitude_m * omega * math.cos(omega * t_s)
    acceleration[axis] = -amplitude_m * omega**2 * math.sin(omega * t_s)
    return SetpointSample(pose, velocity, acceleration)
