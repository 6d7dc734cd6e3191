"""LQG baseline: steady-state Kalman filter with force-disturbance states + LQR (pure numpy).

The model is the controller's own nominal model (eq. 10, :func:`~.model.nominal_model`), per
unit inertia and linearised about the operating point x0, with a constant (random-walk)
disturbance acceleration ``d`` per axis and ``n`` samples of actuation delay::

    ddX = A0 dX + K0 (X - x0) + w(t - n dt) + d,    K0 = B_d0 dD/dX,    dd/dt = white

``w = B_u0 U_ctrl`` is the commanded acceleration (eq. 13), held over each period (zero-order
hold). Its exact discretisation at ``dt`` is ``z_{k+1} = Phi z_k + Gamma w_k``, state ``z = [X -
x0, dX, d, w_{k-1} .. w_{k-n}]``; the pose (from the pose estimator) is measured.

Design rules, per axis i (``bandwidth`` omega_c, ``observer_bandwidth`` omega_o):

* LQR on ``[X - x0, dX, w history]`` with cost ``sum dt (omega_c^4 e_i^2 + w_i^2)``: for the
  double integrator its closed-loop poles are the 2nd-order Butterworth pair at omega_c. It is
  designed on each axis' own terms (the diagonals of A0 and K0): on the coupled model the
  gain uses the translations to steer the rotations through the drag coupling of eq. 7 and
  feeds the rotations' larger sensor noise into x and y (hold noise about doubled in the
  batch loop, docs/control.md). Its eigenvalues on the coupled model are checked by tests.
* Kalman filter with measurement noise ``r_i`` (the single-sample pose noise of the stage's
  sensors) and disturbance random-walk variance ``r_i omega_o^6 dt^2`` per period: for the
  triple integrator from d to the pose its poles are the 3rd-order Butterworth set at omega_o.
  The disturbance estimate is the law's integral action. The command history is known
  exactly, so the filter gain is that of the plant and disturbance states alone.

The law ``w = w_ff - d_hat - K (z_hat - z_ref)`` with ``w_ff`` the nominal feedforward of the
setpoint (:func:`~.pid.model_feedforward`) and ``z_ref = [X_d - x0, dX_d, (w_ff - d_hat) ...]``.
The filter is told the acceleration actually delivered after the eq. 13 limiting, so a
saturated period winds nothing up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from positioner_control.control.config import FloatArray
from positioner_control.control.model import NominalModel
from positioner_control.control.pid import model_feedforward, model_stiffness
from positioner_control.errors import ConfigError

AXES = 6


def continuous_model(model: NominalModel, coupled: bool = True) -> tuple[FloatArray, FloatArray]:
    """``(F, G)`` of ``d/dt [X - x0; dX] = F [X - x0; dX] + G w`` (eq. 10), (12, 12), (12, 6).

    ``coupled`` False keeps only each axis' own terms (the diagonals of A0 and K0).
    """
    a0, _, _ = model.normalised()
    stiffness = model_stiffness(model)
    if not coupled:
        a0, stiffness = np.diag(np.diag(a0)), np.diag(np.diag(stiffness))
    f = np.zeros((2 * AXES, 2 * AXES))
    f[:AXES, AXES:] = np.eye(AXES)
    f[AXES:, :AXES] = stiffness
    f[AXES:, AXES:] = a0
    g = np.zeros((2 * AXES, AXES))
    g[AXES:] = np.eye(AXES)
    return f, g


def zero_order_hold(f: FloatArray, g: FloatArray, dt_s: float) -> tuple[FloatArray, FloatArray]:
    """Exact discretisation ``(Phi, Gamma)`` of ``dx/dt = F x + G w`` with ``w`` held for dt."""
    n, m = g.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = f
    block[:n, n:] = g
    result = scipy.linalg.expm(block * dt_s)
    return result[:n, :n], result[:n, n:]


def _riccati(a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray, what: str) -> FloatArray:
    """The discrete algebraic Riccati equation's stabilising solution, or a ConfigError."""
    try:
        result: FloatArray = scipy.linalg.solve_discrete_are(a, b, q, r)
    except (ValueError, np.linalg.LinAlgError) as error:
        raise ConfigError(
            f'lqg: no stabilising {what} solution for these bandwidths: {error}'
        ) from error
    return result


def lqr_gain(phi: FloatArray, gamma: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
    """Discrete LQR gain K of ``w = -K x`` minimising ``sum x'Qx + w'Rw``."""
    p = _riccati(phi, gamma, q, r, 'LQR')
    gain: FloatArray = np.asarray(
        np.linalg.solve(r + gamma.T @ p @ gamma, gamma.T @ p @ phi), dtype=np.float64
    )
    return gain


def steady_state_kalman_gain(
    phi: FloatArray, c: FloatArray, q: FloatArray, r: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``(L, P)``: the filter gain of ``x_k|k = x_k|k-1 + L (y - C x_k|k-1)`` and the steady
    prior covariance P for ``x' = Phi x + noise(Q)``, ``y = C x + noise(R)``."""
    p = _riccati(phi.T, c.T, q, r, 'Kalman filter')
    gain: FloatArray = np.asarray(np.linalg.solve(c @ p @ c.T + r, c @ p).T, dtype=np.float64)
    return gain, p


@dataclass(frozen=True)
class LqgDesign:
    """The matrices of the law: filter model ``phi`` (n, n), ``gamma`` (n, 6), measurement ``c``
    (6, n), Kalman gain ``kalman`` (n, 6), LQR gain ``lqr`` (6, n - 6) on ``[X - x0, dX, w
    history]``, ``delay_samples``; n = 18 + 6 delay."""

    phi: FloatArray
    gamma: FloatArray
    c: FloatArray
    kalman: FloatArray
    lqr: FloatArray
    delay_samples: int

    @property
    def closed_loop_matrix(self) -> FloatArray:
        """``Phi_c - Gamma_c K`` of the controlled part (state feedback, no disturbance)."""
        keep = _controlled(self.delay_samples)
        phi = self.phi[np.ix_(keep, keep)]
        gamma = self.gamma[keep]
        result: FloatArray = phi - gamma @ self.lqr
        return result


def _controlled(delay: int) -> FloatArray:
    """Indices of ``[X - x0, dX, w history]`` in the filter state."""
    return np.concatenate([np.arange(2 * AXES), np.arange(3 * AXES, (3 + delay) * AXES)]).astype(
        np.intp
    )


def filter_model(
    model: NominalModel, dt_s: float, delay_samples: int, coupled: bool = True
) -> tuple[FloatArray, FloatArray]:
    """``(Phi, Gamma)`` of the filter state ``[X - x0, dX, d, w_{k-1} .. w_{k-n}]``."""
    f, g = continuous_model(model, coupled)
    phi_p, gamma_p = zero_order_hold(f, g, dt_s)
    n = (3 + delay_samples) * AXES
    phi = np.zeros((n, n))
    gamma = np.zeros((n, AXES))
    plant, dist = slice(0, 2 * AXES), slice(2 * AXES, 3 * AXES)
    phi[plant, plant] = phi_p
    phi[plant, dist] = gamma_p
    phi[dist, dist] = np.eye(AXES)
    if delay_samples == 0:
        gamma[plant] = gamma_p
        return phi, gamma
    phi[plant, n - AXES :] = gamma_p  # the oldest command acts now
    gamma[3 * AXES : 4 * AXES] = np.eye(AXES)
    for lag in range(1, delay_samples):
        rows = slice((3 + lag) * AXES, (4 + lag) * AXES)
        cols = slice((2 + lag) * AXES, (3 + lag) * AXES)
        phi[rows, cols] = np.eye(AXES)
    return phi, gamma


def lqg_design(
    model: NominalModel,
    dt_s: float,
    bandwidth_rad_s: FloatArray,
    observer_bandwidth_rad_s: FloatArray,
    measurement_noise: FloatArray,
    delay_samples: int = 0,
) -> LqgDesign:
    """The LQR and steady-state Kalman gains of the module docstring's design rules.

    ``measurement_noise`` is the pose noise per axis (1 sigma) [m, rad].
    """
    wc = np.asarray(bandwidth_rad_s, dtype=np.float64)
    wo = np.asarray(observer_bandwidth_rad_s, dtype=np.float64)
    noise = np.asarray(measurement_noise, dtype=np.float64)
    for name, value in (('bandwidth', wc), ('observer bandwidth', wo), ('noise', noise)):
        if value.shape != (AXES,) or not np.all(np.isfinite(value)) or np.any(value <= 0.0):
            raise ConfigError(f'lqg {name}: expected six positive numbers, got {value!r}')
    phi, gamma = filter_model(model, dt_s, delay_samples)
    n = phi.shape[0]
    c = np.zeros((AXES, n))
    c[:, :AXES] = np.eye(AXES)
    keep = _controlled(delay_samples)
    q_lqr = np.zeros((keep.size, keep.size))
    q_lqr[:AXES, :AXES] = np.diag(dt_s * wc**4)
    phi_axes, gamma_axes = filter_model(model, dt_s, delay_samples, coupled=False)
    lqr = lqr_gain(phi_axes[np.ix_(keep, keep)], gamma_axes[keep], q_lqr, dt_s * np.eye(AXES))
    r = np.diag(noise**2)
    # the command history is known exactly (no noise, zero covariance): its gain rows are zero
    # and the filter is the steady-state one of the plant and disturbance states
    m = 3 * AXES
    q_kf = np.zeros((m, m))
    q_kf[2 * AXES :, 2 * AXES :] = np.diag(noise**2 * wo**6 * dt_s**2)
    kalman = np.zeros((n, AXES))
    kalman[:m], _ = steady_state_kalman_gain(phi[:m, :m], c[:, :m], q_kf, r)
    return LqgDesign(phi, gamma, c, kalman, lqr, delay_samples)


class LqgLaw:
    """The filter and the law of the module docstring; :meth:`demand` then :meth:`update`."""

    def __init__(self, model: NominalModel, design: LqgDesign) -> None:
        self.model = model
        self.design = design
        self._keep = _controlled(design.delay_samples)
        self.estimate = np.zeros(design.phi.shape[0])
        self._started = False
        self._command = np.zeros(AXES)

    @property
    def disturbance(self) -> FloatArray:
        """d_hat (6,) [m/s^2 | rad/s^2 per unit inertia]."""
        result: FloatArray = self.estimate[2 * AXES : 3 * AXES]
        return result

    def reset(self) -> None:
        """The next :meth:`demand` starts the filter from the pose it is given."""
        self._started = False

    def continue_from(self, other: LqgLaw) -> None:
        """Take over the filter state of ``other`` (same delay; new gains)."""
        if other.design.delay_samples == self.design.delay_samples:
            self.estimate[:] = other.estimate
            self._started = other._started

    def demand(
        self,
        pose: FloatArray,
        velocity: FloatArray,
        setpoint_pose: FloatArray,
        setpoint_velocity: FloatArray,
        setpoint_acceleration: FloatArray,
    ) -> FloatArray:
        """Filter correction with ``pose``, then the commanded acceleration ``w`` (6,)."""
        x0 = self.model.operating_pose
        z = self.estimate
        if not self._started:
            z[:] = 0.0
            z[:AXES] = pose - x0
            z[AXES : 2 * AXES] = velocity
            self._started = True
        d = self.design
        z += d.kalman @ (pose - x0 - z[:AXES])
        steady = (
            model_feedforward(self.model, setpoint_pose, setpoint_velocity, setpoint_acceleration)
            - z[2 * AXES : 3 * AXES]
        )
        deviation = z[self._keep]
        deviation[:AXES] -= setpoint_pose - x0
        deviation[AXES : 2 * AXES] -= setpoint_velocity
        if d.delay_samples:
            deviation[2 * AXES :] -= np.tile(steady, d.delay_samples)
        self._command = steady - d.lqr @ deviation
        return self._command

    def update(self, applied: FloatArray) -> None:
        """Predict the next period with the acceleration ``applied`` after limiting."""
        d = self.design
        self.estimate = d.phi @ self.estimate + d.gamma @ applied
