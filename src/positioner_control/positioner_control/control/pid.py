"""PID baseline with back-calculation anti-windup, gains by pole placement (pure numpy).

Each axis is taken as the diagonal of the nominal model (eq. 10, per unit inertia, linearised
about the operating point)::

    ddx = a dx + k (x - x0) + w + d,    a = A0_ii,  k = (B_d0 dD/dX)_ii

with ``w`` the commanded acceleration (``w = B_u0 U_ctrl``, eq. 13) and ``d`` a constant
disturbance. The law ``w = w_ff - Kp e - Kd de - q``, ``dq/dt = Ki e`` gives the closed-loop
polynomial ``s^3 + (Kd - a) s^2 + (Kp - k) s + Ki``; the design rule places all three poles at
``-omega`` (the axis' bandwidth, ``pid_bandwidth``)::

    Kd = 3 omega + a,    Kp = 3 omega^2 + k,    Ki = omega^3

a critically damped loop: no overshoot from the poles themselves (``Kd``, ``Kp`` >= 0: where
the fluid damping or the gap stiffness alone is larger, that gain is 0). ``w_ff = ddX_d - A0 dX_d -
B_d0 dD/dX (X_d - x0)`` is the nominal model's feedforward. Anti-windup by back-calculation
(Astrom and Hagglund): with ``w_applied`` the acceleration the limited currents deliver (the
direction-preserving limit of eq. 13 against the coils' current and power limits of the stage
description), ``dq/dt = Ki e + (w - w_applied) / T_t`` with the tracking time
``T_t = sqrt(T_i T_d)`` of the rule's double-integrator gains (``T_i = 3 / omega``,
``T_d = 1 / omega``: ``T_t = sqrt(3) / omega``): while the coils saturate the integrator
follows the command that can be delivered instead of growing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from positioner_control.control.config import FloatArray
from positioner_control.control.model import NominalModel
from positioner_control.errors import ConfigError


def model_stiffness(model: NominalModel) -> FloatArray:
    """``B_d0 dD/dX`` (6, 6) [1/s^2]: the air gaps' force slope per unit inertia (eq. 5, 10)."""
    _, bd0, _ = model.normalised()
    result: FloatArray = bd0 @ model.gap_jacobian
    return result


def model_feedforward(
    model: NominalModel,
    setpoint_pose: FloatArray,
    setpoint_velocity: FloatArray,
    setpoint_acceleration: FloatArray,
) -> FloatArray:
    """The acceleration that holds the nominal model (eq. 10) on the setpoint, (6,)."""
    a0, _, _ = model.normalised()
    result: FloatArray = (
        setpoint_acceleration
        - a0 @ setpoint_velocity
        - model_stiffness(model) @ (setpoint_pose - model.operating_pose)
    )
    return result


@dataclass(frozen=True)
class PidGains:
    """Per-axis gains per unit inertia: ``kp`` [1/s^2], ``ki`` [1/s^3], ``kd`` [1/s] and the
    back-calculation tracking time ``tracking_time_s`` [s], each (6,)."""

    kp: FloatArray
    ki: FloatArray
    kd: FloatArray
    tracking_time_s: FloatArray

    def __post_init__(self) -> None:
        for name in ('kp', 'ki', 'kd', 'tracking_time_s'):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (6,) or not np.all(np.isfinite(value)):
                raise ConfigError(f'pid {name}: expected six finite numbers, got {value!r}')
            if np.any(value < 0.0) or (name in ('ki', 'tracking_time_s') and np.any(value == 0)):
                raise ConfigError(f'pid {name}: must be positive, got {value!r}')
            object.__setattr__(self, name, value)


def pole_placement_gains(model: NominalModel, bandwidth_rad_s: FloatArray) -> PidGains:
    """Gains placing each axis' three closed-loop poles at ``-bandwidth`` (module docstring).

    Where the axis' own fluid damping (stiffness) exceeds the rule's, ``3 omega + a < 0``
    (``3 omega^2 + k < 0``), e.g. psi and phi below ~10 rad/s, ``Kd = 0`` (``Kp = 0``): the
    plant's own term then acts alone.
    """
    omega = np.asarray(bandwidth_rad_s, dtype=np.float64)
    a0, _, _ = model.normalised()
    a = np.diag(a0)
    k = np.diag(model_stiffness(model))
    kd = np.maximum(3.0 * omega + a, 0.0)
    kp = np.maximum(3.0 * omega**2 + k, 0.0)
    ki = omega**3
    return PidGains(kp=kp, ki=ki, kd=kd, tracking_time_s=np.sqrt(3.0) / omega)


class PidLaw:
    """The PID of the module docstring; :meth:`demand` then :meth:`update` each period."""

    def __init__(self, model: NominalModel, gains: PidGains, dt_s: float) -> None:
        if not dt_s > 0.0:
            raise ConfigError(f'dt_s: must be > 0, got {dt_s}')
        self.model = model
        self.gains = gains
        self.dt_s = float(dt_s)
        # Euler step of the back-calculation, at most one period's full correction
        self._tracking_step = np.minimum(self.dt_s / gains.tracking_time_s, 1.0)
        self.integral = np.zeros(6)
        self._error = np.zeros(6)
        self._command = np.zeros(6)

    def reset(self) -> None:
        """Integrator to zero."""
        self.integral[:] = 0.0

    def demand(
        self,
        pose: FloatArray,
        velocity: FloatArray,
        setpoint_pose: FloatArray,
        setpoint_velocity: FloatArray,
        setpoint_acceleration: FloatArray,
    ) -> FloatArray:
        """The commanded acceleration ``w`` per unit inertia (6,) for this period."""
        g = self.gains
        self._error = pose - setpoint_pose
        feedforward = model_feedforward(
            self.model, setpoint_pose, setpoint_velocity, setpoint_acceleration
        )
        self._command = (
            feedforward
            - g.kp * self._error
            - g.kd * (velocity - setpoint_velocity)
            - self.integral
        )
        return self._command

    def update(self, applied: FloatArray) -> None:
        """Integrate with back-calculation from ``applied``, the delivered part of the demand."""
        self.integral += self.dt_s * self.gains.ki * self._error + self._tracking_step * (
            self._command - applied
        )
