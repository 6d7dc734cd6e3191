"""Giving back the impulse a failed coil did not deliver before it was found.

A coil that stops making force (a short: only the force residual shows it) is found some
milliseconds after the onset (``estimation.coil_force_monitor``: 10-11 ms for a vertical coil
on the ``lab`` plant at 1 kHz); until then the allocation still counts on it and the platen
takes the missing wrench ``W_k i_k`` (eq. 6) as a force step: with a vertical coil's 55 mA
bias, 50 mN and 3 mN m for those milliseconds. The re-allocation (eq. 9 over the other
coils) stops the loss; the momentum already lost stays, and the loop takes it back slowly
(the tilt loop's slow pole). :class:`LostImpulse` gives it back at once: the impulse
``W_k i_k lost_s`` over ``give_back_s``, as the least-norm currents of the coils left,
``pinv(W_r) W_k i_k lost_s / give_back_s`` (the seven-coil solve of
:func:`~positioner_control.control.allocation.reduced_allocation`), added to the law's
command before the eq. 13 limits
(:meth:`~positioner_control.control.controller.Controller.with_added_currents`).

``lost_s`` is the detection delay plus the actuation delay: the monitor's measured vertical
latency by default. Batch closed loop as ``bench/bench_coil_failure.py``'s (lab plant, ASMC,
Y sine, seed 1), z1 shorted at 3 s, ``lost_s`` varied (step beyond the healthy run in the
0.5 s after): 22.4 um without; with ``lost_s`` 6 / 8 / 11 / 14 / 17 ms 12.1 / 10.0
/ 8.9 / 10.2 / 16.1 um, so a latency off by 3 ms costs little. Only a fault found fast (its
onset, :attr:`~positioner_control.estimation.coil_force_monitor.CoilForceMonitor.onset_s`, at
most ``max_onset_s``) is given back: a horizontal coil found after 0.2 s has been compensated
by the loop's own integral action by then.
"""

from __future__ import annotations

import math

import numpy as np

from positioner_control.control.allocation import BoolArray, reduced_allocation
from positioner_control.control.config import FloatArray
from positioner_control.errors import ConfigError
from positioner_control.estimation.coil_force_monitor import CoilForceMonitor


class LostImpulse:
    """The give-back currents, sample by sample (module docstring).

    Parameters
    ----------
    wrench_of_currents
        ``W`` (6, coils) [N/A, N m/A] (eq. 6; ``positioner_description.coil_wrench_matrix``).
    dt_s
        Sample period [s].
    lost_s
        How long the failed coil's force was missing before the re-allocation [s].
    give_back_s
        How long the impulse is given back over [s] (whole periods, at least one).
    max_onset_s
        A fault whose onset lasted longer before its flag is not given back [s].
    """

    def __init__(
        self,
        wrench_of_currents: FloatArray,
        dt_s: float,
        lost_s: float = 0.011,
        give_back_s: float = 0.003,
        max_onset_s: float = 0.05,
    ) -> None:
        for name, value in (
            ('dt_s', dt_s),
            ('lost_s', lost_s),
            ('give_back_s', give_back_s),
            ('max_onset_s', max_onset_s),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f'lost impulse {name}: must be finite and > 0, got {value!r}')
        self._wrench = np.asarray(wrench_of_currents, dtype=np.float64)
        self._periods = max(1, round(give_back_s / dt_s))
        self._scale = lost_s / (self._periods * dt_s)
        self.max_onset_s = max_onset_s
        self._currents = np.zeros(self._wrench.shape[1])
        self._left = 0

    @property
    def active(self) -> bool:
        """True while currents are still to be given back."""
        return self._left > 0

    def start(self, coil: int, current_a: float, excluded: BoolArray, onset_s: float) -> bool:
        """Coil ``coil`` was found carrying ``current_a`` [A] but making no force, ``onset_s``
        [s] after its fault showed; ``excluded`` the coils left out now (``coil`` must be among
        them). True if the impulse is to be given back (:meth:`next_currents`)."""
        excluded = np.asarray(excluded, dtype=np.bool_)
        if not (onset_s <= self.max_onset_s and math.isfinite(current_a) and excluded[coil]):
            return False
        lost = self._wrench[:, coil] * current_a * self._scale
        self._currents[:] = reduced_allocation(self._wrench, lost[:, None], excluded)[:, 0]
        self._left = self._periods
        return True

    def start_after(self, monitor: CoilForceMonitor, new: BoolArray, excluded: BoolArray) -> bool:
        """:meth:`start` for the first coil the force test ``monitor`` flagged at this sample
        (``new``), with the current and onset it saw; False if it flagged none."""
        flagged = np.flatnonzero(new)
        if flagged.size == 0:
            return False
        k = int(flagged[0])
        return self.start(
            k, float(monitor.smoothed_currents[k]), excluded, float(monitor.onset_s[k])
        )

    def next_currents(self) -> FloatArray | None:
        """The currents (coils,) [A] to add to this sample's command, or None when done."""
        if self._left <= 0:
            return None
        self._left -= 1
        return self._currents.copy()
