"""Smooth scalar shapes and quintic segments the profiles are built from.

Every shape is a polynomial evaluated in normalised time ``u = t / T`` in [0, 1]; it returns
the value and its first two derivatives with respect to *time* (already divided by ``T`` and
``T**2``), so the profiles' velocities and accelerations are analytic.
"""

from __future__ import annotations

import numpy as np

from positioner_control.trajectory.sample import FloatArray

Shape3 = tuple[FloatArray, FloatArray, FloatArray]


def minimum_jerk(t_s: FloatArray, duration_s: float) -> Shape3:
    """Rest-to-rest minimum-jerk blend ``s = 10u^3 - 15u^4 + 6u^5`` from 0 to 1 over T.

    Peak ``ds/dt = 1.875 / T``, peak ``|d2s/dt2| = 5.7735 / T^2``; zero velocity and
    acceleration at both ends.
    """
    u = np.clip(t_s / duration_s, 0.0, 1.0)
    value = u**3 * (10.0 + u * (-15.0 + 6.0 * u))
    rate = 30.0 * u**2 * (1.0 - u) ** 2 / duration_s
    curvature = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / duration_s**2
    return value, rate, curvature


def blended_ramp(t_s: FloatArray, duration_s: float, blend_s: float) -> Shape3:
    """A ramp from 0 to 1 over T at constant speed, its corners blended over ``blend_s`` each.

    The speed rises from 0 to ``V = 1 / (T - blend_s)`` with a minimum-jerk shape over the
    first ``blend_s``, stays at V and falls symmetrically over the last ``blend_s``; so the
    acceleration is continuous and ``|d2s/dt2| <= 1.875 V / blend_s``. ``2 blend_s <= T``.
    """
    speed = 1.0 / (duration_s - blend_s)
    t = np.clip(t_s, 0.0, duration_s)
    head = _ramp_head(t, blend_s, speed)
    tail = _ramp_head(duration_s - t, blend_s, speed)
    in_tail = t > 0.5 * duration_s
    value = np.where(in_tail, 1.0 - tail[0], head[0])
    rate = np.where(in_tail, tail[1], head[1])
    curvature = np.where(in_tail, -tail[2], head[2])
    return value, rate, curvature


def _ramp_head(t: FloatArray, blend_s: float, speed: float) -> Shape3:
    """Start of :func:`blended_ramp`: speed ``V s(t / blend)``, then constant ``V``."""
    u = np.clip(t / blend_s, 0.0, 1.0)
    distance = speed * blend_s * u**4 * (2.5 + u * (-3.0 + u))
    value = np.where(t < blend_s, distance, speed * (t - 0.5 * blend_s))
    smooth, slope, _ = minimum_jerk(t, blend_s)
    return value, speed * smooth, speed * slope


def envelope(t_s: FloatArray, duration_s: float, fade_s: float) -> Shape3:
    """0 -> 1 minimum-jerk fade over the first ``fade_s``, 1, and 1 -> 0 over the last."""
    rise = minimum_jerk(t_s, fade_s)
    fall = minimum_jerk(duration_s - t_s, fade_s)
    return (
        rise[0] * fall[0],
        rise[1] * fall[0] - rise[0] * fall[1],
        (rise[2] * fall[0] - 2.0 * rise[1] * fall[1] + rise[0] * fall[2]),
    )


def quintic_coefficients(
    start: tuple[FloatArray, FloatArray, FloatArray],
    end: tuple[FloatArray, FloatArray, FloatArray],
    duration_s: float,
) -> FloatArray:
    """Coefficients (6, n) in normalised time of the quintic joining two (p, v, a) states.

    ``start`` and ``end`` are (pose, velocity, acceleration) arrays of shape (n,); the quintic
    meets all six boundary conditions (the minimum-jerk solution, paper-independent).
    """
    p0, v0, a0 = start
    p1, v1, a1 = end
    big_v0, big_v1 = v0 * duration_s, v1 * duration_s
    big_a0, big_a1 = a0 * duration_s**2, a1 * duration_s**2
    d = p1 - p0
    return np.array(
        [
            p0,
            big_v0,
            0.5 * big_a0,
            10.0 * d - 6.0 * big_v0 - 4.0 * big_v1 - 0.5 * (3.0 * big_a0 - big_a1),
            -15.0 * d + 8.0 * big_v0 + 7.0 * big_v1 + 0.5 * (3.0 * big_a0 - 2.0 * big_a1),
            6.0 * d - 3.0 * big_v0 - 3.0 * big_v1 - 0.5 * (big_a0 - big_a1),
        ]
    )


def evaluate_quintic(coefficients: FloatArray, t_s: FloatArray, duration_s: float) -> Shape3:
    """Value, time derivative and second time derivative (N, n) of a quintic at ``t_s`` (N,)."""
    u = np.clip(t_s / duration_s, 0.0, 1.0)[:, None]
    c = coefficients
    value = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
    rate = c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * 5.0 * c[5])))
    curvature = 2.0 * c[2] + u * (6.0 * c[3] + u * (12.0 * c[4] + u * 20.0 * c[5]))
    return value, rate / duration_s, curvature / duration_s**2
