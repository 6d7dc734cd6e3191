"""Open-coil detection from the coil-current read-back: commanded against measured currents.

The driver runs it each cycle where the backend reads the coil currents back
(:attr:`~positioner_driver.daq.DaqCapabilities.current_readback`); a batch loop of the cores
runs it on the simulator's coil currents.

A coil whose current does not follow its command (an open circuit, a dead amplifier channel)
is flagged once the current it carries, over a short exponential window, falls below a
fraction of the current it was asked for. Per coil, window ``w`` and sample ``n``::

    m_n = a_w m_{n-1} + i_meas^2,   e_n = a_w e_{n-1} + i_cmd^2,   a_w = exp(-dt / tau_w)

``g = sqrt(m / e)`` is the coil's apparent current gain (1 when it follows, the read-back
noise over the command when open). Energies, not the correlation of command and read-back:
the ratio does not depend on the actuation delay and amplifier lag between the two (a
command that is mostly sensor noise decorrelates from its read-back one sample later). The
command's term ``i_cmd^2`` is the smallest square of the last ``1 + lag_samples`` commands, so
a read-back up to ``lag_samples`` periods behind a fast-changing command is not taken for a
missing current. A
window judges a coil only while it holds enough command (window RMS ``>= min_command_a`` of
that window, ``e >= min^2 / (1 - a)``): a short window with a high floor catches a coil that
carries a large current (the vertical coils' bias) within a few samples, a longer one with a
low floor a coil that carries only the small control currents. ``g < gain_threshold`` in any
judging window for ``confirm_samples`` samples in a row flags the coil; a flag stays until
:meth:`CoilMonitor.reset`. A coil that is never commanded cannot be judged (nor is it
needed). A short that keeps the current flowing but loses the force is not visible to a
current read-back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_driver.errors import ConfigError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

Window = tuple[float, float]
"""``(time_constant_s, min_command_a)`` of one exponential window."""


@dataclass(frozen=True)
class CoilMonitorConfig:
    """The read-back test's settings.

    ``windows`` the exponential windows ``(tau [s], min_command_a [A])``: each judges a coil
    while its RMS command is at least ``min_command_a`` (set above the read-back noise);
    ``gain_threshold`` the apparent current gain below which a coil is failing [1];
    ``confirm_samples`` how many samples in a row it must be [1]; ``lag_samples`` how many
    periods the read-back may lag the command [1]; ``dt_s`` the sample period [s].
    """

    dt_s: float = 1e-3
    windows: tuple[Window, ...] = ((0.5e-3, 10e-3), (5e-3, 1e-3))
    gain_threshold: float = 0.5
    confirm_samples: int = 1
    lag_samples: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise ConfigError(f'coil monitor dt_s: must be finite and > 0, got {self.dt_s!r}')
        if not self.windows:
            raise ConfigError('coil monitor windows: at least one (time_constant_s, min_a)')
        for window in self.windows:
            if len(window) != 2 or not all(math.isfinite(v) and v > 0.0 for v in window):
                raise ConfigError(
                    'coil monitor windows: each must be (time_constant_s, min_command_a), '
                    f'both finite and > 0, got {window!r}'
                )
        if not 0.0 < self.gain_threshold < 1.0:
            raise ConfigError(
                f'coil monitor gain_threshold: must lie in (0, 1), got {self.gain_threshold!r}'
            )
        for name, low in (('confirm_samples', 1), ('lag_samples', 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= 100:
                raise ConfigError(
                    f'coil monitor {name}: must be an int in {low}..100, got {value!r}'
                )

    def detection_time_s(self, current_a: float) -> float:
        """Worst-case detection time of an open coil that carried a steady ``current_a`` (well
        above the read-back noise): the shortest window that judges it, whose gain
        ``exp(-t / 2 tau)`` crosses the threshold after ``2 tau ln(1 / threshold)``, rounded up
        to a sample, one sample more for the read-back noise and ``confirm_samples - 1`` more
        [s]; inf if none judges it."""
        taus = [tau for tau, floor in self.windows if abs(current_a) >= floor]
        if not taus:
            return math.inf
        crossing = 2.0 * min(taus) * math.log(1.0 / self.gain_threshold)
        return (math.ceil(crossing / self.dt_s - 1e-9) + self.confirm_samples) * self.dt_s


class CoilMonitor:
    """Per-coil read-back test (module docstring); :meth:`update` once per sample."""

    def __init__(self, config: CoilMonitorConfig | None = None, coils: int = 8) -> None:
        self.config = config or CoilMonitorConfig()
        taus = np.array([tau for tau, _ in self.config.windows])
        floors = np.array([floor for _, floor in self.config.windows])
        self._keep = np.exp(-self.config.dt_s / taus)[:, None]
        self._min_energy = (floors**2 / (1.0 - self._keep[:, 0]))[:, None]
        self._measured = np.zeros((taus.size, coils))
        self._energy = np.zeros((taus.size, coils))
        self._count = np.zeros(coils, dtype=np.int64)
        self._failed = np.zeros(coils, dtype=np.bool_)
        self._recent = np.zeros((self.config.lag_samples + 1, coils))
        self._next = 0

    @property
    def failed(self) -> BoolArray:
        """Per coil: flagged as not following its command (a copy)."""
        return self._failed.copy()

    def reset(self) -> None:
        """Forget the windows and the flags."""
        self._measured[:] = 0.0
        self._energy[:] = 0.0
        self._count[:] = 0
        self._failed[:] = False
        self._recent[:] = 0.0

    def update(self, commanded: FloatArray, measured: FloatArray) -> BoolArray:
        """Take one sample's commanded and measured currents (8,) [A]; the newly flagged coils.

        ``measured`` is the read-back of the period ``commanded`` was held over. A coil whose
        command or read-back is not finite is skipped this sample (its windows hold).
        """
        ok = np.isfinite(measured) & np.isfinite(commanded)
        cmd = np.where(ok, commanded, 0.0)
        meas = np.where(ok, measured, 0.0)
        recent = self._recent
        recent[self._next] = np.where(ok, cmd * cmd, recent[self._next - 1])
        self._next = (self._next + 1) % recent.shape[0]
        keep = np.where(ok, self._keep, 1.0)
        self._measured *= keep
        self._measured += meas * meas
        self._energy *= keep
        self._energy += np.where(ok, recent.min(axis=0), 0.0)
        threshold = self.config.gain_threshold
        low_in = (self._energy >= self._min_energy) & (
            self._measured < threshold * threshold * self._energy
        )
        low = ok & np.any(low_in, axis=0)
        self._count = np.where(low, self._count + 1, np.where(ok, 0, self._count))
        new = (self._count >= self.config.confirm_samples) & ~self._failed
        self._failed |= new
        return new
