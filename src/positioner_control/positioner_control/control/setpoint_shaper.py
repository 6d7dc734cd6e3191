"""Shaping every setpoint into a feasible motion before the control law sees it (pure).

Two stages, both per axis in pose order (x, y, z, psi, phi, theta):

* :func:`check_setpoint`, on arrival: a non-finite pose, velocity or acceleration is rejected
  with a reason (the previous setpoint stays in force); a pose outside the travel (the stage
  description's, narrowed by a margin) is clamped to the nearest pose inside it, the clamped
  axes at rest, with a reason.
* :class:`SetpointShaper`, every control period (inside ``Controller.step``): a setpoint the
  platen can follow from the last shaped one within one period passes unchanged (a profile
  that ``validate_trajectory`` accepts, sampled at the control rate, is never altered); any
  other (a step, a jump, a velocity or acceleration beyond the limits) is approached by a
  rate- and acceleration-limited motion: |velocity| <= ``max_velocity``, |acceleration| <=
  ``max_acceleration``, braking early enough to arrive at rest on the target (time-optimal
  bang-bang in velocity, trapezoidal integration), then locked on to it again.

The limits default to the stage description's ``motion_limits`` and travel
(:meth:`ShaperLimits.from_stage`), the ones ``validate_trajectory`` checks profiles against.
The per-period step is one compiled kernel (:func:`shape_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_control.errors import ConfigError
from positioner_control.trajectory.sample import AXES, AXIS_UNITS, FloatArray, SetpointSample
from positioner_description import Stage
from positioner_runtime.jit import njit

# Rows of the limits array (4, 6) the kernel takes.
L_VELOCITY, L_ACCELERATION, L_LOWER, L_UPPER = 0, 1, 2, 3
# Rows of the shaper state (3, 6): the shaped setpoint of the last period.
X_POSE, X_VELOCITY, X_ACCELERATION = 0, 1, 2
LOCK_SLACK = 1e-9
"""Relative slack on the one-period pass-through bounds (rounding of the profile's samples)."""


def _limit_vector(values: npt.ArrayLike | None, default: FloatArray, what: str) -> FloatArray:
    """``values`` (6,) with zeros meaning the default's entry; every entry positive."""
    if values is None:
        array = np.array(default, dtype=np.float64)
    else:
        array = np.array(values, dtype=np.float64)
        if array.shape != (6,) or not np.all(np.isfinite(array)) or np.any(array < 0.0):
            raise ConfigError(f'{what}: expected six finite numbers >= 0, got {values!r}')
        array = np.where(array == 0.0, default, array)
    if np.any(array > default):
        axis = int(np.argmax(array > default))
        raise ConfigError(
            f"{what}: {AXES[axis]} {array[axis]:.6g} exceeds the stage description's "
            f'{default[axis]:.6g}'
        )
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class ShaperLimits:
    """Per-axis limits of shaped setpoints, each (6,) in pose order.

    ``max_velocity`` [m/s | rad/s], ``max_acceleration`` [m/s^2 | rad/s^2] (positive),
    ``travel_lower`` < ``travel_upper`` [m | rad]. Build with :meth:`from_stage`.
    """

    max_velocity: FloatArray
    max_acceleration: FloatArray
    travel_lower: FloatArray
    travel_upper: FloatArray

    def __post_init__(self) -> None:
        for name in ('max_velocity', 'max_acceleration', 'travel_lower', 'travel_upper'):
            value = np.array(getattr(self, name), dtype=np.float64)
            if value.shape != (6,) or not np.all(np.isfinite(value)):
                raise ConfigError(f'{name}: expected six finite numbers, got {value!r}')
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if np.any(self.max_velocity <= 0.0) or np.any(self.max_acceleration <= 0.0):
            raise ConfigError('max_velocity, max_acceleration: every limit must be positive')
        if np.any(self.travel_lower >= self.travel_upper):
            raise ConfigError('travel: every lower bound must be below its upper bound')

    @classmethod
    def from_stage(
        cls,
        stage: Stage,
        max_velocity: npt.ArrayLike | None = None,
        max_acceleration: npt.ArrayLike | None = None,
        travel_margin: npt.ArrayLike | None = None,
    ) -> ShaperLimits:
        """The description's motion limits and travel; a 0 entry (or None) keeps its value.

        ``max_velocity`` / ``max_acceleration`` may only lower the description's limits;
        ``travel_margin`` (6,) [m | rad] >= 0 narrows the travel on both sides.
        """
        limits = stage.motion_limits
        velocity = _limit_vector(max_velocity, limits.max_velocity, 'setpoint_max_velocity')
        acceleration = _limit_vector(
            max_acceleration, limits.max_acceleration, 'setpoint_max_acceleration'
        )
        margin = np.zeros(6) if travel_margin is None else np.array(travel_margin, float)
        if margin.shape != (6,) or not np.all(np.isfinite(margin)) or np.any(margin < 0.0):
            raise ConfigError(
                f'setpoint_travel_margin: expected six finite numbers >= 0, got {travel_margin!r}'
            )
        lower, upper = stage.travel_lower + margin, stage.travel_upper - margin
        if np.any(lower >= upper):
            raise ConfigError(f'setpoint_travel_margin: {margin.tolist()} leaves no travel')
        return cls(velocity, acceleration, lower, upper)

    def packed(self) -> FloatArray:
        """The (4, 6) array :func:`shape_step` takes (rows ``L_*``)."""
        return np.ascontiguousarray(
            np.stack(
                [self.max_velocity, self.max_acceleration, self.travel_lower, self.travel_upper]
            )
        )


@dataclass(frozen=True)
class SetpointCheck:
    """What :func:`check_setpoint` made of an arriving setpoint.

    ``setpoint`` None: rejected (keep the previous one); ``clamped``: moved into the travel;
    ``reason``: '' when accepted unchanged, else one line saying why.
    """

    setpoint: SetpointSample | None
    clamped: bool
    reason: str


def check_setpoint(
    limits: ShaperLimits,
    pose: npt.ArrayLike,
    velocity: npt.ArrayLike,
    acceleration: npt.ArrayLike,
) -> SetpointCheck:
    """Reject a non-finite setpoint, clamp one outside the travel (clamped axes at rest)."""
    arrays = [np.asarray(v, dtype=np.float64) for v in (pose, velocity, acceleration)]
    for name, array in zip(('pose', 'velocity', 'acceleration'), arrays, strict=True):
        if array.shape != (6,):
            return SetpointCheck(None, False, f'rejected: {name} has shape {array.shape}')
        bad = ~np.isfinite(array)
        if np.any(bad):
            axis = int(np.argmax(bad))
            return SetpointCheck(
                None, False, f'rejected: {name} {AXES[axis]} is {array[axis]} (not finite)'
            )
    requested = SetpointSample(*arrays)
    clipped = np.clip(requested.pose, limits.travel_lower, limits.travel_upper)
    outside = clipped != requested.pose
    if not np.any(outside):
        return SetpointCheck(requested, False, '')
    axes = ', '.join(
        f'{AXES[i]} {requested.pose[i]:.6g} -> {clipped[i]:.6g} {AXIS_UNITS[i]}'
        for i in np.flatnonzero(outside)
    )
    clamped = SetpointSample(
        clipped,
        np.where(outside, 0.0, requested.velocity),
        np.where(outside, 0.0, requested.acceleration),
    )
    return SetpointCheck(clamped, True, f'clamped into the travel: {axes}')


@njit
def shape_step(
    state: FloatArray,
    target_pose: FloatArray,
    target_velocity: FloatArray,
    target_acceleration: FloatArray,
    limits: FloatArray,
    dt_s: float,
) -> bool:
    """One period of the shaper: ``state`` (3, 6) becomes the shaped setpoint; True if limited.

    Per axis: the target (pose p_t, velocity v_t, acceleration a_t) passes when its rates are
    within the limits and it is reachable from the last shaped (p, v) in one period
    (|p_t - p| <= v_max dt, |v_t - v| <= a_max dt). Otherwise the shaped velocity heads for
    ``v_t + c``, the closing speed ``c = sqrt((a_max dt)^2 / 4 + 2 a_max |e| - a_max r dt) -
    a_max dt / 2`` (e the error, r the closing speed now) being the fastest from which braking
    at a_max, after this period's move, stops on the target; it is capped at v_max and changes
    by at most a_max dt; the pose integrates it (trapezoidal) and stays in the travel.
    """
    limited = False
    for i in range(state.shape[1]):
        v_max = limits[L_VELOCITY, i]
        a_max = limits[L_ACCELERATION, i]
        pose = state[X_POSE, i]
        velocity = state[X_VELOCITY, i]
        p_t = target_pose[i]
        v_t = target_velocity[i]
        a_t = target_acceleration[i]
        slack = 1.0 + LOCK_SLACK
        if (
            abs(v_t) <= v_max * slack
            and abs(a_t) <= a_max * slack
            and abs(p_t - pose) <= v_max * dt_s * slack
            and abs(v_t - velocity) <= a_max * dt_s * slack
        ):
            state[X_POSE, i] = p_t
            state[X_VELOCITY, i] = v_t
            state[X_ACCELERATION, i] = a_t
            continue
        limited = True
        error = p_t - pose
        step = a_max * dt_s
        toward = math.copysign(1.0, error)
        relative = (velocity - v_t) * toward  # closing speed now
        reach = 0.25 * step * step + 2.0 * a_max * abs(error) - a_max * relative * dt_s
        closing = math.sqrt(reach) - 0.5 * step if reach > 0.0 else 0.0
        wanted = min(max(v_t, -v_max), v_max) + toward * closing
        wanted = min(max(wanted, -v_max), v_max)
        acceleration = min(max((wanted - velocity) / dt_s, -a_max), a_max)
        new_velocity = velocity + acceleration * dt_s
        new_pose = pose + 0.5 * (velocity + new_velocity) * dt_s
        low, high = limits[L_LOWER, i], limits[L_UPPER, i]
        if new_pose < low or new_pose > high:
            new_pose = min(max(new_pose, low), high)
            new_velocity = 0.0
            acceleration = 0.0
        state[X_POSE, i] = new_pose
        state[X_VELOCITY, i] = new_velocity
        state[X_ACCELERATION, i] = acceleration
    return limited


class SetpointShaper:
    """The per-period shaper; starts at the first measured pose (at rest) given to it.

    Until :meth:`start` (the first valid pose), :meth:`shape` passes setpoints unchanged.
    The shaped pose, velocity and acceleration are views of one internal array, valid until
    the next call.
    """

    def __init__(self, limits: ShaperLimits, dt_s: float) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ConfigError(f'dt_s: expected a positive period, got {dt_s!r}')
        self.limits = limits
        self.dt_s = float(dt_s)
        self._packed = limits.packed()
        self._state: FloatArray = np.zeros((3, 6))
        self.pose: FloatArray = self._state[X_POSE]
        """The last shaped pose (6,) [m | rad] (a view, updated in place)."""
        self.velocity: FloatArray = self._state[X_VELOCITY]
        """The last shaped velocity (6,) [m/s | rad/s] (a view, updated in place)."""
        self.acceleration: FloatArray = self._state[X_ACCELERATION]
        """The last shaped acceleration (6,) [m/s^2 | rad/s^2] (a view, updated in place)."""
        self.started = False

    def start(self, pose: npt.ArrayLike) -> None:
        """Start (or restart) at ``pose`` at rest, clipped into the travel."""
        self._state[:] = 0.0
        self._state[X_POSE] = np.clip(pose, self.limits.travel_lower, self.limits.travel_upper)
        self.started = True

    def shape(self, setpoint: SetpointSample) -> bool:
        """Shape ``setpoint`` for this period into :attr:`pose` etc.; True if it was limited."""
        if not self.started:
            self._state[X_POSE] = setpoint.pose
            self._state[X_VELOCITY] = setpoint.velocity
            self._state[X_ACCELERATION] = setpoint.acceleration
            return False
        return bool(
            shape_step(
                self._state,
                setpoint.pose,
                setpoint.velocity,
                setpoint.acceleration,
                self._packed,
                self.dt_s,
            )
        )
