"""The sensor calibration check's excitation: known coil currents added to the command.

One source for the offline check on the simulated stage
(:mod:`positioner_bringup.calibration_run`) and the controller node, which adds it to its
command on the live graph (``~/start_excitation``, docs/calibration.md):

* on each of the six control axes (x, y, z, psi, phi, theta) a random telegraph of
  ``+-amplitude_a`` (eq. 9's control vector U, held ``pulse_s``, independent per axis, its
  steps smoothed), put on the coils through the allocation matrix (eq. 9);
* currents that make no wrench at the operating pose (the null space of eq. 9's coil map):
  ``null_current_a`` times ``(x1, x2, y1, y2) = (+, -, -, +)`` and ``(z1, z2, z3, z4) = (+,
  +, -, -)``, positive in the first half and negative in the second. They make a stiffness
  in x and y (the gain's slope with the air gap, eq. 5), so that a pose offset changes the
  force and the fit sees it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_control.errors import ConfigError
from positioner_description import allocation_matrix

FloatArray = npt.NDArray[np.float64]
NULL_CURRENTS = np.array([[1.0, -1.0, -1.0, 1.0, 0, 0, 0, 0], [0, 0, 0, 0, 1.0, 1.0, -1.0, -1.0]])
"""Coil current patterns (coil order, eq. 6) that make no wrench at the operating pose."""


@dataclass(frozen=True)
class ExcitationConfig:
    """The excitation of the calibration check (module docstring).

    Parameters
    ----------
    duration_s
        Length of the excitation [s].
    settle_s
        Hover before it starts (the controller settles on the readings as they are) [s].
    amplitude_a
        Telegraph amplitude of each control axis, U of eq. 9 [A].
    pulse_s
        Hold time of each telegraph level [s].
    null_current_a
        Amplitude of the lateral and of the vertical wrench-free current pattern
        (:data:`NULL_CURRENTS`) [A].
    seed
        Seed of the telegraph.
    """

    duration_s: float = 8.0
    settle_s: float = 1.0
    amplitude_a: tuple[float, ...] = (0.05, 0.05, 0.03, 0.002, 0.002, 0.03)
    pulse_s: float = 0.05
    null_current_a: tuple[float, float] = (0.15, 0.0)
    seed: int = 0

    def __post_init__(self) -> None:
        for name, low, high in (
            ('duration_s', 0.5, 600.0),
            ('settle_s', 0.0, 60.0),
            ('pulse_s', 1e-3, 10.0),
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and low <= value <= high):
                raise ConfigError(f'excitation {name}: must be in [{low}, {high}], got {value!r}')
        amplitude = tuple(float(a) for a in self.amplitude_a)
        if len(amplitude) != 6 or not all(0.0 <= a <= 0.2 for a in amplitude):
            raise ConfigError(
                f'excitation amplitude_a: expected 6 numbers in [0, 0.2] A, got {self.amplitude_a}'
            )
        object.__setattr__(self, 'amplitude_a', amplitude)
        null = tuple(float(a) for a in self.null_current_a)
        if len(null) != 2 or not all(0.0 <= a <= 0.4 for a in null):
            raise ConfigError(
                f'excitation null_current_a: expected 2 numbers in [0, 0.4] A, got '
                f'{self.null_current_a}'
            )
        object.__setattr__(self, 'null_current_a', null)
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ConfigError(f'excitation seed: must be a non-negative int, got {self.seed!r}')

    def peak_current_a(self) -> float:
        """Largest coil current the excitation adds to the controller's [A]."""
        peak = np.abs(allocation_matrix()) @ np.array(self.amplitude_a)
        return float((peak + np.array(self.null_current_a) @ np.abs(NULL_CURRENTS)).max())


def excitation_currents(config: ExcitationConfig, rate_hz: float) -> FloatArray:
    """The coil currents (n, 8) [A] the excitation adds, one row per sample of ``duration_s``.

    The rows are put on the coils through the allocation matrix (eq. 9) and added to the
    controller's command before the limits (eq. 13).
    """
    n = int(round(config.duration_s * rate_hz))
    hold = max(1, int(round(config.pulse_s * rate_hz)))
    rng = np.random.default_rng(config.seed)
    levels = rng.choice((-1.0, 1.0), size=(n // hold + 1, 6))
    telegraph = np.repeat(levels, hold, axis=0)[: n + hold]
    # smooth steps (a Hann window of half a hold): far below the amplifiers' slew limit
    window = np.hanning(max(3, hold // 2 | 1))
    smooth = np.stack(
        [np.convolve(telegraph[:, a], window / window.sum(), mode='same') for a in range(6)], 1
    )
    control = smooth[:n] * np.array(config.amplitude_a)
    currents = control @ allocation_matrix().T
    sign = np.where(np.arange(n) < n // 2, 1.0, -1.0)
    currents += sign[:, None] * (np.array(config.null_current_a) @ NULL_CURRENTS)[None, :]
    result: FloatArray = currents
    return result
