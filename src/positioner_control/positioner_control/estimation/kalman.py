"""Steady-state Kalman filter on a constant-acceleration model, one per DOF.

Only positions are measured (the solved pose). Each DOF gets a state ``(position, velocity,
acceleration)`` driven by white jerk of spectral density ``q``; the measurement is the solved
pose with white noise of variance ``r`` (the sensors' noise mapped through the inverse sensor
Jacobian). The gains are the steady-state ones (discrete Riccati equation, solved once), so an
update costs a few small array operations. The solved pose's noise is correlated between z and
psi (both use s1..s3); the per-DOF filters ignore that: slightly suboptimal, not biased.

Tuning by bandwidth: for a triple integrator the steady-state filter is a third-order
Butterworth low-pass of the measurement with corner ``omega = (q / r_c)^(1/6)``, where
``r_c = r dt`` is the measurement noise density. :func:`jerk_psd_for_bandwidth` inverts that,
so the filter is configured by its position bandwidth [Hz]; :func:`frequency_response` gives
the discrete filter's exact response (the tests check the -3 dB point).

Skipped samples: a correction ``n`` nominal periods after the previous one uses the steady-state
gain of a filter sampled every ``n dt`` (same bandwidth), not the one-period gain. The one-period
gain applied after a longer prediction is a different, slower and worse-damped filter (spectral
radius of ``(I - K H) F(n dt)``: 0.939 at n = 1, 0.957 at 2, 1.0003 at 4, i.e. unstable from 4
periods on), and a 1 kHz loop whose estimator skips every second sample lost the platen with it
(docs/driver.md). :func:`periods_between` rounds the elapsed time to whole periods.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from positioner_control.estimation.sensor_model import FloatArray

MEASUREMENT_ROW = np.array([[1.0, 0.0, 0.0]])


def transition_matrix(dt_s: float) -> FloatArray:
    """Constant-acceleration transition ``F(dt)`` of one DOF, shape (3, 3)."""
    return np.array([[1.0, dt_s, 0.5 * dt_s * dt_s], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])


def white_jerk_covariance(dt_s: float, jerk_psd: float) -> FloatArray:
    """Process noise ``Q`` of white jerk with spectral density ``jerk_psd`` over ``dt_s``."""
    t = dt_s
    return jerk_psd * np.array(
        [
            [t**5 / 20.0, t**4 / 8.0, t**3 / 6.0],
            [t**4 / 8.0, t**3 / 3.0, t**2 / 2.0],
            [t**3 / 6.0, t**2 / 2.0, t],
        ]
    )


def jerk_psd_for_bandwidth(corner_hz: float, measurement_variance: float, dt_s: float) -> float:
    """Jerk density ``q = r dt (2 pi f_c)^6`` that puts the filter's poles at ``corner_hz``."""
    return measurement_variance * dt_s * (2.0 * math.pi * corner_hz) ** 6


def steady_state_gain(dt_s: float, measurement_variance: float, corner_hz: float) -> FloatArray:
    """Steady-state Kalman gain ``(k_pos, k_vel, k_acc)`` of one DOF, shape (3,).

    The Riccati equation is solved in scaled units (state ``(p, v dt, a dt^2)``, noise relative
    to ``measurement_variance``) so that it stays well conditioned for micrometre noise.
    """
    unit_step = transition_matrix(1.0)
    ratio = jerk_psd_for_bandwidth(corner_hz, measurement_variance, dt_s) / measurement_variance
    scaled_noise = white_jerk_covariance(1.0, ratio * dt_s**5)
    prior = scipy.linalg.solve_discrete_are(
        unit_step.T, MEASUREMENT_ROW.T, scaled_noise, np.ones((1, 1))
    )
    scaled_gain = prior[:, 0] / (prior[0, 0] + 1.0)
    gain: FloatArray = scaled_gain / np.array([1.0, dt_s, dt_s * dt_s])
    return gain


def frequency_response(gain: FloatArray, dt_s: float, frequency_hz: float) -> FloatArray:
    """Response of the filter's (position, velocity, acceleration) to the measurement.

    Complex (3,) at ``frequency_hz``: position ideally 1, velocity ``j w``, acceleration
    ``-w^2``; the phase of ``response[1] / (j w)`` gives the velocity lag.
    """
    transition = transition_matrix(dt_s)
    closed_loop = (np.eye(3) - np.outer(gain, MEASUREMENT_ROW[0])) @ transition
    z = np.exp(1j * 2.0 * math.pi * frequency_hz * dt_s)
    response: FloatArray = np.linalg.solve(z * np.eye(3) - closed_loop, gain) * z
    return response


MAX_GAIN_PERIODS = 64
"""Most sample periods between corrections with a gain of their own (longer gaps use this one)."""


def gain_periods(dt_s: float, invalid_after_s: float) -> int:
    """How many gains a filter needs: one per whole period up to ``invalid_after_s`` (a longer
    gap restarts the filter), at most :data:`MAX_GAIN_PERIODS`."""
    return max(1, min(MAX_GAIN_PERIODS, int(invalid_after_s / dt_s + 1e-9) + 1))


def periods_between(elapsed_s: float, dt_s: float, periods: int) -> int:
    """``elapsed_s`` in whole periods of ``dt_s``, rounded, within ``[1, periods]``."""
    n = int(elapsed_s / dt_s + 0.5) if elapsed_s > 0.0 else 1
    return min(max(n, 1), periods)


class PoseFilter:
    """Six independent steady-state constant-acceleration Kalman filters (one per DOF).

    Parameters
    ----------
    dt_s
        Nominal sample period the gains are computed for [s].
    measurement_std
        Noise of the solved pose per DOF [m or rad], shape (6,).
    bandwidth_hz
        Position bandwidth (-3 dB) per DOF [Hz], shape (6,).
    periods
        Gains for corrections 1 .. ``periods`` nominal periods apart (module docstring).
    """

    def __init__(
        self,
        dt_s: float,
        measurement_std: FloatArray,
        bandwidth_hz: FloatArray,
        periods: int = 1,
    ) -> None:
        self.dt_s = dt_s
        self.gains: FloatArray = np.array(
            [
                np.column_stack(
                    [
                        steady_state_gain(n * dt_s, float(std) ** 2, float(band))
                        for std, band in zip(measurement_std, bandwidth_hz, strict=True)
                    ]
                )
                for n in range(1, max(1, periods) + 1)
            ]
        )
        """``gains[n - 1]``: rows (position, velocity, acceleration) for ``n`` periods,
        shape (periods, 3, 6)."""
        self.gain: FloatArray = self.gains[0]
        self.state: FloatArray = np.zeros((3, 6))
        self._transition = transition_matrix(dt_s)

    def reset(self, pose: FloatArray) -> None:
        """Start at ``pose`` at rest (zero velocity and acceleration)."""
        self.state = np.zeros((3, 6))
        self.state[0] = pose

    def predict(self, dt_s: float) -> None:
        """Propagate the state by ``dt_s`` [s] with the constant-acceleration model."""
        if dt_s > 0.0:
            transition = self._transition
            transition[0, 1] = transition[1, 2] = dt_s
            transition[0, 2] = 0.5 * dt_s * dt_s
            self.state = transition @ self.state

    def hold_velocity(self) -> None:
        """Drop the acceleration estimate: while coasting, extrapolate at constant velocity."""
        self.state[2] = 0.0

    def correct(self, measured_pose: FloatArray, elapsed_s: float | None = None) -> None:
        """Blend in one measured pose with the steady-state gains for ``elapsed_s`` since the
        previous correction (None: one period)."""
        periods = (
            1 if elapsed_s is None else periods_between(elapsed_s, self.dt_s, len(self.gains))
        )
        self.state += self.gains[periods - 1] * (measured_pose - self.state[0])

    @property
    def pose(self) -> FloatArray:
        """Filtered pose (x, y, z, psi, phi, theta)."""
        result: FloatArray = self.state[0].copy()
        return result

    @property
    def velocity(self) -> FloatArray:
        """Estimated velocity [m/s, rad/s]."""
        result: FloatArray = self.state[1].copy()
        return result

    @property
    def acceleration(self) -> FloatArray:
        """Estimated acceleration [m/s^2, rad/s^2]."""
        result: FloatArray = self.state[2].copy()
        return result
