"""Input-aware steady-state Kalman filter: the dynamic model, the applied currents, a force
disturbance per DOF (paper eq. 5-13).

Model (per unit inertia, linearised about the operating pose x0, the controller's own nominal
model :func:`positioner_control.control.model.nominal_model`, whose A is
``positioner_description.damping_matrix``)::

    ddX = A0 dX + K0 (X - x0) + w(t - n dt) + d,    K0 = B_d0 dD/dX,    dd/dt = white

``w = M^-1 (W i - G)`` is the acceleration of the coil currents ``i`` actually applied, ``W``
the wrench of each coil's current at the operating gap (eq. 5-6), ``G`` the weight left after
buoyancy (eq. 11-12): zero at the bias currents. ``n`` is the plant's actuation delay in whole
periods (1 for the simulator's ``lab`` plant and a read-compute-write DAQ). ``d`` is a random
walk per DOF: a steady force or torque does not bias the pose, and its estimate ``M d`` is the
force the model does not explain. Each period the currents are held (zero-order hold), so the
exact discretisation is ``z_{k+1} = Phi z_k + Gamma w_k`` on ``z = [X - x0, dX, d, w_{k-1} ..
w_{k-n}]`` (:func:`positioner_control.control.lqg.filter_model`).

Measurement: the pose solved from the six sensors, white noise ``r_i`` per DOF (the
single-sample pose noise, the inverse sensor Jacobian times the sensor noise).

Tuning by corner frequency (as the kinematic filter): with the disturbance's random-walk
variance ``r_i omega_i^6 dt^2`` per period the filter's poles on the triple integrator from d
to the pose are the 3rd-order Butterworth set at ``omega_i = 2 pi corner_hz_i``. In physical
units that is a force noise density ``m_i r_i^0.5 omega_i^3 dt^0.5`` [N/sqrt(s), N m/sqrt(s)]
(:func:`force_noise_density`). The gain is solved once (scipy's discrete Riccati solver); the
command history is known exactly, so its gain rows are zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from positioner_control.errors import ConfigError
from positioner_control.estimation.sensor_model import FloatArray
from positioner_description import Stage, current_gains, force_kinematics_matrix

AXES = 6


@dataclass(frozen=True)
class ModelFilterDesign:
    """The matrices of the filter (module docstring), built by :func:`model_filter_design`.

    Attributes
    ----------
    phi, gamma
        ``z_{k+1} = phi z_k + gamma w_k``, (n, n) and (n, 6); n = 18 + 6 delay.
    gain
        Steady-state Kalman gain (n, 6) of ``z += gain (pose - x0 - z[:6])``.
    wrench_of_currents
        W (6, 8) [N/A, N m/A]: the wrench of each coil's current at the operating gap.
    inverse_inertia
        Diagonal of M^-1 (6,) [1/kg, 1/(kg m^2)].
    gravity_acceleration
        M^-1 G (6,): the weight left after buoyancy per unit inertia.
    operating_pose
        x0 (6,).
    delay_periods
        n, the actuation delay in whole periods.
    continuous_f
        The continuous model's ``F`` (12, 12) of ``[X - x0, dX]`` (for the acceleration).
    innovation_covariance
        ``C P C' + R`` (6, 6) [m^2, rad^2]: the innovations' covariance the design expects
        (``P`` the steady prior covariance of the plant and disturbance states).
    """

    phi: FloatArray
    gamma: FloatArray
    gain: FloatArray
    wrench_of_currents: FloatArray
    inverse_inertia: FloatArray
    gravity_acceleration: FloatArray
    operating_pose: FloatArray
    delay_periods: int
    continuous_f: FloatArray
    innovation_covariance: FloatArray

    @property
    def error_matrix(self) -> FloatArray:
        """``(I - gain C) phi`` of the plant and disturbance states: the estimation error's
        transition (its eigenvalues are the filter's poles)."""
        m = 3 * AXES
        c = np.zeros((AXES, m))
        c[:, :AXES] = np.eye(AXES)
        result: FloatArray = (np.eye(m) - self.gain[:m] @ c) @ self.phi[:m, :m]
        return result


def force_noise_density(
    stage: Stage, pose_noise: FloatArray, corner_hz: FloatArray, dt_s: float
) -> FloatArray:
    """The disturbance's force noise density per DOF [N/sqrt(s), N m/sqrt(s)] of the corners:
    ``m_i sqrt(r_i dt) omega_i^3`` (module docstring)."""
    inertia = np.diag(np.asarray(stage.mass_matrix, dtype=np.float64))
    omega = 2.0 * math.pi * np.asarray(corner_hz, dtype=np.float64)
    result: FloatArray = inertia * np.asarray(pose_noise) * math.sqrt(dt_s) * omega**3
    return result


def disturbance_observer_gain(
    phi: FloatArray, c: FloatArray, pose_noise: FloatArray, corner_hz: FloatArray, dt_s: float
) -> tuple[FloatArray, FloatArray]:
    """``(gain, prior)``: the steady-state Kalman gain and prior covariance of ``z = [X, dX,
    d]`` (3 blocks of ``c.shape[0]`` axes, transition ``phi``), the pose measured with noise
    ``pose_noise`` and ``d`` a random walk of variance ``r omega^6 dt^2`` per period
    (``omega = 2 pi corner_hz``: the Butterworth rule of the module docstring).

    Raises
    ------
    ConfigError
        When the Riccati equation has no stabilising solution.
    """
    from positioner_control.control.lqg import steady_state_kalman_gain

    axes = c.shape[0]
    omega = 2.0 * math.pi * np.asarray(corner_hz, dtype=np.float64)
    noise = np.asarray(pose_noise, dtype=np.float64)
    q = np.zeros((3 * axes, 3 * axes))
    q[2 * axes :, 2 * axes :] = np.diag(noise**2 * omega**6 * dt_s**2)
    try:
        return steady_state_kalman_gain(phi, c, q, np.diag(noise**2))
    except ConfigError as error:
        raise ConfigError(f'model filter: {error}') from error


def model_filter_design(
    stage: Stage,
    dt_s: float,
    pose_noise: FloatArray,
    corner_hz: FloatArray,
    delay_periods: int,
) -> ModelFilterDesign:
    """Solve the steady-state gain of the module docstring's filter.

    Parameters
    ----------
    stage
        Stage description (the nominal model, the coils' wrench).
    dt_s
        Sample period [s].
    pose_noise
        Single-sample pose noise per DOF (1 sigma) [m, rad], (6,).
    corner_hz
        Butterworth corner per DOF [Hz], (6,).
    delay_periods
        Actuation delay of the plant in whole periods (>= 0).

    Raises
    ------
    ConfigError
        When an argument is out of range or the Riccati equation has no stabilising solution.
    """
    # deferred: positioner_control.control imports the estimation package
    from positioner_control.control.lqg import continuous_model, filter_model
    from positioner_control.control.model import nominal_model

    noise = np.asarray(pose_noise, dtype=np.float64)
    corners = np.asarray(corner_hz, dtype=np.float64)
    for name, value in (('pose noise', noise), ('corner_hz', corners)):
        if value.shape != (AXES,) or not np.all(np.isfinite(value)) or np.any(value <= 0.0):
            raise ConfigError(f'model filter {name}: expected six positive numbers, got {value}')
    if not (isinstance(delay_periods, int) and delay_periods >= 0):
        raise ConfigError(f'model filter delay: expected an integer >= 0, got {delay_periods!r}')
    model = nominal_model(stage)
    phi, gamma = filter_model(model, dt_s, delay_periods)
    f, _ = continuous_model(model)
    m = 3 * AXES
    c = np.zeros((AXES, m))
    c[:, :AXES] = np.eye(AXES)
    gain = np.zeros((phi.shape[0], AXES))
    gain[:m], prior = disturbance_observer_gain(phi[:m, :m], c, noise, corners, dt_s)
    pose = np.asarray(stage.operating_pose, dtype=np.float64)
    wrench = force_kinematics_matrix(stage, pose) * current_gains(
        stage, np.full(len(stage.actuators), stage.air_gap_m)
    )
    inverse_inertia = model.inverse_inertia
    return ModelFilterDesign(
        phi=phi,
        gamma=gamma,
        gain=gain,
        wrench_of_currents=np.asarray(wrench, dtype=np.float64),
        inverse_inertia=inverse_inertia,
        gravity_acceleration=inverse_inertia * model.gravity_wrench,
        operating_pose=pose,
        delay_periods=delay_periods,
        continuous_f=f,
        innovation_covariance=c @ prior @ c.T + np.diag(noise**2),
    )


class ModelFilter:
    """The filter's state and its two steps; :meth:`predict` then :meth:`correct`.

    Parameters
    ----------
    design
        The matrices (:func:`model_filter_design`).
    """

    def __init__(self, design: ModelFilterDesign) -> None:
        self.design = design
        self.state: FloatArray = np.zeros(design.phi.shape[0])
        self.command: FloatArray = np.zeros(AXES)
        """The acceleration of the currents applied next (per unit inertia), (6,)."""
        self._wrench_scaled = design.inverse_inertia[:, None] * design.wrench_of_currents
        self._rows = design.gain.shape[0]

    def apply(self, currents: FloatArray) -> None:
        """The coil currents (8,) [A] commanded after this sample: the input of the next
        prediction (held until the next call, as a DAQ output holds its value)."""
        self.command = self._wrench_scaled @ currents - self.design.gravity_acceleration

    def reset(self, pose: FloatArray) -> None:
        """Start at ``pose`` at rest, no disturbance, the command history at the current
        command."""
        state = self.state
        state[:] = 0.0
        state[:AXES] = pose - self.design.operating_pose
        for lag in range(self.design.delay_periods):
            state[(3 + lag) * AXES : (4 + lag) * AXES] = self.command

    def predict(self, periods: int = 1) -> None:
        """Propagate ``periods`` sample periods with the held command."""
        design = self.design
        for _ in range(periods):
            self.state = design.phi @ self.state + design.gamma @ self.command

    def correct(self, measured_pose: FloatArray) -> FloatArray:
        """Blend in one solved pose; returns the innovation (measured - predicted pose)."""
        innovation: FloatArray = measured_pose - self.design.operating_pose - self.state[:AXES]
        self.state += self.design.gain @ innovation
        return innovation

    @property
    def pose(self) -> FloatArray:
        """Filtered pose (x, y, z, psi, phi, theta) [m, rad]."""
        result: FloatArray = self.state[:AXES] + self.design.operating_pose
        return result

    @property
    def velocity(self) -> FloatArray:
        """Estimated velocity [m/s, rad/s]."""
        result: FloatArray = self.state[AXES : 2 * AXES].copy()
        return result

    @property
    def disturbance_acceleration(self) -> FloatArray:
        """d (6,) [m/s^2, rad/s^2]: the acceleration the model does not explain."""
        result: FloatArray = self.state[2 * AXES : 3 * AXES].copy()
        return result

    @property
    def acceleration(self) -> FloatArray:
        """The model's acceleration now: ``A0 dX + K0 (X - x0) + w_acting + d``."""
        design = self.design
        state = self.state
        n = design.delay_periods
        acting = self.command if n == 0 else state[(2 + n) * AXES : (3 + n) * AXES]
        result: FloatArray = (
            design.continuous_f[AXES:] @ state[: 2 * AXES] + acting + state[2 * AXES : 3 * AXES]
        )
        return result
